//! Truth simulators that feed the estimator: deterministic by seed, SI throughout.
//!
//! - [`paper`]: the paper's experiment, two independent channels of its own error model
//!   (eqs. 4-10) with the true gyro drift, along a flight profile.
//! - [`strapdown`]: a full strapdown INS on a WGS-84 Earth, flown along an aircraft
//!   profile with an IMU error model and a GNSS velocity aid. It integrates the nonlinear
//!   navigation equations and shares no code with the estimator's error models, which
//!   are linearisations of them: that is what makes it a test of them.

pub mod coupled_feed;
pub mod paper;
pub mod strapdown;

pub use paper::{GyroChange, SimConfig, SimEvent, Simulator, Truth};

use crate::estimation::estimator::{ImuSample, Input, PositionSample, VelocitySample};
use crate::estimation::params::Frame;

/// Which of the strapdown INS's outputs become estimator inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StrapdownInputs {
    /// The IMU's attitude and specific force (`sensor_msgs/Imu`).
    pub imu: bool,
    /// The INS's position (`sensor_msgs/NavSatFix`).
    pub position: bool,
}

impl StrapdownInputs {
    /// The estimator inputs of one event of the strapdown simulator, in order: the INS
    /// velocity (then its IMU and position when asked for), the GNSS velocity; none
    /// for the truth. Velocities NED as the INS gives them, the IMU's orientation from
    /// its body (forward-right-down) into NED.
    pub fn inputs(&self, ev: &strapdown::Event) -> Vec<Input> {
        let velocity = |stamp_ns: i64, v: &nalgebra::Vector3<f64>| VelocitySample {
            stamp_ns,
            velocity: [v.x, v.y, v.z],
            frame: Frame::Ned,
            variance: None,
        };
        match ev {
            strapdown::Event::Ins(s) => {
                let mut out = vec![Input::Ins(velocity(s.stamp_ns, &s.velocity_ned))];
                if self.imu {
                    let q = s.attitude.quaternion();
                    let f = s.specific_force_body;
                    out.push(Input::Imu(ImuSample {
                        stamp_ns: s.stamp_ns,
                        orientation: [q.i, q.j, q.k, q.w],
                        specific_force: Some([f.x, f.y, f.z]),
                        frame: Frame::Ned,
                    }));
                }
                if self.position {
                    out.push(Input::Position(PositionSample {
                        stamp_ns: s.stamp_ns,
                        latitude: s.lat_rad,
                        longitude: s.lon_rad,
                        height: s.height_m,
                    }));
                }
                out
            }
            strapdown::Event::Gnss(g) => vec![Input::Aid(velocity(g.stamp_ns, &g.velocity_ned))],
            strapdown::Event::Truth(_) => Vec::new(),
        }
    }
}
