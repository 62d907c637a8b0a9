//! `drivebus fleet`: the control room over Zenoh (docs/fleet.md): `ls` (the machines
//! present), `watch` (their status, live), `estop` (one machine or all), `sim` (N simulated
//! forklifts on this host), `router` (a Zenoh router for the fleet).

mod connect;
mod estop;
mod ls;
mod router;
mod sim;
mod watch;

use std::time::Duration;

use clap::Subcommand;
use drivebus_runtime::fleet::FleetError;

use crate::error::ToolError;

pub use connect::ConnectArgs;
pub use watch::status_text;

/// `drivebus fleet` subcommands.
#[derive(Debug, Subcommand)]
pub enum FleetCommand {
    /// The machines present: state, lease holder, age of the last status.
    Ls(ls::LsArgs),
    /// The status of one machine or of every one, live (text, or --json lines).
    Watch(watch::WatchArgs),
    /// E-stop one machine or every machine of the fleet (any authenticated operator's e-stop
    /// is honoured, lease or not).
    Estop(estop::EstopArgs),
    /// N complete simulated forklifts on this host, joined to the fleet.
    Sim(sim::SimArgs),
    /// A Zenoh router for the fleet.
    Router(router::RouterArgs),
}

/// Run a `drivebus fleet` subcommand.
pub fn run(cmd: FleetCommand) -> Result<(), ToolError> {
    match cmd {
        FleetCommand::Ls(args) => ls::run(&args),
        FleetCommand::Watch(args) => watch::run(&args),
        FleetCommand::Estop(args) => estop::run(&args),
        FleetCommand::Sim(args) => sim::run(&args),
        FleetCommand::Router(args) => router::run(&args),
    }
}

/// A fleet error as the tool's: I/O class for what the network did, usage for names.
pub fn tool_error(e: FleetError) -> ToolError {
    match e {
        FleetError::Name(_) | FleetError::Setting { .. } | FleetError::ConfigFile { .. } => {
            ToolError::Usage(e.to_string())
        }
        FleetError::Open(_) | FleetError::Io { .. } | FleetError::Declare { .. } => {
            ToolError::Device(e.to_string())
        }
        FleetError::Duplicate { .. } | FleetError::DerivedKey(_) => {
            ToolError::Failed(e.to_string())
        }
    }
}

/// How long a control-room command waits for the fleet link before it asks.
pub const LINK_WAIT: Duration = Duration::from_secs(3);
