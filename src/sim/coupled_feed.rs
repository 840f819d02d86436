//! The strapdown simulator's flight as the coupled model's bank sees it, without the
//! pipeline: at each GNSS epoch the INS velocity and position become a flight step
//! (`Kinematics`, velocity-derived specific force, no IMU), and the observation is
//! `z = V_INS - V_aid` (ENU, m/s, east and north). For benches, probes and unit tests
//! of the bank; the product's path is `StrapdownInputs` and the `Estimator`.

use super::strapdown::{Event, InsSample, SimConfig, Simulator, TruthSample};
use crate::estimation::coupled::kinematics::{FlightStep, Kinematics, NavSample, enu_from_ned};
use crate::estimation::coupled::model::Terms;

/// One item of the feed.
#[derive(Clone, Debug)]
pub enum Fed {
    /// A GNSS epoch: the flight step to it and the observation (m/s, east and north).
    Step(FlightStep, [f64; 2]),
    /// The truth at the epoch of the step before it (a truth at an epoch that made no
    /// step is not fed).
    Truth(TruthSample),
}

/// An iterator of [`Fed`] over one simulated flight.
pub struct CoupledFeed {
    sim: Simulator,
    kinematics: Kinematics,
    ins: Option<InsSample>,
    /// Stamp (ns) of the latest step.
    stepped_ns: Option<i64>,
}

impl CoupledFeed {
    /// The feed of the flight `cfg` describes; the simulator's message when `cfg` is
    /// invalid.
    pub fn new(cfg: SimConfig) -> Result<Self, String> {
        let site = (Some(cfg.profile.lat_rad), cfg.profile.altitude_m);
        Ok(Self {
            sim: Simulator::new(cfg)?,
            kinematics: Kinematics::new(Terms::default(), site),
            ins: None,
            stepped_ns: None,
        })
    }

    /// Only the steps, collected: the first `seconds` of the reference flight.
    pub fn reference_steps(seconds: f64) -> Result<Vec<(FlightStep, [f64; 2])>, String> {
        let mut cfg = SimConfig::reference();
        cfg.duration_s = seconds;
        Ok(Self::new(cfg)?
            .filter_map(|f| match f {
                Fed::Step(s, z) => Some((s, z)),
                Fed::Truth(_) => None,
            })
            .collect())
    }
}

impl Iterator for CoupledFeed {
    type Item = Fed;

    fn next(&mut self) -> Option<Fed> {
        let ned = enu_from_ned();
        loop {
            match self.sim.next()? {
                Event::Ins(s) => self.ins = Some(s),
                Event::Gnss(g) => {
                    // A GNSS epoch between INS outputs has no INS velocity to pair with.
                    let Some(s) = self.ins.as_ref().filter(|s| s.stamp_ns == g.stamp_ns) else {
                        continue;
                    };
                    let (v, va) = (ned * s.velocity_ned, ned * g.velocity_ned);
                    // Always Some: the site's latitude is known from the start.
                    let Some(step) = self.kinematics.step(&NavSample {
                        t_ns: g.stamp_ns,
                        velocity: v,
                        attitude: None,
                        specific_force: None,
                        position: Some((s.lat_rad, s.height_m)),
                    }) else {
                        continue;
                    };
                    self.stepped_ns = Some(g.stamp_ns);
                    return Some(Fed::Step(step, [v.x - va.x, v.y - va.y]));
                }
                Event::Truth(t) if self.stepped_ns == Some(t.stamp_ns) => {
                    return Some(Fed::Truth(*t));
                }
                Event::Truth(_) => {}
            }
        }
    }
}
