//! `drivebus run`: the main job, every mode on the one runner
//! ([`drivebus_runtime::forklift::runner`]):
//!
//! - with no `--config`: the built-in simulated forklift in real time: the real-time plant (two
//!   mock ODrive boards on an in-process virtual CAN bus, or on `--iface vcan0`; two mock MR-J4
//!   amplifiers on a pseudo-terminal; simulated lift I/O), with the authenticated UDP operator
//!   link; the `--mission` operator is a real client of that link (or, with `--mission none`,
//!   an external `drivebus teleop`);
//! - `--config FILE`: the real machine the file names (CAN interfaces, the RS-422 adapter, the
//!   lift's IIO DAC and counter devices); the operator drives it with `drivebus teleop`;
//! - `--sim-time` (alias `--devices`): the same simulated machine on simulated time, through the
//!   same drivers and the same RS-422 link (an in-memory line): deterministic, as fast as the
//!   host allows;
//! - `--twin`: the digital twin of the paper's comparison.
//!
//! Every device run prints the same live status and events on stderr and the same report (text,
//! or `--json`; `--report DIR`: `metrics.json`, SVG plots, `can.log`).

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use drivebus_runtime::forklift::config::ForkliftConfig;
use drivebus_runtime::forklift::plant::builtin_config;
use drivebus_runtime::forklift::runner::{
    OperatorScript, RunLabels, drive_and_lift, lift_cycle, rectangle_drive,
};

use crate::error::ToolError;

/// The built-in missions of the simulated machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MissionArg {
    /// The rectangle drive of the paper's Figure 7.
    Drive,
    /// The paper's lift experiment at full stroke: 10 -> 90 -> 10 mm at 12 mm/s every 23 s
    /// (with --load).
    Lift,
    /// Both at once.
    Both,
    /// No built-in operator: drive it with `drivebus teleop` (live runs only).
    None,
}

/// Arguments of `drivebus run`.
#[derive(Debug, Args)]
#[command(after_help = "Example:\n  \
drivebus run                                   # the simulated forklift in real time, 24 s: the rectangle and the full-stroke lift, 60+140 kg\n\n\
More examples:\n  \
drivebus run --mission none --duration 120     # drive it yourself with `drivebus teleop` (address and key printed)\n  \
drivebus run --iface vcan0 --report out/       # the mocks and the driver on SocketCAN; metrics, plots, candump log\n  \
drivebus run --config forklift.toml            # the real machine, until Ctrl-C\n  \
drivebus run --sim-time --mission both         # the same machine on simulated time (deterministic)\n  \
drivebus run --twin --mission lift             # the digital twin (the paper's comparison)")]
pub struct RunArgs {
    /// The machine config (TOML, see tools/examples/forklift.toml): run the real hardware it
    /// names. Without it, the built-in simulated machine runs.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Run the simulated machine with this config instead of the built-in one (try a machine's
    /// rates, gains and limits on the mocks before the hardware). Its shape must be the
    /// simulation's (one bus of four 0.5 nodes, two stations); the devices it names are not
    /// opened: the mocks stand in for them.
    #[arg(long, conflicts_with_all = ["config", "twin"])]
    pub sim_config: Option<PathBuf>,
    /// Seconds to run (default: 24 for the simulated machine, 30 with --sim-time / --twin, until
    /// Ctrl-C with --config).
    #[arg(long)]
    pub duration: Option<f64>,
    /// The built-in mission of the simulated machine (default both; none with --config).
    #[arg(long, value_enum)]
    pub mission: Option<MissionArg>,
    /// Put the simulated machine's mock ODrives and the driver on this bus instead of an
    /// in-process virtual bus: a SocketCAN interface (vcan0) or socketcand://HOST:PORT/CHANNEL
    /// (e.g. served by `drivebus bus serve`).
    #[arg(long)]
    pub iface: Option<String>,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the run's metrics (`metrics.json`) into this folder; on devices also the SVG plots
    /// and a candump log of the CAN traffic (`can.log`).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Status lines per second on stderr (redrawn in place on a terminal; one log line per
    /// second otherwise).
    #[arg(long, default_value_t = 5.0)]
    pub status_hz: f64,
    /// Show the run in the terminal's live view (`drivebus monitor`'s widgets, fed from the
    /// run's status) instead of the status line; q stops the run as Ctrl-C does.
    #[arg(long, conflicts_with_all = ["sim_time", "twin", "json"])]
    pub tui: bool,
    /// Sleep to this many microseconds before each cycle deadline, then spin (docs/timing.md).
    #[arg(long, default_value_t = 0)]
    pub spin_margin_us: u64,
    /// SCHED_FIFO priority (1..=99) for the cycle thread (needs privileges; refused = warning).
    #[arg(long)]
    pub fifo_priority: Option<u8>,
    /// Lock the process's memory (mlockall; needs privileges).
    #[arg(long)]
    pub lock_memory: bool,
    /// Pin the cycle thread to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Run the simulated machine through the real drivers on simulated time (deterministic).
    #[arg(long, visible_alias = "devices", conflicts_with_all = ["twin", "config", "iface"])]
    pub sim_time: bool,
    /// Run the digital twin of the paper's comparison.
    #[arg(long, conflicts_with_all = ["config", "iface"])]
    pub twin: bool,
    /// With --twin: time the twin's lift cycles by the start lateness a real-time run measured,
    /// read from that run's report folder (`DIR/metrics.json` of `drivebus run --report DIR`;
    /// its `timing.lateness` percentiles). Without it the twin's cycles run on the grid.
    #[arg(long, value_name = "DIR")]
    pub timing_from: Option<std::path::PathBuf>,
    /// Lift loads `MASTER,SLAVE` in kg, of the twin and of the simulated machine (its `[sim]
    /// load_kg`; the paper's uneven case by default).
    #[arg(long, value_delimiter = ',', num_args = 1, default_value = "60,140")]
    pub load: Vec<f64>,
    /// Noise seed of the twin's simulated sensors and of the simulated machine's effects (its
    /// `[sim] seed`).
    #[arg(long, default_value_t = drivebus_runtime::twin::experiment::EVALUATION_SEED)]
    pub seed: u64,
    /// The simulated machine's physics period, ms (its mock boards and servos integrate on
    /// their own fine grid whatever it is; a longer one wakes the plant less often: `drivebus
    /// fleet sim` runs many machines on one host at 4).
    #[arg(long, default_value_t = 1.0, conflicts_with_all = ["config", "sim_time", "twin"])]
    pub plant_tick_ms: f64,
    /// Run the simulated machine without its CAN bus monitor (the status's bus load is then
    /// not measured): the monitor polls its socket every millisecond, a third of a simulated
    /// machine's CPU (`drivebus fleet sim` runs its machines without it unless asked).
    #[arg(long, conflicts_with_all = ["config", "sim_time", "twin"])]
    pub no_bus_monitor: bool,
    /// The fleet: the machine on a Zenoh session (docs/fleet.md).
    #[command(flatten)]
    pub fleet: fleet::FleetArgs,
}

/// The default run length of the real-time simulated machine, s: one lift cycle of the
/// paper's experiment at full stroke (`forklift::runner::LIFT_CYCLE_S`) and the rectangle.
const LIVE_SIM_DURATION_S: f64 = 24.0;

/// The default run length on simulated time and of the twin, s.
const SIM_DURATION_S: f64 = 30.0;

/// The longest run a `--duration` may ask for, s (a day).
const MAX_DURATION_S: f64 = 86_400.0;

fn duration_s(given: Option<f64>, default: Option<f64>) -> Result<Option<f64>, ToolError> {
    match given {
        None => Ok(default),
        Some(d) if d.is_finite() && d > 0.0 && d <= MAX_DURATION_S => Ok(Some(d)),
        Some(d) => Err(ToolError::Usage(format!(
            "--duration must be in (0, {MAX_DURATION_S}] s, got {d}"
        ))),
    }
}

/// Run the forklift.
pub fn run(args: RunArgs) -> Result<(), ToolError> {
    // Before anything is brought up: a report folder that cannot be written fails now.
    if let Some(dir) = &args.report {
        report::probe_dir(dir)?;
    }
    if args.fleet.enabled() && (args.twin || args.sim_time) {
        return Err(ToolError::Usage(
            "--zenoh-*: the fleet runs on real time (the simulated machine or --config), not with --sim-time or --twin".into(),
        ));
    }
    if let (Some(dir), false) = (&args.timing_from, args.twin) {
        return Err(ToolError::Usage(format!(
            "--timing-from {}: only the twin (--twin) draws its cycle timing from a run's report",
            dir.display()
        )));
    }
    if args.twin {
        let d = duration_s(args.duration, Some(SIM_DURATION_S))?.unwrap_or(SIM_DURATION_S);
        return twin::run(&args, d);
    }
    if !(args.status_hz.is_finite() && args.status_hz > 0.0 && args.status_hz <= 100.0) {
        return Err(ToolError::Usage(format!(
            "--status-hz must be in (0, 100], got {}",
            args.status_hz
        )));
    }
    if args.tui {
        crate::cmd::monitor::terminal::require_terminal()?;
    }
    if args.sim_time {
        let d = duration_s(args.duration, Some(SIM_DURATION_S))?.unwrap_or(SIM_DURATION_S);
        return sim_time::run(&args, d);
    }
    match &args.config {
        Some(path) => {
            let d = duration_s(args.duration, None)?;
            real_time::run_hardware(&args, path, d)
        }
        None => {
            let d = duration_s(args.duration, Some(LIVE_SIM_DURATION_S))?;
            real_time::run_sim(&args, d)
        }
    }
}

/// The heaviest `--load` on a carrier, kg (the config's `[sim] load_kg` bound).
const MAX_LOAD_KG: f64 = 500.0;

/// `--load MASTER,SLAVE`: two masses in 0 ..= 500 kg.
fn loads_kg(args: &RunArgs) -> Result<[f64; 2], ToolError> {
    let [m, s] = args.load.as_slice() else {
        return Err(ToolError::Usage(format!(
            "--load takes two masses MASTER,SLAVE in kg, got {} value(s)",
            args.load.len()
        )));
    };
    for kg in [*m, *s] {
        if !(kg.is_finite() && (0.0..=MAX_LOAD_KG).contains(&kg)) {
            return Err(ToolError::Usage(format!(
                "--load: each mass must be within 0 ..= {MAX_LOAD_KG} kg, got {kg}"
            )));
        }
    }
    Ok([*m, *s])
}

/// The simulated machine's config: `--sim-config FILE`, or the built-in one, with the run's
/// `--load` and `--seed` as its `[sim] load_kg` and `seed`.
fn simulated_config(args: &RunArgs) -> Result<ForkliftConfig, ToolError> {
    let mut config = match &args.sim_config {
        Some(path) => ForkliftConfig::load(path),
        None => builtin_config(),
    }
    .map_err(|e| ToolError::Failed(e.to_string()))?;
    config.sim.load_kg = loads_kg(args)?;
    config.sim.seed = args.seed;
    Ok(config)
}

/// The mission's script (`None` for `--mission none`).
fn mission_script(mission: MissionArg) -> Option<OperatorScript> {
    match mission {
        MissionArg::Drive => Some(Box::new(rectangle_drive)),
        MissionArg::Lift => Some(Box::new(lift_cycle)),
        MissionArg::Both => Some(Box::new(drive_and_lift)),
        MissionArg::None => None,
    }
}

/// The mission's name in the report (`drive`, `lift`, `both`, `none`).
fn mission_name(mission: MissionArg) -> String {
    format!("{mission:?}").to_lowercase()
}

/// What the report says ran.
fn labels(args: &RunArgs, mission: MissionArg) -> RunLabels {
    RunLabels {
        machine: args
            .config
            .as_ref()
            .map_or_else(|| "simulated".to_owned(), |p| p.display().to_string()),
        mission: mission_name(mission),
    }
}

/// CAN frames per second the candump record reserves room for: the built-in machine sends
/// about 4 x 500 encoder estimates (2 ms, docs/odrive.md §2 cmd 0x009), 4 x 500 setpoints and the
/// heartbeats (100 ms) per second.
const RECORD_FRAMES_PER_S: f64 = 4_500.0;

/// Longest stretch of run the candump record holds, s.
const RECORD_MAX_S: f64 = 120.0;

/// Room for the candump record of a run of `duration_s` (bring-up and shutdown included),
/// when `--report` asks for one.
fn record_frames(args: &RunArgs, duration_s: Option<f64>) -> Option<usize> {
    let record_s = duration_s.unwrap_or(RECORD_MAX_S).min(RECORD_MAX_S) + 10.0;
    args.report
        .as_ref()
        .map(|_| (record_s * RECORD_FRAMES_PER_S) as usize)
}

/// The machine on its fleet (Zenoh).
mod fleet;
/// `drivebus run` and `drivebus run --config`: the runner on real time.
mod real_time;
/// The report: text, JSON and files, the same for every device run.
pub(crate) mod report;
/// `drivebus run --sim-time`: the runner on simulated time.
mod sim_time;
/// The live status line and log lines.
pub(crate) mod status_line;
/// `drivebus run --twin`: the digital twin.
mod twin;
