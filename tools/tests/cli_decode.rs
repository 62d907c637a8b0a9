//! End to end: `drivebus decode` of the committed two-interface candump fixture, text and JSON.

mod cli_support;

use cli_support::{assert_success, fixture, json_lines, repeated_fixture, run};

fn fixture_path() -> String {
    fixture("candump-two-ifaces.log")
        .to_str()
        .expect("utf-8 path")
        .to_owned()
}

#[test]
fn decode_text_names_nodes_messages_fields_and_units() {
    let out = run(&["decode", &fixture_path()]);
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 14, "{text}");
    assert!(
        lines[0].starts_with("(1797145043.255404) vcan0 061#0000000008000100  node 3 Heartbeat")
    );
    assert!(
        lines[0].contains("Axis_State=CLOSED_LOOP_CONTROL(8)"),
        "{}",
        lines[0]
    );
    assert!(
        text.contains("node 3 Get_Encoder_Estimates Pos_Estimate=1.5 rev Vel_Estimate=2 rev/s")
    );
    assert!(text.contains("node 3 Set_Input_Vel Input_Vel=3 rev/s Input_Torque_FF=0.5 Nm"));
    assert!(text.contains("node 3 Get_Bus_Voltage_Current Bus_Voltage=24 V Bus_Current=1.25 A"));
    assert!(text.contains("vcan0 069#R  node 3 Get_Encoder_Estimates (request)"));
    assert!(text.contains("raw: extended (29-bit) id 0x1ABCDEF0 is not a CAN Simple frame"));
    assert!(text.contains("error frame: error passive (rx true, tx true), bus off"));
    assert!(
        lines[12].starts_with("(1797145045.699563) vcan10 081#0000000001000000  node 4 Heartbeat")
    );
    assert!(lines[12].contains("Axis_State=IDLE(1)"));
}

#[test]
fn decode_json_has_one_object_per_record_on_both_interfaces() {
    let out = run(&["decode", &fixture_path(), "--json"]);
    assert_success(&out);
    let objects = json_lines(&out);
    assert_eq!(objects.len(), 14);
    let kinds = |k: &str| objects.iter().filter(|o| o["kind"] == k).count();
    assert_eq!(
        (kinds("message"), kinds("raw"), kinds("error_frame")),
        (11, 2, 1)
    );
    assert_eq!(objects.iter().filter(|o| o["iface"] == "vcan10").count(), 2);
    let estimates = &objects[13];
    assert_eq!(estimates["node"], 4);
    assert_eq!(estimates["message"], "Get_Encoder_Estimates");
    assert_eq!(estimates["fields"][0]["value"], 1.0);
    assert_eq!(estimates["fields"][0]["unit"], "rev");
}

#[test]
fn decode_of_a_log_many_chunks_long_keeps_every_line_in_order() {
    // 2000 copies of the 14-record fixture: about 1.2 MB of output, many 64 KiB writes.
    let path = repeated_fixture("candump-two-ifaces.log", 2000, "cli_decode_many_chunks.log");
    let out = run(&["decode", path.to_str().expect("utf-8 path")]);
    assert_success(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 14 * 2000);
    let first = run(&["decode", &fixture_path()]);
    let one: Vec<String> = String::from_utf8_lossy(&first.stdout)
        .lines()
        .map(str::to_owned)
        .collect();
    for (i, line) in lines.iter().enumerate() {
        assert_eq!(*line, one[i % 14], "line {}", i + 1);
    }
}

#[test]
fn decode_json_names_nan_and_infinities() {
    use std::io::Write as _;
    let mut child = cli_support::drivebus()
        .args(["decode", "-", "--json", "--dialect", "0.6"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start drivebus decode");
    // Get_Encoder_Estimates of node 3: (NaN, +inf), then (-inf, 1.5).
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(
            b"(1.000000) vcan0 069#0000C07F0000807F\n(1.000001) vcan0 069#000080FF0000C03F\n",
        )
        .expect("write stdin");
    let out = child.wait_with_output().expect("decode");
    assert_success(&out);
    let objects = json_lines(&out);
    let values: Vec<&serde_json::Value> = objects
        .iter()
        .flat_map(|o| [&o["fields"][0]["value"], &o["fields"][1]["value"]])
        .collect();
    assert_eq!(
        values,
        [
            &serde_json::json!("NaN"),
            &serde_json::json!("inf"),
            &serde_json::json!("-inf"),
            &serde_json::json!(1.5)
        ]
    );
}
