//! End to end: `--dialect auto` and can-utils habits of the bus tools on committed logs:
//! the run's own `can.log` decides 0.5, a contradicted dialect is a warning naming the frame, a
//! log that cannot be decided asks for `--dialect`, candump filters, the `candump -x` direction
//! flags, global options after the subcommand, no ANSI escapes into a pipe, the pty parity note
//! and the run's other nodes on a shared bus at debug level, and `scan --dialect 0.5` on a 0.6
//! bus warning.

mod cli_support;

use cli_support::{
    Killed, assert_one_error_line, assert_success, drivebus, fixture, json_lines, lines_of,
    next_line, run, scratch, sim_mrj4,
};

fn path(name: &str) -> String {
    fixture(name).to_str().expect("utf-8 path").to_owned()
}

#[test]
fn the_runs_own_log_decodes_as_0_5_and_says_why() {
    let out = run(&["decode", &path("run_v05_can.log")]);
    assert_success(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(
            "drivebus decode: dialect 0.5, decided by frame 1: node 0's heartbeat has byte 7 = 0x80"
        ),
        "{err}"
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 400);
    assert!(
        text.lines().next().is_some_and(|l| l.contains(
            "node 0 Heartbeat Axis_Error=0x0[] Axis_State=IDLE(1) Motor_Error_Flag=false"
        )),
        "{text}"
    );
    let out = run(&["decode", &path("run_v05_can.log"), "--json"]);
    assert_success(&out);
    let objects = json_lines(&out);
    assert!(objects.iter().all(|o| o["schema"] == 1));
    assert!(
        objects
            .iter()
            .filter(|o| o["kind"] == "message")
            .all(|o| o["dialect"] == "0.5")
    );
}

#[test]
fn a_given_dialect_the_log_contradicts_is_a_warning_naming_the_frame() {
    let out = run(&["decode", &path("run_v05_can.log"), "--dialect", "0.6"]);
    assert_success(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "one warning: {err}");
    assert!(
        err.contains("drivebus decode: warning: decoding as 0.6 but frame 1 is one only the other dialect sends: node 0's heartbeat has byte 7 = 0x80"),
        "{err}"
    );
    let out = run(&[
        "decode",
        &path("odrive_v05_bringup.log"),
        "--dialect",
        "0.5",
    ]);
    assert_success(&out);
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_log_that_cannot_be_decided_asks_for_the_dialect() {
    let log = scratch("cli_dialect_undecided.log");
    std::fs::write(
        &log,
        "(1.000000) vcan0 001#0000000001000000\n(1.010000) vcan0 009#0000C03F00000040\n",
    )
    .expect("write log");
    let log = log.to_str().expect("utf-8 path");
    let out = run(&["decode", log]);
    assert_one_error_line(
        &out,
        &[
            "cannot tell the ODrive dialect",
            "none of 2 frame(s)",
            "give --dialect 0.5 or --dialect 0.6",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    let out = run(&["decode", log, "--dialect", "0.5"]);
    assert_success(&out);
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 2);
}

#[test]
fn candump_filters_select_records_and_a_bad_one_names_the_character() {
    let log = path("run_v05_can.log");
    // All but the heartbeats (cmd 0x01 of any node), as `candump can0,001~01F` would.
    let out = run(&["decode", &log, "--iface", "any,001~01F", "--dialect", "0.5"]);
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!text.is_empty() && !text.contains("Heartbeat"), "{text}");
    // Node 1's frames only (ids 0x020..0x03F), of the log's interface.
    let out = run(&["decode", &log, "--iface", "vsim0,020:7E0"]);
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.lines().count() > 10);
    assert!(text.lines().all(|l| l.contains("  node 1 ")), "{text}");
    // Another interface selects nothing; the traffic still tells the dialect.
    let out = run(&["decode", &log, "--iface", "vcan9"]);
    assert_success(&out);
    assert!(out.stdout.is_empty());
    let out = run(&["decode", &log, "--iface", "any,0x20:7E0"]);
    let line = assert_one_error_line(&out, &["--iface", "'x' at position 2"]);
    assert!(line.contains("0x20:7E0"), "{line}");
    assert_eq!(out.status.code(), Some(2));
    let out = run(&["bus-load", "--iface", "vcan0,123:7FF,~1"]);
    assert_one_error_line(&out, &["--iface", "\"~1\"", "the id is empty"]);
    let out = run(&["dump", "--iface", "vcan0,12345:FFFFFFFFF"]);
    assert_one_error_line(&out, &["more than 8 hex digits"]);
}

#[test]
fn text_decode_keeps_the_direction_flags_and_global_options_follow_the_subcommand() {
    let out = run(&[
        "decode",
        &path("candump-x-flags.log"),
        "--log-level",
        "debug",
    ]);
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.lines()
            .next()
            .is_some_and(|l| l
                .starts_with("(1797145043.255404) vcan0 061#0000000008000100 T  node 3 Heartbeat")),
        "{text}"
    );
    assert!(
        text.lines()
            .all(|l| l.contains(" T  ") || l.contains(" R  ")),
        "{text}"
    );
}

#[test]
fn the_pty_parity_note_is_debug_chatter_and_logs_carry_no_ansi_into_a_pipe() {
    let (_sim, pty) = sim_mrj4(&["--stations", "0"]);
    let out = run(&["mrj4", "--port", &pty, "--station", "0", "alarms"]);
    assert_success(&out);
    assert!(
        out.stderr.is_empty(),
        "nothing on stderr by default: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = run(&[
        "mrj4",
        "--port",
        &pty,
        "--station",
        "0",
        "alarms",
        "--log-level",
        "debug",
    ]);
    assert_success(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("pseudo-terminal dropped the parity bit"),
        "{err}"
    );
    assert!(err.contains("DEBUG"), "{err}");
    assert!(!err.contains('\x1b'), "no ANSI escape into a pipe: {err:?}");
}

#[test]
fn scan_as_0_5_on_a_0_6_bus_warns_and_auto_tells_0_6() {
    let serve = drivebus()
        .args(["bus", "serve", "--listen", "127.0.0.1:0"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start drivebus bus serve");
    let mut serve = Killed(serve);
    let stdout = lines_of(serve.0.stdout.take().expect("stdout"));
    let url = next_line(&stdout, "bus serve address");
    let sim = drivebus()
        .args([
            "sim",
            "odrive",
            "--dialect",
            "0.6",
            "--nodes",
            "0,1",
            "--json",
        ])
        .args(["--iface", &url])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start drivebus sim odrive");
    let mut sim = Killed(sim);
    let banner = next_line(
        &lines_of(sim.0.stdout.take().expect("stdout")),
        "sim odrive banner",
    );
    let banner: serde_json::Value = serde_json::from_str(&banner).expect("JSON banner");
    assert_eq!(banner["schema"], 1);
    assert_eq!(banner["document"], "odrive_mock");
    assert_eq!(banner["boards"][1]["nodes"][0], 1);

    let out = run(&[
        "scan",
        "--iface",
        &url,
        "--dialect",
        "0.5",
        "--window-ms",
        "1000",
    ]);
    assert_success(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("drivebus scan: warning: scanning as 0.5 but frame")
            && err.contains("sent an Address frame (serial 3A5F0000000"),
        "{err}"
    );
    let out = run(&["scan", "--iface", &url, "--json", "--window-ms", "1000"]);
    assert_success(&out);
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON document");
    assert_eq!(doc["schema"], 1);
    assert_eq!(doc["dialect"], "0.6");
    assert!(
        doc["dialect_reason"]
            .as_str()
            .is_some_and(|r| r.contains("Address frame")),
        "{doc}"
    );
    let nodes = doc["nodes"].as_array().expect("nodes");
    assert_eq!(nodes.len(), 2, "{doc}");
    assert_eq!(nodes[0]["serial"], "3A5F00000000");
    assert_eq!(nodes[0]["version"], "hw 4.4.58 fw 0.6.11");
    assert_eq!(doc["warnings"].as_array().map(Vec::len), Some(0));
}

#[test]
fn other_nodes_on_a_shared_bus_are_debug_chatter_in_a_run() {
    let (_serve, url, _err) = cli_support::bus_serve();
    // Node 9 is not one of the machine's: its heartbeats are another machine's traffic.
    let _other = cli_support::sim_odrive(&url, &["--dialect", "0.5", "--nodes", "9"]);
    let sim = cli_support::stall_proof_sim_config("run_other_nodes", "");
    let args = [
        "run",
        "--sim-config",
        &sim,
        "--iface",
        &url,
        "--duration",
        "1",
        "--mission",
        "none",
    ];
    let quiet = "from a node not configured on this bus";
    let out = cli_support::drivebus_run(&args);
    assert_success(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains(quiet), "{err}");
    let mut debug = args.to_vec();
    debug.extend(["--log-level", "debug"]);
    let out = cli_support::drivebus_run(&debug);
    assert_success(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.lines()
            .any(|l| l.contains("DEBUG") && l.contains("node 9:") && l.contains(quiet)),
        "{err}"
    );
}
