//! `drivebus run --zenoh-connect/--zenoh-listen/--zenoh-config --fleet NAME --machine ID`: the
//! machine on its fleet ([`drivebus_runtime::fleet`]). Joined before bring-up (a machine of the
//! same name present refuses this one before anything moves), its info and operator commands
//! attached after, its status and events published from the run's status thread.

use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;
use drivebus_runtime::fleet::{FleetMachine, FleetSink, SessionMode, SessionSettings};
use drivebus_runtime::forklift::bringup::BringupReport;
use drivebus_runtime::forklift::config::ForkliftConfig;
use drivebus_runtime::forklift::runner::RunSink;
use drivebus_runtime::operator::{LinkKey, OperatorInlet};

use crate::cmd::output::note;
use crate::error::ToolError;

/// The fleet arguments of `drivebus run`.
#[derive(Debug, Clone, Args)]
pub struct FleetArgs {
    /// Join the fleet through this Zenoh endpoint (a router or a peer, e.g.
    /// tcp/192.168.1.10:7447); repeatable.
    #[arg(long = "zenoh-connect", value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
    /// Listen for the fleet's peers on this Zenoh endpoint (e.g. tcp/0.0.0.0:7447); repeatable.
    #[arg(long = "zenoh-listen", value_name = "ENDPOINT")]
    pub zenoh_listen: Vec<String>,
    /// A Zenoh config file (Zenoh's JSON5 format) for the session.
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// The fleet's name (one key expression chunk).
    #[arg(long, default_value = "default")]
    pub fleet: String,
    /// This machine's id in the fleet (one key expression chunk); needed with a Zenoh option.
    #[arg(long)]
    pub machine: Option<String>,
    /// Fleet status documents per second.
    #[arg(long, default_value_t = 10.0)]
    pub fleet_status_hz: f64,
}

impl FleetArgs {
    /// The Zenoh session's settings.
    pub fn session(&self) -> SessionSettings {
        SessionSettings {
            connect: self.zenoh_connect.clone(),
            listen: self.zenoh_listen.clone(),
            config_file: self.zenoh_config.clone(),
            mode: SessionMode::Peer,
        }
    }

    /// Whether the run joins a fleet.
    pub fn enabled(&self) -> bool {
        self.session().is_set()
    }
}

/// The status rate the run must deliver: the status line's and the fleet's, whichever is
/// higher.
pub fn status_hz(args: &FleetArgs, status_line_hz: f64) -> f64 {
    if args.enabled() {
        status_line_hz.max(args.fleet_status_hz)
    } else {
        status_line_hz
    }
}

/// Join the fleet, when asked (before bring-up).
pub fn join(args: &FleetArgs) -> Result<Option<FleetMachine>, ToolError> {
    if !args.enabled() {
        if args.machine.is_some() {
            return Err(ToolError::Usage(
                "--machine names this machine in a fleet: give --zenoh-connect, --zenoh-listen or --zenoh-config too".into(),
            ));
        }
        return Ok(None);
    }
    let Some(machine) = args.machine.as_deref() else {
        return Err(ToolError::Usage(
            "a fleet run needs --machine ID (this machine's name in the fleet)".into(),
        ));
    };
    if !(args.fleet_status_hz.is_finite()
        && args.fleet_status_hz > 0.0
        && args.fleet_status_hz <= 100.0)
    {
        return Err(ToolError::Usage(format!(
            "--fleet-status-hz must be in (0, 100], got {}",
            args.fleet_status_hz
        )));
    }
    let joined = FleetMachine::join(&args.fleet, machine, &args.session())
        .map_err(|e| ToolError::Failed(e.to_string()))?;
    note!(
        "fleet: machine {machine} joined fleet {} as {} (Zenoh id {}); the fleet link is {}",
        args.fleet,
        joined.keys().presence(),
        joined.session().zid(),
        if joined.link_up() {
            "up"
        } else {
            "down (running locally, retrying)"
        }
    );
    Ok(Some(joined))
}

/// The info document's config summary and bring-up.
fn info(config: &ForkliftConfig, bringup: &BringupReport) -> serde_json::Value {
    let buses: Vec<serde_json::Value> = config
        .can
        .iter()
        .map(|b| {
            serde_json::json!({
                "interface": b.interface,
                "bitrate": b.bitrate,
                "dialect": format!("{:?}", b.dialect.dialect()),
                "nodes": b.nodes.len(),
            })
        })
        .collect();
    serde_json::json!({
        "config": {
            "can": buses,
            "serial_port": config.serial.port.display().to_string(),
            "operator_bind": config.operator.bind,
            "deadman_timeout_ms": config.operator.deadman_timeout_ms,
        },
        "bringup": serde_json::to_value(bringup).unwrap_or(serde_json::Value::Null),
    })
}

/// After bring-up: the info, the commands into the run's `inlet`, and the sink publishing
/// the run (wrapping `inner`).
pub fn attach(
    mut machine: FleetMachine,
    args: &FleetArgs,
    config: &ForkliftConfig,
    bringup: &BringupReport,
    inlet: Arc<OperatorInlet>,
    key: &LinkKey,
    inner: Box<dyn RunSink>,
) -> Result<Box<dyn RunSink>, ToolError> {
    machine.extend_info(info(config, bringup));
    machine
        .attach_operator(Arc::clone(&inlet), key)
        .map_err(|e| ToolError::Failed(e.to_string()))?;
    note!(
        "fleet: status at {} Hz on {}, commands on {}",
        args.fleet_status_hz,
        machine.keys().status(),
        machine.keys().operator()
    );
    Ok(Box::new(FleetSink::new(
        inner,
        machine,
        inlet,
        args.fleet_status_hz,
    )))
}
