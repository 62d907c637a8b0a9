//! End to end: every exit code of the README's CLI reference, on the real binary. 2 for bad
//! usage, 3 for I/O (a missing file, a serial port that cannot be opened, an unreachable operator
//! link, a stdout that cannot be written), 1 otherwise (a frame that fails its checksum); a stdout
//! or stderr whose reader is gone never panics: a closed stdout ends the output quietly with 0,
//! a closed stderr loses the messages and keeps the code.

mod cli_support;

use std::os::unix::fs::PermissionsExt;
use std::process::{Command, Output, Stdio};

use cli_support::{
    assert_one_error_line, drivebus, fixture, repeated_fixture, run, scratch, sim_mrj4,
};

/// The write end of a pipe whose read end is already closed: every write fails with EPIPE.
fn closed_pipe() -> Stdio {
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    Stdio::from(writer)
}

/// Run `cmd` to completion.
fn output(cmd: &mut Command) -> Output {
    cmd.output().expect("run drivebus")
}

/// Assert the process ended with `code` and did not panic (a panic exits 101).
fn assert_code(out: &Output, code: i32, what: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    assert_eq!(out.status.code(), Some(code), "{what}: stderr:\n{stderr}");
}

/// A candump log of about `bytes` bytes (the v0.6 bring-up fixture, 13.5 kB, repeated).
fn big_log(name: &str, bytes: usize) -> std::path::PathBuf {
    repeated_fixture("odrive_v06_bringup.log", bytes / 13_000 + 1, name)
}

/// A valid operator key file (mode 0600) in the scratch folder.
fn key_file(name: &str) -> std::path::PathBuf {
    let key = scratch(name);
    std::fs::write(
        &key,
        "c0ffee00112233445566778899aabbccddeeff00112233445566778899aabbcc",
    )
    .expect("write key");
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).expect("chmod");
    key
}

/// A UDP port on 127.0.0.1 that nothing listens on (bound, then released).
fn closed_udp_port() -> String {
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
    let addr = socket.local_addr().expect("address");
    drop(socket);
    addr.to_string()
}

#[test]
fn bad_usage_exits_2() {
    let log = fixture("odrive_v06_bringup.log");
    let log = log.to_str().expect("utf-8 path");
    let cases: &[&[&str]] = &[
        &["decode", log, "--dialect", "0.7"],
        &["decode", log, "--no-such-flag"],
        &["no-such-command"],
        &["replay", log, "--iface", "can9", "--speed", "0"],
        &["dump", "--iface", "can9", "--seconds", "1e300"],
        &["sim", "odrive", "--duration-s", "-1"],
        &["mrj4", "--port", "/dev/null", "--baud", "1234", "status"],
        &["mrj4", "explain", "\\xZZ"],
        &["--log-level", "=[", "decode", log],
    ];
    for args in cases {
        let out = run(args);
        assert_code(&out, 2, &format!("{args:?}"));
    }
}

#[test]
fn a_serial_port_that_cannot_be_opened_exits_3() {
    let out = run(&["mrj4", "--port", "/dev/nonexistent-tty", "status"]);
    assert_one_error_line(&out, &["/dev/nonexistent-tty"]);
    assert_code(&out, 3, "mrj4 on a missing port");
}

#[test]
fn a_missing_file_exits_3() {
    let key = key_file("cli_exit_codes.key");
    let key = key.to_str().expect("utf-8 path");
    let cases: &[(&[&str], &str)] = &[
        (
            &["decode", "/nonexistent/session.log"],
            "/nonexistent/session.log",
        ),
        (
            &["replay", "/nonexistent/session.log", "--iface", "can9"],
            "/nonexistent/session.log",
        ),
        (
            &[
                "mrj4",
                "--config",
                "/nonexistent/forklift.toml",
                "--port",
                "/dev/null",
                "status",
            ],
            "/nonexistent/forklift.toml",
        ),
        (
            &[
                "teleop",
                "--target",
                "127.0.0.1:9",
                "--key",
                "/nonexistent/operator.key",
                "--script",
                "-",
            ],
            "/nonexistent/operator.key",
        ),
        (
            &[
                "teleop",
                "--target",
                "127.0.0.1:9",
                "--key",
                key,
                "--script",
                "/nonexistent/s.txt",
            ],
            "/nonexistent/s.txt",
        ),
    ];
    for (args, path) in cases {
        let out = run(args);
        assert_one_error_line(&out, &[path]);
        assert_code(&out, 3, &format!("{args:?}"));
    }
}

#[test]
fn a_missing_can_interface_exits_3() {
    let out = run(&["scan", "--iface", "can9"]);
    assert_one_error_line(&out, &["can9"]);
    assert_code(&out, 3, "scan on can9");
}

#[test]
fn a_stdout_that_cannot_be_written_exits_3() {
    let log = big_log("cli_exit_codes_full.log", 200_000);
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    let out = output(drivebus().arg("decode").arg(&log).stdout(full));
    assert_one_error_line(&out, &["writing stdout"]);
    assert_code(&out, 3, "decode onto /dev/full");
}

#[test]
fn a_frame_that_fails_its_checksum_exits_1_after_its_explanation() {
    // docs/mrj4.md §2.5 worked command with FE instead of its checksum FF.
    let out = run(&["mrj4", "explain", "01 30 30 31 02 38 31 03 46 45"]);
    let line = assert_one_error_line(&out, &["checksum", "MISMATCH (received FE)", "computed FF"]);
    assert_code(&out, 1, &line);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("computed FF: MISMATCH (received FE)"),
        "{text}"
    );
    let good = run(&["mrj4", "explain", "01 30 30 31 02 38 31 03 46 46"]);
    assert_code(&good, 0, "the worked frame");
}

#[test]
fn teleop_to_a_closed_udp_port_exits_3_naming_it_and_the_fix() {
    let target = closed_udp_port();
    let key = key_file("cli_exit_codes_teleop.key");
    let script = scratch("cli_exit_codes_teleop.txt");
    std::fs::write(&script, "enter\nwait 20\n").expect("write script");
    let out = output(
        drivebus()
            .args(["teleop", "--target", &target, "--rate-hz", "100", "--key"])
            .arg(&key)
            .arg("--script")
            .arg(&script),
    );
    let line = assert_one_error_line(&out, &[&target, "unreachable", "nothing listens", "fix:"]);
    assert_code(&out, 3, &line);
}

#[test]
fn a_closed_stdout_ends_the_output_quietly_with_0() {
    let log = big_log("cli_exit_codes_closed.log", 1_000_000);
    let runs: Vec<(&str, Output)> = vec![
        (
            "decode",
            // A given dialect: `auto` would say on stderr what it decided.
            output(
                drivebus()
                    .arg("decode")
                    .arg(&log)
                    .args(["--dialect", "0.6"])
                    .stdout(closed_pipe()),
            ),
        ),
        (
            "decode --json",
            output(
                drivebus()
                    .arg("decode")
                    .arg(&log)
                    .args(["--json", "--dialect", "0.6"])
                    .stdout(closed_pipe()),
            ),
        ),
        (
            "mrj4 explain",
            output(
                drivebus()
                    .args(["mrj4", "explain", "01 30 30 31 02 38 31 03 46 46"])
                    .stdout(closed_pipe()),
            ),
        ),
        (
            "--help",
            output(drivebus().arg("--help").stdout(closed_pipe())),
        ),
        (
            "sim odrive --serial",
            output(
                drivebus()
                    .args(["sim", "odrive", "--serial", "--duration-s", "0"])
                    .stdout(closed_pipe()),
            ),
        ),
    ];
    for (what, out) in &runs {
        assert_code(out, 0, what);
        assert!(
            out.stderr.is_empty(),
            "{what}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn a_closed_stderr_keeps_the_exit_code_without_a_panic() {
    let malformed = scratch("cli_exit_codes_malformed.log");
    std::fs::write(&malformed, "(1.000000) vcan0 061#01\nnot a candump line\n").expect("write");
    let cases: Vec<(&str, Output, i32)> = vec![
        (
            "missing file",
            output(
                drivebus()
                    .args(["decode", "/nonexistent/session.log"])
                    .stderr(closed_pipe()),
            ),
            3,
        ),
        (
            "malformed line",
            output(
                drivebus()
                    .arg("decode")
                    .arg(&malformed)
                    .args(["--dialect", "0.6"])
                    .stderr(closed_pipe()),
            ),
            1,
        ),
        (
            "usage",
            output(
                drivebus()
                    .args(["decode", "--dialect", "0.7"])
                    .stderr(closed_pipe()),
            ),
            2,
        ),
        (
            "bad --log-level",
            output(
                drivebus()
                    .args(["--log-level", "=[", "decode"])
                    .stderr(closed_pipe()),
            ),
            2,
        ),
        (
            "checksum",
            output(
                drivebus()
                    .args(["mrj4", "explain", "01 30 30 31 02 38 31 03 46 45"])
                    .stderr(closed_pipe()),
            ),
            1,
        ),
        (
            // The output stops at the closed stdout, before the end of the log: 0.
            "stdout and stderr closed",
            output(
                drivebus()
                    .arg("decode")
                    .arg(&malformed)
                    .args(["--dialect", "0.6"])
                    .stdout(closed_pipe())
                    .stderr(closed_pipe()),
            ),
            0,
        ),
    ];
    for (what, out, code) in &cases {
        // stderr is gone: the code is all there is to check (101 would be a panic).
        assert_eq!(out.status.code(), Some(*code), "{what}");
    }
    let out = &cases[1].1;
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("061#01"),
        "the good line is still decoded: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn a_closed_stderr_does_not_break_tracing_events() {
    // The mock MR-J4 line is a pseudo-terminal: opening it logs a debug event (the pty drops the
    // parity bit), so with --log-level debug the tracing subscriber writes to the closed stderr.
    let (_sim, path) = sim_mrj4(&["--stations", "0"]);
    let seen = output(
        drivebus()
            .args(["mrj4", "--port", &path, "--station", "0", "alarms"])
            .args(["--log-level", "debug"])
            .stderr(Stdio::piped()),
    );
    assert_code(&seen, 0, "mrj4 alarms with stderr open");
    assert!(
        String::from_utf8_lossy(&seen.stderr).contains("parity"),
        "the warning this test relies on: {}",
        String::from_utf8_lossy(&seen.stderr)
    );
    let out = output(
        drivebus()
            .args(["mrj4", "--port", &path, "--station", "0", "alarms"])
            .args(["--log-level", "debug"])
            .stderr(closed_pipe()),
    );
    assert_eq!(out.status.code(), Some(0), "a panic would be 101");
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("current alarm"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}
