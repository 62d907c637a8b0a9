//! The link budget of the wheels' links, checked at load: the worst-case load of each CAN bus
//! ([`can`], bits against the bit rate) and of each ODrive ASCII port ([`ascii`], bytes and
//! queries against the port's time), one [`LinkLoad`] with the arithmetic, refused above its
//! limit with a [`LinkBudgetError`].
//!
//! A load is a sum of [`LoadLine`]s, each a kind of traffic: `axes x rate_hz` exchanges a second
//! of `sent + received` units (bits on CAN, bytes on a serial port) and `queries` answered
//! lines. The link's time a second is every unit's time plus a turnaround per query (only USB
//! has one); the load is that time in percent.

pub mod ascii;
pub mod can;

use core::fmt;

use thiserror::Error;

pub use ascii::{
    USB_FULL_SPEED_BYTES_PER_S, USB_QUERY_TURNAROUND_S, ascii_port_load, check_port, port_medium,
};
pub use can::{bus_load, check_bus, worst_case_extended_frame_bits, worst_case_frame_bits};

/// Bits a character takes on an 8N1 UART.
const UART_BITS_PER_BYTE: f64 = 10.0;

/// What carries a link's traffic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Medium {
    /// A classic CAN bus at `bitrate` bit/s (frames counted in bits).
    Can {
        /// The bit rate, bit/s.
        bitrate: u32,
    },
    /// An ODrive's UART_A at `baud` (8N1, 10 bits a byte; no turnaround counted: the firmware
    /// answers within a control period, 125 µs on v3.6).
    Uart {
        /// The baud rate.
        baud: u32,
    },
    /// An ODrive's USB CDC port at full speed ([`USB_FULL_SPEED_BYTES_PER_S`],
    /// [`USB_QUERY_TURNAROUND_S`] a query).
    Usb,
}

impl Medium {
    /// The unit lines are counted in: `bit` on CAN, `B` on a serial port.
    pub fn unit(&self) -> &'static str {
        match self {
            Medium::Can { .. } => "bit",
            Medium::Uart { .. } | Medium::Usb => "B",
        }
    }

    /// Seconds of link time one unit takes.
    pub fn unit_time_s(&self) -> f64 {
        match self {
            Medium::Can { bitrate } => 1.0 / f64::from((*bitrate).max(1)),
            Medium::Uart { baud } => UART_BITS_PER_BYTE / f64::from((*baud).max(1)),
            Medium::Usb => 1.0 / USB_FULL_SPEED_BYTES_PER_S,
        }
    }

    /// Seconds of turnaround one query takes.
    pub fn turnaround_s(&self) -> f64 {
        match self {
            Medium::Can { .. } | Medium::Uart { .. } => 0.0,
            Medium::Usb => USB_QUERY_TURNAROUND_S,
        }
    }
}

/// One kind of traffic on a link.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadLine {
    /// What it is (`setpoints`, `encoder feedback`, `heartbeats`, `feedback`, `state`, ...).
    pub what: &'static str,
    /// The unit of `sent` and `received` (`bit` or `B`, the medium's).
    pub unit: &'static str,
    /// Axes sending or receiving it.
    pub axes: usize,
    /// Exchanges per second per axis.
    pub rate_hz: f64,
    /// Units sent per exchange (a CAN frame's worst-case bits; a query or setpoint line's bytes).
    pub sent: usize,
    /// Units received per exchange (the answer's bytes; 0 on CAN, where each frame is a line).
    pub received: usize,
    /// Queries (answered lines) per exchange.
    pub queries: usize,
}

impl LoadLine {
    /// Units per second of this line, both directions.
    pub fn units_per_s(&self) -> f64 {
        self.axes as f64 * self.rate_hz * (self.sent + self.received) as f64
    }

    /// Queries per second.
    pub fn queries_per_s(&self) -> f64 {
        self.axes as f64 * self.rate_hz * self.queries as f64
    }

    /// Seconds of `medium`'s time a second this line takes.
    fn time_s(&self, medium: &Medium) -> f64 {
        self.units_per_s() * medium.unit_time_s() + self.queries_per_s() * medium.turnaround_s()
    }
}

impl fmt::Display for LoadLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {} x {} Hz x ", self.what, self.axes, self.rate_hz)?;
        if self.received == 0 {
            write!(f, "{} {}", self.sent, self.unit)?;
        } else {
            write!(f, "({} + {}) {}", self.sent, self.received, self.unit)?;
        }
        write!(f, " = {} {}/s", self.units_per_s(), self.unit)
    }
}

/// What one wheel cycle of one axis costs on a serial port when `f` is asked every cycle:
/// the setpoint, the `f` query and its answer, one query (the highest loop rate's arithmetic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CycleCost {
    /// Bytes, both directions.
    pub bytes: usize,
    /// Queries.
    pub queries: usize,
}

/// The worst-case load of one link, with the arithmetic.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkLoad {
    /// The link's index in its config list (`can[i]`, `ascii.port[i]`).
    pub index: usize,
    /// The link: the CAN interface, or the serial device.
    pub name: String,
    /// What carries it.
    pub medium: Medium,
    /// The wheel loop rate the setpoints go at, Hz.
    pub wheel_loop_hz: f64,
    /// The traffic, line by line.
    pub lines: Vec<LoadLine>,
    /// On a serial port: what a wheel cycle of one axis costs with `f` every cycle.
    pub cycle_cost: Option<CycleCost>,
    /// The limit it was checked against, percent.
    pub limit_pct: f64,
}

impl LinkLoad {
    /// Units per second (bits on CAN, bytes on a serial port), both directions.
    pub fn units_per_s(&self) -> f64 {
        self.lines.iter().map(LoadLine::units_per_s).sum()
    }

    /// Units per wheel cycle (every line's units spread over the cycles of a second).
    pub fn units_per_cycle(&self) -> f64 {
        self.units_per_s() / self.wheel_loop_hz
    }

    /// Queries per second.
    pub fn queries_per_s(&self) -> f64 {
        self.lines.iter().map(LoadLine::queries_per_s).sum()
    }

    /// Worst-case load, percent of the link's time.
    pub fn load_pct(&self) -> f64 {
        100.0
            * self
                .lines
                .iter()
                .map(|l| l.time_s(&self.medium))
                .sum::<f64>()
    }

    /// On a serial port, the highest wheel loop rate it carries within the limit with one `f`
    /// per axis every cycle and the same state polls, Hz (`None` on CAN).
    pub fn max_wheel_loop_hz(&self) -> Option<f64> {
        let cost = self.cycle_cost?;
        let axes = self.lines.first().map_or(0, |l| l.axes) as f64;
        let state: f64 = self
            .lines
            .iter()
            .filter(|l| l.what == "state")
            .map(|l| l.time_s(&self.medium))
            .sum();
        let per_cycle_s = axes
            * (cost.bytes as f64 * self.medium.unit_time_s()
                + cost.queries as f64 * self.medium.turnaround_s());
        Some(((self.limit_pct / 100.0 - state) / per_cycle_s).max(0.0))
    }

    /// The load checked against its limit.
    pub fn checked(self) -> Result<Self, LinkBudgetError> {
        // NaN never fits.
        if self.load_pct() <= self.limit_pct {
            Ok(self)
        } else {
            Err(LinkBudgetError {
                load: Box::new(self),
            })
        }
    }

    fn write_lines(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, line) in self.lines.iter().enumerate() {
            if i > 0 {
                f.write_str(" + ")?;
            }
            write!(f, "{line}")?;
        }
        Ok(())
    }
}

impl fmt::Display for LinkLoad {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let units = self.units_per_s();
        match self.medium {
            Medium::Can { bitrate } => {
                write!(f, "{} at {bitrate} bit/s: ", self.name)?;
                self.write_lines(f)?;
                return write!(
                    f,
                    "; total {units} bit/s = {:.1} % (limit {} %)",
                    self.load_pct(),
                    self.limit_pct
                );
            }
            Medium::Uart { baud } => {
                write!(f, "{} (UART {baud} baud, 10 bit a byte): ", self.name)?
            }
            Medium::Usb => write!(
                f,
                "{} (USB full speed, {USB_FULL_SPEED_BYTES_PER_S} B/s, {} ms a query): ",
                self.name,
                USB_QUERY_TURNAROUND_S * 1e3
            )?,
        }
        self.write_lines(f)?;
        write!(
            f,
            "; total {units} B/s = {:.1} B per wheel cycle at {} Hz",
            self.units_per_cycle(),
            self.wheel_loop_hz
        )?;
        match self.medium {
            Medium::Uart { baud } => write!(
                f,
                "; {units} B/s x 10 bit / {baud} bit/s = {:.1} %",
                self.load_pct()
            )?,
            _ => write!(
                f,
                "; {units} B/s / {USB_FULL_SPEED_BYTES_PER_S} B/s + {} queries/s x 1 ms = {:.1} %",
                self.queries_per_s(),
                self.load_pct()
            )?,
        }
        write!(
            f,
            " (limit {} %: at most {:.1} Hz with feedback every cycle)",
            self.limit_pct,
            self.max_wheel_loop_hz().unwrap_or(0.0)
        )
    }
}

/// A link whose worst-case load is above its limit: the arithmetic and the fix.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{}", refusal(.load))]
pub struct LinkBudgetError {
    /// The load with its arithmetic.
    pub load: Box<LinkLoad>,
}

fn refusal(load: &LinkLoad) -> String {
    match load.medium {
        Medium::Can { .. } => format!(
            "CAN bus budget exceeded: {load}; lower rates.wheel_loop_hz or encoder feedback \
             (encoder_rate_ms), split the nodes over two buses, or raise bus_load_limit_pct"
        ),
        Medium::Uart { .. } | Medium::Usb => format!(
            "ODrive ASCII link budget exceeded: {load}; lower rates.wheel_loop_hz or the feedback \
             (encoder_rate_ms), use the USB port, or raise ascii.link_load_limit_pct"
        ),
    }
}

/// Exchanges per second of a period in ms (0: none).
fn per_s(period_ms: u32) -> f64 {
    if period_ms == 0 {
        0.0
    } else {
        1000.0 / f64::from(period_ms)
    }
}

/// Four wheel axes (nodes 0..=3) on `interface` at 1 Mbit/s, 0.5, torque setpoints, heartbeats
/// every 100 ms and the estimates every `encoder_rate_ms`: the machine the budgets' tests count.
#[cfg(test)]
fn four_axes(interface: &str, encoder_rate_ms: u32) -> crate::forklift::config::CanBus {
    use crate::forklift::config::{CanNode, DialectName, SetpointKind, WheelPosition};
    crate::forklift::config::CanBus {
        interface: interface.into(),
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
