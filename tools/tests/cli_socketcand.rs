//! End to end: one bus shared across processes over the socketcand protocol, on loopback.
//!
//! `drivebus bus serve --listen 127.0.0.1:0` (the OS picks the port; the first stdout line says
//! which), `drivebus sim odrive --iface socketcand://...` in another process, and `scan`, `odrive`,
//! `dump`, `bus-load` and `replay` in more; then python-can's own socketcand client (a client this
//! project did not write) on the same bus; and `drivebus run --iface socketcand://...` (the
//! simulated machine's mock boards and driver on the shared bus) heard by a dump. Every wait is bounded and fails naming what it awaited.

mod cli_support;

use std::process::{Command, Output, Stdio};
use std::sync::mpsc;

use cli_support::{
    Killed, WAIT, assert_one_error_line, assert_success, bus_serve, drivebus, drivebus_run,
    lines_of, next_line, scratch, sim_odrive,
};

/// `drivebus dump --json --count N ARGS` on `url`, once it listens; its stdout lines.
fn dump_listening(url: &str, count: u32, args: &[&str]) -> (Killed, mpsc::Receiver<String>) {
    let count = count.to_string();
    let child = drivebus()
        .args(["dump", "--iface", url, "--json", "--count", &count])
        .args(args)
        .args(["--seconds", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start drivebus dump");
    let mut dump = Killed(child);
    let out = lines_of(dump.0.stdout.take().expect("stdout"));
    let err = lines_of(dump.0.stderr.take().expect("stderr"));
    let listening = next_line(&err, "dump listening");
    assert!(
        listening.contains("listening on socketcand://"),
        "{listening}"
    );
    (dump, out)
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Wait for a stderr line of `bus serve` that contains `needle`.
fn serve_says(stderr: &mpsc::Receiver<String>, needle: &str) -> String {
    loop {
        let line = next_line(stderr, &format!("bus serve saying {needle:?}"));
        if line.contains(needle) {
            return line;
        }
    }
}

#[test]
fn the_bus_tools_share_one_bus_through_bus_serve_in_separate_processes() {
    let (_serve, url, serve_err) = bus_serve();
    let _sim = sim_odrive(&url, &["--nodes", "0,1", "--calibrated"]);
    for _ in 0..2 {
        serve_says(&serve_err, "joined vcan0");
    }

    let scan = drivebus_run(&["scan", "--iface", &url, "--window-ms", "1000"]);
    assert_success(&scan);
    let text = stdout(&scan);
    assert!(
        text.contains("node  0  state IDLE  serial 3A5F00000000"),
        "{text}"
    );
    assert!(
        text.contains("node  1  state IDLE  serial 3A5F00000001"),
        "{text}"
    );

    let state = drivebus_run(&[
        "odrive",
        "--iface",
        &url,
        "--node",
        "0",
        "state",
        "closed-loop",
    ]);
    assert_success(&state);
    assert_eq!(stdout(&state).trim(), "node 0: CLOSED_LOOP_CONTROL");

    // A read is an RTR request answered by the mock in another process.
    let status = drivebus_run(&["odrive", "--iface", &url, "--node", "0", "status"]);
    assert_success(&status);
    assert!(
        stdout(&status).contains("  bus 24.00 V"),
        "{}",
        stdout(&status)
    );

    let dump = drivebus_run(&[
        "dump",
        "--iface",
        &url,
        "--json",
        "--count",
        "40",
        "--seconds",
        "10",
    ]);
    assert_success(&dump);
    let lines = cli_support::json_lines(&dump);
    assert_eq!(lines.len(), 40);
    assert!(lines.iter().all(|l| l["iface"] == "vcan0"), "{lines:?}");
    for node in [0, 1] {
        assert!(
            lines
                .iter()
                .any(|l| l["node"] == node && l["message"] == "Heartbeat"),
            "no heartbeat of node {node} in {lines:?}"
        );
    }
    assert!(
        lines.iter().any(|l| l["node"] == 0
            && l["message"] == "Heartbeat"
            && l["fields"][1]["label"] == "CLOSED_LOOP_CONTROL"),
        "node 0 not in closed loop: {lines:?}"
    );

    let load = drivebus_run(&["bus-load", "--iface", &url, "--seconds", "1"]);
    assert_success(&load);
    let total = stdout(&load)
        .lines()
        .find(|l| l.starts_with("total: 1 s, "))
        .map(str::to_owned)
        .unwrap_or_else(|| panic!("no total line: {}", stdout(&load)));
    let frames: u64 = total
        .trim_start_matches("total: 1 s, ")
        .split(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(frames > 0, "{total}");

    // Each tool left as a client that closed; none broke the protocol.
    let left = serve_says(&serve_err, "closed by the client");
    assert!(left.contains("0 malformed"), "{left}");
}

#[test]
fn the_simulated_machine_runs_on_the_bus_served_by_bus_serve_and_another_process_hears_it() {
    let (_serve, url, _serve_err) = bus_serve();
    // A dump in another process, joined before the machine: it hears the machine's traffic (a
    // count it does not reach: it is killed at the end of the test).
    let (_dump, dumped) = dump_listening(&url, 100_000, &["--dialect", "0.5"]);
    let sim = cli_support::stall_proof_sim_config("run_socketcand", "");
    let out = drivebus_run(&[
        "run",
        "--sim-config",
        &sim,
        "--iface",
        &url,
        "--duration",
        "3",
        "--mission",
        "drive",
        "--json",
    ]);
    assert_success(&out);
    let m: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("run --json prints one JSON document");
    // The bus is the served channel; the machine came up and drove over it.
    assert_eq!(m["interface"], "vcan0", "{}", m["interface"]);
    assert_eq!(m["bringup"]["ok"], true, "{}", m["bringup"]);
    assert_eq!(
        m["final_state"]["safety"], "running",
        "{}",
        m["final_state"]
    );
    let path_m = m["odometry"]["path_m"].as_f64().expect("odometry.path_m");
    assert!(path_m > 0.05, "the wheels did not move: path {path_m} m");
    assert_eq!(m["bus"]["driver"]["bad_frames"], 0, "{}", m["bus"]);
    // Every mock axis's heartbeat and the driver's setpoints crossed the shared bus.
    let mut heartbeats = [false; 4];
    let mut setpoints = false;
    // (The dump ran beside the whole run: its first lines are there to read now.)
    for _ in 0..20_000 {
        if heartbeats == [true; 4] && setpoints {
            break;
        }
        let line = next_line(&dumped, "a dumped frame of the machine");
        let l: serde_json::Value =
            serde_json::from_str(&line).unwrap_or_else(|e| panic!("{line:?}: {e}"));
        let node = l["node"].as_u64().and_then(|n| usize::try_from(n).ok());
        match (node, l["message"].as_str()) {
            (Some(n @ 0..=3), Some("Heartbeat")) => heartbeats[n] = true,
            (Some(0..=3), Some("Set_Input_Vel" | "Set_Input_Torque")) => setpoints = true,
            _ => {}
        }
    }
    assert_eq!(heartbeats, [true; 4], "heartbeats heard per node");
    assert!(setpoints, "no wheel setpoint heard");
}

#[test]
fn a_log_replayed_through_bus_serve_reaches_a_dump_in_another_process() {
    let (_serve, url, serve_err) = bus_serve();
    let (_dump, dump_out) = dump_listening(&url, 3, &["--dialect", "0.6"]);
    serve_says(&serve_err, "joined vcan0");

    let log = scratch("socketcand_replay.log");
    std::fs::write(
        &log,
        "(0.000000) can0 7F0#01\n(0.010000) can0 1ABCDEF0#0203\n(0.020000) can0 7F1#R\n",
    )
    .unwrap();
    let replay = drivebus_run(&["replay", log.to_str().unwrap(), "--iface", &url]);
    assert_success(&replay);

    let frames: Vec<String> = (0..3)
        .map(|_| {
            let line = next_line(&dump_out, "dumped frame");
            let v: serde_json::Value = serde_json::from_str(&line).expect("JSON line");
            assert_eq!(v["iface"], "vcan0", "{line}");
            v["frame"].as_str().unwrap_or_default().to_owned()
        })
        .collect();
    assert_eq!(frames, ["7F0#01", "1ABCDEF0#0203", "7F1#R"]);
}

#[test]
fn bad_addresses_and_unreachable_or_refusing_servers_are_one_clear_line() {
    let out = drivebus_run(&["scan", "--iface", "can 0"]);
    assert_one_error_line(&out, &["--iface", "character ' ' at 3"]);
    assert_eq!(out.status.code(), Some(2));
    let out = drivebus_run(&["dump", "--iface", "socketcand://127.0.0.1/"]);
    assert_one_error_line(&out, &["--iface", "channel"]);
    assert_eq!(out.status.code(), Some(2));

    // Nothing listens on a port just freed.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let nobody = format!("socketcand://127.0.0.1:{port}/vcan0");
    let out = drivebus_run(&["dump", "--iface", &nobody]);
    assert_one_error_line(
        &out,
        &["cannot connect to 127.0.0.1:", "drivebus bus serve"],
    );
    assert_eq!(out.status.code(), Some(3));

    let (_serve, url, _err) = bus_serve();
    let wrong = url.replace("/vcan0", "/can7");
    let out = drivebus_run(&["odrive", "--iface", &wrong, "--node", "0", "status"]);
    assert_one_error_line(&out, &["refused < open can7 >", "could not open bus"]);
    assert_eq!(out.status.code(), Some(3));

    // The port is taken by the server above.
    let taken = url
        .trim_start_matches("socketcand://")
        .trim_end_matches("/vcan0")
        .to_owned();
    let out = drivebus_run(&["bus", "serve", "--listen", &taken]);
    assert_one_error_line(&out, &["bind", &taken]);
    assert_eq!(out.status.code(), Some(3));

    let out = drivebus_run(&[
        "bus",
        "serve",
        "--listen",
        "127.0.0.1:0",
        "--channel",
        "a b",
    ]);
    assert_one_error_line(&out, &["--channel \"a b\""]);
    assert_eq!(out.status.code(), Some(2));

    let out = drivebus_run(&[
        "bus",
        "serve",
        "--listen",
        "127.0.0.1:0",
        "--duration-s",
        "0.2",
    ]);
    assert_success(&out);
    let text = stdout(&out);
    assert!(
        text.lines()
            .last()
            .unwrap_or("")
            .starts_with("drivebus bus serve: 0 clients served"),
        "{text}"
    );
}

/// The Python interpreter for the python-can test (`DRIVEBUS_PYTHON`, else `python3`).
fn python() -> String {
    std::env::var("DRIVEBUS_PYTHON").unwrap_or_else(|_| "python3".to_owned())
}

/// Whether python-can can be imported; under `CI=true` its absence fails the test.
fn python_can_available() -> bool {
    let ok = Command::new(python())
        .args(["-c", "import can"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok && std::env::var("CI").as_deref() == Ok("true") {
        panic!(
            "python-can is not importable by {} under CI=true (`cargo xtask test` installs it as root: python3 -m pip install python-can)",
            python()
        );
    }
    ok
}

#[test]
fn python_can_joins_the_bus_served_by_bus_serve() {
    if !python_can_available() {
        eprintln!(
            "skipped: python-can is not installed for {} (python3 -m pip install python-can)",
            python()
        );
        return;
    }
    let (_serve, url, serve_err) = bus_serve();
    let port = url
        .trim_start_matches("socketcand://127.0.0.1:")
        .trim_end_matches("/vcan0")
        .to_owned();

    // A drivebus dump listens first: python-can's first frame must reach it.
    let (_dump, dump_out) = dump_listening(&url, 1, &["--dialect", "0.6"]);

    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/socketcand/python_can_client.py");
    let child = Command::new(python())
        .arg(&script)
        .args(["127.0.0.1", &port, "vcan0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the python-can client");
    let mut py = Killed(child);
    let py_out = lines_of(py.0.stdout.take().expect("stdout"));
    let py_err = lines_of(py.0.stderr.take().expect("stderr"));
    let said = |what: &str| {
        py_out.recv_timeout(WAIT).unwrap_or_else(|_| {
            let err: Vec<String> = py_err.try_iter().collect();
            panic!(
                "python-can client: no {what:?} within {} s; stderr: {err:?}",
                WAIT.as_secs()
            )
        })
    };
    assert_eq!(said("joined"), "joined");

    // python-can's frame, through the server, decoded by drivebus dump.
    let line = next_line(&dump_out, "dump of python-can's frame");
    let v: serde_json::Value = serde_json::from_str(&line).expect("JSON line");
    assert_eq!(v["frame"], "123#DEADBEEF", "{line}");

    // The mock ODrive in another process, driven by python-can.
    let _sim = sim_odrive(&url, &["--nodes", "0", "--calibrated"]);
    assert_eq!(said("heartbeat"), "heartbeat state 1");
    assert_eq!(said("closed loop"), "closed loop");
    match py_out.recv_timeout(WAIT) {
        Err(mpsc::RecvTimeoutError::Disconnected) => {}
        Ok(extra) => panic!("python-can client said more than expected: {extra:?}"),
        Err(mpsc::RecvTimeoutError::Timeout) => {
            panic!("python-can client did not end within {} s", WAIT.as_secs())
        }
    }
    let status = py.0.wait().expect("python exits");
    assert!(status.success(), "python-can client: {status}");
    let left = serve_says(&serve_err, "0 malformed");
    assert!(left.contains("closed by the client"), "{left}");
}
