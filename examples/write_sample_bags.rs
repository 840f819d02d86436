//! Writes the sample bags that `tests/python/check_bags.py` cross-checks with independent
//! decoders: `OUT/sample.mcap` (bare, zstd), `OUT/sample_bag/` (rosbag2 directory, lz4)
//! and `OUT/expected.json` (per topic: type, count and the first message's fields).
//!
//! `cargo run --example write_sample_bags -- OUT`

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ins_health::bag::{BagWriter, Compression, Durability, Layout, Options, Qos};
use ins_health::msgs::{
    ChannelHealth, ChannelTruth, DiagnosticArray, DiagnosticStatus, Header, Imu, InputCount,
    InputCounters, InsHealth, KeyValue, NavSatFix, NavSatStatus, Odometry, Point, Pose,
    PoseWithCovariance, Quaternion, RosMsg, SimTruth, Time, Twist, TwistStamped,
    TwistWithCovariance, TwistWithCovarianceStamped, Vector3, Vector3Stamped,
};

const T0: i64 = 1_700_000_000_000_000_000;
const STEP: i64 = 100_000_000;
const N: i64 = 50;

#[derive(Default)]
struct Expected {
    topics: BTreeMap<String, serde_json::Value>,
}

fn header(t: i64) -> Header {
    Header {
        stamp: Time::from_nanos(t),
        frame_id: "enu".into(),
    }
}

fn cov(k: f64) -> [f64; 36] {
    std::array::from_fn(|i| if i % 7 == 0 { k } else { i as f64 * 1e-3 })
}

fn health(i: i64, t: i64) -> InsHealth {
    let channel = |axis: &str, s: f64| ChannelHealth {
        axis: axis.into(),
        state: [0.01 * s, 1e-5 * s, 2e-4, 3e-7],
        covariance: std::array::from_fn(|k| (k as f64 + 1.0) * 1e-6),
        tau_w: 3600.0 + s,
        tau_w_lo: 1800.0,
        tau_w_hi: 7200.0,
        sigma_w: 4.8e-8,
        sigma_w_lo: 2.0e-8,
        sigma_w_hi: 9.0e-8,
        tau_w_nominal: 3600.0,
        sigma_w_nominal: 4.8e-8,
        d_tau_w: s,
        d_sigma_w: 0.0,
        q_w: 2.0 * 4.8e-8 * 4.8e-8 / 3600.0,
        q_w_lo: 1e-19,
        q_w_hi: 1e-17,
        glr: 0.5 * s,
        glr_threshold: 13.8,
        nis_block: 1.02,
        nis_threshold: 1.5,
        innovation: 0.003,
        innovation_sigma: 0.05,
        model_mismatch: i % 2 == 0,
        output_inconsistent: false,
        param_at_edge: i % 3 == 0,
        stale: false,
        level: InsHealth::OK,
        message: format!("{axis} ok"),
    };
    let count = InputCount {
        accepted: u64::try_from(i).unwrap_or(0) * 10,
        non_finite: 1,
        duplicate: 2,
        backwards: 3,
        out_of_buffer: 4,
        ins_gap: 5,
        outlier: 6,
        overflow: 7,
        decode_error: 8,
    };
    InsHealth {
        header: header(t),
        level: InsHealth::WARN,
        message: format!("sample {i}: ünïcode ok"),
        channels: vec![channel("east", i as f64), channel("north", -(i as f64))],
        inputs: InputCounters {
            ins: count,
            aid: InputCount {
                accepted: 5,
                ..InputCount::default()
            },
            resets: 1,
            gaps: u64::MAX,
            imu: InputCount {
                accepted: 50,
                backwards: 1,
                ..InputCount::default()
            },
            position: InputCount {
                accepted: 10,
                ..InputCount::default()
            },
        },
        error_model: "coupled".into(),
        azimuth_error: 1e-4 * i as f64,
        azimuth_error_sigma: 5e-4,
        aid_latency_compensated: 0.05,
        aid_latency: 0.1,
        aid_latency_lo: 0.08,
        aid_latency_hi: 0.12,
        attitude_from_imu: i % 2 == 0,
        position_from_ins: true,
        coupled_state: (0..13).map(|k| k as f64 * 0.5 - i as f64).collect(),
        coupled_sigma: vec![0.125; 13],
        false_alarms_per_hour: 0.001,
        glr_since_start: vec![3.5, 4.25],
        edge_statistic: vec![0.5, 1.5],
        edge_threshold: 12.0,
        drift_below_box: vec![false, true],
        unit_flights: vec![7, 6],
        unit_hours: vec![42.5, 36.5],
        unit_tau_w: vec![3000.0, 4000.0],
        unit_tau_w_lo: vec![2000.0, 2500.0],
        unit_tau_w_hi: vec![5000.0, 6000.0],
        unit_sigma_w: vec![4.8e-6, 5.0e-6],
        unit_sigma_w_lo: vec![4.0e-6, 4.1e-6],
        unit_sigma_w_hi: vec![5.5e-6, 6.0e-6],
        unit_q_w: vec![1.5e-14, 1.25e-14],
        unit_q_w_lo: vec![1e-14, 1e-14],
        unit_q_w_hi: vec![2e-14, 2e-14],
        trend_statistic: vec![1.5, 12.5 + i as f64],
        trend_threshold: vec![10.2, 10.2],
        drift_model_changed: vec![false, true],
    }
}

struct Sample<'a> {
    writer: BagWriter,
    expected: &'a mut Expected,
}

impl Sample<'_> {
    fn topic<T: RosMsg>(
        &mut self,
        name: &str,
        qos: Qos,
        make: impl Fn(i64, i64) -> T,
    ) -> Result<(), Box<dyn std::error::Error>> {
        let id = self.writer.add_topic_for::<T>(name, &[qos])?;
        for i in 0..N {
            let t = T0 + i * STEP;
            let msg = make(i, t);
            if i == 0 {
                self.expected.topics.insert(
                    name.to_string(),
                    serde_json::json!({
                        "type": T::TYPE_NAME,
                        "count": N,
                        "first_log_time": t + 1,
                        "first": serde_json::to_value(&msg)?,
                        "type_hash": ins_health::msgs::type_hash(T::TYPE_NAME)?,
                    }),
                );
            }
            let log = u64::try_from(t + 1)?;
            let publish = u64::try_from(t)?;
            self.writer.write_msg(id, log, publish, &msg)?;
        }
        Ok(())
    }
}

fn write(
    path: &Path,
    compression: Compression,
    layout: Layout,
    expected: &mut Expected,
) -> Result<(), Box<dyn std::error::Error>> {
    let writer = BagWriter::create(
        path,
        Options {
            compression,
            layout,
            chunk_size: Some(16 * 1024),
            ..Options::default()
        },
    )?;
    let mut s = Sample { writer, expected };
    let q = Qos::default();
    s.topic("/ins/velocity", q, |i, t| TwistStamped {
        header: header(t),
        twist: Twist {
            linear: Vector3 {
                x: 1.5 + i as f64,
                y: -0.25,
                z: 1e-3,
            },
            angular: Vector3::default(),
        },
    })?;
    s.topic("/aid/velocity", q, |i, t| TwistWithCovarianceStamped {
        header: header(t),
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: 1.5 + i as f64,
                    y: -0.2,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 7.29e-5,
                },
            },
            covariance: cov(0.01),
        },
    })?;
    s.topic("/aid/vector", q, |i, t| Vector3Stamped {
        header: header(t),
        vector: Vector3 {
            x: i as f64,
            y: 2.0,
            z: 3.0,
        },
    })?;
    s.topic("/odom", q, |i, t| Odometry {
        header: header(t),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: i as f64,
                    y: 0.0,
                    z: -1.0,
                },
                orientation: Quaternion::default(),
            },
            covariance: cov(1.0),
        },
        twist: TwistWithCovariance {
            twist: Twist::default(),
            covariance: cov(0.1),
        },
    })?;
    s.topic("/ins_health", q, health)?;
    s.topic(
        "/sim/truth",
        Qos {
            durability: Durability::TransientLocal,
            depth: 1,
            ..q
        },
        |i, t| SimTruth {
            header: header(t),
            channels: vec![ChannelTruth {
                axis: "east".into(),
                state: [i as f64, 1e-6, 0.0, 5e-8],
                tau_w: 3600.0,
                sigma_w: 4.8e-8,
            }],
            coupled_state: vec![i as f64; 13],
            aid_latency: 0.1,
        },
    )?;
    s.topic("/ins/imu", q, |i, t| Imu {
        header: header(t),
        orientation: Quaternion {
            x: 0.1,
            y: -0.2,
            z: 0.3 + 0.01 * i as f64,
            w: 0.9,
        },
        orientation_covariance: [1e-6; 9],
        angular_velocity: Vector3 {
            x: 0.01,
            y: -0.02,
            z: 0.05,
        },
        angular_velocity_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        linear_acceleration: Vector3 {
            x: 0.5,
            y: 1.5,
            z: 9.8 + i as f64,
        },
        linear_acceleration_covariance: [1e-4; 9],
    })?;
    s.topic("/ins/fix", q, |i, t| NavSatFix {
        header: header(t),
        status: NavSatStatus {
            status: -1 + (i % 3) as i8,
            service: 1 | 8,
        },
        latitude: 55.0 + 1e-6 * i as f64,
        longitude: -10.5,
        altitude: 10_000.0,
        position_covariance: [4.0; 9],
        position_covariance_type: 2,
    })?;
    s.topic("/diagnostics", q, |i, t| DiagnosticArray {
        header: header(t),
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: "ins_health: east".into(),
            message: format!("status {i}"),
            hardware_id: "ins0".into(),
            values: vec![KeyValue {
                key: "tau_w".into(),
                value: "3600".into(),
            }],
        }],
    })?;
    s.writer.finish()?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: write_sample_bags OUT_DIR")?,
    );
    std::fs::create_dir_all(&out)?;
    let bare = out.join("sample.mcap");
    let dir = out.join("sample_bag");
    let _ = std::fs::remove_file(&bare);
    let _ = std::fs::remove_dir_all(&dir);
    let mut expected = Expected::default();
    write(&bare, Compression::Zstd, Layout::Bare, &mut expected)?;
    let mut again = Expected::default();
    write(&dir, Compression::Lz4, Layout::Rosbag2Dir, &mut again)?;
    let json = serde_json::json!({ "topics": expected.topics });
    std::fs::write(
        out.join("expected.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    println!("wrote {}, {}, expected.json", bare.display(), dir.display());
    Ok(())
}
