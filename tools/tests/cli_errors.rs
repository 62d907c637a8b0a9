//! End to end: a failing command exits non-zero with exactly one clear `drivebus: error:` line.
//!
//! The CAN commands are pointed at `can9`, which exists nowhere: on a host without SocketCAN the
//! error says so, on one with it the interface is missing; both name `can9` and the fix.

mod cli_support;

use cli_support::{assert_one_error_line, fixture, run, scratch};

#[test]
fn decode_of_a_missing_file_names_the_file() {
    let out = run(&["decode", "/nonexistent/session.log"]);
    assert_one_error_line(&out, &["/nonexistent/session.log", "No such file"]);
    assert_eq!(out.status.code(), Some(3));
}

#[test]
fn mrj4_on_a_missing_port_names_the_port() {
    let out = run(&["mrj4", "--port", "/dev/nonexistent-tty", "status"]);
    assert_one_error_line(&out, &["/dev/nonexistent-tty"]);
    assert_eq!(out.status.code(), Some(3));
}

#[test]
fn mrj4_without_a_port_says_it_is_required() {
    let out = run(&["mrj4", "status"]);
    assert_one_error_line(&out, &["--port"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn can_commands_on_a_missing_interface_name_it_and_the_fix() {
    let log = fixture("candump-two-ifaces.log");
    let log = log.to_str().expect("utf-8 path");
    let cases: &[&[&str]] = &[
        &["odrive", "--iface", "can9", "--node", "0", "status"],
        &["scan", "--iface", "can9"],
        &["dump", "--iface", "can9"],
        &["bus-load", "--iface", "can9", "--seconds", "1"],
        &["replay", log, "--iface", "can9"],
    ];
    for args in cases {
        let out = run(args);
        let line = assert_one_error_line(&out, &["can9", "ip link add dev can9 type vcan"]);
        assert_eq!(out.status.code(), Some(3), "{args:?}: {line}");
        assert!(out.stdout.is_empty(), "{args:?} printed on stdout");
    }
}

#[test]
fn bad_arguments_are_usage_errors() {
    let log = fixture("candump-two-ifaces.log");
    let log = log.to_str().expect("utf-8 path");
    let out = run(&["replay", log, "--iface", "can9", "--speed", "0"]);
    assert_one_error_line(&out, &["--speed 0"]);
    assert_eq!(out.status.code(), Some(2));
    let out = run(&["replay", log, "--iface", "can9=vcan0"]);
    assert_one_error_line(&out, &["vcan10", "--iface IF=vcan10"]);
    assert_eq!(out.status.code(), Some(2));
    let out = run(&["bus-load", "--iface", "can9", "--seconds", "0"]);
    assert_one_error_line(&out, &["--seconds 0"]);
    let out = run(&["odrive", "--iface", "can9", "--node", "64", "status"]);
    assert_one_error_line(&out, &["--node"]);
}

#[test]
fn replay_reports_malformed_lines_by_number_before_the_bus_error() {
    let path = scratch("cli_errors_malformed.log");
    std::fs::write(
        &path,
        "(1700000000.000000) vcan0 061#01\nnot a candump line\n(1700000000.100000) vcan0 062#GG\n(1700000000.200000) vcan0 063#03\n",
    )
    .expect("write log");
    let out = run(&["replay", path.to_str().expect("utf-8"), "--iface", "can9"]);
    assert_one_error_line(&out, &["can9"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let skipped: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("drivebus replay: skipped "))
        .collect();
    assert_eq!(skipped.len(), 2, "{stderr}");
    assert!(skipped[0].contains(": line 2: "), "{}", skipped[0]);
    assert!(skipped[1].contains(": line 3: "), "{}", skipped[1]);
}

#[test]
fn replay_of_a_log_with_nothing_classic_to_send_fails() {
    let path = scratch("cli_errors_only_errors.log");
    std::fs::write(
        &path,
        "(1700000000.000000) vcan0 20000040#0000000000000000\n(1700000000.000001) vcan0 123##1AABB\n",
    )
    .expect("write log");
    let out = run(&["replay", path.to_str().expect("utf-8"), "--iface", "can9"]);
    assert_one_error_line(
        &out,
        &["no classic CAN frame", "1 error frames, 1 FD frames"],
    );
}
