//! The `[ascii]` table: the wheels over the ODrive ASCII protocol, one serial port per board
//! (docs/odrive.md §7: one drive per UART; the USB CDC port speaks ASCII too).
//!
//! With `[ascii]` present the wheel nodes of `[[can]]` keep their meaning (their ids are the
//! machine's names for the axes, and the table's dialect, setpoint kind, `heartbeat_rate_ms` and
//! `encoder_rate_ms` apply: over ASCII they are the periods the link polls the axis state and
//! `f` at), its `interface` and `bitrate` are not used, and the ASCII link budget
//! ([`crate::forklift::link_budget::ascii`]) replaces the CAN bus budget.

use std::path::PathBuf;

use serde::Deserialize;
use thiserror::Error;

use super::sections::CanBus;

fn default_baud() -> u32 {
    115_200 // docs/odrive.md §7: uart_a_baudrate default
}

fn default_reply_timeout_ms() -> u32 {
    20
}

fn default_link_load_limit() -> f64 {
    70.0
}

/// What carries the ASCII lines of one board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AsciiLinkKind {
    /// The board's USB CDC-ACM port (`/dev/ttyACM0`): USB 2.0 full speed.
    Usb,
    /// UART_A (GPIO1/2) through a 3.3 V adapter (`/dev/ttyUSB0`), 8N1 at `baud`.
    Uart,
}

/// One board's serial port (`[[ascii.port]]`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AsciiPort {
    /// The serial device (`/dev/ttyACM0`, `/dev/ttyUSB0`).
    pub path: PathBuf,
    /// USB or UART.
    pub link: AsciiLinkKind,
    /// UART baud rate, bit/s (default 115200; not used over USB).
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// The `[[can.node]]` ids of this board's axes: axis0 first, then axis1 (0.5: at most two;
    /// 0.6: one).
    pub nodes: Vec<u8>,
}

/// The wheels over ASCII (`[ascii]`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AsciiWheels {
    /// How long the link waits for a reply line, ms (1 ..= 1000; default 20).
    #[serde(default = "default_reply_timeout_ms")]
    pub reply_timeout_ms: u32,
    /// The highest allowed worst-case load of each port, percent of its time (default 70).
    #[serde(default = "default_link_load_limit")]
    pub link_load_limit_pct: f64,
    /// One port per board (`[[ascii.port]]`).
    #[serde(rename = "port")]
    pub ports: Vec<AsciiPort>,
}

/// Why an `[ascii]` table is refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AsciiConfigError {
    /// No port.
    #[error("ascii: no [[ascii.port]] (fix: one per board, naming its nodes)")]
    NoPort,
    /// A port names a node that no `[[can.node]]` has.
    #[error("ascii.port[{port}].nodes: node {node} is not a [[can.node]] id")]
    UnknownNode {
        /// The port's index.
        port: usize,
        /// The node id.
        node: u8,
    },
    /// A node is on two ports, or twice on one.
    #[error("ascii.port[{port}].nodes: node {node} is already on a port")]
    NodeTwice {
        /// The port's index.
        port: usize,
        /// The node id.
        node: u8,
    },
    /// A `[[can.node]]` is on no port.
    #[error(
        "ascii: [[can.node]] id {node} is on no [[ascii.port]] (fix: add it to its board's nodes)"
    )]
    NodeMissing {
        /// The node id.
        node: u8,
    },
    /// A port has no node, or more axes than its board.
    #[error(
        "ascii.port[{port}].nodes: {count} nodes, a firmware {dialect} board has 1 ..= {max} axes"
    )]
    AxisCount {
        /// The port's index.
        port: usize,
        /// The nodes named.
        count: usize,
        /// The dialect's name.
        dialect: &'static str,
        /// Axes per board.
        max: usize,
    },
    /// A UART baud rate out of range.
    #[error("ascii.port[{port}].baud = {baud}: out of range, allowed 9600 ..= 3000000 bit/s")]
    Baud {
        /// The port's index.
        port: usize,
        /// The baud rate.
        baud: u32,
    },
    /// The reply timeout out of range.
    #[error("ascii.reply_timeout_ms = {0}: out of range, allowed 1 ..= 1000 ms")]
    ReplyTimeout(u32),
    /// The load limit out of range.
    #[error("ascii.link_load_limit_pct = {0}: out of range, allowed 1 ..= 100 %")]
    LoadLimit(f64),
}

impl AsciiWheels {
    /// Check the ports against the wheel bus `bus`: every node on exactly one port, as many
    /// as the board has axes, the rates in range.
    pub fn check(&self, bus: &CanBus) -> Result<(), AsciiConfigError> {
        if !(1..=1000).contains(&self.reply_timeout_ms) {
            return Err(AsciiConfigError::ReplyTimeout(self.reply_timeout_ms));
        }
        if !(1.0..=100.0).contains(&self.link_load_limit_pct) {
            return Err(AsciiConfigError::LoadLimit(self.link_load_limit_pct));
        }
        if self.ports.is_empty() {
            return Err(AsciiConfigError::NoPort);
        }
        let (dialect, max) = match bus.dialect {
            super::DialectName::V05 => ("0.5", 2),
            super::DialectName::V06 => ("0.6", 1),
        };
        let mut seen: Vec<u8> = Vec::new();
        for (port, p) in self.ports.iter().enumerate() {
            if p.nodes.is_empty() || p.nodes.len() > max {
                return Err(AsciiConfigError::AxisCount {
                    port,
                    count: p.nodes.len(),
                    dialect,
                    max,
                });
            }
            if p.link == AsciiLinkKind::Uart && !(9600..=3_000_000).contains(&p.baud) {
                return Err(AsciiConfigError::Baud { port, baud: p.baud });
            }
            for &node in &p.nodes {
                if !bus.nodes.iter().any(|n| n.id == node) {
                    return Err(AsciiConfigError::UnknownNode { port, node });
                }
                if seen.contains(&node) {
                    return Err(AsciiConfigError::NodeTwice { port, node });
                }
                seen.push(node);
            }
        }
        if let Some(n) = bus.nodes.iter().find(|n| !seen.contains(&n.id)) {
            return Err(AsciiConfigError::NodeMissing { node: n.id });
        }
        Ok(())
    }
}
