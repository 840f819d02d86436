//! Seeds the fuzz corpora (`fuzz/corpus/<target>/`) from a bag: a few messages of each
//! topic (the `cdr_decode` seeds carry the type selector byte first), short simulated
//! bags for `bag_reader` (a paper one of each compression, a strapdown one with the
//! IMU and position for the coupled targets), the shipped config files for
//! `params_yaml`.
//!
//! `cargo run --example fuzz_seeds -- BAG OUT_DIR` (see `fuzz/seed_corpus.sh`).

use std::path::{Path, PathBuf};

use ins_health::bag::{BagReader, Compression, Layout};
use ins_health::params::Params;
use ins_health::replay::{self, BagOutput};
use ins_health::sim::{SimConfig, strapdown};
use ins_health::simulate::{self, SimulateOptions, StrapdownOptions};

/// Selector byte of each type in the `cdr_decode` target.
const SELECTORS: &[(&str, u8)] = &[
    ("geometry_msgs/msg/TwistStamped", 0),
    ("geometry_msgs/msg/TwistWithCovarianceStamped", 1),
    ("geometry_msgs/msg/Vector3Stamped", 2),
    ("nav_msgs/msg/Odometry", 3),
    ("ins_health_msgs/msg/InsHealth", 4),
    ("diagnostic_msgs/msg/DiagnosticArray", 5),
    ("ins_health_msgs/msg/SimTruth", 6),
    ("sensor_msgs/msg/Imu", 7),
    ("sensor_msgs/msg/NavSatFix", 8),
];

/// Messages kept per topic.
const PER_TOPIC: usize = 4;

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join(name), bytes)
}

fn seed_messages(
    reader: &BagReader,
    out: &Path,
    prefix: &str,
) -> Result<usize, Box<dyn std::error::Error>> {
    let mut n = 0;
    for t in reader.topics() {
        let sel = SELECTORS.iter().find(|(ty, _)| *ty == t.type_name);
        let msgs: Vec<_> = reader
            .messages()
            .iter()
            .filter(|m| *m.topic == *t.name)
            .take(PER_TOPIC)
            .collect();
        for (i, m) in msgs.iter().enumerate() {
            let name = format!(
                "{prefix}{}-{i}",
                t.name.trim_start_matches('/').replace('/', "_")
            );
            if let Some((_, s)) = sel {
                let mut b = vec![*s];
                b.extend_from_slice(&m.data);
                write(&out.join("cdr_decode"), &name, &b)?;
            }
            // Pipeline seeds: the raw CDR (the target's arbitrary input wraps it).
            write(&out.join("pipeline"), &name, &m.data)?;
            write(&out.join("pipeline_coupled"), &name, &m.data)?;
            n += 1;
        }
    }
    Ok(n)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(bag), Some(out)) = (args.next(), args.next()) else {
        return Err("usage: fuzz_seeds BAG OUT_DIR".into());
    };
    let out = PathBuf::from(out);
    let mut n = seed_messages(&BagReader::open(&bag)?, &out, "")?;
    // A short bag of each compression for bag_reader (and for estimator/pipeline: the
    // fuzzer mutates any bytes).
    let tmp = std::env::temp_dir().join(format!("ins-health-seeds-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    for (name, compression) in [
        ("sim-zstd.mcap", Compression::Zstd),
        ("sim-lz4.mcap", Compression::Lz4),
        ("sim-none.mcap", Compression::None),
    ] {
        let path = tmp.join(name);
        let s = simulate::simulate(&SimulateOptions {
            sim: SimConfig::paper(5.0, 1),
            params: Params::paper(),
            output: BagOutput {
                path: path.clone(),
                compression,
                layout: Layout::Bare,
            },
        })?;
        let bytes = std::fs::read(&s.mcap_path)?;
        if matches!(compression, Compression::Zstd) {
            // The estimator's outputs (InsHealth, DiagnosticArray) as cdr_decode seeds.
            let replayed = tmp.join("replayed.mcap");
            replay::replay(
                &s.mcap_path,
                &replay::ReplayOptions {
                    params: Params::paper(),
                    output: BagOutput {
                        path: replayed.clone(),
                        compression,
                        layout: Layout::Bare,
                    },
                    progress: false,
                    with_nominal: false,
                },
            )?;
            n += seed_messages(&BagReader::open(&replayed)?, &out, "replayed-")?;
        }
        write(&out.join("bag_reader"), name, &bytes)?;
        write(&out.join("bag_stream"), name, &bytes)?;
        for target in ["estimator", "estimator_coupled"] {
            write(&out.join(target), name, &bytes[..bytes.len().min(4096)])?;
        }
        n += 1;
    }
    // A short strapdown flight (INS, GNSS, and the IMU and position the coupled model
    // takes: `Imu` and `NavSatFix` seeds), and its replay's coupled outputs.
    let flight = tmp.join("strapdown.mcap");
    let mut sim = strapdown::SimConfig::reference();
    sim.duration_s = 5.0;
    sim.imu_rate_hz = 20.0;
    sim.ins_rate_hz = 10.0;
    sim.gnss_rate_hz = 2.0;
    let mut coupled = Params::default();
    coupled.io.imu_topic = simulate::DEFAULT_IMU_TOPIC.into();
    coupled.io.position_topic = simulate::DEFAULT_POSITION_TOPIC.into();
    let bare = |path: PathBuf| BagOutput {
        path,
        compression: Compression::Zstd,
        layout: Layout::Bare,
    };
    simulate::simulate_strapdown(&StrapdownOptions {
        sim,
        params: coupled.clone(),
        output: bare(flight.clone()),
    })?;
    n += seed_messages(&BagReader::open(&flight)?, &out, "strapdown-")?;
    let replayed = tmp.join("strapdown-replayed.mcap");
    replay::replay(
        &flight,
        &replay::ReplayOptions {
            params: coupled,
            output: bare(replayed.clone()),
            progress: false,
            with_nominal: false,
        },
    )?;
    n += seed_messages(&BagReader::open(&replayed)?, &out, "strapdown-replayed-")?;
    let bytes = std::fs::read(&flight)?;
    write(
        &out.join("estimator_coupled"),
        "strapdown.mcap",
        &bytes[..bytes.len().min(4096)],
    )?;
    let _ = std::fs::remove_dir_all(&tmp);
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    for e in std::fs::read_dir(config)? {
        let p = e?.path();
        if p.extension().is_some_and(|x| x == "yaml")
            && let Some(f) = p.file_name().and_then(|f| f.to_str())
        {
            write(&out.join("params_yaml"), f, &std::fs::read(&p)?)?;
            n += 1;
        }
    }
    write(
        &out.join("params_yaml"),
        "defaults.yaml",
        Params::paper().to_ros_yaml().as_bytes(),
    )?;
    println!("{} seed files in {}", n + 1, out.display());
    Ok(())
}
