//! `drivebus fleet router --listen ENDPOINT`: a Zenoh router for the fleet (the machines and
//! the control rooms connect to it; docs/fleet.md, going to many machines).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use clap::Args;
use drivebus_runtime::fleet::{SessionMode, SessionSettings};
use drivebus_runtime::forklift::runner::install_sigint;

use crate::cmd::output::note;
use crate::error::ToolError;

/// Arguments of `drivebus fleet router`.
#[derive(Debug, Args)]
#[command(after_help = "Example:\n  drivebus fleet router --listen tcp/0.0.0.0:7447")]
pub struct RouterArgs {
    /// Endpoints to listen on; repeatable.
    #[arg(long, required = true, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Other routers to connect to; repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Seconds to run (until Ctrl-C by default).
    #[arg(long)]
    pub duration: Option<f64>,
}

/// Open a router session; it routes until dropped.
pub fn open(
    listen: &[String],
    connect: &[String],
) -> Result<drivebus_runtime::fleet::Session, ToolError> {
    SessionSettings {
        connect: connect.to_vec(),
        listen: listen.to_vec(),
        config_file: None,
        mode: SessionMode::Router,
    }
    .open()
    .map_err(super::tool_error)
}

/// Run `drivebus fleet router`.
pub fn run(args: &RouterArgs) -> Result<(), ToolError> {
    let session = open(&args.listen, &args.connect)?;
    note!(
        "fleet router: Zenoh id {}, listening on {}",
        session.zid(),
        args.listen.join(", ")
    );
    let stop = Arc::new(AtomicBool::new(false));
    if let Err(e) = install_sigint(Arc::clone(&stop)) {
        note!("drivebus: warning: Ctrl-C handler not installed ({e})");
    }
    let end = args
        .duration
        .map(|d| Instant::now() + Duration::from_secs_f64(d.clamp(0.0, 86_400.0 * 365.0)));
    while !stop.load(Ordering::Relaxed) && end.is_none_or(|e| Instant::now() < e) {
        // The router works on Zenoh's threads; this one only waits for the end.
        std::thread::sleep(Duration::from_millis(100));
    }
    drop(session);
    Ok(())
}
