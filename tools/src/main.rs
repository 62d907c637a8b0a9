//! `drivebus`: the command-line front end of the drivebus stack.

mod cmd;
mod error;

/// The unit tests' allocator: measures the peak heap of a closure (`replay`'s bounded memory).
#[cfg(test)]
#[global_allocator]
static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;

use clap::{Parser, Subcommand};

use crate::cmd::output::{QuietStderr, note};
use crate::error::ToolError;

/// drivebus: field-bus driver stack and control runtime for the mecanum forklift.
#[derive(Debug, Parser)]
#[command(name = "drivebus", version, about, long_about = None)]
struct Cli {
    /// Log filter (tracing env-filter syntax), e.g. `info` or `drivebus=debug`; else
    /// `RUST_LOG`, else `warn` with Zenoh's session start-up at `error` (README, logging).
    #[arg(long, global = true, env = "DRIVEBUS_LOG")]
    log_level: Option<String>,
    #[command(subcommand)]
    command: Command,
}

/// The subcommands, one module each under `cmd/`.
#[derive(Debug, Subcommand)]
enum Command {
    /// Run the forklift (the simulated machine when no hardware is configured).
    Run(cmd::run::RunArgs),
    /// Simulations: the digital twin experiments and the mock devices.
    #[command(
        subcommand,
        after_help = "Example:\n  drivebus sim lift --strategy all\n  drivebus sim odrive --iface vcan0 --nodes 0,1"
    )]
    Sim(cmd::sim::SimCommand),
    /// System identification of the wheel or lift plants (a chirp through the real drivers).
    Ident(cmd::ident::IdentArgs),
    /// Decode a candump -L log as ODrive CAN Simple (text or --json).
    Decode(cmd::decode::DecodeArgs),
    /// Decode live ODrive CAN Simple traffic from a SocketCAN interface.
    Dump(cmd::dump::DumpArgs),
    /// MR-J4 amplifiers on an RS-422 line: status, alarms, parameters, I/O; explain a frame.
    Mrj4(cmd::mrj4::Mrj4Args),
    /// The operator's client: drive the forklift from the keyboard over the operator link.
    Teleop(cmd::teleop::TeleopArgs),
    /// One ODrive axis over CAN: status, state, clear-errors, vel, torque, reboot.
    Odrive(cmd::odrive::OdriveArgs),
    /// List the ODrive nodes on a CAN bus (heartbeats; 0.6 Address query).
    Scan(cmd::scan::ScanArgs),
    /// Load of a CAN bus from the frames seen (worst-case bit stuffing), per second and in total.
    BusLoad(cmd::bus_load::BusLoadArgs),
    /// Send a candump -L log onto a CAN bus with its original timing.
    Replay(cmd::replay::ReplayArgs),
    /// A CAN bus shared across processes and hosts: `bus serve` (socketcand protocol, raw mode).
    #[command(
        subcommand,
        after_help = "Example:\n  drivebus bus serve --listen 127.0.0.1:29536 --channel vcan0"
    )]
    Bus(cmd::bus::BusCommand),
    /// A live view of a CAN bus in the terminal: nodes, states, errors, rates, load, live plots.
    Monitor(cmd::monitor::MonitorArgs),
    /// The fleet over Zenoh: the machines present, their status, e-stop (docs/fleet.md).
    #[command(
        subcommand,
        after_help = "Example:\n  drivebus fleet ls --zenoh tcp/192.168.1.10:7447\n  drivebus fleet estop --all --zenoh tcp/192.168.1.10:7447 --key operator.key"
    )]
    Fleet(cmd::fleet::FleetCommand),
}

/// Whether log lines may carry ANSI colour: only onto a terminal, and never when `NO_COLOR` is
/// set to anything but the empty string (no-color.org).
fn colour_on_stderr() -> bool {
    use std::io::IsTerminal as _;
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

/// The log filter without `--log-level`, `DRIVEBUS_LOG` or `RUST_LOG`: warnings, except the
/// Zenoh session's orchestrator (its start-up), which warns "Scouting delay elapsed before
/// start conditions are met" whenever a machine starts before its router or peer is
/// reachable: expected, and reported by drivebus itself (`fleet link down ... retrying`).
/// Zenoh's other warnings (transport, links, config) stay.
const DEFAULT_LOG_FILTER: &str = "warn,zenoh::net::runtime::orchestrator=error";

fn main() {
    // clap prints usage errors itself (exit 2) and ignores a closed pipe while doing so.
    let cli = Cli::parse();
    let (what, text) = match (cli.log_level, std::env::var("RUST_LOG")) {
        (Some(text), _) => ("--log-level", text),
        (None, Ok(text)) if !text.is_empty() => ("RUST_LOG", text),
        (None, _) => ("the default log filter", DEFAULT_LOG_FILTER.to_owned()),
    };
    let filter = match tracing_subscriber::EnvFilter::try_new(&text) {
        Ok(filter) => filter,
        Err(e) => {
            note!("drivebus: error: {what} {text:?} is not a valid filter: {e}");
            std::process::exit(2);
        }
    };
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(colour_on_stderr())
        .with_writer(QuietStderr)
        .log_internal_errors(false)
        .init();
    let result: Result<(), ToolError> = match cli.command {
        Command::Run(args) => cmd::run::run(args),
        Command::Sim(sim) => cmd::sim::run(sim),
        Command::Ident(args) => cmd::ident::run(args),
        Command::Decode(args) => cmd::decode::run(args),
        Command::Dump(args) => cmd::dump::run(args),
        Command::Mrj4(args) => cmd::mrj4::run(args),
        Command::Teleop(args) => cmd::teleop::run(args),
        Command::Odrive(args) => cmd::odrive::run(args),
        Command::Scan(args) => cmd::scan::run(args),
        Command::BusLoad(args) => cmd::bus_load::run(args),
        Command::Replay(args) => cmd::replay::run(args),
        Command::Bus(cmd) => cmd::bus::run(cmd),
        Command::Monitor(args) => cmd::monitor::run(args),
        Command::Fleet(cmd) => cmd::fleet::run(cmd),
    };
    match result {
        Ok(()) => {}
        // The reader of stdout went away (`| head`): nothing more to say, and nowhere to say it.
        Err(ToolError::StdoutClosed) => {}
        Err(err) => {
            note!("drivebus: error: {err}");
            std::process::exit(err.exit_code());
        }
    }
}
