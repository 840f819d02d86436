//! Forward strapdown mechanization in the NED frame and its exact inverse.
//!
//! One step of `dt` (s) from state k-1 to k with the gyro increment
//! `dtheta` (rad, body) and the accelerometer increment `dv` (m/s, body)
//! (Groves 2nd ed. ch. 5.4, eqs. 5.45-5.56; Titterton & Weston 2nd ed.
//! ch. 3.6; Savage 1998 for the frame-rotation split):
//!
//! ```text
//! w_in^n  = w_ie^n(L) + w_en^n(L, h, V^n)      at the state k-1
//! q_n     = exp(-w_in^n dt)                   rotation of the nav frame
//! q_b     = exp(dtheta)                       rotation of the body frame
//! q(k)    = q_n (x) q(k-1) (x) q_b            body->NED, then normalised
//! q_mid   = exp(-w_in^n dt/2) (x) q(k-1) (x) exp(dtheta/2)
//! V(k)    = V(k-1) + q_mid dv q_mid* + [g^n - (2 w_ie^n + w_en^n) x V(k-1)] dt
//! (L, lambda, h)(k) by the trapezoidal rule of `earth::position_update`
//! ```
//!
//! `exp(r)` is the quaternion of rotation vector `r`, `(x)` the Hamilton
//! product; `q v q*` rotates a body vector into NED. Earth rate, transport
//! rate, gravity and Coriolis use the mechanization's *own* state at k-1.
//!
//! The inverse ([`inverse_step`]) solves the same equations for the
//! increments, given two consecutive true states:
//!
//! ```text
//! dtheta = log(q(k-1)* (x) q_n* (x) q(k))
//! dv     = q_mid* {V(k) - V(k-1) - [g^n - (2 w_ie^n + w_en^n) x V(k-1)] dt} q_mid
//! ```
//!
//! so that [`forward_step`] fed with them reproduces the true states to
//! rounding. This shared set of formulas is the simulator's internal
//! consistency; nothing here is linearised.
//!
//! Vertical channel: [`Vertical::Held`] overwrites the down velocity and the
//! height with the true values after the velocity update and before the
//! position update (a perfectly aided vertical channel), which removes the
//! unstable vertical loop from the horizontal error dynamics.

use super::earth::{Earth, Local, Position, position_update};
use super::rotation::{quat_from_rotvec, rotvec_from_quat};
use nalgebra::{UnitQuaternion, Vector3};

/// Navigation state of the truth or of the INS.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavState {
    /// Attitude quaternion body (FRD) -> NED: `v_ned = att * v_body`.
    pub att: UnitQuaternion<f64>,
    /// Velocity w.r.t. the Earth in NED (m/s).
    pub vel: Vector3<f64>,
    /// Geodetic position.
    pub pos: Position,
}

/// How the vertical channel is treated in [`forward_step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Vertical {
    /// Free inertial vertical channel (unstable; not used by the simulator).
    Free,
    /// Down velocity (m/s) and height (m) forced to these (true) values.
    Held {
        /// True down velocity at the end of the step (m/s).
        v_down_m_s: f64,
        /// True height at the end of the step (m).
        h_m: f64,
    },
}

/// Quantities of one step that depend on the state at its start.
struct StepTerms {
    local: Local,
    /// w_in^n dt (rad).
    nav_rot: Vector3<f64>,
    /// [g^n - (2 w_ie^n + w_en^n) x V^n] dt (m/s).
    dv_grav_cor: Vector3<f64>,
}

fn step_terms(earth: &Earth, s: &NavState, dt_s: f64) -> StepTerms {
    let local = Local::new(s.pos.lat_rad);
    let w_ie = earth.earth_rate(&local);
    let w_en = local.transport_rate(s.pos.h_m, &s.vel);
    let g = Vector3::new(0.0, 0.0, local.gravity(s.pos.h_m));
    StepTerms {
        local,
        nav_rot: (w_ie + w_en) * dt_s,
        dv_grav_cor: (g - (2.0 * w_ie + w_en).cross(&s.vel)) * dt_s,
    }
}

/// Mid-interval attitude used to rotate `dv` into NED.
fn mid_attitude(
    att0: &UnitQuaternion<f64>,
    nav_rot: &Vector3<f64>,
    dtheta: &Vector3<f64>,
) -> UnitQuaternion<f64> {
    quat_from_rotvec(&(-0.5 * nav_rot)) * att0 * quat_from_rotvec(&(0.5 * dtheta))
}

/// Output of one forward step, with by-products useful to callers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// State at the end of the step.
    pub state: NavState,
    /// The accelerometer increment rotated into NED, q_mid dv q_mid* (m/s).
    pub dv_ned: Vector3<f64>,
}

/// One forward mechanization step (see the module doc).
#[must_use]
pub fn forward_step(
    earth: &Earth,
    s: &NavState,
    dtheta: &Vector3<f64>,
    dv: &Vector3<f64>,
    dt_s: f64,
    vertical: Vertical,
) -> StepOutput {
    let t = step_terms(earth, s, dt_s);
    let att = UnitQuaternion::new_normalize(
        (quat_from_rotvec(&(-t.nav_rot)) * s.att * quat_from_rotvec(dtheta)).into_inner(),
    );
    let dv_ned = mid_attitude(&s.att, &t.nav_rot, dtheta) * dv;
    let mut vel = s.vel + dv_ned + t.dv_grav_cor;
    if let Vertical::Held { v_down_m_s, .. } = vertical {
        vel.z = v_down_m_s;
    }
    let mut pos = position_update(&s.pos, &t.local, &s.vel, &vel, dt_s);
    if let Vertical::Held { h_m, .. } = vertical {
        pos.h_m = h_m;
    }
    StepOutput {
        state: NavState { att, vel, pos },
        dv_ned,
    }
}

/// Ideal IMU output of one step, from [`inverse_step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Increments {
    /// Gyro increment (rad, body).
    pub dtheta: Vector3<f64>,
    /// Accelerometer increment (m/s, body).
    pub dv: Vector3<f64>,
    /// The accelerometer increment in NED, q_mid dv q_mid* (m/s).
    pub dv_ned: Vector3<f64>,
}

/// Inverse mechanization: the increments that take `s0` to `s1` in one
/// [`forward_step`] of `dt_s` (s). The position of `s1` is not used: it
/// follows from the velocities by the shared position update.
#[must_use]
pub fn inverse_step(earth: &Earth, s0: &NavState, s1: &NavState, dt_s: f64) -> Increments {
    let t = step_terms(earth, s0, dt_s);
    let q_b = s0.att.inverse() * quat_from_rotvec(&t.nav_rot) * s1.att;
    let dtheta = rotvec_from_quat(&q_b);
    let dv_ned = s1.vel - s0.vel - t.dv_grav_cor;
    let dv = mid_attitude(&s0.att, &t.nav_rot, &dtheta).inverse() * dv_ned;
    Increments { dtheta, dv, dv_ned }
}

/// Attitude error phi (rad, NED) of `att_ins` w.r.t. `att_true`, defined by
/// `C_ins = exp(-[phi x]) C_true`, i.e. `C_ins ~ (I - [phi x]) C_true`.
///
/// A computed heading larger than the true one by `d` gives
/// `phi = [0, 0, -d]`; a computed roll error rotates about the body x axis
/// resolved in NED.
#[must_use]
pub fn attitude_error(
    att_ins: &UnitQuaternion<f64>,
    att_true: &UnitQuaternion<f64>,
) -> Vector3<f64> {
    -rotvec_from_quat(&(att_ins * att_true.inverse()))
}

/// Computed attitude carrying the error `phi` (rad, NED): inverse of
/// [`attitude_error`].
#[must_use]
pub fn apply_attitude_error(
    att_true: &UnitQuaternion<f64>,
    phi: &Vector3<f64>,
) -> UnitQuaternion<f64> {
    quat_from_rotvec(&(-phi)) * att_true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(roll: f64, pitch: f64, yaw: f64, v: Vector3<f64>) -> NavState {
        NavState {
            att: UnitQuaternion::from_euler_angles(roll, pitch, yaw),
            vel: v,
            pos: Position {
                lat_rad: 0.9,
                lon_rad: 0.2,
                h_m: 10_000.0,
            },
        }
    }

    #[test]
    fn heading_error_sign() {
        let t = UnitQuaternion::from_euler_angles(0.3, -0.1, 1.0);
        let c = UnitQuaternion::from_euler_angles(0.3, -0.1, 1.0 + 1e-3);
        let phi = attitude_error(&c, &t);
        assert!(
            (phi - Vector3::new(0.0, 0.0, -1e-3)).norm() < 1e-15,
            "{phi}"
        );
        // Small-angle form: C_ins = (I - [phi x]) C_true.
        let lhs = c.to_rotation_matrix().into_inner();
        let rhs = (nalgebra::Matrix3::identity() - super::super::rotation::skew(&phi))
            * t.to_rotation_matrix().into_inner();
        assert!((lhs - rhs).norm() < 1e-6);
        let back = apply_attitude_error(&t, &phi);
        assert!(back.angle_to(&c) < 1e-15);
    }

    #[test]
    fn inverse_then_forward_is_identity() {
        let earth = Earth::wgs84();
        let s0 = state(0.4, 0.05, 2.0, Vector3::new(-120.0, 150.0, -5.0));
        let mut s1 = state(0.41, 0.051, 2.003, Vector3::new(-120.5, 149.7, -5.01));
        s1.pos = position_update(&s0.pos, &Local::new(s0.pos.lat_rad), &s0.vel, &s1.vel, 0.01);
        let inc = inverse_step(&earth, &s0, &s1, 0.01);
        let out = forward_step(&earth, &s0, &inc.dtheta, &inc.dv, 0.01, Vertical::Free);
        assert!(attitude_error(&out.state.att, &s1.att).norm() < 1e-15);
        assert!((out.state.vel - s1.vel).norm() < 1e-12);
        assert_eq!(out.state.pos, s1.pos);
        assert!((out.dv_ned - inc.dv_ned).norm() < 1e-14);
    }
}
