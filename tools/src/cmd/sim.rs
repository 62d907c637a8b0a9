//! `drivebus sim ...`: digital-twin experiments and mock devices.
//!
//! Each experiment is one variant of [`SimCommand`] with its own `Args` struct and `run_*`
//! function; add a variant and a match arm to extend it.
//!
//! `--json` documents (`sim lift`, `sim drive`, and the banner of `sim odrive` / `sim mrj4`)
//! carry `"schema"` and `"document"` (which one it is): docs/json/sim.md.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use drivebus_runtime::control::lift_loop::LiftLoopParams;
use drivebus_runtime::control::sync::{CouplingGains, SyncStrategy};
use drivebus_runtime::forklift::config::ForkliftConfig;
use drivebus_runtime::twin::experiment::Setup;
use drivebus_runtime::twin::{
    self, DriveTwinConfig, Feedback, Measurement, SimSettings, TwinError, experiment, output,
};

use crate::cmd::output::{emit, note, to_json, write_out};
use crate::error::ToolError;

/// The `schema` version of the `sim` JSON documents (docs/json/sim.md).
pub const SCHEMA: u32 = 1;

/// `value` (an object) as the `document` kind of `sim` JSON: `schema` and `document` first.
pub fn sim_document<T: serde::Serialize>(document: &str, value: &T) -> Result<String, ToolError> {
    let inner = serde_json::to_value(value).map_err(|e| ToolError::Failed(format!("JSON: {e}")))?;
    let mut doc = serde_json::Map::new();
    doc.insert("schema".into(), serde_json::json!(SCHEMA));
    doc.insert("document".into(), serde_json::json!(document));
    match inner {
        serde_json::Value::Object(fields) => doc.extend(fields),
        other => {
            doc.insert("value".into(), other);
        }
    }
    to_json(&serde_json::Value::Object(doc))
}

/// The `sim` subcommands.
#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// The lift synchronisation experiment of the paper (Figures 15-19) on the digital twin.
    Lift(LiftArgs),
    /// The wheel velocity experiment of the paper (Figures 7-9) on the digital twin.
    Drive(DriveArgs),
    /// Mock MR-J4 amplifiers on a pseudo-terminal (prints the path it serves).
    Mrj4(crate::cmd::mrj4::SimMrj4Args),
    /// Mock ODrive boards on a CAN interface, or over ASCII on a pseudo-terminal (--serial).
    Odrive(crate::cmd::sim_odrive::SimOdriveArgs),
}

/// Which synchronisation strategy to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StrategyArg {
    /// Both loops follow the target.
    Independent,
    /// The slave follows the master.
    MasterSlave,
    /// The proposed cross-coupled method.
    Proposed,
    /// All three, with the comparison.
    All,
}

/// Which feedback path the lift controllers measure through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FeedbackArg {
    /// The MR-J4's A/B pulse output counted x4 (the paper's myRIO): see --ab-pulses, --ab-delay-us.
    AbOutput,
    /// The motor's own 22-bit encoder count, no delay (idealised).
    Encoder22,
}

/// Whether the simulated machine's effects are on (`[sim.effects]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EffectsArg {
    /// Friction with stick-slip, analog path, cycle jitter, pallet, ... (the defaults).
    On,
    /// The plants are exactly their identified models.
    Off,
    /// Both, one after the other.
    Both,
}

/// Arguments of `drivebus sim lift`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus sim lift --strategy all --load 60,140 --out out/\n  drivebus sim lift --effects off --no-gain-matched\n  drivebus sim lift --sim-config forklift.toml   # its [sim] tables and [gains.lift]"
)]
pub struct LiftArgs {
    /// Strategy to run.
    #[arg(long, value_enum, default_value_t = StrategyArg::All)]
    pub strategy: StrategyArg,
    /// One load case `MASTER,SLAVE` in kg (default: the paper's three: 0,0 / 100,100 / 60,140).
    #[arg(long, value_delimiter = ',', num_args = 1)]
    pub load: Option<Vec<f64>>,
    /// Noise seed.
    #[arg(long, default_value_t = experiment::EVALUATION_SEED)]
    pub seed: u64,
    /// Feedback path of the lift loops.
    #[arg(long, value_enum, default_value_t = FeedbackArg::AbOutput)]
    pub feedback: FeedbackArg,
    /// A/B output pulses per motor revolution (MR-J4-A PA15; counted x4).
    #[arg(long, default_value_t = Feedback::MRJ4_PA15_DEFAULT)]
    pub ab_pulses: u32,
    /// Delay of the A/B pulse output, microseconds (resolved to the 100 us physics step).
    #[arg(long, default_value_t = Feedback::AB_DEFAULT_DELAY_S * 1e6)]
    pub ab_delay_us: f64,
    /// Standard deviation of the encoder-reading noise before quantisation, rad (default: none on
    /// the A/B path, 2e-4 on the 22-bit path).
    #[arg(long)]
    pub noise_rad: Option<f64>,
    /// Coupling gain k1 of the proposed method (default: the tuned value).
    #[arg(long)]
    pub k1: Option<f64>,
    /// Coupling gain k2 of the proposed method (default: the tuned value).
    #[arg(long)]
    pub k2: Option<f64>,
    /// Also repeat the comparison over noise seeds 1..=N and say how often each claim holds.
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Rerun the k1/k2 grid search (on the tuning seed), print it, and use its choice.
    #[arg(long)]
    pub tune: bool,
    /// The simulated machine's effects: on, off (the plants are exactly their models) or both.
    #[arg(long, value_enum, default_value_t = EffectsArg::Both)]
    pub effects: EffectsArg,
    /// Leave out the gain-matched baselines (independent and master-slave with the feedback
    /// scale the proposed coupling gives each carrier).
    #[arg(long)]
    pub no_gain_matched: bool,
    /// A forklift config whose `[sim]` tables (plants, effects), `[gains.lift]` loop design
    /// and k1/k2 the twin uses (default: the built-in simulated machine).
    #[arg(long)]
    pub sim_config: Option<PathBuf>,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write CSV time series and SVG plots into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Which drive trajectory to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TrajectoryArg {
    /// The rectangle of Figure 7.
    Rectangle,
}

/// Arguments of `drivebus sim drive`.
#[derive(Debug, Args)]
#[command(after_help = "Example:\n  drivebus sim drive --trajectory rectangle --json")]
pub struct DriveArgs {
    /// The trajectory.
    #[arg(long, value_enum, default_value_t = TrajectoryArg::Rectangle)]
    pub trajectory: TrajectoryArg,
    /// Noise seed.
    #[arg(long, default_value_t = experiment::EVALUATION_SEED)]
    pub seed: u64,
    /// The simulated machine's effects: on or off (the wheels are exactly their models, no
    /// rolling resistance, no speed-estimate noise).
    #[arg(long, value_enum, default_value_t = EffectsArg::On)]
    pub effects: EffectsArg,
    /// A forklift config whose `[sim]` tables the twin uses.
    #[arg(long)]
    pub sim_config: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write CSV time series and SVG plots into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Run a `sim` subcommand.
pub fn run(cmd: SimCommand) -> Result<(), ToolError> {
    match cmd {
        SimCommand::Lift(args) => run_lift(&args),
        SimCommand::Drive(args) => run_drive(&args),
        SimCommand::Mrj4(args) => crate::cmd::mrj4::run_sim(args),
        SimCommand::Odrive(args) => crate::cmd::sim_odrive::run(args),
    }
}

fn failed(e: TwinError) -> ToolError {
    ToolError::Failed(e.to_string())
}

fn slug(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

fn measurement(args: &LiftArgs) -> Measurement {
    let mut m = Measurement::with_default_noise(match args.feedback {
        FeedbackArg::AbOutput => Feedback::AbOutput {
            pulses_per_rev: args.ab_pulses,
            delay_s: args.ab_delay_us / 1e6,
        },
        FeedbackArg::Encoder22 => Feedback::MotorEncoder22Bit,
    });
    if let Some(n) = args.noise_rad {
        m.noise_rad = n;
    }
    m
}

/// What `--sim-config` gives the twin: its `[sim]` tables, its lift loop design and k1/k2.
struct SimConfig {
    sim: SimSettings,
    loop_params: Option<LiftLoopParams>,
    gains: Option<(f64, f64)>,
}

/// The settings of `--sim-config`, or the built-in simulated machine's.
fn sim_setup(path: Option<&PathBuf>) -> Result<SimConfig, ToolError> {
    match path {
        None => Ok(SimConfig {
            sim: SimSettings::paper_machine(),
            loop_params: None,
            gains: None,
        }),
        Some(p) => {
            let c = ForkliftConfig::load(p).map_err(|e| ToolError::Usage(e.to_string()))?;
            let mut lp = c.lift_loop_params();
            lp.period_s = 1e-3;
            Ok(SimConfig {
                sim: c.sim.clone(),
                loop_params: Some(lp),
                gains: Some((c.gains.lift.k1, c.gains.lift.k2)),
            })
        }
    }
}

fn run_lift(args: &LiftArgs) -> Result<(), ToolError> {
    let meas = measurement(args);
    let SimConfig {
        sim,
        loop_params,
        gains: config_gains,
    } = sim_setup(args.sim_config.as_ref())?;
    let mut setup = Setup::with_measurement(meas);
    setup.sim = sim;
    if let Some(lp) = loop_params {
        setup.loop_params = lp;
    }
    let effects: Vec<bool> = match args.effects {
        EffectsArg::On => vec![true],
        EffectsArg::Off => vec![false],
        EffectsArg::Both => vec![true, false],
    };
    let (default_k1, default_k2) =
        config_gains.unwrap_or((experiment::TUNED_K1, experiment::TUNED_K2));
    let (mut k1, mut k2) = (args.k1.unwrap_or(default_k1), args.k2.unwrap_or(default_k2));
    let mut tune_json = None;
    if args.tune {
        let grid = experiment::default_grid();
        let tune_setup = setup.clone().effects(effects[0]);
        let t =
            experiment::tune(&grid, &grid, experiment::TUNING_SEED, &tune_setup).map_err(failed)?;
        let best = t
            .best
            .ok_or_else(|| ToolError::Failed("tuning: no admissible grid point".into()))?;
        (k1, k2) = (best.k1, best.k2);
        if args.json {
            tune_json = Some(t);
        } else {
            emit(&t.to_text())?;
        }
    }
    let gains = CouplingGains::new(k1, k2).map_err(|e| ToolError::Usage(e.to_string()))?;
    let all = experiment::strategies(gains);
    let strategies: Vec<SyncStrategy> = match args.strategy {
        StrategyArg::Independent => vec![all[0]],
        StrategyArg::MasterSlave => vec![all[1]],
        StrategyArg::Proposed => vec![all[2]],
        StrategyArg::All => all.to_vec(),
    };
    let custom;
    let cases: &[experiment::LoadCase] = match &args.load {
        None => &experiment::PAPER_CASES,
        Some(v) => {
            let [m, s] = v.as_slice() else {
                return Err(ToolError::Usage(format!(
                    "--load wants MASTER,SLAVE in kg, got {} values",
                    v.len()
                )));
            };
            custom = [experiment::LoadCase {
                name: "custom load",
                loads_kg: [*m, *s],
                paper_sync_um: None,
            }];
            &custom
        }
    };
    let mut tables = Vec::new();
    for on in &effects {
        let s = setup.clone().effects(*on);
        let table =
            experiment::lift_table_with(&strategies, cases, args.seed, &s, !args.no_gain_matched)
                .map_err(failed)?;
        if !args.json {
            emit(&table.to_text())?;
        }
        tables.push(table);
    }
    if args.json {
        #[derive(serde::Serialize)]
        struct Out<'a> {
            tuning: Option<experiment::TuneResult>,
            tables: &'a [experiment::LiftTable],
        }
        emit(&format!(
            "{}\n",
            sim_document(
                "lift",
                &Out {
                    tuning: tune_json,
                    tables: &tables
                }
            )?
        ))?;
    }
    if let Some(n) = args.seeds {
        let seeds: Vec<u64> = (1..=n).collect();
        for on in &effects {
            let s = setup.clone().effects(*on);
            let sweep = experiment::seed_sweep(&strategies, cases, &seeds, &s).map_err(failed)?;
            if args.json {
                emit(&format!("{}\n", sim_document("lift_seed_sweep", &sweep)?))?;
            } else {
                emit(&sweep.to_text())?;
            }
        }
    }
    if let Some(dir) = &args.out {
        let mut files = Vec::new();
        for on in &effects {
            let s = setup.clone().effects(*on);
            let tag = if *on { "effects" } else { "exact" };
            for case in cases {
                for st in &strategies {
                    let cfg = experiment::case_config(*st, case, args.seed, &s, [1.0; 2])
                        .map_err(failed)?;
                    let mut r = twin::run(Some(&cfg), None, cfg.reference.duration_s(), true)
                        .map_err(failed)?;
                    let samples = r
                        .state
                        .lift
                        .as_mut()
                        .map(|l| l.take_samples())
                        .unwrap_or_default();
                    let name = format!("lift_{tag}_{}_{}", slug(case.name), slug(st.name()));
                    files.push((format!("{name}.csv"), output::lift_csv(&samples)));
                    files.extend(output::lift_plots(&name, &samples)?);
                }
            }
        }
        write_out(dir, &files)?;
        note!("wrote {} files to {}", files.len(), dir.display());
    }
    Ok(())
}

fn run_drive(args: &DriveArgs) -> Result<(), ToolError> {
    let TrajectoryArg::Rectangle = args.trajectory;
    let mut cfg = DriveTwinConfig::experiment(args.seed).map_err(failed)?;
    cfg.sim = sim_setup(args.sim_config.as_ref())?.sim;
    cfg.sim.effects.enabled = match args.effects {
        EffectsArg::On => true,
        EffectsArg::Off => false,
        EffectsArg::Both => {
            return Err(ToolError::Usage(
                "sim drive runs one plant: --effects on or off".into(),
            ));
        }
    };
    let duration = cfg.path.duration_s() + 1.0;
    let mut r = twin::run(None, Some(&cfg), duration, args.out.is_some()).map_err(failed)?;
    let Some(part) = r.state.drive.as_mut() else {
        return Err(ToolError::Failed(
            "drive part missing from the twin run".into(),
        ));
    };
    let m = part.metrics();
    if args.json {
        emit(&format!("{}\n", sim_document("drive", &m)?))?;
    } else {
        use std::fmt::Write as _;
        let mut t = String::new();
        let _ = writeln!(
            t,
            "wheel experiment (twin, rectangle {duration:.1} s, seed {}, effects {})",
            args.seed,
            if cfg.sim.effects.enabled { "on" } else { "off" }
        );
        let _ = writeln!(
            t,
            "body velocity error from the encoders (the paper's measure): mean {:.2} mm/s, max {:.2} mm/s (paper: mean below 20 mm/s)",
            m.mean_velocity_error_m_s * 1e3,
            m.max_velocity_error_m_s * 1e3
        );
        let _ = writeln!(
            t,
            "true body velocity error: mean {:.2} mm/s, max {:.2} mm/s",
            m.mean_true_velocity_error_m_s * 1e3,
            m.max_true_velocity_error_m_s * 1e3
        );
        let _ = writeln!(
            t,
            "path error of the true body: mean {:.3} mm, max {:.3} mm; final position error {:.3} mm",
            m.mean_path_error_m * 1e3,
            m.max_path_error_m * 1e3,
            m.final_position_error_m * 1e3
        );
        let _ = writeln!(
            t,
            "odometry (measured speeds integrated) against the true body: max {:.3} mm, at the end {:.3} mm",
            m.max_odometry_error_m * 1e3,
            m.final_odometry_error_m * 1e3
        );
        for (i, n) in ["FL", "FR", "RL", "RR"].iter().enumerate() {
            let _ = writeln!(
                t,
                "wheel {n}: speed error mean {:.4} rad/s, max {:.4} rad/s",
                m.mean_wheel_error_rad_s[i], m.max_wheel_error_rad_s[i]
            );
        }
        emit(&t)?;
    }
    if let Some(dir) = &args.out {
        let samples = part.take_samples();
        let mut files = vec![(
            "drive_rectangle.csv".to_string(),
            output::drive_csv(&samples),
        )];
        files.extend(output::drive_plots(&samples)?);
        write_out(dir, &files)?;
        note!("wrote {} files to {}", files.len(), dir.display());
    }
    Ok(())
}
