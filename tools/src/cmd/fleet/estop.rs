//! `drivebus fleet estop MACHINE|--all`: a signed e-stop to one machine or to every machine
//! present, confirmed by each machine's status.

use std::path::PathBuf;
use std::sync::{Arc, PoisonError};
use std::time::Duration;

use clap::Args;
use drivebus_runtime::fleet::StatusSample;
use drivebus_runtime::operator::{Commands, LeaseRequest, LinkKey, OperatorIntent};

use super::ConnectArgs;
use super::ls::{Latest, wait_for_all};
use crate::cmd::output::emit;
use crate::error::ToolError;

/// E-stop datagrams sent to each machine (a few: the deadman keeps it stopped anyway).
const ESTOPS_SENT: u32 = 3;

/// Arguments of `drivebus fleet estop`.
#[derive(Debug, Args)]
#[command(after_help = "Example:\n  drivebus fleet estop --all --zenoh tcp/192.168.1.10:7447 --key operator.key --operator 7")]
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
        return Err(ToolError::Usage("--operator must be 1..=65535 (0 is the anonymous UDP operator)".into()));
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
                if let StatusSample::Status(s) = sample
                    && s.stop_reason.as_deref() == Some("estop_command")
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
    for m in &targets {
        let mut commander = client
            .commander(m, &key, args.operator)
            .map_err(super::tool_error)?;
        for _ in 0..ESTOPS_SENT {
            commander
                .send(&estop, LeaseRequest::None)
                .map_err(super::tool_error)?;
        }
    }
    wait_for_all(&stopped, &targets, Duration::from_millis(args.confirm_ms));
    let map = stopped.0.lock().unwrap_or_else(PoisonError::into_inner).clone();
    let mut text = String::new();
    let mut missing = Vec::new();
    for m in &targets {
        match map.get(m) {
            Some(s) => text.push_str(&format!("{m}: e-stopped ({})\n", s.safety)),
            None => {
                text.push_str(&format!("{m}: e-stop sent, not confirmed within {} ms\n", args.confirm_ms));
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
