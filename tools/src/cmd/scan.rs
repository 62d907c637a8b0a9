//! `drivebus scan --iface IF [--dialect auto|0.5|0.6] [--window-ms MS] [--json]`: the ODrive
//! nodes on a bus.
//!
//! The scan first sends the 0.6 Address query (a remote frame to 0x7E6, which 0.6 drives answer
//! and 0.5 drives ignore unless one has node id 63), whatever the dialect. With `--dialect auto`
//! (the default) it then listens for up to the window for a frame that tells the dialect
//! (`cmd::dialect`) and says what decided and why; a bus that does not tell is refused, asking
//! for `--dialect`. Then it
//! discovers the nodes in that dialect (heartbeats; on 0.6 the Address replies and each node's
//! version). A second socket watches the traffic all along: a given dialect the traffic
//! contradicts is a warning naming the frame. `--json` prints one document (docs/json/scan.md).

use std::sync::Arc;
use std::time::Duration;

use clap::Args;
use drivebus_drivers::odrive::{MonotonicClock, OdriveBus, OdriveEvent};
use drivebus_protocol::odrive::can::Dialect;
use serde_json::{Value, json};

use crate::cmd::dialect::{DialectChoice, LiveDialect};
use crate::cmd::iface;
use crate::cmd::output::Stdout;
use crate::error::ToolError;

/// The `schema` version of the `--json` document (docs/json/scan.md).
pub const SCHEMA: u32 = 1;

/// Arguments of `drivebus scan`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus scan --iface can0\n  drivebus scan --iface can0 --dialect 0.5 --json"
)]
pub struct ScanArgs {
    /// CAN bus: can0, vcan0 or socketcand://HOST:PORT/CHANNEL.
    #[arg(long, default_value = "can0")]
    pub iface: String,
    /// Firmware dialect: auto (decided from the traffic), 0.5 (listen for heartbeats) or 0.6
    /// (also Address query and versions).
    #[arg(long, default_value = "auto", value_name = "auto|0.5|0.6")]
    pub dialect: DialectChoice,
    /// Listening window, ms (three heartbeat periods by default).
    #[arg(long, default_value_t = 300)]
    pub window_ms: u64,
    /// One JSON document (docs/json/scan.md).
    #[arg(long)]
    pub json: bool,
}

/// How long each 0.6 node may take to answer Get_Version.
const VERSION_TIMEOUT: Duration = Duration::from_millis(200);

/// Run `drivebus scan`.
pub fn run(args: ScanArgs) -> Result<(), ToolError> {
    let window = Duration::from_millis(args.window_ms);
    let rt = crate::cmd::runtime()?;
    rt.block_on(async move {
        // The Address query goes out whatever the dialect: 0.6 drives answer it, so a 0.6 bus
        // scanned as 0.5 is told.
        let mut live = LiveDialect::open("drivebus scan", &args.iface)?;
        let (dialect, reason) = live.decide(args.dialect, window).await?;
        let bus = iface::open(&args.iface)?;
        let mut od = OdriveBus::new(bus, dialect, Arc::new(MonotonicClock::new()));
        let found = od
            .discover_async(window, (dialect == Dialect::V06).then_some(VERSION_TIMEOUT))
            .await?;
        let warnings: Vec<String> = live.check("scanning as", dialect)?.into_iter().collect();
        let conflicts: Vec<(u8, u64, u64)> = od
            .take_events()
            .into_iter()
            .filter_map(|e| match e {
                OdriveEvent::NodeIdConflict { node, serials } => {
                    Some((node.get(), serials.0, serials.1))
                }
                _ => None,
            })
            .collect();
        let mut out = Stdout::stdout();
        if args.json {
            let nodes: Vec<Value> = found
                .iter()
                .map(|d| {
                    json!({
                        "node": d.node.get(),
                        "state": d.heartbeat.map(|h| h.axis_state.name()),
                        "state_raw": d.heartbeat.map(|h| u8::from(h.axis_state)),
                        "axis_error": d.heartbeat.map(|h| h.axis_error.bits()),
                        "serial": d.serial_number.map(|s| format!("{s:012X}")),
                        "version": d.version.map(|v| v.to_string()),
                    })
                })
                .collect();
            let doc = json!({
                "schema": SCHEMA,
                "iface": args.iface,
                "dialect": dialect.as_str(),
                "dialect_reason": reason,
                "window_ms": args.window_ms,
                "nodes": nodes,
                "conflicts": conflicts.iter().map(|(n, a, b)| json!({
                    "node": n, "serials": [format!("{a:012X}"), format!("{b:012X}")]
                })).collect::<Vec<_>>(),
                "warnings": warnings,
            });
            out.line(format_args!("{doc}"))?;
            return out.flush();
        }
        if found.is_empty() {
            out.line(format_args!(
                "no ODrive heard on {} in {} ms",
                args.iface, args.window_ms
            ))?;
        }
        for d in &found {
            let state = d
                .heartbeat
                .map_or("-".to_owned(), |h| h.axis_state.to_string());
            let serial = d
                .serial_number
                .map_or("-".to_owned(), |s| format!("{s:012X}"));
            let version = d.version.map_or("-".to_owned(), |v| v.to_string());
            out.line(format_args!(
                "node {:2}  state {state}  serial {serial}  {version}",
                d.node.get()
            ))?;
        }
        for (node, a, b) in conflicts {
            out.line(format_args!(
                "CONFLICT: node {node} answered by serials {a:012X} and {b:012X}"
            ))?;
        }
        out.flush()
    })
}
