//! Tests of the decoders: each velocity type and its covariance rules, `Odometry`
//! rotated into the navigation frame, the header checks.

use super::encode::odometry_msg;
use super::*;
use crate::io::msgs::{
    self, Header, Time, Twist, TwistStamped, TwistWithCovariance, TwistWithCovarianceStamped,
    Vector3, Vector3Stamped, encode_cdr,
};
use crate::params::{Frame, OdomTwistFrame, VelocityMsgType};

#[test]
fn decodes_each_type_and_covariance_rules() {
    let header = Header {
        stamp: Time::from_nanos(1_500_000_000),
        frame_id: "enu".into(),
    };
    let lin = Vector3 {
        x: 1.0,
        y: 2.0,
        z: 3.0,
    };
    let ts = TwistStamped {
        header: header.clone(),
        twist: Twist {
            linear: lin,
            ..Twist::default()
        },
    };
    let s = decode_velocity(
        VelocityMsgType::TwistStamped,
        Frame::Ned,
        OdomTwistFrame::Child,
        &encode_cdr(&ts).unwrap(),
    )
    .unwrap();
    assert_eq!(s.stamp_ns, 1_500_000_000);
    assert_eq!(s.velocity, [1.0, 2.0, 3.0]);
    assert_eq!(s.frame, Frame::Ned);
    let mut cov = [0.0; 36];
    cov[0] = 0.04;
    cov[7] = 0.09;
    let tc = TwistWithCovarianceStamped {
        header: header.clone(),
        twist: TwistWithCovariance {
            twist: Twist {
                linear: lin,
                ..Twist::default()
            },
            covariance: cov,
        },
    };
    let bytes = encode_cdr(&tc).unwrap();
    let s = decode_velocity(
        VelocityMsgType::TwistWithCovarianceStamped,
        Frame::Enu,
        OdomTwistFrame::Child,
        &bytes,
    )
    .unwrap();
    assert_eq!(s.variance, Some([0.04, 0.09]));
    let mut unknown = tc.clone();
    unknown.twist.covariance[0] = -1.0;
    let bytes = encode_cdr(&unknown).unwrap();
    let s = decode_velocity(
        VelocityMsgType::TwistWithCovarianceStamped,
        Frame::Enu,
        OdomTwistFrame::Child,
        &bytes,
    )
    .unwrap();
    assert_eq!(s.variance, None);
    let v3 = Vector3Stamped {
        header,
        vector: lin,
    };
    let s = decode_velocity(
        VelocityMsgType::Vector3Stamped,
        Frame::Enu,
        OdomTwistFrame::Child,
        &encode_cdr(&v3).unwrap(),
    )
    .unwrap();
    assert_eq!(s.velocity, [1.0, 2.0, 3.0]);
    let err = decode_velocity(
        VelocityMsgType::Odometry,
        Frame::Enu,
        OdomTwistFrame::Child,
        &[0, 1, 0, 0, 1],
    )
    .unwrap_err();
    assert!(err.to_string().contains("nav_msgs/msg/Odometry"), "{err}");
}

/// A body turning at 0.3 rad/s and rocking in roll and pitch, its navigation-frame
/// velocity and covariance known (the truth), published as `Odometry` by a
/// standard-conforming encoder: the decoder returns the truth.
#[test]
fn odometry_twist_of_a_rotating_body_is_rotated_into_the_navigation_frame() {
    use nalgebra::{Matrix3, UnitQuaternion, Vector3 as V3};
    let truth_cov = Matrix3::new(0.04, 0.01, 0.0, 0.01, 0.09, 0.002, 0.0, 0.002, 0.25);
    let mut max_err = 0.0_f64;
    let mut max_body_gap = 0.0_f64;
    for frame in [Frame::Enu, Frame::Ned] {
        for k in 0..200 {
            let t = f64::from(k) * 0.1;
            let att = UnitQuaternion::from_euler_angles(
                0.2 * (0.5 * t).sin(),
                0.1 * (0.3 * t).cos(),
                0.3 * t,
            );
            let v = V3::new(10.0 * (0.05 * t).cos(), 5.0 * (0.07 * t).sin(), 0.5);
            let m = odometry_msg(k.into(), ("odom", "base_link"), &att, &v, &truth_cov);
            let bytes = encode_cdr(&m).unwrap();
            let s = decode_velocity(
                VelocityMsgType::Odometry,
                frame,
                OdomTwistFrame::Child,
                &bytes,
            )
            .unwrap();
            assert_eq!(s.frame, frame);
            for i in 0..3 {
                max_err = max_err.max((s.velocity[i] - v[i]).abs());
            }
            let var = s.variance.unwrap();
            max_err = max_err.max((var[0] - truth_cov[(0, 0)]).abs());
            max_err = max_err.max((var[1] - truth_cov[(1, 1)]).abs());
            // Read as a navigation-frame velocity, the body-frame twist is wrong.
            let h = decode_velocity(
                VelocityMsgType::Odometry,
                frame,
                OdomTwistFrame::Header,
                &bytes,
            )
            .unwrap();
            max_body_gap = max_body_gap.max((h.velocity[0] - v[0]).abs());
        }
    }
    assert!(
        max_err < 1e-12,
        "rotated twist differs from the truth by {max_err}"
    );
    assert!(max_body_gap > 5.0, "{max_body_gap}");
}

/// `odom_twist_frame: header` takes the twist as it is, whatever the orientation; a
/// twist to rotate with no valid orientation is a decode error, not a guess.
#[test]
fn odometry_header_frame_and_invalid_orientation() {
    use nalgebra::{Matrix3, UnitQuaternion, Vector3 as V3};
    let v = V3::new(3.0, -4.0, 0.0);
    let att = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0);
    let mut m = odometry_msg(5, ("odom", "base_link"), &att, &v, &Matrix3::identity());
    // A publisher that writes the navigation-frame velocity into the twist.
    m.twist.twist.linear = Vector3 {
        x: 3.0,
        y: -4.0,
        z: 0.0,
    };
    let bytes = encode_cdr(&m).unwrap();
    let s = decode_velocity(
        VelocityMsgType::Odometry,
        Frame::Enu,
        OdomTwistFrame::Header,
        &bytes,
    )
    .unwrap();
    assert_eq!(s.velocity, [3.0, -4.0, 0.0]);
    m.pose.pose.orientation = msgs::Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 0.0,
    };
    let bytes = encode_cdr(&m).unwrap();
    let err = decode_velocity(
        VelocityMsgType::Odometry,
        Frame::Enu,
        OdomTwistFrame::Child,
        &bytes,
    )
    .unwrap_err();
    assert!(err.to_string().contains("unit quaternion"), "{err}");
    assert!(
        decode_velocity(
            VelocityMsgType::Odometry,
            Frame::Enu,
            OdomTwistFrame::Header,
            &bytes
        )
        .is_ok()
    );
    // An unknown covariance (-1) stays unknown after the rotation.
    let mut m = odometry_msg(5, ("odom", "base_link"), &att, &v, &Matrix3::identity());
    m.twist.covariance[0] = -1.0;
    let s = decode_velocity(
        VelocityMsgType::Odometry,
        Frame::Enu,
        OdomTwistFrame::Child,
        &encode_cdr(&m).unwrap(),
    )
    .unwrap();
    assert_eq!(s.variance, None);
    assert!((s.velocity[0] - 3.0).abs() < 1e-12 && (s.velocity[1] + 4.0).abs() < 1e-12);
}

#[test]
fn header_frame_id_and_the_ned_suffix() {
    let m = TwistStamped {
        header: header(7, "odom_ned"),
        twist: Twist::default(),
    };
    let bytes = encode_cdr(&m).unwrap();
    assert_eq!(header_frame_id(&bytes), Some("odom_ned"));
    assert!(frame_contradicts("odom_ned", Frame::Enu));
    assert!(!frame_contradicts("odom_ned", Frame::Ned));
    assert!(!frame_contradicts("odom", Frame::Enu));
    assert_eq!(header_frame_id(&bytes[..14]), None);
    let empty = encode_cdr(&TwistStamped::default()).unwrap();
    assert_eq!(header_frame_id(&empty), Some(""));
}
