//! Unit conversions. The API is SI throughout; these are the only places where
//! the avionics units of the paper (deg/h, mg, mrad) are turned into SI.

/// Standard gravity used to define the milli-g, m/s^2 (not the model's `g`,
/// which is a parameter).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// One degree per hour in rad/s.
pub const DEG_PER_HOUR: f64 = std::f64::consts::PI / 180.0 / 3600.0;

/// One milli-g in m/s^2.
pub const MILLI_G: f64 = 1e-3 * STANDARD_GRAVITY;

/// One milliradian in rad.
pub const MILLIRAD: f64 = 1e-3;

/// Nanoseconds per second.
pub const NS_PER_S: f64 = 1e9;

/// Converts a stamp difference in ns to seconds.
#[inline]
pub fn ns_to_s(ns: i64) -> f64 {
    ns as f64 / NS_PER_S
}

/// Converts seconds to ns, rounding to the nearest ns.
#[inline]
pub fn s_to_ns(s: f64) -> i64 {
    (s * NS_PER_S).round() as i64
}
