//! End to end: `drivebus replay --dry-run` streams a log through its checks and timing without an
//! interface (the host has no vcan; the vcan suite sends for real), and what replay refuses.

mod cli_support;

use cli_support::{assert_one_error_line, assert_success, fixture, repeated_fixture, run};

#[test]
fn dry_run_checks_and_times_a_two_interface_log_without_sending() {
    let log = fixture("candump-two-ifaces.log");
    let log = log.to_str().expect("utf-8 path");
    let out = run(&[
        "replay",
        log,
        "--iface",
        "can0=vcan0",
        "--iface",
        "can1=vcan10",
        "--speed",
        "1000",
        "--dry-run",
    ]);
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    // 14 records: 13 classic frames, 1 error frame.
    assert!(
        lines[0].starts_with("drivebus replay: 13 frames over ")
            && lines[0].contains("onto can0,can1 (dry run: nothing sent)")
            && lines[0].contains("skipped 1 error frames, 0 CAN FD frames"),
        "{}",
        lines[0]
    );
    assert!(
        lines[1].starts_with("timed 13 frames in 1 pass(es)"),
        "{}",
        lines[1]
    );
}

#[test]
fn dry_run_of_a_large_log_sends_every_frame_once() {
    let path = repeated_fixture("odrive_v06_bringup.log", 500, "cli_replay_large.log");
    let out = run(&[
        "replay",
        path.to_str().expect("utf-8 path"),
        "--iface",
        "can0",
        "--speed",
        "1e9",
        "--dry-run",
    ]);
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    let frames = 290 * 500;
    assert!(
        text.contains(&format!("drivebus replay: {frames} frames over "))
            && text.contains("timestamps went backwards"),
        "{text}"
    );
    assert!(
        text.contains(&format!("timed {frames} frames in 1 pass(es)")),
        "{text}"
    );
}

#[test]
fn a_log_that_is_not_a_regular_file_is_refused_before_reading() {
    let out = run(&["replay", "/dev/null", "--iface", "can0", "--dry-run"]);
    assert_one_error_line(&out, &["/dev/null", "not a regular file"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn an_unmapped_interface_is_refused_by_the_dry_run_too() {
    let log = fixture("candump-two-ifaces.log");
    let out = run(&[
        "replay",
        log.to_str().expect("utf-8 path"),
        "--iface",
        "can0=vcan0",
        "--dry-run",
    ]);
    assert_one_error_line(&out, &["vcan10", "--iface IF=vcan10"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty(), "nothing is timed before the check");
}
