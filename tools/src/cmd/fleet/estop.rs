//! `drivebus fleet estop MACHINE|--all`: a signed e-stop to one machine or to every machine
//! present, confirmed by each machine's status.

use std::path::PathBuf;
use std::sync::{Arc, PoisonError};
use std::time::{Duration, Instant};

use clap::Args;
use drivebus_runtime::fleet::StatusSample;
use drivebus_runtime::operator::{Commands, LeaseRequest, LinkKey, OperatorIntent};

use super::ConnectArgs;
use super::ls::{Latest, wait_for_all};
use crate::cmd::output::emit;
use crate::error::ToolError;

/// How often the e-stop is sent again to a machine that has not reported it yet.
const RESEND: Duration = Duration::from_millis(100);

/// Arguments of `drivebus fleet estop`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus fleet estop --all --zenoh tcp/192.168.1.10:7447 --key operator.key --operator 7"
)]
pub struct EstopArgs {
    /// The machine to stop.
    #[arg(required_unless_present = "all", conflicts_with = "all")]
    pub machine: Option<String>,
    /// Every machine present in the fleet.
    #[arg(long)]
    pub all: bool,
    /// The fleet.
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// The operator key file (64 hex digits, mode 0600).
    #[arg(long)]
    pub key: PathBuf,
    /// This operator's id (1..=65535).
    #[arg(long, default_value_t = 1)]
    pub operator: u16,
    /// How long to wait for each machine to report the stop, ms.
    #[arg(long, default_value_t = 3000)]
    pub confirm_ms: u64,
}

/// Run `drivebus fleet estop`.
pub fn run(args: &EstopArgs) -> Result<(), ToolError> {
    if args.operator == 0 {
        return Err(ToolError::Usage(
            "--operator must be 1..=65535 (0 is the anonymous UDP operator)".into(),
        ));
    }
    let key = LinkKey::load_file(&args.key)?;
    let client = args.connect.open()?;
    let targets = match &args.machine {
        Some(m) => vec![m.clone()],
        None => client.machines().map_err(super::tool_error)?,
    };
    if targets.is_empty() {
        return Err(ToolError::Device(format!(
            "fleet estop: no machine present in fleet {}",
            client.fleet()
        )));
    }
    let stopped: Latest = Arc::default();
    let _sub = {
        let stopped = Arc::clone(&stopped);
        client
            .watch_status(None, move |sample| {
                // Stopped by the e-stop; or disabled, which drives nothing (the machine records
                // an e-stop as a stop only while it runs: disabled, it refuses to enable while
                // the e-stop is held).
                if let StatusSample::Status(s) = sample
                    && (s.stop_reason.as_deref() == Some("estop_command")
                        || s.safety == "disabled"
                        || s.safety == "estop")
                {
                    let (lock, cv) = &*stopped;
                    lock.lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .insert(s.machine.clone(), *s);
                    cv.notify_all();
                }
            })
            .map_err(super::tool_error)?
    };
    let estop = OperatorIntent {
        commands: Commands {
            estop: true,
            ..Commands::default()
        },
        ..OperatorIntent::default()
    };
    let mut commanders = targets
        .iter()
        .map(|m| client.commander(m, &key, args.operator))
        .collect::<Result<Vec<_>, _>>()
        .map_err(super::tool_error)?;
    // Sent until each machine's status reports the stop (a publisher just declared may not
    // have met the machine's subscriber yet), within --confirm-ms.
    let deadline = Instant::now() + Duration::from_millis(args.confirm_ms);
    loop {
        let confirmed = stopped
            .0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone();
        let pending: Vec<_> = commanders
            .iter_mut()
            .filter(|c| !confirmed.contains_key(c.keys().machine()))
            .collect();
        if pending.is_empty() || Instant::now() >= deadline {
            break;
        }
        for c in pending {
            c.send(&estop, LeaseRequest::None)
                .map_err(super::tool_error)?;
        }
        wait_for_all(
            &stopped,
            &targets,
            RESEND.min(deadline.saturating_duration_since(Instant::now())),
        );
    }
    let map = stopped
        .0
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .clone();
    let mut text = String::new();
    let mut missing = Vec::new();
    for m in &targets {
        match map.get(m) {
            Some(s) if s.stop_reason.as_deref() == Some("estop_command") => {
                text.push_str(&format!("{m}: e-stopped ({})\n", s.safety));
            }
            Some(s) => text.push_str(&format!(
                "{m}: e-stop sent; the machine is {} (not driving)\n",
                s.safety
            )),
            None => {
                text.push_str(&format!(
                    "{m}: e-stop sent, not confirmed within {} ms\n",
                    args.confirm_ms
                ));
                missing.push(m.clone());
            }
        }
    }
    emit(&text)?;
    if missing.is_empty() {
        Ok(())
    } else {
        Err(ToolError::Device(format!(
            "fleet estop: no stop reported by {} within {} ms",
            missing.join(", "),
            args.confirm_ms
        )))
    }
}
