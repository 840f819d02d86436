//! What the coupled model needs to know about the flight, from what an INS publishes.
//!
//! At every aid step the model's `A` is built from the step's mean specific force, the
//! velocity, the attitude and the position ([`Flight`]). They come from:
//!
//! - **specific force**: the INS velocity's rate over the step with gravity and the
//!   Coriolis and transport terms removed, `f = dV/dt + (2 w_ie + w_en) x V - g`
//!   (always available), or the mean of `C_b^n f_b` over the IMU samples of the step
//!   (`sensor_msgs/Imu` with orientation) when there are any;
//! - **attitude**: the IMU orientation when given; otherwise the *flight attitude*:
//!   heading along the track, pitch along the flight path, and the bank of a
//!   coordinated turn (the lateral specific force balanced by the bank). For sensor
//!   errors of the same statistics on every axis that frame is as good as the body's:
//!   what matters is how the sensor axes turn against the navigation frame, and an
//!   aircraft turns with its track;
//! - **latitude and height**: the INS's position (`sensor_msgs/NavSatFix`) when given,
//!   else the parameters (a rig at a fixed site).
//!
//! The latency row uses the horizontal acceleration of the step (`dV/dt`).
//!
//! An unaided INS on a 1 deg/h unit is off by 30-100 m/s in velocity and up to
//! 20 mrad in latitude within 2 h, so the INS's own state is not where `A` should be
//! evaluated ([`FlightStep::linearisation_point`]): the track of the INS velocity is
//! then 10-30 degrees off the aircraft's heading, and the kinematic terms (transport
//! rate, `tan L`) linearised at the INS state miss products of errors such as
//! `dw_en(dV) x dV` (0.2 mg at 100 m/s east at 55 deg N: an east tilt of 0.2 mrad).
//! The bank's estimates of the errors correct both: the flight attitude is that of the
//! estimated true velocity `V_INS - dV`, and the velocity and latitude of `A` are
//! those of the midpoint `V_INS - dV / 2`, `L_INS - dL / 2` between the INS and the
//! estimated truth, where the difference of the kinematic terms is exact to the second
//! order (the midpoint rule). The specific force stays the INS's own (`C_INS f_b`, what
//! the large-angle terms of [`super::model::add_large_angle_terms`] are written in).

use nalgebra::{Matrix3, Vector3};

use super::frame::{Flight, Terms};

/// Below this horizontal speed (m/s) the track has no direction: the last flight
/// attitude is kept.
const MIN_TRACK_SPEED: f64 = 1.0;

/// One paired INS sample as the coupled model takes it (ENU, SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavSample {
    /// Filter time, ns (the aid stamp minus the compensated latency).
    pub t_ns: i64,
    /// INS velocity at `t_ns`, ENU, m/s.
    pub velocity: Vector3<f64>,
    /// The attitude (body to ENU) from the INS's IMU, when it publishes one.
    pub attitude: Option<Matrix3<f64>>,
    /// The mean specific force (ENU, m/s^2) of the IMU over the step, when given.
    pub specific_force: Option<Vector3<f64>>,
    /// Latitude (rad) and height (m) of the INS, when it publishes them.
    pub position: Option<(f64, f64)>,
}

/// One step of the flight: its duration, `A`'s inputs and the horizontal acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightStep {
    /// Step, s (0 at the first sample).
    pub dt: f64,
    /// The step's mean flight state.
    pub flight: Flight,
    /// Horizontal acceleration over the step (E, N), m/s^2.
    pub acceleration: [f64; 2],
    /// Whether the attitude came from the IMU.
    pub from_imu: bool,
    /// The attitude error `phi` (ENU, rad) at which the specific-force coupling is
    /// linearised ([`super::model::add_large_angle_terms`]): the bank's estimate when
    /// the estimator drives it, zero (the small-angle model) from [`Kinematics::step`].
    pub attitude_error_ref: Vector3<f64>,
    /// The velocity error `dV = V_INS - V_true` (ENU, m/s; the up component unused)
    /// that places [`FlightStep::linearisation_point`]: the bank's estimate when the
    /// estimator drives it, zero (the INS state) from [`Kinematics::step`].
    pub velocity_error_ref: Vector3<f64>,
    /// The latitude error `dL = L_INS - L_true` (rad) of the same point.
    pub latitude_error_ref: f64,
}

impl FlightStep {
    /// The flight state `A` is built at: the velocity and latitude of the midpoint
    /// between the INS and the estimated true state (`V_INS - dV_ref / 2`,
    /// `L_INS - dL_ref / 2`, where the kinematic terms of the error model are exact to
    /// the second order in the errors) and, without an IMU attitude, the flight
    /// attitude of the estimated true velocity `V_INS - dV_ref` (the INS's own
    /// attitude when the IMU gives it; the step's when that track is too slow). The
    /// specific force and the height are the step's. With zero references it is
    /// [`FlightStep::flight`] unchanged.
    pub fn linearisation_point(&self) -> Flight {
        let mut fl = self.flight;
        if self.velocity_error_ref == Vector3::zeros() && self.latitude_error_ref == 0.0 {
            return fl;
        }
        let dv = Vector3::new(self.velocity_error_ref.x, self.velocity_error_ref.y, 0.0);
        if !self.from_imu
            && let Some(c) = flight_attitude(&(fl.velocity - dv), &fl.specific_force)
        {
            fl.attitude = c;
        }
        fl.velocity -= dv * 0.5;
        fl.latitude -= 0.5 * self.latitude_error_ref;
        fl
    }
}

/// Turns consecutive paired INS samples into flight steps.
#[derive(Debug, Clone)]
pub struct Kinematics {
    terms: Terms,
    /// Site latitude (rad), when given, and height (m), used when the INS gives none.
    site: (Option<f64>, f64),
    last: Option<NavSample>,
    /// Latitude (rad) and height (m): the INS's latest, else the site's.
    position: Option<(f64, f64)>,
    attitude: Matrix3<f64>,
}

impl Kinematics {
    /// A tracker for `terms`, with the fixed-site position `site` (latitude rad, if
    /// known, and height m) used until the INS gives one.
    pub fn new(terms: Terms, site: (Option<f64>, f64)) -> Self {
        Self {
            terms,
            site,
            last: None,
            position: site.0.map(|lat| (lat, site.1)),
            attitude: Matrix3::identity(),
        }
    }

    /// Whether a latitude is known: from the INS or from the site.
    pub fn has_position(&self) -> bool {
        self.position.is_some()
    }

    /// The flight step from the previous sample to `s`; None while no latitude is
    /// known (no INS position yet and no site latitude): the model cannot be built.
    pub fn step(&mut self, s: &NavSample) -> Option<FlightStep> {
        if let Some(p) = s.position {
            self.position = Some(p);
        }
        let (lat, h) = self.position?;
        let prev = self.last.replace(*s);
        let dt = prev.map_or(0.0, |p| crate::estimation::units::ns_to_s(s.t_ns - p.t_ns));
        let (v_mean, dv) = match prev {
            Some(p) if dt > 0.0 => ((s.velocity + p.velocity) * 0.5, s.velocity - p.velocity),
            _ => (s.velocity, Vector3::zeros()),
        };
        let from_velocity = if dt > 0.0 {
            self.terms.specific_force(&dv, dt, &v_mean, lat, h)
        } else {
            self.terms
                .specific_force(&Vector3::zeros(), 1.0, &v_mean, lat, h)
        };
        let specific_force = s.specific_force.unwrap_or(from_velocity);
        let from_imu = match s.attitude {
            Some(c) => {
                self.attitude = c;
                true
            }
            None => {
                if let Some(c) = flight_attitude(&v_mean, &specific_force) {
                    self.attitude = c;
                }
                false
            }
        };
        let acceleration = if dt > 0.0 {
            [dv.x / dt, dv.y / dt]
        } else {
            [0.0; 2]
        };
        Some(FlightStep {
            dt,
            flight: Flight {
                velocity: v_mean,
                specific_force,
                attitude: self.attitude,
                latitude: lat,
                height: h,
            },
            acceleration,
            from_imu,
            attitude_error_ref: Vector3::zeros(),
            velocity_error_ref: Vector3::zeros(),
            latitude_error_ref: 0.0,
        })
    }

    /// Forgets the previous sample (after a reset). The position goes back to the
    /// site's, or stays the INS's last when there is no site latitude (a reset is a
    /// jump in time, not a move).
    pub fn restart(&mut self) {
        self.last = None;
        if let Some(lat) = self.site.0 {
            self.position = Some((lat, self.site.1));
        }
        self.attitude = Matrix3::identity();
    }
}

/// Body (forward-right-down) to ENU of an aircraft in coordinated flight with
/// velocity `v` and specific force `f` (ENU): yaw along the track, pitch along the
/// flight path, roll balancing the lateral specific force. None below
/// `MIN_TRACK_SPEED` (1 m/s).
pub fn flight_attitude(v: &Vector3<f64>, f: &Vector3<f64>) -> Option<Matrix3<f64>> {
    let vh = v.x.hypot(v.y);
    if vh < MIN_TRACK_SPEED {
        return None;
    }
    let yaw = v.x.atan2(v.y);
    let pitch = v.z.atan2(vh);
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    // The roll that leaves no specific force along the body y axis (no sideslip):
    // tan(roll) = f_lateral / (f_up cos(pitch) - f_forward sin(pitch)).
    let lateral = f.x * cy - f.y * sy;
    let forward = f.x * sy + f.y * cy;
    let roll = lateral.atan2(f.z * cp - forward * sp);
    Some(enu_from_ned() * ned_from_body(yaw, pitch, roll))
}

/// `C_b^NED` of yaw-pitch-roll Euler angles (rad): `Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn ned_from_body(yaw: f64, pitch: f64, roll: f64) -> Matrix3<f64> {
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sr, cr) = roll.sin_cos();
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    rz * ry * rx
}

/// The rotation from NED to ENU components (a proper rotation: both frames are
/// right-handed).
pub fn enu_from_ned() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}
