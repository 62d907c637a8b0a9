//! One refused edit of the example config per refusal class: each message names the file and
//! line, the key's full path, the value as written and the allowed bound (and, for a bound
//! computed from other keys, those keys with their lines).

use std::path::Path;

use super::{ConfigError, ForkliftConfig};

const EXAMPLE: &str = include_str!("../../../../tools/examples/forklift.toml");

/// The example with the first `from` replaced by `to`, and the 1-based line where `to` starts.
fn edit(from: &str, to: &str) -> (String, usize) {
    let at = EXAMPLE
        .find(from)
        .unwrap_or_else(|| panic!("example lacks {from:?}"));
    let line = EXAMPLE[..at].matches('\n').count() + 1;
    (EXAMPLE.replacen(from, to, 1), line)
}

fn line_of(text: &str, start: &str) -> usize {
    text.lines()
        .position(|l| l.starts_with(start))
        .unwrap_or_else(|| panic!("no line starts with {start:?}"))
        + 1
}

fn refusal(text: &str) -> String {
    match ForkliftConfig::from_toml(text, Path::new("machine.toml")) {
        Err(e @ ConfigError::Check { .. }) => e.to_string(),
        other => panic!("expected a check error, got {other:?}"),
    }
}

/// One refusal: the edit, then what its message must say.
struct Case {
    from: &'static str,
    to: &'static str,
    key: &'static str,
    value: &'static str,
    bound: &'static str,
    /// The start of the refused key's line when it is not the edited one.
    at: &'static str,
}

const CASES: &[Case] = &[
    // A sequence window shorter than the timestamp window refuses a short operator pause.
    Case {
        from: "seq_window = 1000000",
        to: "seq_window = 1000",
        key: "operator.seq_window",
        value: "1000",
        bound: "700000 <= value <= 3600000000 sequence steps",
        at: "",
    },
    // A status poll too slow for the amplifier alarm's promised bound (1e-300 printed as such).
    Case {
        from: "status_poll_hz = 10.0",
        to: "status_poll_hz = 1e-300",
        key: "rates.status_poll_hz",
        value: "1e-300",
        bound: "2.19 <= value <= 30.96 Hz",
        at: "",
    },
    // Faster than the line carries a poll round of two stations at 57600 baud.
    Case {
        from: "status_poll_hz = 10.0",
        to: "status_poll_hz = 60.0",
        key: "rates.status_poll_hz",
        value: "60",
        bound: "2.19 <= value <= 30.96 Hz",
        at: "",
    },
    // A promised bound no poll rate can keep.
    Case {
        from: "amplifier_alarm_bound_ms = 500",
        to: "amplifier_alarm_bound_ms = 30",
        key: "safety.amplifier_alarm_bound_ms",
        value: "30",
        bound: "76 <= value <= 5000 ms",
        at: "",
    },
    // Torque setpoint without encoder feedback.
    Case {
        from: "encoder_rate_ms = 2 ",
        to: "encoder_rate_ms = 0 ",
        key: "can[0].encoder_rate_ms",
        value: "0",
        bound: "1 <= value <= 14.67 ms",
        at: "",
    },
    // Torque setpoint with feedback too slow for the wheel loop.
    Case {
        from: "encoder_rate_ms = 2 ",
        to: "encoder_rate_ms = 20 ",
        key: "can[0].encoder_rate_ms",
        value: "20",
        bound: "1 <= value <= 14.67 ms",
        at: "",
    },
    // A silent axis detected too late: 60 periods of 100 ms.
    Case {
        from: "stale_heartbeat_periods = 3 ",
        to: "stale_heartbeat_periods = 60 ",
        key: "can[0].heartbeat_rate_ms",
        value: "100",
        bound: "1 <= value <= 83.33 ms",
        at: "heartbeat_rate_ms",
    },
    Case {
        from: "stale_heartbeat_periods = 3 ",
        to: "stale_heartbeat_periods = 1 ",
        key: "safety.stale_heartbeat_periods",
        value: "1",
        bound: "2 <= value <= 100 periods",
        at: "",
    },
    // Stale wheel feedback: longer than the torque loop needs to run a wheel away.
    Case {
        from: "wheel_feedback_stale_ms = 200",
        to: "wheel_feedback_stale_ms = 400",
        key: "safety.wheel_feedback_stale_ms",
        value: "400",
        bound: "151 <= value <= 295.3 ms",
        at: "",
    },
    // Shorter than the watch can see: it needs a heartbeat after the last estimate.
    Case {
        from: "wheel_feedback_stale_ms = 200",
        to: "wheel_feedback_stale_ms = 100",
        key: "safety.wheel_feedback_stale_ms",
        value: "100",
        bound: "151 <= value <= 295.3 ms",
        at: "",
    },
    // Stale lift encoder: longer than the sync limit allows at the lift speed limit.
    Case {
        from: "lift_encoder_stale_ms = 100",
        to: "lift_encoder_stale_ms = 500",
        key: "safety.lift_encoder_stale_ms",
        value: "500",
        bound: "4 <= value <= 133.3 ms",
        at: "",
    },
    // DAC range: min above max, NaN, no 0 V inside.
    Case {
        from: "range = { min_v = -10.0, max_v = 10.0 }",
        to: "range = { min_v = 5.0, max_v = -5.0 }",
        key: "lift_io.carrier[0].dac.range.min_v",
        value: "5",
        bound: "-10 <= value <= 0 V",
        at: "",
    },
    Case {
        from: "range = { min_v = -10.0, max_v = 10.0 }",
        to: "range = { min_v = -10.0, max_v = nan }",
        key: "lift_io.carrier[0].dac.range.max_v",
        value: "nan",
        bound: "0 <= value <= 10 V",
        at: "",
    },
    // The lift loop's command limit must fit the DAC range.
    Case {
        from: "range = { min_v = -10.0, max_v = 10.0 }",
        to: "range = { min_v = -5.0, max_v = 5.0 }",
        key: "gains.lift.command_limit_v",
        value: "10",
        bound: "0 < value <= 5 V",
        at: "command_limit_v",
    },
    // Gear and lead positive.
    Case {
        from: "cmx = 1 ",
        to: "cmx = 0 ",
        key: "mrj4.gear.cmx",
        value: "0",
        bound: "1 <= value <= 16777215",
        at: "",
    },
    Case {
        from: "lead_mm = 5.0",
        to: "lead_mm = 0.0",
        key: "mrj4.gear.lead_mm",
        value: "0",
        bound: "0 < value <= 100 mm",
        at: "",
    },
    Case {
        from: "cmx = 1 ",
        to: "cmx = 16000000 ",
        key: "mrj4.gear.cmx",
        value: "16000000",
        bound: "0.1 <= value <= 4000 (CMX/CDV)",
        at: "",
    },
    // A link timeout of a year.
    Case {
        from: "reply_start_timeout_ms = 300",
        to: "reply_start_timeout_ms = 31536000000",
        key: "mrj4.link.reply_start_timeout_ms",
        value: "31536000000",
        bound: "0.8 < value <= 5000 ms",
        at: "",
    },
    // Timeouts each fine, together too slow to notice a silent amplifier.
    Case {
        from: "reply_start_timeout_ms = 300",
        to: "reply_start_timeout_ms = 4000",
        key: "mrj4.link.reply_start_timeout_ms",
        value: "4000",
        bound: "0.8 < value <= 3216 ms",
        at: "",
    },
    // A plain range, the value printed readably.
    Case {
        from: "max_speed_m_s = 0.69",
        to: "max_speed_m_s = 1e300",
        key: "limits.max_speed_m_s",
        value: "1e300",
        bound: "0 < value <= 2.5 m/s",
        at: "",
    },
    // Ranges ordered.
    Case {
        from: "lift_min_mm = 0.0",
        to: "lift_min_mm = 100.0",
        key: "limits.lift_min_mm",
        value: "100",
        bound: "0 <= value < 100 mm",
        at: "",
    },
    // The limiter must let the operator feed the deadman.
    Case {
        from: "rate_limit_hz = 100.0",
        to: "rate_limit_hz = 1.0",
        key: "operator.rate_limit_hz",
        value: "1",
        bound: "8 <= value <= 10000 datagrams/s",
        at: "",
    },
    Case {
        from: "deadman_timeout_ms = 250",
        to: "deadman_timeout_ms = 4294967295",
        key: "operator.deadman_timeout_ms",
        value: "4294967295",
        bound: "20 <= value <= 5000 ms",
        at: "",
    },
    Case {
        from: "max_age_ms = 500",
        to: "max_age_ms = 0",
        key: "operator.max_age_ms",
        value: "0",
        bound: "1 <= value <= 60000 ms",
        at: "",
    },
    // A loop rate that would make every stop wait.
    Case {
        from: "wheel_loop_hz = 500.0",
        to: "wheel_loop_hz = 1e-300",
        key: "rates.wheel_loop_hz",
        value: "1e-300",
        bound: "10 <= value <= 8000 Hz",
        at: "",
    },
    Case {
        from: "bitrate = 1000000",
        to: "bitrate = 2000000",
        key: "can[0].bitrate",
        value: "2000000",
        bound: "10000 <= value <= 1000000 bit/s",
        at: "",
    },
];

#[test]
fn every_refusal_names_line_key_value_and_bound() {
    let mut wrong = Vec::new();
    for case in CASES {
        let (text, line) = edit(case.from, case.to);
        let line = if case.at.is_empty() {
            line
        } else {
            line_of(&text, case.at)
        };
        let msg = refusal(&text);
        let head = format!(
            "machine.toml:{line}: {} = {}: out of range, allowed {}: ",
            case.key, case.value, case.bound
        );
        if !msg.starts_with(&head) || msg.contains('\n') {
            wrong.push(format!("{}:\n  want {head}\n  got  {msg}", case.to));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn a_bound_computed_from_other_keys_names_them_with_their_lines() {
    let (text, line) = edit("status_poll_hz = 10.0", "status_poll_hz = 1e-300");
    let msg = refusal(&text);
    assert!(msg.starts_with(&format!("machine.toml:{line}: ")), "{msg}");
    let bound_line = line_of(&text, "amplifier_alarm_bound_ms");
    let baud_line = line_of(&text, "baud = ");
    assert!(
        msg.contains("safety.amplifier_alarm_bound_ms = 500"),
        "names the promise and its value: {msg}"
    );
    assert!(
        msg.ends_with(&format!(
            "[safety.amplifier_alarm_bound_ms: line {bound_line}] [serial.baud: line {baud_line}]"
        )),
        "{msg}"
    );
    // The same refusal from the other side names the poll.
    let (text, _) = edit(
        "amplifier_alarm_bound_ms = 500",
        "amplifier_alarm_bound_ms = 30",
    );
    let msg = refusal(&text);
    let poll_line = line_of(&text, "status_poll_hz");
    assert!(
        msg.contains(&format!("[rates.status_poll_hz: line {poll_line}]")),
        "{msg}"
    );
    assert!(msg.contains("fix: raise the bound or serial.baud"), "{msg}");
}

#[test]
fn torque_without_feedback_is_refused_with_the_reason() {
    let (text, line) = edit("encoder_rate_ms = 2 ", "encoder_rate_ms = 0 ");
    let msg = refusal(&text);
    assert!(
        msg.starts_with(&format!(
            "machine.toml:{line}: can[0].encoder_rate_ms = 0: "
        )),
        "{msg}"
    );
    assert!(msg.contains("setpoint = \"torque\""), "{msg}");
    assert!(msg.contains("integrates toward its torque limit"), "{msg}");
    // The velocity setpoint runs the ODrive's own loop: no feedback is fine there.
    let text = text.replacen("setpoint = \"torque\"", "setpoint = \"velocity\"", 1);
    let c = ForkliftConfig::from_toml(&text, Path::new("machine.toml")).unwrap();
    assert_eq!(c.can[0].encoder_rate_ms, 0);
}

#[test]
fn a_refused_default_says_it_is_the_default() {
    // A stronger wheel loop makes the default feedback staleness (200 ms) too long, and with
    // the 100 ms heartbeat no value fits.
    let text = EXAMPLE
        .replacen("command_limit_nm = 2.0", "command_limit_nm = 10.0", 1)
        .replacen("wheel_feedback_stale_ms = 200 ", "", 1);
    let msg = refusal(&text);
    let safety_line = line_of(&text, "[safety]");
    assert!(
        msg.starts_with(&format!(
            "machine.toml:{safety_line}: safety.wheel_feedback_stale_ms = 200: out of range, \
             allowed 151 <= value <= 59.06 ms"
        )),
        "{msg}"
    );
    assert!(msg.contains("no value fits"), "{msg}");
    assert!(
        msg.contains(
            "(safety.wheel_feedback_stale_ms is not in the file: the value shown is its default)"
        ),
        "{msg}"
    );
}

/// Found by the `forklift_config` fuzz target (`runtime/fuzz`, input `be 01 9f 9f 36 30`: the
/// built-in simulated config with `lift_speed_mm_s = 60`): a refused default whose table is not
/// in the file was reported without a line. It now names the line of the written key that made
/// the default fail.
#[test]
fn fuzz_regression_a_refused_default_without_its_table_names_a_written_line() {
    let builtin = crate::forklift::plant::BUILTIN_CONFIG_TOML;
    assert!(!builtin.contains("[safety]"));
    let text = builtin.replacen("lift_speed_mm_s = 12.0", "lift_speed_mm_s = 60", 1);
    let msg = refusal(&text);
    let speed_line = line_of(&text, "lift_speed_mm_s = 60");
    assert!(
        msg.starts_with(&format!(
            "machine.toml:{speed_line}: safety.lift_encoder_stale_ms = 100: out of range"
        )),
        "{msg}"
    );
    assert!(
        msg.contains(
            "(safety.lift_encoder_stale_ms is not in the file: the value shown is its default)"
        ),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("[limits.lift_speed_mm_s: line {speed_line}]")),
        "{msg}"
    );
}

#[test]
fn keys_and_names_that_are_not_numbers_are_refused_naming_them() {
    for (from, to, head) in [
        (
            "key_file = \"operator.key\"",
            "key = \"0000000000000000000000000000000000000000000000000000000000000000\"",
            "operator.key = (64 characters, hidden): all 32 bytes are 0x00",
        ),
        (
            "key_file = \"operator.key\"",
            "key = \"abab\"",
            "operator.key = (4 characters, hidden): ",
        ),
        (
            "interface = \"can0\"",
            "interface = \"a-very-long-can-interface\"",
            "can[0].interface = \"a-very-long-can-interface\": 25 bytes long",
        ),
        (
            "counter = { counter = 1, count = 0 }",
            "counter = { counter = 0, count = 0 }",
            "lift_io.carrier[1].counter = { counter = 0, count = 0 }: carrier 1 uses the same \
             encoder counter",
        ),
        (
            "bind = \"0.0.0.0:7700\"",
            "bind = \"localhost\"",
            "operator.bind = \"localhost\": not an IP:PORT address",
        ),
        (
            "baud = 57600",
            "baud = 56000",
            "serial.baud = 56000: allowed one of 9600, 19200, 38400, 57600, 115200 bit/s",
        ),
    ] {
        let (text, line) = edit(from, to);
        let msg = refusal(&text);
        assert!(
            msg.starts_with(&format!("machine.toml:{line}: {head}")),
            "{to}:\n  want machine.toml:{line}: {head}\n  got  {msg}"
        );
        assert!(
            !msg.contains("0000000000000000"),
            "a key is never echoed: {msg}"
        );
    }
}

#[test]
fn parse_errors_name_the_key_and_the_line() {
    for (from, to, key, what) in [
        (
            "status_poll_hz = 10.0",
            "status_poll_hz = \"fast\"",
            "rates.status_poll_hz",
            "invalid type",
        ),
        ("cdv = 1 ", "cdv = -1 ", "mrj4.gear.cdv", "invalid value"),
        (
            "startup_wait_ms = 3500",
            "startup_wait = 3500",
            "mrj4.link.startup_wait",
            "unknown field",
        ),
        (
            "setpoint = \"torque\"",
            "setpoint = \"current\"",
            "can[0].setpoint",
            "unknown variant",
        ),
        (
            "deadman_timeout_ms = 250",
            "deadman_timeout_ms = 250 x",
            "operator.deadman_timeout_ms",
            "",
        ),
        (
            "lead_mm = 5.0",
            "lead_mm = 5.0\nlead_mm = 6.0",
            "mrj4.gear.lead_mm",
            "duplicate key",
        ),
    ] {
        let (text, line) = edit(from, to);
        let line = if what == "duplicate key" {
            line + 1
        } else {
            line
        };
        let err = ForkliftConfig::from_toml(&text, Path::new("machine.toml")).unwrap_err();
        let msg = err.to_string();
        assert!(
            matches!(&err, ConfigError::Parse { key: Some(k), line: l, .. } if k == key && *l == line),
            "{to}: {msg}"
        );
        assert!(
            msg.starts_with(&format!("machine.toml:{line}:"))
                && msg.contains(&format!(": {key}: {what}")),
            "{to}: {msg}"
        );
    }
    // A missing key: its table's line and the key it lacks.
    let (text, _) = edit("port = \"/dev/ttyUSB0\"\n", "");
    let err = ForkliftConfig::from_toml(&text, Path::new("machine.toml")).unwrap_err();
    let serial_line = line_of(&text, "[serial]");
    assert!(
        matches!(&err, ConfigError::Parse { key: Some(k), line, .. } if k == "serial.port" && *line == serial_line),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("serial.port: missing field `port`"),
        "{err}"
    );
}

/// The example in pulse mode: a PWM output per carrier, `extra` appended to the first one.
fn pulse_mode(extra: &str, mrj4: &str) -> String {
    let pwm = |chip: u32, extra: &str| {
        format!(
            "pwm = {{ chip = {chip}, pulse_channel = 0, second_line = {{ kind = \"gpio\", number = 5 }}, \
             form = \"pulse_sign\", max_rate_pps = 200000.0{extra} }}"
        )
    };
    let first = format!(
        "range = {{ min_v = -10.0, max_v = 10.0 }} }}\n{}",
        pwm(0, extra)
    );
    EXAMPLE
        .replacen("command = \"analog\"", "command = \"pulse\"", 1)
        .replacen("range = { min_v = -10.0, max_v = 10.0 } }", &first, 1)
        .replacen(
            "dac = { device = 0, channel = 1, range = { min_v = -10.0, max_v = 10.0 } }",
            &format!(
                "dac = {{ device = 0, channel = 1, range = {{ min_v = -10.0, max_v = 10.0 }} }}\n{}",
                pwm(1, "")
            ),
            1,
        )
        .replacen("[mrj4.gear]", &format!("{mrj4}\n[mrj4.gear]"), 1)
}

#[test]
fn pulse_outputs_must_match_the_amplifiers_pulse_input() {
    ForkliftConfig::from_toml(&pulse_mode("", ""), Path::new("machine.toml")).unwrap();
    for (extra, mrj4, head) in [
        (
            ", form = \"ab_phase\"",
            "",
            "lift_io.carrier[0].pwm.form = \"ab_phase\": must be the form the amplifier counts, \
             mrj4.pulse_input.form = \"pulse_sign\"",
        ),
        (
            "",
            "[mrj4.pulse_input]\nform = \"ab_phase\"",
            "lift_io.carrier[0].pwm.form = \"pulse_sign\": must be the form",
        ),
        (
            ", inverted = true",
            "",
            "lift_io.carrier[0].pwm.inverted = true: must be the logic the amplifier expects",
        ),
        (
            ", duty_fraction = 1.0",
            "",
            "lift_io.carrier[0].pwm.duty_fraction = 1: out of range, allowed 0 < value < 1",
        ),
        (
            "",
            "[mrj4.pulse_input]\ninput_filter_digit = 3\nmax_rate_differential_pps = 1e5",
            "lift_io.carrier[0].pwm.max_rate_pps = 200000: out of range, allowed 0 < value <= \
             100000 pulses/s",
        ),
    ] {
        // A form that does not parse as one key is a duplicate: drop the base form first.
        let text = if extra.contains("form =") {
            pulse_mode(extra, mrj4).replacen(
                "form = \"pulse_sign\", max_rate_pps = 200000.0, ",
                "max_rate_pps = 200000.0, ",
                1,
            )
        } else {
            pulse_mode(extra, mrj4)
        };
        let msg = refusal(&text);
        assert!(
            msg.contains(&format!(": {head}")),
            "{extra} {mrj4}:\n  {msg}"
        );
    }
    // sysfs PWM cannot phase-shift: A/B phase needs the character device.
    let ab = "[mrj4.pulse_input]\nform = \"ab_phase\"";
    let text = pulse_mode("", ab).replace("form = \"pulse_sign\"", "form = \"ab_phase\"");
    let msg = refusal(&text);
    assert!(
        msg.contains("lift_io.carrier[0].pwm.driver = \"sysfs\": the sysfs PWM interface cannot"),
        "{msg}"
    );
    let text = text.replace(
        "form = \"ab_phase\", max",
        "form = \"ab_phase\", driver = \"cdev\", max",
    );
    ForkliftConfig::from_toml(&text, Path::new("machine.toml")).unwrap();
}

#[test]
fn uniqueness_and_carrier_refusals_name_line_key_and_value() {
    for (from, to, head) in [
        (
            "id = 3                      # board B, axis1",
            "id = 1",
            "can[0].node[3].id = 1: node id 1 appears twice (on can0 and can0); node ids must be \
             unique",
        ),
        (
            "wheel = \"RR\"",
            "wheel = \"FL\"",
            "can[0].node[3].wheel = \"FL\": wheel FL is driven by node 0 and node 3",
        ),
        (
            "station = 1                 # Pr. PC20 = 1",
            "station = 0",
            "serial.station[1].station = 0: serial station 0 appears twice; station numbers \
             (Pr. PC20) must be unique",
        ),
        (
            "carrier = 2                 # slave carrier",
            "carrier = 1",
            "serial.station[1].carrier = 1: carrier 1 appears twice in serial.station",
        ),
        (
            "carrier = 2                 # slave carrier",
            "carrier = 3",
            "serial.station[1].carrier = 3: out of range, allowed 1 <= value <= 2: 1 is the \
             master carrier, 2 the slave",
        ),
        (
            "lift_loop_hz = 1000.0",
            "lift_loop_hz = 750.0",
            "rates.wheel_loop_hz = 500 and rates.lift_loop_hz = 750: the faster rate must be a \
             whole multiple of the slower",
        ),
    ] {
        let (text, line) = edit(from, to);
        let msg = refusal(&text);
        assert!(
            msg.starts_with(&format!("machine.toml:{line}: {head}")),
            "{to}:\n  want machine.toml:{line}: {head}\n  got  {msg}"
        );
    }
    // A missing carrier: the section's line.
    let (text, _) = edit(
        "[[serial.station]]\nstation = 1                 # Pr. PC20 = 1\ncarrier = 2                 # slave carrier\n",
        "",
    );
    let msg = refusal(&text);
    let line = line_of(&text, "[[serial.station]]");
    assert!(
        msg.starts_with(&format!(
            "machine.toml:{line}: serial.station: carrier 2 is missing (carriers 1 and 2 are both required)"
        )),
        "{msg}"
    );
}

#[test]
fn the_example_configs_sample_refusal_is_what_the_loader_says() {
    // The example's header quotes a refusal; keep it true.
    let quoted: Vec<&str> = EXAMPLE
        .lines()
        .filter_map(|l| l.strip_prefix("#   "))
        .collect();
    let first = quoted[0].trim_end();
    let (text, _) = edit("status_poll_hz = 10.0", "status_poll_hz = 1.0 ");
    let msg = ForkliftConfig::from_toml(&text, Path::new("forklift.toml"))
        .unwrap_err()
        .to_string();
    assert!(msg.starts_with(first), "quoted {first:?}\n  got {msg}");
    let related = quoted[1]
        .find('[')
        .zip(quoted[1].find(']'))
        .and_then(|(a, b)| quoted[1].get(a..=b))
        .unwrap_or_else(|| panic!("no related key in {:?}", quoted[1]));
    assert!(msg.contains(related), "quoted {related:?}\n  got {msg}");
}

/// Every number written in the example, at its byte range.
fn number_sites() -> Vec<(usize, std::ops::Range<usize>)> {
    let mut sites = Vec::new();
    let mut start = 0;
    for (n, line) in EXAMPLE.split_inclusive('\n').enumerate() {
        let code = line.split('#').next().unwrap_or("");
        let mut from = 0;
        while let Some(at) = code[from..].find("= ") {
            let value_at = from + at + 2;
            let len = code[value_at..]
                .find([',', ' ', '}', '\n'])
                .unwrap_or(code.len() - value_at);
            let token = &code[value_at..value_at + len];
            if !token.is_empty() && token.parse::<f64>().is_ok() {
                sites.push((n + 1, start + value_at..start + value_at + len));
            }
            from = value_at;
        }
        start += line.len();
    }
    sites
}

#[test]
fn every_number_in_the_example_made_hostile_is_refused_at_its_line() {
    let sites = number_sites();
    assert!(sites.len() > 60, "found only {} numbers", sites.len());
    let mut wrong = Vec::new();
    for (line, range) in sites {
        for hostile in ["nan", "inf", "-inf", "1e300", "-1e300"] {
            let text = format!(
                "{}{hostile}{}",
                &EXAMPLE[..range.start],
                &EXAMPLE[range.end..]
            );
            let what = format!("line {line}: {} -> {hostile}", &EXAMPLE[range.clone()]);
            let err = match ForkliftConfig::from_toml(&text, Path::new("machine.toml")) {
                Ok(_) => {
                    wrong.push(format!("{what}: accepted"));
                    continue;
                }
                Err(e) => e,
            };
            let msg = err.to_string();
            let at_line = match &err {
                ConfigError::Parse { line: l, key, .. } => *l == line && key.is_some(),
                ConfigError::Check {
                    line: l, related, ..
                } => *l == line || related.iter().any(|r| r.line == line),
                _ => false,
            };
            let named = msg.to_lowercase().contains(hostile.trim_start_matches('-'));
            if msg.contains('\n') || !at_line || !named {
                wrong.push(format!("{what}: {msg}"));
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
