//! Input messages to core samples: the velocity types, `Imu` and `NavSatFix` decoded
//! from CDR, and the header checks done before decoding (`frame_id`, the `_ned` suffix).

use crate::estimation::estimator::{ImuSample, PositionSample, VelocitySample};
use crate::io::msgs::{
    self, Header, Imu, NavSatFix, Odometry, RosMsg, TwistStamped, TwistWithCovarianceStamped,
    Vector3, Vector3Stamped,
};
use crate::params::{Frame, OdomTwistFrame, VelocityMsgType};

/// The `header.frame_id` of a serialized message that starts with a `std_msgs/Header`
/// (every velocity input type), without decoding the rest; `None` if the bytes are too
/// short or not UTF-8.
pub(crate) fn header_frame_id(cdr: &[u8]) -> Option<&str> {
    let len: [u8; 4] = cdr.get(12..16)?.try_into().ok()?;
    let len = match cdr.get(1)? {
        1 | 3 => u32::from_le_bytes(len),
        0 | 2 => u32::from_be_bytes(len),
        _ => return None,
    };
    let len = usize::try_from(len).ok()?;
    // The CDR string length counts its terminating NUL.
    let bytes = cdr.get(16..16 + len.checked_sub(1)?)?;
    std::str::from_utf8(bytes).ok()
}

/// Whether an input's `frame_id` contradicts the configured frame: REP 103 marks NED
/// frames with a `_ned` suffix, so one on an input configured as ENU is a mistake in the
/// configuration or the publisher (nothing can be said of a frame without the suffix).
pub(crate) fn frame_contradicts(frame_id: &str, frame: Frame) -> bool {
    frame == Frame::Enu && frame_id.ends_with("_ned")
}

/// An input message that could not be turned into a sample.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// The bytes are not a CDR message of the type.
    #[error("cannot decode {type_name}: {source}")]
    Cdr {
        /// ROS type the bytes were decoded as.
        type_name: &'static str,
        /// Cause.
        source: msgs::CdrError,
    },
    /// The message decodes but lacks what the estimator needs.
    #[error("{type_name} {what}")]
    Incomplete {
        /// ROS type.
        type_name: &'static str,
        /// What is missing.
        what: &'static str,
    },
}

/// Variances of the x and y velocities from a 6x6 row-major twist covariance, when both
/// are known: finite and > 0 (ROS marks an unknown covariance with -1 or all zeros).
fn xy_variance(cov: &[f64; 36]) -> Option<[f64; 2]> {
    let v = [cov[0], cov[7]];
    v.iter().all(|x| x.is_finite() && *x > 0.0).then_some(v)
}

fn sample(
    header: &Header,
    v: &Vector3,
    frame: Frame,
    variance: Option<[f64; 2]>,
) -> VelocitySample {
    VelocitySample {
        stamp_ns: header.stamp.as_nanos(),
        velocity: [v.x, v.y, v.z],
        frame,
        variance,
    }
}

// The same tolerance as an IMU orientation's.
use crate::estimation::estimator::QUATERNION_NORM_TOLERANCE;

/// The navigation-frame velocity and x,y variances of an `Odometry` whose twist is in
/// `child_frame_id` (the body): `v_nav = R(q) v_body`, `Sigma_nav = R Sigma_body R^T` on
/// the 3x3 linear block of the twist covariance (known when its diagonal is finite,
/// the x and y variances > 0 and every element finite).
fn odometry_in_nav_frame(m: &Odometry) -> Result<(Vector3, Option<[f64; 2]>), DecodeError> {
    use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3 as V3};
    let o = m.pose.pose.orientation;
    let q = Quaternion::new(o.w, o.x, o.y, o.z);
    let norm = q.norm();
    if !(norm.is_finite() && (norm - 1.0).abs() <= QUATERNION_NORM_TOLERANCE) {
        return Err(DecodeError::Incomplete {
            type_name: Odometry::TYPE_NAME,
            what: "with a pose.pose.orientation that is not a unit quaternion (the twist \
                   is in child_frame_id and cannot be rotated; odom_twist_frame: header \
                   takes it as a navigation-frame velocity)",
        });
    }
    let r = UnitQuaternion::from_quaternion(q)
        .to_rotation_matrix()
        .into_inner();
    let l = m.twist.twist.linear;
    let v = r * V3::new(l.x, l.y, l.z);
    let c = &m.twist.covariance;
    let body = Matrix3::from_fn(|i, j| c[6 * i + j]);
    let known = body.iter().all(|x| x.is_finite()) && c[0] > 0.0 && c[7] > 0.0 && c[14] >= 0.0;
    let variance = known
        .then(|| {
            let nav = r * body * r.transpose();
            [nav[(0, 0)], nav[(1, 1)]]
        })
        .filter(|v| v.iter().all(|x| x.is_finite() && *x > 0.0));
    Ok((
        Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        },
        variance,
    ))
}

/// Decodes a CDR message of type `ty` into a velocity sample in `frame`: the linear
/// twist of a `TwistStamped` or `TwistWithCovarianceStamped` (with the x,y covariance
/// when valid), the vector of a `Vector3Stamped`, and for an `Odometry` its twist
/// rotated from `child_frame_id` into the navigation frame by `pose.pose.orientation`
/// (`odom` [`OdomTwistFrame::Child`], the message's definition) or taken as it is
/// ([`OdomTwistFrame::Header`]). The stamp is the header's.
///
/// # Errors
/// [`DecodeError::Cdr`] when the bytes are not a CDR message of that type,
/// [`DecodeError::Incomplete`] for an `Odometry` to rotate whose orientation is not a
/// unit quaternion.
pub(crate) fn decode_velocity(
    ty: VelocityMsgType,
    frame: Frame,
    odom: OdomTwistFrame,
    cdr: &[u8],
) -> Result<VelocitySample, DecodeError> {
    let err = |source| DecodeError::Cdr {
        type_name: ty.ros_name(),
        source,
    };
    Ok(match ty {
        VelocityMsgType::TwistStamped => {
            let m: TwistStamped = msgs::decode_cdr(cdr).map_err(err)?;
            sample(&m.header, &m.twist.linear, frame, None)
        }
        VelocityMsgType::TwistWithCovarianceStamped => {
            let m: TwistWithCovarianceStamped = msgs::decode_cdr(cdr).map_err(err)?;
            sample(
                &m.header,
                &m.twist.twist.linear,
                frame,
                xy_variance(&m.twist.covariance),
            )
        }
        VelocityMsgType::Vector3Stamped => {
            let m: Vector3Stamped = msgs::decode_cdr(cdr).map_err(err)?;
            sample(&m.header, &m.vector, frame, None)
        }
        VelocityMsgType::Odometry => {
            let m: Odometry = msgs::decode_cdr(cdr).map_err(err)?;
            match odom {
                OdomTwistFrame::Child => {
                    let (v, variance) = odometry_in_nav_frame(&m)?;
                    sample(&m.header, &v, frame, variance)
                }
                OdomTwistFrame::Header => sample(
                    &m.header,
                    &m.twist.twist.linear,
                    frame,
                    xy_variance(&m.twist.covariance),
                ),
            }
        }
    })
}

/// Decodes a `sensor_msgs/msg/Imu` whose orientation is in the world frame `frame`
/// (REP 103/145: ENU, or NED for an `_ned` frame). A covariance whose first element is
/// -1 marks its quantity as absent (REP 145): no orientation makes the message useless
/// here (an error), no linear acceleration leaves the specific force out.
///
/// # Errors
/// [`DecodeError::Cdr`] for bytes that are not an `Imu`, [`DecodeError::Incomplete`]
/// for one without an orientation.
pub fn decode_imu(frame: Frame, cdr: &[u8]) -> Result<ImuSample, DecodeError> {
    let m: Imu = msgs::decode_cdr(cdr).map_err(|source| DecodeError::Cdr {
        type_name: Imu::TYPE_NAME,
        source,
    })?;
    if m.orientation_covariance[0] == -1.0 {
        return Err(DecodeError::Incomplete {
            type_name: Imu::TYPE_NAME,
            what: "without orientation (orientation_covariance[0] = -1)",
        });
    }
    let q = m.orientation;
    let a = m.linear_acceleration;
    Ok(ImuSample {
        stamp_ns: m.header.stamp.as_nanos(),
        orientation: [q.x, q.y, q.z, q.w],
        specific_force: (m.linear_acceleration_covariance[0] != -1.0).then_some([a.x, a.y, a.z]),
        frame,
    })
}

/// Decodes a `sensor_msgs/msg/NavSatFix` into a position (degrees to radians).
///
/// # Errors
/// [`DecodeError::Cdr`] for bytes that are not a `NavSatFix`, [`DecodeError::Incomplete`]
/// for one without a fix (`status < STATUS_FIX`).
pub fn decode_position(cdr: &[u8]) -> Result<PositionSample, DecodeError> {
    let m: NavSatFix = msgs::decode_cdr(cdr).map_err(|source| DecodeError::Cdr {
        type_name: NavSatFix::TYPE_NAME,
        source,
    })?;
    if m.status.status < 0 {
        return Err(DecodeError::Incomplete {
            type_name: NavSatFix::TYPE_NAME,
            what: "without a fix (status < 0)",
        });
    }
    Ok(PositionSample {
        stamp_ns: m.header.stamp.as_nanos(),
        latitude: m.latitude.to_radians(),
        longitude: m.longitude.to_radians(),
        height: m.altitude,
    })
}
