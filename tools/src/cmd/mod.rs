//! One module per `drivebus` subcommand.

pub mod args;
pub mod bus;
pub mod bus_load;
pub mod decode;
pub mod dialect;
pub mod dump;
pub mod filter;
pub mod fleet;
pub mod ident;
pub mod iface;
pub mod monitor;
pub mod mrj4;
pub mod odrive;
pub mod output;
pub mod replay;
pub mod run;
pub mod scan;
pub mod sim;
pub mod sim_odrive;
pub mod teleop;

use crate::error::ToolError;

/// The single-threaded tokio runtime a command's device I/O runs on.
pub fn runtime() -> Result<tokio::runtime::Runtime, ToolError> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|source| ToolError::Io {
            what: "starting the tokio runtime".into(),
            source,
        })
}
