//! End to end: `drivebus run --sim-config tools/examples/forklift-ascii.toml`, the wheels over
//! ODrive ASCII on the mocks' pseudo-terminals; `--config` and `--sim-time` refuse `[ascii]`.

mod cli_support;

use cli_support::{assert_one_error_line, run, scratch};

const EXAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/forklift-ascii.toml");

/// The ASCII example on loopback with its real-time liveness limits widened (a stall of the
/// shared host must not become a stop the test did not ask for), in a scratch file.
fn stall_proof_ascii_config(name: &str) -> String {
    let mut text = std::fs::read_to_string(EXAMPLE).expect("the ASCII example");
    for (from, to) in [
        ("bind = \"0.0.0.0:7700\"", "bind = \"127.0.0.1:0\""),
        ("reply_timeout_ms = 20 ", "reply_timeout_ms = 1000 "),
        ("deadman_timeout_ms = 250 ", "deadman_timeout_ms = 2000 "),
        (
            "stale_heartbeat_periods = 3 ",
            "stale_heartbeat_periods = 20 ",
        ),
        ("arm_timeout_ms = 300 ", "arm_timeout_ms = 2000 "),
        ("overrun_fault_ms = 50 ", "overrun_fault_ms = 0 "),
        (
            "amplifier_alarm_bound_ms = 500 ",
            "amplifier_alarm_bound_ms = 5000 ",
        ),
        (
            "reply_start_timeout_ms = 300 ",
            "reply_start_timeout_ms = 1500 ",
        ),
    ] {
        assert!(text.contains(from), "the ASCII example lacks {from:?}");
        text = text.replacen(from, to, 1);
    }
    let dir = scratch(name);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let path = dir.join("forklift-ascii.toml");
    std::fs::write(&path, text).expect("write the config");
    path.to_string_lossy().into_owned()
}

#[test]
fn run_sim_config_ascii_brings_the_wheels_up_over_ptys_and_reports_the_link() {
    let config = stall_proof_ascii_config("run_ascii");
    let out = run(&[
        "run",
        "--sim-config",
        &config,
        "--duration",
        "3",
        "--mission",
        "drive",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the JSON report");
    assert_eq!(m["bringup"]["ok"], true);
    let axes = m["bringup"]["axes"].as_array().expect("axes");
    assert_eq!(axes.len(), 4, "{axes:?}");
    assert!(
        axes.iter().all(|a| a["axis_state"] == "ClosedLoopControl"),
        "{axes:?}"
    );
    let boards = m["wheel_link"].as_array().expect("wheel_link");
    assert_eq!(boards.len(), 2, "{boards:?}");
    assert_eq!(boards[0]["nodes"], serde_json::json!([0, 1]));
    assert_eq!(boards[1]["nodes"], serde_json::json!([2, 3]));
    for b in boards {
        assert!(b["counts"]["replies"].as_u64() > Some(0), "{b}");
        assert!(b["counts"]["rounds"].as_u64() > Some(0), "{b}");
        assert_eq!(b["counts"]["garbled"], 0, "{b}");
    }
    let path_m = m["odometry"]["path_m"].as_f64().expect("odometry.path_m");
    assert!(path_m > 0.05, "the wheels did not move: path {path_m} m");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("ODrive ASCII ports /dev/pts/"), "{stderr}");
}

#[test]
fn run_config_and_sim_time_refuse_ascii_wheels_naming_the_way_that_runs() {
    let out = run(&["run", "--config", EXAMPLE, "--duration", "1"]);
    assert_one_error_line(&out, &["[ascii]", "--sim-config"]);
    assert_ne!(out.status.code(), Some(0));
    let out = run(&[
        "run",
        "--sim-config",
        EXAMPLE,
        "--sim-time",
        "--duration",
        "1",
    ]);
    assert_one_error_line(&out, &["[ascii]", "--sim-time"]);
    assert_ne!(out.status.code(), Some(0));
}
