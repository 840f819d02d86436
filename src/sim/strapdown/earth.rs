//! WGS-84 Earth model in the local-level NED frame.
//!
//! Equations (Groves 2nd ed. ch. 2: eqs. 2.105-2.106, 2.134, 2.139, 2.123;
//! ch. 5: eqs. 5.44, 5.56; Titterton & Weston 2nd ed. ch. 3):
//!
//! ```text
//! e^2      = f (2 - f)
//! R_N(L)   = a (1 - e^2) / (1 - e^2 sin^2 L)^(3/2)      meridian radius (m)
//! R_E(L)   = a / sqrt(1 - e^2 sin^2 L)                  transverse radius (m)
//! g0(L)    = g_e (1 + k sin^2 L) / sqrt(1 - e^2 sin^2 L)  Somigliana (m/s^2),
//!            k = b g_p / (a g_e) - 1
//! g(L, h)  = g0(L) [1 - 2/a (1 + f + m - 2 f sin^2 L) h + 3 h^2 / a^2],
//!            m = Omega^2 a^2 b / mu                       free-air correction
//! g^n      = [0, 0, g(L, h)]          (horizontal components taken as zero)
//! w_ie^n   = [Omega cos L, 0, -Omega sin L]               Earth rate (rad/s)
//! w_en^n   = [V_E/(R_E+h), -V_N/(R_N+h), -V_E tan L/(R_E+h)]  transport rate
//! ```
//!
//! Position update, trapezoidal in velocity (Groves eq. 5.56):
//!
//! ```text
//! h+   = h- - dt/2 (V_D- + V_D+)
//! L+   = L- + dt/2 (V_N-/(R_N(L-)+h-) + V_N+/(R_N(L-)+h+))
//! lam+ = lam- + dt/2 (V_E-/((R_E(L-)+h-) cos L-) + V_E+/((R_E(L+)+h+) cos L+))
//! ```
//!
//! [`Earth::non_rotating`] sets Omega to zero in the kinematics (Earth rate,
//! Coriolis) only; normal gravity keeps its WGS-84 value (it includes the
//! centrifugal term of the real Earth). It exists for textbook Schuler tests.

use nalgebra::Vector3;
use std::f64::consts::PI;

/// WGS-84 semi-major axis a (m).
pub const A_M: f64 = 6_378_137.0;
/// WGS-84 flattening f (-).
pub const F: f64 = 1.0 / 298.257_223_563;
/// WGS-84 first eccentricity squared e^2 (-).
pub const E2: f64 = F * (2.0 - F);
/// WGS-84 semi-minor axis b = a (1 - f) (m).
pub const B_M: f64 = A_M * (1.0 - F);
/// WGS-84 Earth rotation rate Omega_ie (rad/s).
pub const OMEGA_IE_RAD_S: f64 = 7.292_115e-5;
/// WGS-84 gravitational constant mu (m^3/s^2).
pub const MU_M3_S2: f64 = 3.986_004_418e14;
/// WGS-84 normal gravity at the equator g_e (m/s^2).
pub const G_EQUATOR_M_S2: f64 = 9.780_325_335_9;
/// WGS-84 normal gravity at the poles g_p (m/s^2).
pub const G_POLE_M_S2: f64 = 9.832_184_937_8;
/// Somigliana constant k = b g_p / (a g_e) - 1 (-), computed rather than
/// rounded so that the pole value is reproduced to rounding.
const SOMIGLIANA_K: f64 = B_M * G_POLE_M_S2 / (A_M * G_EQUATOR_M_S2) - 1.0;
/// m = Omega^2 a^2 b / mu (-), in the free-air height correction.
const M_RATIO: f64 = OMEGA_IE_RAD_S * OMEGA_IE_RAD_S * A_M * A_M * B_M / MU_M3_S2;
/// Standard gravity (m/s^2), for unit conversions only (1 mg = 9.80665e-3 m/s^2).
pub const G0_STANDARD_M_S2: f64 = 9.806_65;

/// Meridian radius of curvature R_N(L) (m) at geodetic latitude `lat_rad`.
#[must_use]
pub fn meridian_radius(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    let d = 1.0 - E2 * s * s;
    A_M * (1.0 - E2) / (d * d.sqrt())
}

/// Transverse (prime vertical) radius of curvature R_E(L) (m).
#[must_use]
pub fn transverse_radius(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    A_M / (1.0 - E2 * s * s).sqrt()
}

/// WGS-84 normal gravity magnitude (m/s^2) at latitude `lat_rad`, height
/// `h_m` above the ellipsoid (Somigliana plus free-air correction).
#[must_use]
pub fn gravity(lat_rad: f64, h_m: f64) -> f64 {
    Local::new(lat_rad).gravity(h_m)
}

/// Latitude-dependent quantities evaluated once per position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Local {
    /// sin L (-).
    pub sin_lat: f64,
    /// cos L (-).
    pub cos_lat: f64,
    /// Meridian radius R_N (m).
    pub r_n_m: f64,
    /// Transverse radius R_E (m).
    pub r_e_m: f64,
}

impl Local {
    /// Evaluates the radii at latitude `lat_rad`.
    #[must_use]
    pub fn new(lat_rad: f64) -> Self {
        let (sin_lat, cos_lat) = lat_rad.sin_cos();
        let d = 1.0 - E2 * sin_lat * sin_lat;
        let sd = d.sqrt();
        Self {
            sin_lat,
            cos_lat,
            r_n_m: A_M * (1.0 - E2) / (d * sd),
            r_e_m: A_M / sd,
        }
    }

    /// Normal gravity (m/s^2) at height `h_m` (m).
    #[must_use]
    pub fn gravity(&self, h_m: f64) -> f64 {
        let s2 = self.sin_lat * self.sin_lat;
        let g0 = G_EQUATOR_M_S2 * (1.0 + SOMIGLIANA_K * s2) / (1.0 - E2 * s2).sqrt();
        g0 * (1.0 - 2.0 / A_M * (1.0 + F + M_RATIO - 2.0 * F * s2) * h_m
            + 3.0 * h_m * h_m / (A_M * A_M))
    }

    /// Transport rate w_en^n (rad/s) for NED velocity `v` (m/s) at height `h_m`.
    #[must_use]
    pub fn transport_rate(&self, h_m: f64, v: &Vector3<f64>) -> Vector3<f64> {
        let re = self.r_e_m + h_m;
        Vector3::new(
            v.y / re,
            -v.x / (self.r_n_m + h_m),
            -v.y * self.sin_lat / (self.cos_lat * re),
        )
    }
}

/// The Earth as seen by both the truth generator and the INS.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Earth {
    /// Rotation rate used in the kinematics (rad/s): WGS-84 or zero.
    pub omega_ie_rad_s: f64,
}

impl Default for Earth {
    fn default() -> Self {
        Self::wgs84()
    }
}

impl Earth {
    /// The rotating WGS-84 Earth.
    #[must_use]
    pub const fn wgs84() -> Self {
        Self {
            omega_ie_rad_s: OMEGA_IE_RAD_S,
        }
    }

    /// WGS-84 geometry and gravity without rotation (textbook tests only).
    #[must_use]
    pub const fn non_rotating() -> Self {
        Self {
            omega_ie_rad_s: 0.0,
        }
    }

    /// Earth rate in the NED frame w_ie^n (rad/s).
    #[must_use]
    pub fn earth_rate(&self, local: &Local) -> Vector3<f64> {
        Vector3::new(
            self.omega_ie_rad_s * local.cos_lat,
            0.0,
            -self.omega_ie_rad_s * local.sin_lat,
        )
    }
}

/// Geodetic position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Position {
    /// Geodetic latitude L (rad).
    pub lat_rad: f64,
    /// Longitude lambda (rad), wrapped to [-pi, pi).
    pub lon_rad: f64,
    /// Height above the WGS-84 ellipsoid h (m).
    pub h_m: f64,
}

/// Wraps an angle (rad) to [-pi, pi).
#[must_use]
pub fn wrap_pi(a_rad: f64) -> f64 {
    (a_rad + PI).rem_euclid(2.0 * PI) - PI
}

/// Trapezoidal position update (Groves eq. 5.56) from the NED velocities
/// (m/s) at the start `v0` and end `v1` of a step of `dt_s` (s); `local0`
/// must be [`Local::new`] of `p0.lat_rad`.
#[must_use]
pub fn position_update(
    p0: &Position,
    local0: &Local,
    v0: &Vector3<f64>,
    v1: &Vector3<f64>,
    dt_s: f64,
) -> Position {
    let h1 = p0.h_m - 0.5 * dt_s * (v0.z + v1.z);
    let lat1 =
        p0.lat_rad + 0.5 * dt_s * (v0.x / (local0.r_n_m + p0.h_m) + v1.x / (local0.r_n_m + h1));
    let local1 = Local::new(lat1);
    let lon1 = p0.lon_rad
        + 0.5
            * dt_s
            * (v0.y / ((local0.r_e_m + p0.h_m) * local0.cos_lat)
                + v1.y / ((local1.r_e_m + h1) * local1.cos_lat));
    Position {
        lat_rad: lat1,
        lon_rad: wrap_pi(lon1),
        h_m: h1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn gravity_equator_and_pole() {
        assert!((gravity(0.0, 0.0) - 9.780_325_335_9).abs() < 1e-9);
        assert!((gravity(FRAC_PI_2, 0.0) - 9.832_184_937_8).abs() < 1e-9);
        assert!((gravity(-FRAC_PI_2, 0.0) - 9.832_184_937_8).abs() < 1e-9);
    }

    #[test]
    fn gravity_height_gradient() {
        // Free-air gradient ~ -3.086e-6 s^-2 at mid latitudes.
        let l = 45f64.to_radians();
        let grad = (gravity(l, 1000.0) - gravity(l, 0.0)) / 1000.0;
        assert!((grad + 3.086e-6).abs() < 0.01e-6, "{grad}");
        // 10 km at 55 N: 9.815073 (1 - 3.1430e-3 + 7.4e-6) = 9.784297.
        let g = gravity(55f64.to_radians(), 10_000.0);
        assert!((g - 9.784_297).abs() < 2e-6, "{g}");
    }

    #[test]
    fn radii() {
        assert!((meridian_radius(0.0) - A_M * (1.0 - E2)).abs() < 1e-6);
        assert!((transverse_radius(0.0) - A_M).abs() < 1e-6);
        // At the pole both equal a / sqrt(1 - e^2) = a^2 / b.
        let rp = A_M * A_M / B_M;
        assert!((meridian_radius(FRAC_PI_2) - rp).abs() < 1e-6);
        assert!((transverse_radius(FRAC_PI_2) - rp).abs() < 1e-6);
        assert!((meridian_radius(0.0) - 6_335_439.327).abs() < 1e-3);
        assert!((rp - 6_399_593.626).abs() < 1e-3);
    }

    #[test]
    fn earth_and_transport_rate() {
        let loc = Local::new(55f64.to_radians());
        let w = Earth::wgs84().earth_rate(&loc);
        assert!((w.norm() - OMEGA_IE_RAD_S).abs() < 1e-18);
        assert!(w.z < 0.0 && w.x > 0.0);
        // Due east flight: rotation about north (+) and down (-).
        let t = loc.transport_rate(0.0, &Vector3::new(0.0, 200.0, 0.0));
        assert!(t.x > 0.0 && t.y == 0.0 && t.z < 0.0);
        assert_eq!(Earth::non_rotating().earth_rate(&loc), Vector3::zeros());
    }

    #[test]
    fn position_update_north_flight() {
        let p0 = Position {
            lat_rad: 0.3,
            lon_rad: 0.1,
            h_m: 100.0,
        };
        let v = Vector3::new(100.0, 0.0, -1.0);
        let p1 = position_update(&p0, &Local::new(p0.lat_rad), &v, &v, 1.0);
        assert!((p1.h_m - 101.0).abs() < 1e-12);
        let dl = 100.0 / (meridian_radius(0.3) + 100.5);
        assert!((p1.lat_rad - 0.3 - dl).abs() < 1e-12);
        assert!((p1.lon_rad - 0.1).abs() < 1e-15);
        assert!((wrap_pi(3.0 * PI) + PI).abs() < 1e-12);
    }
}
