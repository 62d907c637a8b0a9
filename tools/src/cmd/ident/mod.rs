//! `drivebus ident wheel|lift`: system identification as the paper did it (issue 12 item 6;
//! [`drivebus_runtime::ident`] has the method). A chirp is driven through the real drivers and
//! the stop machine by the machine's identification session on the one runner, logged
//! synchronously at the loop rate, then the frequency response, the least-squares fit of the
//! paper's model with its spread and fit %, or "not identifiable".
//!
//! - with no `--config`: the simulated machine (the built-in config, or `--sim-config FILE`)
//!   on simulated time (deterministic, faster than real time);
//! - `--config FILE`: the real machine the file names, on real time; Ctrl-C aborts.
//!
//! The excitation is checked against the config's limits before anything is opened or moves;
//! a refusal names the limit (exit 2). A stop during the run aborts it, the partial data are
//! discarded (exit 1). Output: text, or `--json` (`{"schema": 1, "kind": .., "wheels"|"carriers":
//! [{"j_n", "b_n", "fit_pct"}, ..]}`); `--report DIR`: the Bode plots (measured and fitted),
//! `ident.txt`, `ident.json` and `nominal.toml`, the config snippet that sets the identified
//! models as the controllers' nominal models.

mod machine;

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, ValueEnum};
use drivebus_runtime::forklift::config::ForkliftConfig;
use drivebus_runtime::forklift::machine::{IdentAbort, IdentEnd};
use drivebus_runtime::forklift::plant::builtin_config;
use drivebus_runtime::ident::{
    AnalysisSettings, ExcitationSpec, IdentJson, IdentPlan, Identification, Outcome, PlantKind,
    Recorder, analyse_with_latency, report_files, text,
};

use crate::cmd::output::{emit, note, to_json, write_out};
use crate::cmd::run::report::probe_dir;
use crate::error::ToolError;

/// What to identify.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum KindArg {
    /// The four wheels: torque command -> wheel speed, 1 / (J_n s + B_n).
    Wheel,
    /// The two lift carriers: command volts -> motor angle, 1 / (J_n s^2 + B_n s).
    Lift,
}

impl KindArg {
    fn kind(self) -> PlantKind {
        match self {
            KindArg::Wheel => PlantKind::Wheel,
            KindArg::Lift => PlantKind::Lift,
        }
    }
}

/// Arguments of `drivebus ident`.
#[derive(Debug, Args)]
#[command(after_help = "Example:\n  \
drivebus ident lift                            # the simulated machine on simulated time: the paper's 0-10 Hz in 10 s\n\n\
More examples:\n  \
drivebus ident wheel --json                    # 0-30 Hz in 30 s on the four wheels, JSON on stdout\n  \
drivebus ident lift --sim-config my.toml --report out/   # a machine's config on the mocks; Bode plots, nominal.toml\n  \
drivebus ident lift --config forklift.toml --amplitude 1.5   # the real machine (Ctrl-C aborts)")]
pub struct IdentArgs {
    /// Wheel or lift.
    #[arg(value_enum)]
    pub kind: KindArg,
    /// The machine config (TOML): identify the real hardware it names, on real time.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Identify the simulated machine with this config instead of the built-in one (its shape
    /// must be the simulation's), on simulated time.
    #[arg(long, conflicts_with = "config")]
    pub sim_config: Option<PathBuf>,
    /// The chirp's start frequency, Hz (default 0).
    #[arg(long)]
    pub f0_hz: Option<f64>,
    /// The chirp's end frequency, Hz (default: wheel 30, lift 10).
    #[arg(long)]
    pub f1_hz: Option<f64>,
    /// The chirp's length, s (default: wheel 30, lift 10).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// The chirp's amplitude in command units: N m for the wheels (default 0.5), V for the
    /// lift (default 2.5).
    #[arg(long)]
    pub amplitude: Option<f64>,
    /// Lift only: the carriers' position the chirp runs around, mm (default mid-stroke).
    #[arg(long)]
    pub offset_mm: Option<f64>,
    /// Lift only: the bandwidth of the low-gain loop that holds the carriers at the offset, Hz
    /// (default 0.5).
    #[arg(long)]
    pub hold_hz: Option<f64>,
    /// Recording after the chirp ends, s (default 2).
    #[arg(long)]
    pub settle_s: Option<f64>,
    /// Print the result as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the Bode plots, `ident.txt`, `ident.json` and `nominal.toml` into this folder.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// The excitation the arguments ask for: the paper's for the kind, with what was given.
fn spec(args: &IdentArgs) -> Result<ExcitationSpec, ToolError> {
    let mut spec = match args.kind {
        KindArg::Wheel => ExcitationSpec::paper_wheel(),
        KindArg::Lift => ExcitationSpec::paper_lift(),
    };
    if args.kind == KindArg::Wheel && (args.offset_mm.is_some() || args.hold_hz.is_some()) {
        return Err(ToolError::Usage(
            "--offset-mm and --hold-hz are for the lift: the wheels run open loop".into(),
        ));
    }
    let c = &mut spec.chirp;
    c.f0_hz = args.f0_hz.unwrap_or(c.f0_hz);
    c.f1_hz = args.f1_hz.unwrap_or(c.f1_hz);
    c.duration_s = args.duration_s.unwrap_or(c.duration_s);
    c.amplitude = args.amplitude.unwrap_or(c.amplitude);
    if let Some(hold_hz) = args.hold_hz {
        spec.hold_hz = Some(hold_hz);
    }
    spec.settle_s = args.settle_s.unwrap_or(spec.settle_s);
    Ok(spec)
}

/// The plan for `config`, refused (exit 2, naming the limit) before anything moves.
fn plan(args: &IdentArgs, config: &ForkliftConfig) -> Result<IdentPlan, ToolError> {
    let spec = spec(args)?;
    match args.kind {
        KindArg::Wheel => IdentPlan::wheel_from_config(config, spec),
        KindArg::Lift => IdentPlan::lift_from_config(config, spec, args.offset_mm),
    }
    .map_err(|e| {
        ToolError::Usage(format!(
            "{} identification refused before anything moves: {e}",
            args.kind.kind().name()
        ))
    })
}

/// Identify.
pub fn run(args: IdentArgs) -> Result<(), ToolError> {
    if let Some(dir) = &args.report {
        probe_dir(dir)?;
    }
    let started = Instant::now();
    let (plan, end, where_) = match &args.config {
        Some(path) => {
            let config =
                ForkliftConfig::load(path).map_err(|e| ToolError::Failed(e.to_string()))?;
            let plan = plan(&args, &config)?;
            let end = machine::on_hardware(&config, path, &plan)?;
            (plan, end, format!("{} on real time", path.display()))
        }
        None => {
            let config = match &args.sim_config {
                Some(path) => ForkliftConfig::load(path),
                None => builtin_config(),
            }
            .map_err(|e| ToolError::Failed(e.to_string()))?;
            let plan = plan(&args, &config)?;
            let (end, simulated_s) = machine::on_simulated_time(&config, &plan)?;
            (
                plan,
                end,
                format!("the simulated machine, {simulated_s:.1} s of simulated time"),
            )
        }
    };
    let record = completed(end)?;
    let run_s = started.elapsed().as_secs_f64();
    let id = analyse_with_latency(&plan, &record, &AnalysisSettings::default())
        .map_err(|e| ToolError::Failed(format!("identification: {e}")))?;
    let total_s = started.elapsed().as_secs_f64();
    note!(
        "drivebus ident: {} on {where_}: run {run_s:.2} s, analysis {:.2} s (wall clock)",
        plan.kind().name(),
        total_s - run_s
    );
    output(&args, &plan, &id)
}

/// The record of a completed session, or why there is none.
fn completed(end: Option<IdentEnd>) -> Result<Recorder, ToolError> {
    match end {
        Some(IdentEnd::Completed(record)) => Ok(record),
        Some(IdentEnd::Aborted(IdentAbort {
            at_s,
            discarded_cycles,
            reason,
        })) => Err(ToolError::Failed(format!(
            "identification aborted at {at_s:.3} s: {reason}; the axes and amplifiers were made safe by the stop, the partial data ({discarded_cycles} cycles) discarded"
        ))),
        None => Err(ToolError::Failed(
            "identification interrupted before it ended (Ctrl-C): the axes went idle and the amplifiers servo off; the partial data discarded".into(),
        )),
    }
}

/// Text or JSON on stdout, the files of `--report`; exit 1 when a channel is not identifiable.
fn output(args: &IdentArgs, plan: &IdentPlan, id: &Identification) -> Result<(), ToolError> {
    let json = to_json(&IdentJson::from(id))?;
    if let Some(dir) = &args.report {
        let mut files = report_files(plan, id)?;
        files.push(("ident.json".into(), format!("{json}\n")));
        write_out(dir, &files)?;
        note!("drivebus ident: report in {}", dir.display());
    }
    if args.json {
        emit(&format!("{json}\n"))?;
    } else {
        emit(&text(plan, id))?;
    }
    let not = id
        .channels
        .iter()
        .filter(|c| matches!(c.outcome, Outcome::NotIdentifiable(_)))
        .count();
    if not > 0 {
        return Err(ToolError::Failed(format!(
            "{not} of {} {}s not identifiable (see above): no model was made up for them",
            id.channels.len(),
            plan.kind().channel_word()
        )));
    }
    Ok(())
}
