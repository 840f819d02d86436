//! Core samples to messages, for `simulate` and tests: velocity samples as input
//! messages, the simulators' truth as `SimTruth`, the strapdown INS's IMU and position.

use crate::estimation::estimator::{AXES, VelocitySample};
use crate::io::msgs::{
    self, ChannelTruth, Header, Imu, NavSatFix, Odometry, SimTruth, Time, Twist, TwistStamped,
    TwistWithCovariance, TwistWithCovarianceStamped, Vector3, Vector3Stamped,
};
use crate::params::{Frame, VelocityMsgType};
use crate::sim::{SimConfig, Truth};

/// A header with `stamp_ns` and `frame_id`.
pub(crate) fn header(stamp_ns: i64, frame_id: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp_ns),
        frame_id: frame_id.to_string(),
    }
}

/// A sample as a CDR message of type `ty`, the velocity expressed in `frame` (the
/// simulator's samples are ENU). The covariance, where the type has one, is unknown
/// (-1), as the simulator's aid noise is the estimator's `aid_velocity_sigma`. An
/// `Odometry` is written as its definition says, with the body axes those of `frame`
/// (orientation the identity), so its twist in `child_frame_id` is the sample's
/// velocity; `odometry_msg` writes one for a body with any attitude.
///
/// # Errors
/// [`msgs::CdrError`] if encoding fails.
pub fn encode_velocity(
    ty: VelocityMsgType,
    frame: Frame,
    s: &VelocitySample,
) -> Result<Vec<u8>, msgs::CdrError> {
    let v = s.velocity;
    let linear = match frame {
        Frame::Enu => Vector3 {
            x: v[0],
            y: v[1],
            z: v[2],
        },
        Frame::Ned => Vector3 {
            x: v[1],
            y: v[0],
            z: -v[2],
        },
    };
    let h = header(s.stamp_ns, frame.as_str());
    let twist = Twist {
        linear,
        ..Twist::default()
    };
    let mut cov = [0.0; 36];
    cov[0] = -1.0;
    let twc = TwistWithCovariance {
        twist,
        covariance: cov,
    };
    match ty {
        VelocityMsgType::TwistStamped => msgs::encode_cdr(&TwistStamped { header: h, twist }),
        VelocityMsgType::TwistWithCovarianceStamped => {
            msgs::encode_cdr(&TwistWithCovarianceStamped {
                header: h,
                twist: twc,
            })
        }
        VelocityMsgType::Vector3Stamped => msgs::encode_cdr(&Vector3Stamped {
            header: h,
            vector: linear,
        }),
        VelocityMsgType::Odometry => {
            let v = nalgebra::Vector3::new(linear.x, linear.y, linear.z);
            let mut m = odometry_msg(
                s.stamp_ns,
                (frame.as_str(), "base_link"),
                &nalgebra::UnitQuaternion::identity(),
                &v,
                &nalgebra::Matrix3::zeros(),
            );
            m.twist.covariance = twc.covariance;
            msgs::encode_cdr(&m)
        }
    }
}

/// A `nav_msgs/msg/Odometry` as a standard-conforming publisher writes it: the body's
/// attitude `orientation` (body to the navigation frame `frame_id`) in
/// `pose.pose.orientation`, and the navigation-frame velocity `v_nav` (m/s) and its 3x3
/// covariance `cov_nav` (m^2/s^2) expressed in the body frame `child_frame_id`
/// (`v_body = R^T v_nav`, `Sigma_body = R^T Sigma_nav R`); the angular part unknown.
pub(crate) fn odometry_msg(
    stamp_ns: i64,
    (frame_id, child_frame_id): (&str, &str),
    orientation: &nalgebra::UnitQuaternion<f64>,
    v_nav: &nalgebra::Vector3<f64>,
    cov_nav: &nalgebra::Matrix3<f64>,
) -> Odometry {
    let r = orientation.to_rotation_matrix().into_inner();
    let v = r.transpose() * v_nav;
    let c = r.transpose() * cov_nav * r;
    let mut covariance = [0.0; 36];
    for i in 0..3 {
        for j in 0..3 {
            covariance[6 * i + j] = c[(i, j)];
        }
        covariance[6 * (i + 3) + i + 3] = -1.0;
    }
    Odometry {
        header: header(stamp_ns, frame_id),
        child_frame_id: child_frame_id.to_string(),
        pose: msgs::PoseWithCovariance {
            pose: msgs::Pose {
                orientation: msgs::Quaternion {
                    x: orientation.i,
                    y: orientation.j,
                    z: orientation.k,
                    w: orientation.w,
                },
                ..msgs::Pose::default()
            },
            ..msgs::PoseWithCovariance::default()
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: v.x,
                    y: v.y,
                    z: v.z,
                },
                ..Twist::default()
            },
            covariance,
        },
    }
}

/// The truth at an aid sample as a `SimTruth`.
pub(crate) fn truth_msg(t: &Truth, cfg: &SimConfig) -> SimTruth {
    let ch = |axis: &str, x: &nalgebra::Vector4<f64>| ChannelTruth {
        axis: axis.to_string(),
        state: [x[0], x[1], x[2], x[3]],
        tau_w: cfg.gyro.tau,
        sigma_w: cfg.gyro.sigma,
    };
    SimTruth {
        header: header(t.stamp_ns, "enu"),
        channels: vec![ch(AXES[0], &t.east), ch(AXES[1], &t.north)],
        coupled_state: Vec::new(),
        aid_latency: 0.0,
    }
}

/// The INS's IMU output as a `sensor_msgs/msg/Imu`, from the strapdown simulator's
/// body (forward-right-down) and NED: in `frame` NED as it is, in ENU with the body
/// forward-left-up (REP 103/145). Attitude, angular rate and specific force given; the
/// covariances unknown (0, not -1: the quantities are there).
pub(crate) fn imu_msg(s: &crate::sim::strapdown::InsSample, frame: Frame) -> Imu {
    use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
    let (c, flip) = match frame {
        Frame::Ned => (
            s.attitude.to_rotation_matrix().into_inner(),
            Matrix3::identity(),
        ),
        Frame::Enu => {
            // Forward-left-up body: C_enu_flu = T C_ned_frd F, F = diag(1, -1, -1).
            let f = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0));
            (
                crate::estimation::coupled::kinematics::enu_from_ned()
                    * s.attitude.to_rotation_matrix().into_inner()
                    * f,
                f,
            )
        }
    };
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(c));
    let w = flip * s.angular_rate_body;
    let a = flip * s.specific_force_body;
    Imu {
        header: header(s.stamp_ns, "imu"),
        orientation: msgs::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
        orientation_covariance: [0.0; 9],
        angular_velocity: Vector3 {
            x: w.x,
            y: w.y,
            z: w.z,
        },
        angular_velocity_covariance: [0.0; 9],
        linear_acceleration: Vector3 {
            x: a.x,
            y: a.y,
            z: a.z,
        },
        linear_acceleration_covariance: [0.0; 9],
    }
}

/// The INS's position as a `sensor_msgs/msg/NavSatFix` (degrees, ellipsoidal height).
pub(crate) fn fix_msg(s: &crate::sim::strapdown::InsSample) -> NavSatFix {
    NavSatFix {
        header: header(s.stamp_ns, "ins"),
        status: msgs::NavSatStatus {
            status: 0,
            service: 1,
        },
        latitude: s.lat_rad.to_degrees(),
        longitude: s.lon_rad.to_degrees(),
        altitude: s.height_m,
        position_covariance: [0.0; 9],
        position_covariance_type: 0,
    }
}

/// The strapdown simulator's truth as a `SimTruth`: per channel in the paper's
/// coordinates (the coupled state seen through
/// [`crate::estimation::coupled::bank::channel_map`] with the true attitude), and the
/// whole coupled state (body axes forward-right-down).
pub(crate) fn strapdown_truth_msg(t: &crate::sim::strapdown::TruthSample) -> SimTruth {
    use crate::estimation::coupled::bank::channel_map;
    use crate::estimation::coupled::kinematics::enu_from_ned;
    use crate::estimation::coupled::model::{ACC, BIAS, DT, GYR, LAT, N, PE, VE, VN, published};
    let ned = enu_from_ned();
    let phi = ned * t.attitude_error_ned;
    let mut x = nalgebra::SVector::<f64, N>::zeros();
    x[VE] = t.velocity_error_ned.y;
    x[VN] = t.velocity_error_ned.x;
    for k in 0..3 {
        x[PE + k] = phi[k];
        x[ACC + k] = t.accel_error_body[k];
        // The drift is the Gauss-Markov part; the rest of the gyro error (the turn-on
        // bias, and a scale-factor error's share) is the bias state's.
        x[BIAS + k] = t.gyro_error_body[k] - t.gyro_gm_body[k];
        x[GYR + k] = t.gyro_gm_body[k];
    }
    let rm = crate::estimation::coupled::model::earth::meridian_radius(t.lat_rad) + t.height_m;
    x[LAT] = t.position_error_ned_m.x / rm;
    x[DT] = t.gnss_latency_s;
    let attitude = ned * t.attitude.to_rotation_matrix().into_inner();
    let channels = AXES
        .iter()
        .enumerate()
        .map(|(c, axis)| {
            let s = channel_map(c, &attitude) * x;
            ChannelTruth {
                axis: (*axis).to_string(),
                state: [s[0], s[1], s[2], s[3]],
                tau_w: t.gyro_gm_tau_s[0],
                sigma_w: t.gyro_gm_sigma_rad_s[0],
            }
        })
        .collect();
    SimTruth {
        header: header(t.stamp_ns, "enu"),
        channels,
        coupled_state: published(&x.into()).to_vec(),
        aid_latency: t.gnss_latency_s,
    }
}
