//! How a control-room command reaches the fleet (shared by `fleet *` and `teleop --zenoh`).

use std::path::PathBuf;

use clap::Args;
use drivebus_runtime::fleet::{FleetClient, SessionMode, SessionSettings};

use crate::error::ToolError;

/// The fleet's endpoints and name.
#[derive(Debug, Clone, Args)]
pub struct ConnectArgs {
    /// A Zenoh endpoint of the fleet (a router or a machine listening), e.g.
    /// tcp/192.168.1.10:7447; repeatable.
    #[arg(long = "zenoh", alias = "zenoh-connect", value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
    /// A Zenoh config file (Zenoh's JSON5 format).
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// The fleet's name.
    #[arg(long, default_value = "default")]
    pub fleet: String,
}

impl ConnectArgs {
    /// Open the client session (refused without an endpoint or a config file).
    pub fn open(&self) -> Result<FleetClient, ToolError> {
        if self.zenoh_connect.is_empty() && self.zenoh_config.is_none() {
            return Err(ToolError::Usage(
                "give the fleet's endpoint: --zenoh tcp/HOST:PORT (or --zenoh-config FILE)".into(),
            ));
        }
        let settings = SessionSettings {
            connect: self.zenoh_connect.clone(),
            listen: Vec::new(),
            config_file: self.zenoh_config.clone(),
            mode: SessionMode::Client,
        };
        FleetClient::open(&self.fleet, &settings, super::LINK_WAIT).map_err(super::tool_error)
    }
}
