//! The worst-case load of each ODrive ASCII port (`[[ascii.port]]`) from the wheel loop rate
//! and the polling periods, the ASCII counterpart of the CAN [bus budget](super::bus_budget).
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

use core::fmt;

use drivebus_drivers::odrive::ascii_link::{WorstCaseLines, worst_case_lines};
use thiserror::Error;

use super::config::{AsciiLinkKind, AsciiPort, CanBus, SetpointKind};

/// USB 2.0 full-speed bulk payload, bytes/s: 19 packets of 64 bytes per 1 ms frame.
pub const USB_FULL_SPEED_BYTES_PER_S: f64 = 19.0 * 64.0 * 1000.0;

/// The turnaround counted per query over USB, s (one full-speed frame).
pub const USB_QUERY_TURNAROUND_S: f64 = 1e-3;

/// Bits a character takes on an 8N1 UART.
const UART_BITS_PER_BYTE: f64 = 10.0;

/// One kind of traffic on a port.
#[derive(Debug, Clone, PartialEq)]
pub struct PortLine {
    /// What it is (`setpoints`, `feedback`, `state`).
    pub what: &'static str,
    /// Axes on the port.
    pub axes: usize,
    /// Exchanges per second per axis.
    pub rate_hz: f64,
    /// Bytes sent per exchange.
    pub sent_bytes: usize,
    /// Bytes received per exchange.
    pub received_bytes: usize,
    /// Queries (answered lines) per exchange.
    pub queries: usize,
}

impl PortLine {
    /// Bytes per second, both directions.
    pub fn bytes_per_s(&self) -> f64 {
        self.axes as f64 * self.rate_hz * (self.sent_bytes + self.received_bytes) as f64
    }

    /// Queries per second.
    pub fn queries_per_s(&self) -> f64 {
        self.axes as f64 * self.rate_hz * self.queries as f64
    }
}

impl fmt::Display for PortLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {} x {} Hz x ", self.what, self.axes, self.rate_hz)?;
        if self.received_bytes == 0 {
            write!(f, "{} B", self.sent_bytes)?;
        } else {
            write!(f, "({} + {}) B", self.sent_bytes, self.received_bytes)?;
        }
        write!(f, " = {} B/s", self.bytes_per_s())
    }
}

/// The worst-case load of one port, with the arithmetic.
#[derive(Debug, Clone, PartialEq)]
pub struct PortLoad {
    /// The port's index in `ascii.port`.
    pub port: usize,
    /// The serial device.
    pub path: String,
    /// USB or UART.
    pub link: AsciiLinkKind,
    /// The UART baud rate (unused over USB).
    pub baud: u32,
    /// The wheel loop rate the setpoints go at, Hz.
    pub wheel_loop_hz: f64,
    /// The traffic, line by line.
    pub lines: Vec<PortLine>,
    /// The worst-case line lengths.
    pub worst: WorstCaseLines,
    /// The setpoint kind (which setpoint line).
    pub setpoint: SetpointKind,
    /// The limit it was checked against, percent.
    pub limit_pct: f64,
}

impl PortLoad {
    /// Bytes per second, both directions.
    pub fn bytes_per_s(&self) -> f64 {
        self.lines.iter().map(PortLine::bytes_per_s).sum()
    }

    /// Bytes per wheel cycle (every line's bytes spread over the cycles of a second).
    pub fn bytes_per_cycle(&self) -> f64 {
        self.bytes_per_s() / self.wheel_loop_hz
    }

    /// Queries per second.
    pub fn queries_per_s(&self) -> f64 {
        self.lines.iter().map(PortLine::queries_per_s).sum()
    }

    /// Seconds of port time one byte takes.
    pub fn byte_time_s(&self) -> f64 {
        match self.link {
            AsciiLinkKind::Uart => UART_BITS_PER_BYTE / f64::from(self.baud.max(1)),
            AsciiLinkKind::Usb => 1.0 / USB_FULL_SPEED_BYTES_PER_S,
        }
    }

    /// Seconds of turnaround one query takes.
    pub fn turnaround_s(&self) -> f64 {
        match self.link {
            AsciiLinkKind::Uart => 0.0,
            AsciiLinkKind::Usb => USB_QUERY_TURNAROUND_S,
        }
    }

    /// Worst-case load, percent of the port's time.
    pub fn load_pct(&self) -> f64 {
        100.0
            * (self.bytes_per_s() * self.byte_time_s() + self.queries_per_s() * self.turnaround_s())
    }

    /// The highest wheel loop rate the port carries within the limit with one `f` per axis
    /// every cycle and the same state polls, Hz.
    pub fn max_wheel_loop_hz(&self) -> f64 {
        let axes = self.lines.first().map_or(0, |l| l.axes) as f64;
        let state: f64 = self
            .lines
            .iter()
            .filter(|l| l.what == "state")
            .map(|l| l.bytes_per_s() * self.byte_time_s() + l.queries_per_s() * self.turnaround_s())
            .sum();
        let setpoint = match self.setpoint {
            SetpointKind::Torque => self.worst.torque_setpoint,
            SetpointKind::Velocity => self.worst.velocity_setpoint,
        };
        let bytes = (setpoint + self.worst.feedback_query + self.worst.feedback_reply) as f64;
        let per_cycle_s = axes * (bytes * self.byte_time_s() + self.turnaround_s());
        ((self.limit_pct / 100.0 - state) / per_cycle_s).max(0.0)
    }

    fn medium(&self) -> String {
        match self.link {
            AsciiLinkKind::Uart => format!("UART {} baud, 10 bit a byte", self.baud),
            AsciiLinkKind::Usb => format!(
                "USB full speed, {USB_FULL_SPEED_BYTES_PER_S} B/s, {} ms a query",
                USB_QUERY_TURNAROUND_S * 1e3
            ),
        }
    }
}

impl fmt::Display for PortLoad {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({}): ", self.path, self.medium())?;
        for (i, line) in self.lines.iter().enumerate() {
            if i > 0 {
                f.write_str(" + ")?;
            }
            write!(f, "{line}")?;
        }
        let bytes = self.bytes_per_s();
        write!(
            f,
            "; total {bytes} B/s = {:.1} B per wheel cycle at {} Hz",
            self.bytes_per_cycle(),
            self.wheel_loop_hz
        )?;
        match self.link {
            AsciiLinkKind::Uart => write!(
                f,
                "; {bytes} B/s x 10 bit / {} bit/s = {:.1} %",
                self.baud,
                self.load_pct()
            )?,
            AsciiLinkKind::Usb => write!(
                f,
                "; {bytes} B/s / {USB_FULL_SPEED_BYTES_PER_S} B/s + {} queries/s x 1 ms = {:.1} %",
                self.queries_per_s(),
                self.load_pct()
            )?,
        }
        write!(
            f,
            " (limit {} %: at most {:.1} Hz with feedback every cycle)",
            self.limit_pct,
            self.max_wheel_loop_hz()
        )
    }
}

/// A port whose worst-case load is above the limit.
#[derive(Debug, Clone, PartialEq, Error)]
#[error(
    "ODrive ASCII link budget exceeded: {load}; lower rates.wheel_loop_hz or the feedback \
     (encoder_rate_ms), use the USB port, or raise ascii.link_load_limit_pct"
)]
pub struct AsciiBudgetError {
    /// The load with its arithmetic.
    pub load: Box<PortLoad>,
}

fn per_s(period_ms: u32) -> f64 {
    if period_ms == 0 {
        0.0
    } else {
        1000.0 / f64::from(period_ms)
    }
}

/// The worst-case load of port `index` (`port`) carrying axes of `bus` at `wheel_loop_hz`.
pub fn port_load(
    index: usize,
    port: &AsciiPort,
    bus: &CanBus,
    wheel_loop_hz: f64,
    limit_pct: f64,
) -> PortLoad {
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
    let mut lines = vec![
        PortLine {
            what: "setpoints",
            axes,
            rate_hz: wheel_loop_hz,
            sent_bytes: setpoint_bytes,
            received_bytes: 0,
            queries: 0,
        },
        PortLine {
            what: "feedback",
            axes,
            rate_hz: per_s(bus.encoder_rate_ms),
            sent_bytes: worst.feedback_query,
            received_bytes: worst.feedback_reply,
            queries: 1,
        },
        PortLine {
            what: "state",
            axes,
            rate_hz: per_s(bus.heartbeat_rate_ms),
            sent_bytes: worst.state_queries,
            received_bytes: worst.state_replies,
            queries: worst.state_reads,
        },
    ];
    lines.retain(|l| l.rate_hz > 0.0);
    PortLoad {
        port: index,
        path: port.path.display().to_string(),
        link: port.link,
        baud: port.baud,
        wheel_loop_hz,
        lines,
        worst,
        setpoint: bus.setpoint,
        limit_pct,
    }
}

/// [`port_load`], refused with the arithmetic when above `limit_pct`.
pub fn check_port(
    index: usize,
    port: &AsciiPort,
    bus: &CanBus,
    wheel_loop_hz: f64,
    limit_pct: f64,
) -> Result<PortLoad, AsciiBudgetError> {
    let load = port_load(index, port, bus, wheel_loop_hz, limit_pct);
    // NaN never fits.
    if load.load_pct() <= limit_pct {
        Ok(load)
    } else {
        Err(AsciiBudgetError {
            load: Box::new(load),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forklift::config::{CanNode, DialectName, WheelPosition};

    fn bus(encoder_rate_ms: u32) -> CanBus {
        CanBus {
            interface: "ascii".into(),
            bitrate: 1_000_000,
            dialect: DialectName::V05,
            setpoint: SetpointKind::Torque,
            heartbeat_rate_ms: 100,
            encoder_rate_ms,
            other_cyclic_hz: 0.0,
            nodes: WheelPosition::ALL
                .iter()
                .enumerate()
                .map(|(i, &wheel)| CanNode { id: i as u8, wheel })
                .collect(),
        }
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
        assert_eq!(err.load.bytes_per_s(), 63_380.0);
        assert!((err.load.load_pct() - 550.17).abs() < 0.01);
        assert!((err.load.bytes_per_cycle() - 126.76).abs() < 1e-9);
        assert!((err.load.max_wheel_loop_hz() - 53.90).abs() < 0.01);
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
        assert_eq!(load.bytes_per_s(), 7_580.0);
        assert!((load.load_pct() - 65.80).abs() < 0.01);
    }

    /// Over USB the queries' turnaround dominates: 2 x (500 + 20) queries x 1 ms = 104 %.
    #[test]
    fn usb_counts_a_frame_per_query() {
        let err = check_port(0, &port(AsciiLinkKind::Usb), &bus(2), 500.0, 70.0).unwrap_err();
        assert_eq!(err.load.queries_per_s(), 1_040.0);
        assert!((err.load.load_pct() - (104.0 + 100.0 * 63_380.0 / 1_216_000.0)).abs() < 1e-9);
        assert!((err.load.max_wheel_loop_hz() - 313.4).abs() < 0.1);
        let ok = check_port(0, &port(AsciiLinkKind::Usb), &bus(5), 200.0, 70.0).unwrap();
        assert!(ok.load_pct() < 70.0, "{ok}");
    }
}
