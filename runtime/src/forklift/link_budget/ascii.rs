//! The worst-case load of each ODrive ASCII port (`[[ascii.port]]`) from the wheel loop rate
//! and the polling periods, the serial counterpart of the CAN [bus load](super::can).
//!
//! Per axis on the port, per second: one setpoint line per wheel cycle, one `f` query and its
//! answer per `encoder_rate_ms`, and one state poll (`r axisN.current_state` and the error
//! word(s), with their answers) per `heartbeat_rate_ms`, each line at its worst-case length
//! ([`drivebus_drivers::odrive::ascii_link::worst_case_lines`]). The link keeps one query in
//! flight, so the port's time is the sum of every byte's time, both directions, plus a fixed
//! turnaround per query:
//!
//! - UART: 10 bits a byte (8N1) at the baud rate; no turnaround counted (the firmware answers
//!   within a control period, 125 µs on v3.6).
//! - USB (the CDC port, USB 2.0 full speed): 1 216 000 bytes/s (at most 19 bulk packets of 64
//!   bytes in a 1 ms frame) and 1 ms a query (its answer comes back in a later frame).
//!
//! Worked numbers, one v3.6 board (two axes), torque setpoints, feedback every cycle at
//! 500 Hz, state every 100 ms, UART 115200: setpoints 2 x 500 x 20 B = 20 000 B/s, feedback
//! 2 x 500 x (9 + 33) B = 42 000 B/s, state 2 x 10 x (46 + 23) B = 1 380 B/s; 63 380 B/s x 10
//! bit = 550.2 % of the line: refused; the line carries at most 53.9 Hz at 70 %. Over USB:
//! 63 380 B/s takes 5.2 % and 2 x (500 + 10 x 2) queries x 1 ms = 104 %: refused too, at most
//! 313.4 Hz at 70 %.

use drivebus_drivers::odrive::ascii_link::{WorstCaseLines, worst_case_lines};

use super::{CycleCost, LinkBudgetError, LinkLoad, LoadLine, Medium, per_s};
use crate::forklift::config::{AsciiLinkKind, AsciiPort, CanBus, SetpointKind};

/// USB 2.0 full-speed bulk payload, bytes/s: 19 packets of 64 bytes per 1 ms frame.
pub const USB_FULL_SPEED_BYTES_PER_S: f64 = 19.0 * 64.0 * 1000.0;

/// The turnaround counted per query over USB, s (one full-speed frame).
pub const USB_QUERY_TURNAROUND_S: f64 = 1e-3;

/// The medium of `port`: its UART at its baud rate, or its USB port.
pub fn port_medium(port: &AsciiPort) -> Medium {
    match port.link {
        AsciiLinkKind::Uart => Medium::Uart { baud: port.baud },
        AsciiLinkKind::Usb => Medium::Usb,
    }
}

/// The worst-case load of port `index` (`port`) carrying axes of `bus` at `wheel_loop_hz`.
pub fn ascii_port_load(
    index: usize,
    port: &AsciiPort,
    bus: &CanBus,
    wheel_loop_hz: f64,
    limit_pct: f64,
) -> LinkLoad {
    let dialect = bus.dialect.dialect();
    // The builder refuses nothing of these fixed lines; an empty budget would only be wrong.
    let worst = worst_case_lines(dialect).unwrap_or(WorstCaseLines {
        torque_setpoint: 0,
        velocity_setpoint: 0,
        feedback_query: 0,
        feedback_reply: 0,
        state_queries: 0,
        state_replies: 0,
        state_reads: 0,
    });
    let axes = port.nodes.len();
    let setpoint_bytes = match bus.setpoint {
        SetpointKind::Torque => worst.torque_setpoint,
        SetpointKind::Velocity => worst.velocity_setpoint,
    };
    let line = |what, rate_hz, sent, received, queries| LoadLine {
        what,
        unit: "B",
        axes,
        rate_hz,
        sent,
        received,
        queries,
    };
    let mut lines = vec![
        line("setpoints", wheel_loop_hz, setpoint_bytes, 0, 0),
        line(
            "feedback",
            per_s(bus.encoder_rate_ms),
            worst.feedback_query,
            worst.feedback_reply,
            1,
        ),
        line(
            "state",
            per_s(bus.heartbeat_rate_ms),
            worst.state_queries,
            worst.state_replies,
            worst.state_reads,
        ),
    ];
    lines.retain(|l| l.rate_hz > 0.0);
    LinkLoad {
        index,
        name: port.path.display().to_string(),
        medium: port_medium(port),
        wheel_loop_hz,
        lines,
        cycle_cost: Some(CycleCost {
            bytes: setpoint_bytes + worst.feedback_query + worst.feedback_reply,
            queries: 1,
        }),
        limit_pct,
    }
}

/// [`ascii_port_load`], refused with the arithmetic when above `limit_pct`.
pub fn check_port(
    index: usize,
    port: &AsciiPort,
    bus: &CanBus,
    wheel_loop_hz: f64,
    limit_pct: f64,
) -> Result<LinkLoad, LinkBudgetError> {
    ascii_port_load(index, port, bus, wheel_loop_hz, limit_pct).checked()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bus(encoder_rate_ms: u32) -> CanBus {
        super::super::four_axes("ascii", encoder_rate_ms)
    }

    fn port(link: AsciiLinkKind) -> AsciiPort {
        AsciiPort {
            path: "/dev/ttyUSB0".into(),
            link,
            baud: 115_200,
            nodes: vec![0, 1],
        }
    }

    /// The module docs' numbers: 500 Hz over UART 115200 is refused with the arithmetic.
    #[test]
    fn a_500_hz_loop_does_not_fit_a_115200_uart() {
        let err = check_port(0, &port(AsciiLinkKind::Uart), &bus(2), 500.0, 70.0).unwrap_err();
        assert_eq!(err.load.units_per_s(), 63_380.0);
        assert!((err.load.load_pct() - 550.17).abs() < 0.01);
        assert!((err.load.units_per_cycle() - 126.76).abs() < 1e-9);
        assert!((err.load.max_wheel_loop_hz().unwrap() - 53.90).abs() < 0.01);
        let text = err.to_string();
        for part in [
            "setpoints 2 x 500 Hz x 20 B = 20000 B/s",
            "feedback 2 x 500 Hz x (9 + 33) B = 42000 B/s",
            "state 2 x 10 Hz x (46 + 23) B = 1380 B/s",
            "total 63380 B/s = 126.8 B per wheel cycle at 500 Hz",
            "63380 B/s x 10 bit / 115200 bit/s = 550.2 %",
            "at most 53.9 Hz",
        ] {
            assert!(text.contains(part), "{part} not in: {text}");
        }
    }

    /// 50 Hz with feedback every cycle fits: 2 x 50 x 62 B + 1380 B = 7580 B/s = 65.8 %.
    #[test]
    fn a_50_hz_loop_fits_a_115200_uart() {
        let load = check_port(0, &port(AsciiLinkKind::Uart), &bus(20), 50.0, 70.0).unwrap();
        assert_eq!(load.units_per_s(), 7_580.0);
        assert!((load.load_pct() - 65.80).abs() < 0.01);
    }

    /// Over USB the queries' turnaround dominates: 2 x (500 + 20) queries x 1 ms = 104 %.
    #[test]
    fn usb_counts_a_frame_per_query() {
        let err = check_port(0, &port(AsciiLinkKind::Usb), &bus(2), 500.0, 70.0).unwrap_err();
        assert_eq!(err.load.queries_per_s(), 1_040.0);
        assert!((err.load.load_pct() - (104.0 + 100.0 * 63_380.0 / 1_216_000.0)).abs() < 1e-9);
        assert!((err.load.max_wheel_loop_hz().unwrap() - 313.4).abs() < 0.1);
        let ok = check_port(0, &port(AsciiLinkKind::Usb), &bus(5), 200.0, 70.0).unwrap();
        assert!(ok.load_pct() < 70.0, "{ok}");
    }
}
