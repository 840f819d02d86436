//! The command-line convention of every executable: exit codes (0 ok, 1 a runtime
//! failure, 2 usage or parameters, 3 an output that cannot be written; `app::cli::exit`),
//! one test per failure mode, and the node's executable `ins_health` as `ros2 run` and
//! `ros2 launch` start it. Every failure here happens before DDS is joined: nothing goes
//! on the network (and discovery is held to this host in case it did).

use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::{root, scratch};

const TOOL: &str = env!("CARGO_BIN_EXE_ins-health");
const NODE: &str = env!("CARGO_BIN_EXE_ins_health");

fn run(exe: &str, args: &[&str]) -> Output {
    Command::new(exe)
        .args(args)
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env_remove("RUST_LOG")
        .output()
        .unwrap_or_else(|e| panic!("{exe}: {e}"))
}

/// Asserts the exit code and that stderr says `says`; returns stderr.
fn fails(o: &Output, code: i32, says: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(code), "stderr: {err}");
    assert!(err.contains(says), "stderr does not say {says:?}:\n{err}");
    assert!(
        err.starts_with("error: ") || err.contains("\nerror: "),
        "{err}"
    );
    err
}

fn path(p: &Path) -> &str {
    p.to_str()
        .unwrap_or_else(|| panic!("{}: not UTF-8", p.display()))
}

#[test]
fn node_exit_codes() {
    let config = root().join("config/ins_health.yaml");
    let config = path(&config);
    // Usage and parameters: 2.
    for (args, says) in [
        (vec!["--ros-args", "--params-file", config], "latitude"),
        (vec!["stray"], "unexpected argument 'stray'"),
        (vec!["--ros-args", "-p", "aid_timeout:=fast"], "aid_timeout"),
        (
            vec!["--ros-args", "-p", "no_such_parameter:=1"],
            "no_such_parameter",
        ),
        (
            vec!["--ros-args", "--params-file", "no/such/file.yaml"],
            "no/such/file.yaml",
        ),
        (vec!["--ros-args", "--log-level", "loud"], "loud"),
        (vec!["--ros-args", "-r"], "-r"),
    ] {
        for exe in [NODE, TOOL] {
            let mut a = args.clone();
            if exe == TOOL {
                a.insert(0, "node");
            }
            fails(&run(exe, &a), 2, says);
        }
    }
    let o = Command::new(NODE)
        .args(["--ros-args", "-p", "site_latitude_deg:=45.0"])
        .env("ROS_DOMAIN_ID", "999")
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    fails(&o, 2, "ROS_DOMAIN_ID='999'");
    // (A ledger that cannot be opened is not a failure: the node runs without it and
    // says so in /diagnostics; DDS failures, exit 1, are the live tests'.)
}

/// The command line launch_ros builds for `launch/ins_health.launch.xml` with its
/// defaults (`ros_args` first, then the node name and namespace remaps, the parameters
/// file and the temporary file launch_ros writes for `<param name value>`, keyed `/**`):
/// every part is understood, so the node stops only at what the installed default file
/// lacks (the latitude), and starts with it.
#[test]
fn the_node_takes_launch_ros_arguments() {
    let d = scratch("launch_ros");
    let generated = d.join("launch_params_x1y2");
    std::fs::write(
        &generated,
        "/**:\n  ros__parameters:\n    use_sim_time: false\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let config = root().join("config/ins_health.yaml");
    let args = [
        "--ros-args",
        "--log-level",
        "info",
        "-r",
        "__node:=ins_health",
        "-r",
        "__ns:=/",
        "--params-file",
        path(&config),
        "--params-file",
        path(&generated),
    ];
    fails(&run(NODE, &args), 2, "latitude");
    // With a wrong value in the generated file, the file is named: it was read.
    std::fs::write(
        &generated,
        "/**:\n  ros__parameters:\n    use_sim_time: sometimes\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    fails(&run(NODE, &args), 2, "use_sim_time");
}

#[test]
fn help_and_version_exit_0() {
    for (exe, args) in [
        (NODE, vec!["--help"]),
        (NODE, vec!["--version"]),
        (TOOL, vec!["--help"]),
        (TOOL, vec!["node", "--help"]),
    ] {
        let o = run(exe, &args);
        assert_eq!(o.status.code(), Some(0), "{exe} {args:?}");
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(!out.is_empty());
    }
    // Every subcommand that can fail states its exit codes in its --help.
    for sub in [
        "node", "replay", "report", "play", "record", "serve", "simulate", "evaluate", "params",
        "ledger",
    ] {
        let o = run(TOOL, &[sub, "--help"]);
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains("Exit codes: 0"), "{sub} --help:\n{out}");
    }
    let o = run(NODE, &["--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("Exit codes: 0"));
}

#[test]
fn play_record_serve_exit_codes() {
    let d = scratch("live_codes");
    let missing = d.join("no_such_bag");
    // An input that cannot be read: 1.
    fails(&run(TOOL, &["play", path(&missing)]), 1, "no_such_bag");
    fails(
        &run(TOOL, &["serve", path(&missing), "--port", "0"]),
        1,
        "no_such_bag",
    );
    // Usage: 2.
    let bag = root().join("bags/paper_mismatch_1h");
    fails(&run(TOOL, &["play", path(&bag), "--rate=-1"]), 2, "--rate");
    fails(
        &run(TOOL, &["play", path(&bag), "--log-level", "loud"]),
        2,
        "loud",
    );
    // A topic the bag lacks: 2, said before joining DDS.
    fails(
        &run(TOOL, &["play", path(&bag), "--topics", "/nope"]),
        2,
        "/nope",
    );
    fails(
        &run(
            TOOL,
            &[
                "record",
                "-o",
                path(&d.join("r")),
                "/x",
                "--type",
                "notatype",
            ],
        ),
        2,
        "TOPIC=pkg/msg/Type",
    );
    // An output that exists already: 2, said before joining DDS.
    fails(
        &run(TOOL, &["record", "-o", path(&d), "/ins_health/state"]),
        2,
        path(&d),
    );
}

#[test]
fn offline_exit_codes() {
    let d = scratch("offline_codes");
    fails(&run(TOOL, &["evaluate", "--runs", "0"]), 2, "--runs");
    fails(
        &run(TOOL, &["params", "--params-file", "no/such/file.yaml"]),
        2,
        "no/such/file.yaml",
    );
    let simulate = |out: &Path| {
        run(
            TOOL,
            &[
                "simulate",
                "--scenario",
                "paper",
                "--hours",
                "0.01",
                "--output",
                path(out),
            ],
        )
    };
    // An output that cannot be written (its parent is a file): 3.
    let file = d.join("a_file");
    std::fs::write(&file, b"x").unwrap_or_else(|e| panic!("{e}"));
    fails(&simulate(&file.join("bag")), 3, "a_file");
    // An output that exists: 2.
    fails(&simulate(&d), 2, "exists");
}
