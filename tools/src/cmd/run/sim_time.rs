//! `drivebus run --sim-time` (alias `--devices`): the simulated machine on the runner's
//! simulated clock ([`drivebus_runtime::forklift::runner::SimTime`]): the same drivers, the same
//! RS-422 link (on an in-memory line) and the same operator gate as on real time,
//! deterministic and as fast as the host allows; the same live output and report.

use std::time::Duration;

use drivebus_runtime::forklift::plant::SimFaults;
use drivebus_runtime::forklift::runner::{RunOptions, SimRunner};

use super::report::{finish, print_bringup};
use super::status_line::StatusPrinter;
use super::{MissionArg, RunArgs};
use crate::cmd::output::note;
use crate::error::ToolError;

/// Bring up and run the simulated machine for `duration_s` of simulated time, then print (and
/// write) the report.
pub fn run(args: &RunArgs, duration_s: f64) -> Result<(), ToolError> {
    let config = super::simulated_config(args)?;
    if config.ascii.is_some() {
        return Err(ToolError::Usage(
            "--sim-time runs the wheels on the simulated CAN bus only: this config's wheels run over ODrive ASCII ([ascii]); run it on real time (drop --sim-time), where the mocks answer on pseudo-terminals".into(),
        ));
    }
    let mission = args.mission.unwrap_or(MissionArg::Both);
    if mission == MissionArg::None {
        return Err(ToolError::Usage(
            "--sim-time runs a built-in mission (drive, lift or both): nobody can drive it in simulated time".into(),
        ));
    }
    let interface = config
        .can
        .first()
        .map_or_else(|| "?".to_owned(), |b| b.interface.clone());
    let header = format!(
        "simulated machine on simulated time (4 mock ODrive axes on virtual CAN bus {interface}, 2 mock MR-J4 on an in-memory RS-422 line), mission {}, {duration_s} s",
        super::mission_name(mission)
    );
    note!("drivebus run --sim-time: {header}");
    let options = RunOptions {
        duration: Some(Duration::from_secs_f64(duration_s)),
        status_hz: args.status_hz,
        record_frames: super::record_frames(args, Some(duration_s)),
        labels: super::labels(args, mission),
        mission: super::mission_script(mission),
        ..RunOptions::default()
    };
    let mut runner = SimRunner::simulated(&config, SimFaults::default(), options)
        .map_err(|e| ToolError::Failed(e.to_string()))?;
    print_bringup(&runner);
    runner.set_sink(Box::new(StatusPrinter::new(args.status_hz)));
    let report = runner.run();
    finish(args, &header, &report)
}
