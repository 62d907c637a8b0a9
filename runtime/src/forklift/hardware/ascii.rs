//! The wheels' ODrive ASCII ports from the config's `[ascii]` table: each port's path, framing
//! and nodes, and the link's settings (dialect, reply timeout, the `f` and state periods from
//! the wheel bus `[[can]]`), for [`AsciiWheelBus::open`].

use std::path::PathBuf;
use std::time::Duration;

use drivebus_drivers::odrive::ascii::ODRIVE_FRAMING;
use drivebus_drivers::odrive::ascii_link::{
    AsciiLinkError, AsciiLinkSettings, AsciiPortSpec, AsciiWheelBus,
};
use drivebus_drivers::serial::LineFraming;
use drivebus_protocol::odrive::can::NodeId;

use crate::forklift::config::{AsciiLinkKind, ForkliftConfig};

/// The link settings of `config`'s `[ascii]` (none without it or without a `[[can]]` table).
pub fn link_settings(config: &ForkliftConfig) -> Option<AsciiLinkSettings> {
    let ascii = config.ascii.as_ref()?;
    let bus = config.can.first()?;
    Some(AsciiLinkSettings {
        dialect: bus.dialect.dialect(),
        reply_timeout: Duration::from_millis(u64::from(ascii.reply_timeout_ms)),
        feedback_period: Duration::from_millis(u64::from(bus.encoder_rate_ms)),
        state_period: Duration::from_millis(u64::from(bus.heartbeat_rate_ms)),
    })
}

/// The ports of `config`'s `[ascii]`, at `paths` instead of the configured ones when given
/// (the simulated plant's pseudo-terminals, board by board).
pub fn port_specs(config: &ForkliftConfig, paths: Option<&[PathBuf]>) -> Vec<AsciiPortSpec> {
    let Some(ascii) = config.ascii.as_ref() else {
        return Vec::new();
    };
    ascii
        .ports
        .iter()
        .enumerate()
        .map(|(i, p)| AsciiPortSpec {
            path: paths
                .and_then(|ps| ps.get(i).cloned())
                .unwrap_or_else(|| p.path.clone()),
            framing: match p.link {
                AsciiLinkKind::Uart => LineFraming {
                    baud: p.baud,
                    ..ODRIVE_FRAMING
                },
                // The CDC port ignores the line settings (docs/odrive.md §7).
                AsciiLinkKind::Usb => ODRIVE_FRAMING,
            },
            // The config check keeps every node a CAN Simple id.
            nodes: p
                .nodes
                .iter()
                .filter_map(|&n| NodeId::new(n).ok())
                .collect(),
        })
        .collect()
}

/// Open the wheels' ASCII link of `config` on `paths` (or the configured ports).
pub fn open_wheel_link(
    config: &ForkliftConfig,
    paths: Option<&[PathBuf]>,
) -> Result<Option<AsciiWheelBus>, AsciiLinkError> {
    let Some(settings) = link_settings(config) else {
        return Ok(None);
    };
    let name = config.can.first().map_or("ascii", |b| b.interface.as_str());
    AsciiWheelBus::open(name, &port_specs(config, paths), settings).map(Some)
}
