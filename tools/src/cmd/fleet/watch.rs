//! `drivebus fleet watch [MACHINE]`: the status of one machine or of every one, live; a payload
//! on a status key that is no status document is shown and counted, never fatal.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use clap::Args;
use drivebus_runtime::fleet::{FleetStatus, StatusSample};

use super::ConnectArgs;
use crate::cmd::output::{emit, note};
use crate::error::ToolError;

/// Arguments of `drivebus fleet watch`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus fleet watch --zenoh tcp/192.168.1.10:7447 fork-1 --json"
)]
pub struct WatchArgs {
    /// The machine (all of the fleet when left out).
    pub machine: Option<String>,
    /// The fleet.
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// One status document per line, as published (docs/json/fleet-status.md).
    #[arg(long)]
    pub json: bool,
    /// Stop after this many statuses.
    #[arg(long)]
    pub count: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub duration: Option<f64>,
}

/// One status as a line of text.
pub fn status_text(s: &FleetStatus) -> String {
    let w = s.wheels_rad_s;
    format!(
        "{:<16} {:9.3} s  {:<9} {:<16} lease {:>5} | wheels {:+6.2} {:+6.2} {:+6.2} {:+6.2} rad/s | lift {:+7.2} {:+7.2} mm | at ({:+.2}, {:+.2}) m {:+6.1} deg | op {} ok {} refused",
        s.machine,
        s.t_s,
        s.safety,
        s.stop_reason.as_deref().unwrap_or("-"),
        s.operator.map_or("-".to_owned(), |o| o.to_string()),
        w[0],
        w[1],
        w[2],
        w[3],
        s.lift_mm[0],
        s.lift_mm[1],
        s.odometry.x_m,
        s.odometry.y_m,
        s.odometry.heading_deg,
        s.operator_link.accepted,
        s.operator_link.lease_refused,
    )
}

/// Run `drivebus fleet watch`.
pub fn run(args: &WatchArgs) -> Result<(), ToolError> {
    let client = args.connect.open()?;
    let (tx, rx) = mpsc::sync_channel::<StatusSample>(256);
    let _sub = client
        .watch_status(args.machine.as_deref(), move |sample| {
            // A full queue (a slow terminal) drops statuses rather than stalling Zenoh.
            let _ = tx.try_send(sample);
        })
        .map_err(super::tool_error)?;
    let end = args
        .duration
        .map(|d| Instant::now() + Duration::from_secs_f64(d.clamp(0.0, 86_400.0)));
    let (mut shown, mut malformed) = (0u64, 0u64);
    while args.count.is_none_or(|c| shown < c) {
        let wait = end.map_or(Duration::from_secs(3600), |e| {
            e.saturating_duration_since(Instant::now())
        });
        if wait.is_zero() {
            break;
        }
        match rx.recv_timeout(wait) {
            Ok(StatusSample::Status(s)) => {
                shown += 1;
                let line = if args.json {
                    serde_json::to_string(&*s).unwrap_or_default()
                } else {
                    status_text(&s)
                };
                emit(&format!("{line}\n"))?;
            }
            Ok(StatusSample::Malformed { key, reason }) => {
                malformed += 1;
                note!("fleet watch: ignored a payload on {key}: {reason} ({malformed} so far)");
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    if malformed > 0 {
        note!("fleet watch: {malformed} malformed status payload(s) ignored");
    }
    Ok(())
}
