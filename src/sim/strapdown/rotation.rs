//! Rotation helpers: rotation vector <-> unit quaternion, skew matrix.
//!
//! Equations (Groves 2nd ed. appendix E.6, Savage 2000 ch. 3):
//!
//! ```text
//! exp:  q(r) = [cos(|r|/2), sin(|r|/2) r / |r|]          r = rotation vector (rad)
//! log:  r(q) = 2 atan2(|v|, w) v / |v|                    q = [w, v], w >= 0
//! ```
//!
//! Both are written out here (rather than using `UnitQuaternion::scaled_axis`,
//! which goes through `acos(w)`) because the simulator's exactness rests on
//! a log/exp round trip of rotations of 1e-7 rad per step: `acos` near 1
//! loses about half the mantissa there, `atan2` does not. Small angles use
//! truncated Taylor series whose first neglected term is below 1e-18
//! (relative).

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Below this rotation angle (rad) the series forms are used.
const SMALL_ANGLE_RAD: f64 = 1e-3;

/// Unit quaternion of the rotation vector `r` (rad): the rotation by `|r|`
/// about `r / |r|` (right-handed).
#[must_use]
pub fn quat_from_rotvec(r: &Vector3<f64>) -> UnitQuaternion<f64> {
    let a2 = r.norm_squared();
    let (w, k) = if a2 < SMALL_ANGLE_RAD * SMALL_ANGLE_RAD {
        // cos(a/2) and sin(a/2)/a to a^4; the a^6 terms are < 3e-23.
        (
            1.0 - a2 / 8.0 + a2 * a2 / 384.0,
            0.5 - a2 / 48.0 + a2 * a2 / 3840.0,
        )
    } else {
        let a = a2.sqrt();
        let (s, c) = (0.5 * a).sin_cos();
        (c, s / a)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(w, k * r.x, k * r.y, k * r.z))
}

/// Rotation vector (rad) of the unit quaternion `q`, angle in [0, pi].
#[must_use]
pub fn rotvec_from_quat(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (mut w, mut v) = (q.w, q.imag());
    if w < 0.0 {
        // q and -q are the same rotation; take the short way round.
        w = -w;
        v = -v;
    }
    let s = v.norm();
    // r = v * 2 atan(x) / s with x = s / w.
    let k = if s < SMALL_ANGLE_RAD * w {
        let x2 = (s / w) * (s / w);
        // atan(x)/x to x^4; the x^6 term is < 1.5e-19.
        2.0 / w * (1.0 - x2 / 3.0 + x2 * x2 / 5.0)
    } else {
        2.0 * s.atan2(w) / s
    };
    v * k
}

/// Skew-symmetric matrix `[v x]`, so that `skew(a) * b = a x b`.
#[must_use]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_small_and_large() {
        for &a in &[0.0, 1e-12, 3.6e-7, 9e-4, 1.1e-3, 0.3, 2.0, 3.1] {
            let r = Vector3::new(0.3, -0.5, 0.8).normalize() * a;
            let q = quat_from_rotvec(&r);
            assert!((q.norm() - 1.0).abs() < 1e-15);
            let back = rotvec_from_quat(&q);
            assert!((back - r).norm() <= 1e-16 + 1e-15 * a, "a = {a}");
            // Agrees with nalgebra's own exponential.
            let qn = UnitQuaternion::from_scaled_axis(r);
            assert!(q.angle_to(&qn) < 1e-12);
        }
    }

    #[test]
    fn skew_is_cross_product() {
        let a = Vector3::new(1.0, 2.0, 3.0);
        let b = Vector3::new(-0.5, 0.25, 4.0);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
    }
}
