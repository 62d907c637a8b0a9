//! The ASCII example config loads with its link budget; a loop rate a port cannot carry is
//! refused with the arithmetic; ports that do not fit the wheel nodes are refused.

use std::path::Path;

use super::*;

const EXAMPLE: &str = include_str!("../../../../tools/examples/forklift-ascii.toml");

fn load(text: &str) -> Result<ForkliftConfig, ConfigError> {
    ForkliftConfig::from_toml(text, Path::new("forklift-ascii.toml"))
}

fn edited(from: &str, to: &str) -> String {
    assert!(EXAMPLE.contains(from), "example lacks {from:?}");
    EXAMPLE.replacen(from, to, 1)
}

#[test]
fn the_ascii_example_loads_with_its_budget() {
    let c = load(EXAMPLE).unwrap();
    let ascii = c.ascii.as_ref().unwrap();
    assert_eq!(ascii.ports.len(), 2);
    assert_eq!(ascii.ports[1].nodes, vec![2, 3]);
    assert_eq!(ascii.ports[0].link, AsciiLinkKind::Usb);
    // The first bus carries no CAN traffic: no CAN budget for it.
    assert!(c.bus_loads().unwrap().is_empty());
    let loads = c.ascii_loads().unwrap();
    assert_eq!(loads.len(), 2);
    // The figures the example's comment gives.
    assert_eq!(loads[0].units_per_s(), 26_180.0);
    assert!((loads[0].units_per_cycle() - 130.9).abs() < 1e-9);
    assert_eq!(loads[0].queries_per_s(), 440.0);
    assert!((loads[0].load_pct() - 46.15).abs() < 0.01, "{}", loads[0]);
    assert!((loads[0].max_wheel_loop_hz().unwrap() - 313.4).abs() < 0.1);
}

#[test]
fn a_loop_rate_the_uart_cannot_carry_is_refused_with_the_arithmetic() {
    let text = edited(
        "path = \"/dev/ttyACM0\"       # board A's USB port (or its UART adapter, /dev/ttyUSB0, with link = \"uart\")\nlink = \"usb\"",
        "path = \"/dev/ttyUSB0\"\nlink = \"uart\"",
    );
    let e = load(&text).unwrap_err();
    let ConfigError::AsciiBudget { port: 0, line, .. } = &e else {
        panic!("expected the ASCII budget refusal, got {e:?}");
    };
    assert_eq!(
        text.lines().nth(line - 1),
        Some("[[ascii.port]]"),
        "line {line}"
    );
    let msg = e.to_string();
    for part in [
        "ascii.port[0]: ODrive ASCII link budget exceeded: /dev/ttyUSB0 (UART 115200 baud",
        "setpoints 2 x 200 Hz x 20 B = 8000 B/s",
        "feedback 2 x 200 Hz x (9 + 33) B = 16800 B/s",
        "state 2 x 10 Hz x (46 + 23) B = 1380 B/s",
        "26180 B/s x 10 bit / 115200 bit/s = 227.3 %",
        "(limit 70 %: at most 53.9 Hz with feedback every cycle)",
    ] {
        assert!(msg.contains(part), "{part:?} not in {msg}");
    }
    // The torque loop cannot go slower (one 20 ms cycle at 50 Hz already costs more phase than
    // its 5 Hz filter allows), so over this UART the drives close the loops: velocity
    // setpoints at 100 Hz without `f` take 2 x 100 x 31 B + 1380 B = 7580 B/s = 65.8 %.
    let slow = text
        .replacen("wheel_loop_hz = 200.0", "wheel_loop_hz = 100.0", 1)
        .replacen("encoder_rate_ms = 5 ", "encoder_rate_ms = 0 ", 1)
        .replacen("setpoint = \"torque\"", "setpoint = \"velocity\"", 1);
    let c = load(&slow).unwrap();
    let load = &c.ascii_loads().unwrap()[0];
    assert_eq!(load.units_per_s(), 7_580.0);
    assert!((load.load_pct() - 65.80).abs() < 0.01, "{load}");
}

#[test]
fn ports_that_do_not_fit_the_wheel_nodes_are_refused() {
    let cases = [
        (
            "nodes = [2, 3]",
            "nodes = [2]",
            "[[can.node]] id 3 is on no [[ascii.port]]",
        ),
        (
            "nodes = [2, 3]",
            "nodes = [1, 2, 3]",
            "3 nodes, a firmware 0.5 board has 1 ..= 2 axes",
        ),
        (
            "nodes = [2, 3]",
            "nodes = [1, 3]",
            "node 1 is already on a port",
        ),
        (
            "nodes = [2, 3]",
            "nodes = [2, 9]",
            "node 9 is not a [[can.node]] id",
        ),
        (
            "reply_timeout_ms = 20 ",
            "reply_timeout_ms = 0 ",
            "ascii.reply_timeout_ms = 0: out of range",
        ),
    ];
    for (from, to, want) in cases {
        let e = load(&edited(from, to)).unwrap_err();
        assert!(
            matches!(e, ConfigError::Ascii { .. }) && e.to_string().contains(want),
            "{to}: {e}"
        );
    }
    let typo = load(&edited("link = \"usb\"", "lnk = \"usb\"")).unwrap_err();
    assert!(typo.to_string().contains("unknown field `lnk`"), "{typo}");
}
