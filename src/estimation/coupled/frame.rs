//! The navigation frame (ENU) the coupled model lives in: the WGS-84 Earth, its rate,
//! the transport rate, the radii and normal gravity, and what the flight does over one
//! step. The error model ([`super::model`]) and the flight's kinematics
//! ([`super::kinematics`]) both build on these; neither is needed to state them.

use nalgebra::{Matrix3, Vector3};

/// WGS-84 and the Earth's rotation.
pub mod earth {
    /// Semi-major axis, m.
    pub const A: f64 = 6_378_137.0;
    /// First eccentricity squared.
    pub const E2: f64 = 6.694_379_990_14e-3;
    /// Earth rotation rate, rad/s.
    pub const OMEGA: f64 = 7.292_115e-5;
    /// Flattening.
    const F: f64 = 1.0 / 298.257_223_563;
    /// Normal gravity at the equator, m/s^2.
    const GAMMA_E: f64 = 9.780_325_335_9;
    /// Somigliana's constant k = (b gamma_p) / (a gamma_e) - 1.
    const K: f64 = 1.931_852_652_41e-3;
    /// `m = Omega^2 a^2 b / GM`.
    const M: f64 = 3.449_786_506_84e-3;

    /// Meridian radius of curvature R_M(L), m.
    pub fn meridian_radius(lat: f64) -> f64 {
        let s2 = lat.sin().powi(2);
        A * (1.0 - E2) / (1.0 - E2 * s2).powf(1.5)
    }

    /// Transverse (prime vertical) radius of curvature R_N(L), m.
    pub fn transverse_radius(lat: f64) -> f64 {
        A / (1.0 - E2 * lat.sin().powi(2)).sqrt()
    }

    /// Normal gravity at latitude `lat` (rad) and ellipsoidal height `h` (m), m/s^2:
    /// Somigliana's formula with the second-order free-air correction.
    pub fn gravity(lat: f64, h: f64) -> f64 {
        let s2 = lat.sin().powi(2);
        let g0 = GAMMA_E * (1.0 + K * s2) / (1.0 - E2 * s2).sqrt();
        g0 * (1.0 - 2.0 / A * (1.0 + F + M - 2.0 * F * s2) * h + 3.0 * h * h / (A * A))
    }
}

/// Which terms of the model are on (all of them in use; tests switch some off to show
/// that the model reduces to the paper's).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Terms {
    /// Earth rate Omega in `w_ie` and its error terms.
    pub earth_rate: bool,
    /// Transport rate `w_en` and its error terms.
    pub transport_rate: bool,
    /// A spherical Earth of this radius (m) instead of the WGS-84 radii, and this
    /// gravity (m/s^2) instead of normal gravity.
    pub sphere: Option<(f64, f64)>,
}

impl Default for Terms {
    fn default() -> Self {
        Self {
            earth_rate: true,
            transport_rate: true,
            sphere: None,
        }
    }
}

/// What the flight does over one step, ENU, SI: what `A` is built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flight {
    /// Velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Specific force (the step's mean), m/s^2.
    pub specific_force: Vector3<f64>,
    /// Body-to-ENU attitude.
    pub attitude: Matrix3<f64>,
    /// Latitude, rad.
    pub latitude: f64,
    /// Ellipsoidal height, m.
    pub height: f64,
}

/// The rates and radii of a flight state.
#[derive(Debug, Clone, Copy)]
pub struct Rates {
    /// Earth rate in ENU, rad/s.
    pub w_ie: Vector3<f64>,
    /// Transport rate in ENU, rad/s.
    pub w_en: Vector3<f64>,
    /// R_M + h, m.
    pub rm: f64,
    /// R_N + h, m.
    pub rn: f64,
    /// Gravity magnitude, m/s^2.
    pub gravity: f64,
}

impl Terms {
    /// Earth rate, transport rate, radii and gravity at `velocity`, `latitude`, `height`.
    pub fn rates(&self, velocity: &Vector3<f64>, latitude: f64, height: f64) -> Rates {
        let (rm, rn, gravity) = match self.sphere {
            Some((r, g)) => (r, r, g),
            None => (
                earth::meridian_radius(latitude) + height,
                earth::transverse_radius(latitude) + height,
                earth::gravity(latitude, height),
            ),
        };
        let omega = if self.earth_rate { earth::OMEGA } else { 0.0 };
        let (s, c) = latitude.sin_cos();
        let w_en = if self.transport_rate {
            Vector3::new(
                -velocity.y / rm,
                velocity.x / rn,
                velocity.x * latitude.tan() / rn,
            )
        } else {
            Vector3::zeros()
        };
        Rates {
            w_ie: Vector3::new(0.0, omega * c, omega * s),
            w_en,
            rm,
            rn,
            gravity,
        }
    }

    /// The specific force (ENU, m/s^2) that makes the velocity change by `dv` (m/s) over
    /// `dt` (s) at mean velocity `v`: `f = dV/dt + (2 w_ie + w_en) x V - g`.
    pub fn specific_force(
        &self,
        dv: &Vector3<f64>,
        dt: f64,
        v: &Vector3<f64>,
        latitude: f64,
        height: f64,
    ) -> Vector3<f64> {
        let r = self.rates(v, latitude, height);
        dv / dt + (2.0 * r.w_ie + r.w_en).cross(v) + Vector3::new(0.0, 0.0, r.gravity)
    }
}
