//! vcan suite, technician CLI: `drivebus replay` onto vcan0 recorded by `drivebus dump`,
//! `drivebus bus-load` counting a known burst, and `drivebus scan` / `drivebus odrive` against
//! `drivebus sim odrive`. Every child is killed when its test ends; every wait is bounded.

use std::process::{Command, Output, Stdio};
use std::sync::mpsc;

use drivebus_drivers::can::CanBus;
use drivebus_protocol::CanFrame;
use drivebus_protocol::frame::new_extended;
use drivebus_tests::child::{Killed, lines_of, next_line, wait_exit};
use drivebus_tests::vcan::{drivebus_bin, open};

fn spawn(args: &[&str]) -> (Killed, mpsc::Receiver<String>, mpsc::Receiver<String>) {
    let mut child = Command::new(drivebus_bin())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start drivebus {args:?}: {e}"));
    let out = lines_of(child.stdout.take().expect("stdout"));
    let err = lines_of(child.stderr.take().expect("stderr"));
    (Killed(child), out, err)
}

fn run(args: &[&str]) -> Output {
    Command::new(drivebus_bin())
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run drivebus {args:?}: {e}"))
}

/// A log recorded on `vcan10` (mapped onto vcan0 by the replay), 20 ms apart, with an error frame
/// and a CAN FD frame that replay must skip, and a raw DLC that it must keep.
const LOG: &str = "\
(1797145043.000000) vcan10 061#0000000008000100
(1797145043.020000) vcan10 069#0000C03F00000040
(1797145043.040000) vcan10 20000044#0030000000000000
(1797145043.060000) vcan10 077#R
(1797145043.080000) vcan10 123##1AABB
(1797145043.100000) vcan10 1ABCDEF0#0102
(1797145043.120000) vcan10 123#1122334455667788_E
(1797145043.140000) vcan10 07E#
";

/// The classic frames of [`LOG`], in candump syntax, as `drivebus dump --json` reports them.
const SENT: [&str; 6] = [
    "061#0000000008000100",
    "069#0000C03F00000040",
    "077#R",
    "1ABCDEF0#0102",
    "123#1122334455667788_E",
    "07E#",
];

#[test]
#[ignore = "vcan suite: needs vcan0/vcan1, run by `cargo xtask test`"]
fn replay_onto_vcan0_is_recorded_frame_for_frame_by_dump() {
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("session.log");
    std::fs::write(&log, LOG).expect("write log");
    let n = SENT.len().to_string();
    let (mut dump, dump_out, dump_err) = spawn(&[
        "dump",
        "--iface",
        "vcan0",
        "--json",
        "--count",
        &n,
        "--seconds",
        "10",
    ]);
    let ready = next_line(&dump_err, "drivebus dump start");
    assert!(ready.contains("listening on vcan0"), "{ready}");

    let out = run(&[
        "replay",
        log.to_str().expect("utf-8 path"),
        "--iface",
        "vcan0=vcan10",
        "--speed",
        "2",
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "replay: {}{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout
            .contains("6 frames over 0.070 s onto vcan0; skipped 1 error frames, 1 CAN FD frames"),
        "{stdout}"
    );
    assert!(stdout.contains("sent 6 frames in 1 pass(es)"), "{stdout}");
    // The measured lateness, for the suite's output (not asserted: wall-clock figure).
    println!("drivebus replay in this guest: {}", stdout.trim_end());

    let objects: Vec<serde_json::Value> = (0..SENT.len())
        .map(|_| serde_json::from_str(&next_line(&dump_out, "dump output")).expect("JSON line"))
        .collect();
    let status = wait_exit(&mut dump.0, "drivebus dump --count");
    assert!(status.success(), "dump exited with {status}");
    let frames: Vec<&str> = objects
        .iter()
        .map(|o| o["frame"].as_str().expect("frame field"))
        .collect();
    assert_eq!(frames, SENT);
    assert!(objects.iter().all(|o| o["iface"] == "vcan0"));
    let stamps: Vec<f64> = objects
        .iter()
        .map(|o| o["timestamp_s"].as_f64().expect("timestamp_s"))
        .collect();
    assert!(stamps.windows(2).all(|w| w[0] <= w[1]), "{stamps:?}");
}

#[test]
#[ignore = "vcan suite: needs vcan0/vcan1, run by `cargo xtask test`"]
fn replay_loop_starts_the_log_again_until_stopped() {
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("session.log");
    std::fs::write(&log, LOG).expect("write log");
    let passes = 3;
    let n = (SENT.len() * passes).to_string();
    let (mut dump, dump_out, dump_err) = spawn(&[
        "dump",
        "--iface",
        "vcan0",
        "--json",
        "--count",
        &n,
        "--seconds",
        "10",
    ]);
    let ready = next_line(&dump_err, "drivebus dump start");
    assert!(ready.contains("listening on vcan0"), "{ready}");
    let (replay, replay_out, _replay_err) = spawn(&[
        "replay",
        log.to_str().expect("utf-8 path"),
        "--iface",
        "vcan0",
        "--speed",
        "4",
        "--loop",
    ]);
    let banner = next_line(&replay_out, "replay banner");
    assert!(
        banner.contains("6 frames over 0.035 s onto vcan0"),
        "{banner}"
    );
    let frames: Vec<String> = (0..SENT.len() * passes)
        .map(|_| {
            let o: serde_json::Value =
                serde_json::from_str(&next_line(&dump_out, "dump output")).expect("JSON line");
            o["frame"].as_str().expect("frame field").to_owned()
        })
        .collect();
    let status = wait_exit(&mut dump.0, "drivebus dump --count");
    assert!(status.success(), "dump exited with {status}");
    drop(replay);
    let want: Vec<&str> = SENT
        .iter()
        .copied()
        .cycle()
        .take(SENT.len() * passes)
        .collect();
    assert_eq!(frames, want);
}

#[test]
#[ignore = "vcan suite: needs vcan0/vcan1, run by `cargo xtask test`"]
fn bus_load_counts_a_burst_at_its_worst_case_stuffed_length() {
    let (mut load, out, _err) = spawn(&[
        "bus-load",
        "--iface",
        "vcan0",
        "--seconds",
        "5",
        "--bitrate",
        "500000",
    ]);
    // The header is printed once the socket is open: from then on every frame is counted.
    let header = next_line(&out, "bus-load header");
    assert!(
        header.contains("55 + 10 n bit (standard id), 80 + 10 n bit (extended id)"),
        "{header}"
    );
    let mut tx = open("vcan0");
    let std8 = CanFrame::new_standard(0x123, &[0x55; 8]).expect("valid");
    let ext2 = new_extended(0x1ABC_DEF0, &[1, 2]).expect("valid");
    for _ in 0..100 {
        tx.try_send(&std8).expect("send");
    }
    for _ in 0..10 {
        tx.try_send(&ext2).expect("send");
    }
    let seconds: Vec<String> = (0..5).map(|_| next_line(&out, "per-second line")).collect();
    let total = next_line(&out, "total line");
    let status = wait_exit(&mut load.0, "drivebus bus-load --seconds 5");
    assert!(status.success(), "bus-load exited with {status}");
    assert!(
        seconds.iter().all(|l| l.contains(" frames/s ")),
        "{seconds:?}"
    );
    // 100 x (55 + 80) + 10 x (80 + 20) = 14 500 bit; 14 500 / (500 000 x 5 s) = 0.58 %. The burst
    // is sent well inside the 5 s window; which 1 s bins it falls in depends on timing, so the peak
    // is only bounded: at least half the burst shares one bin (1.45 %), all of it at most (2.90 %).
    assert!(
        total.starts_with("total: 5 s, 110 frames (22.0 frames/s), 14500 bit, average load 0.58 %"),
        "{total}"
    );
    assert!(total.ends_with(", error frames 0"), "{total}");
    let peak_pct: f64 = total
        .split("peak ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no peak figure in {total:?}"));
    assert!(
        (1.45..=2.90).contains(&peak_pct),
        "peak {peak_pct} % in {total}"
    );
}

#[test]
#[ignore = "vcan suite: needs vcan0/vcan1, run by `cargo xtask test`"]
fn scan_and_odrive_status_against_the_mock_boards() {
    let (_sim, sim_out, _sim_err) = spawn(&[
        "sim",
        "odrive",
        "--iface",
        "vcan0",
        "--nodes",
        "0,1",
        "--calibrated",
    ]);
    let banner = next_line(&sim_out, "sim odrive banner");
    assert!(
        banner.contains("serving 2 mock ODrive board(s) (0.6) on vcan0: nodes 0,1"),
        "{banner}"
    );

    let out = run(&["scan", "--iface", "vcan0"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "scan: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let nodes: Vec<&str> = text.lines().filter(|l| l.starts_with("node ")).collect();
    assert_eq!(nodes.len(), 2, "{text}");
    assert!(
        nodes[0].starts_with("node  0  state IDLE  serial 3A5F00000000"),
        "{text}"
    );
    assert!(
        nodes[1].starts_with("node  1  state IDLE  serial 3A5F00000001"),
        "{text}"
    );

    let out = run(&["odrive", "--iface", "vcan0", "--node", "0", "status"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "odrive status: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.starts_with("node 0: state IDLE  errors none"),
        "{text}"
    );
    assert!(text.contains("  pos "), "{text}");
    assert!(text.contains(" V "), "{text}");
    assert!(text.contains("fw "), "{text}");

    let out = run(&[
        "odrive",
        "--iface",
        "vcan0",
        "--node",
        "1",
        "state",
        "closed-loop",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "odrive state: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(text.trim(), "node 1: CLOSED_LOOP_CONTROL");

    // A node nobody serves: the status fails within --timeout-ms rather than hanging.
    let out = run(&[
        "odrive",
        "--iface",
        "vcan0",
        "--node",
        "7",
        "--timeout-ms",
        "300",
        "status",
    ]);
    // A node that does not answer: one error line naming it, exit 3 (README "CLI reference").
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("node 7"), "{err}");
}

/// The built-in simulated machine with settings a one-vCPU emulated guest can keep in real time:
/// both loops at 250 Hz, a late cycle only counted, and the liveness limits this test is not
/// about widened (a heartbeat stale after 30 periods, a 3 s deadman and arm timeout, a 1.5 s
/// RS-422 reply timeout): an unoptimised build under TCG on a loaded host stalls for a second
/// and more, and the kernel drops a socket's newest frames once its queue is full (the defaults
/// need a host that keeps 1 kHz; the host tests run them).
fn guest_sim_config(dir: &std::path::Path) -> std::path::PathBuf {
    let text = format!(
        "{}\n[rates]\nwheel_loop_hz = 250.0\nlift_loop_hz = 250.0\n[safety]\nstale_heartbeat_periods = 30\narm_timeout_ms = 3000\noverrun_fault_ms = 0\namplifier_alarm_bound_ms = 5000\n[mrj4.link]\nreply_start_timeout_ms = 1500\n",
        drivebus_runtime::forklift::BUILTIN_CONFIG_TOML
            .replace("[operator]\n", "[operator]\ndeadman_timeout_ms = 3000\n")
    );
    let path = dir.join("sim.toml");
    std::fs::write(&path, text).expect("write the sim config");
    path
}

#[test]
#[ignore = "vcan suite: needs vcan0/vcan1, run by `cargo xtask test`"]
fn run_on_vcan0_brings_up_the_mocks_and_drives_through_the_operator_link() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = guest_sim_config(dir.path());
    let report = dir.path().join("report");
    let out = run(&[
        "run",
        "--iface",
        "vcan0",
        "--sim-config",
        config.to_str().expect("utf-8 path"),
        "--duration",
        "4",
        "--mission",
        "drive",
        "--json",
        "--report",
        report.to_str().expect("utf-8 path"),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "drivebus run failed: {stderr}");
    let m: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("one JSON report ({e}); stderr: {stderr}"));
    assert_eq!(m["interface"], "vcan0", "{}", m["interface"]);
    assert_eq!(m["bringup"]["ok"], true, "{stderr}");
    let axes = m["bringup"]["axes"].as_array().expect("axes");
    assert_eq!(axes.len(), 4);
    assert!(
        axes.iter().all(|a| a["axis_state"] == "ClosedLoopControl"),
        "{axes:?}"
    );
    assert!(m["link"]["accepted"].as_u64() > Some(0), "{}", m["link"]);
    let path_m = m["odometry"]["path_m"].as_f64().expect("odometry.path_m");
    assert!(
        path_m > 0.05,
        "the wheels did not move: path {path_m} m; {stderr}"
    );
    // The candump log of the run holds the driver's setpoints as the kernel carried them.
    let log = std::fs::read_to_string(report.join("can.log")).expect("can.log");
    let setpoints = log
        .lines()
        .filter(|l| l.contains(" vcan0 00E#") || l.contains(" vcan0 02E#"))
        .count();
    assert!(setpoints > 0, "no Set_Input_Torque frames in can.log");
}
