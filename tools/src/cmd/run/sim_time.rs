//! `drivebus run --sim-time` (alias `--devices`): the simulated machine on the runner's
//! simulated clock ([`drivebus_runtime::forklift::runner::SimTime`]): the same drivers, the same
//! RS-422 link (on an in-memory line), the same ODrive ASCII wheel link with `[ascii]` (on
//! in-memory lines) and the same operator gate as on real time, deterministic and as fast as
//! the host allows; the same live output and report.

use std::time::Duration;

use drivebus_runtime::forklift::plant::SimFaults;
use drivebus_runtime::forklift::runner::{RunOptions, SimWheelsRunner};

use super::report::{finish, print_bringup};
use super::status_line::StatusPrinter;
use super::{MissionArg, RunArgs};
use crate::cmd::output::note;
use crate::error::ToolError;

/// Bring up and run the simulated machine for `duration_s` of simulated time, then print (and
/// write) the report.
pub fn run(args: &RunArgs, duration_s: f64) -> Result<(), ToolError> {
    let config = super::simulated_config(args)?;
    let mission = args.mission.unwrap_or(MissionArg::Both);
    if mission == MissionArg::None {
        return Err(ToolError::Usage(
            "--sim-time runs a built-in mission (drive, lift or both): nobody can drive it in simulated time".into(),
        ));
    }
    let wheels = match &config.ascii {
        Some(ascii) => format!(
            "4 mock ODrive axes over ODrive ASCII on {} in-memory lines",
            ascii.ports.len()
        ),
        None => format!(
            "4 mock ODrive axes on virtual CAN bus {}",
            config.can.first().map_or("?", |b| b.interface.as_str())
        ),
    };
    let header = format!(
        "simulated machine on simulated time ({wheels}, 2 mock MR-J4 on an in-memory RS-422 line), mission {}, {duration_s} s",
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
    let mut runner = SimWheelsRunner::simulated_wheels(&config, SimFaults::default(), options)
        .map_err(|e| ToolError::Failed(e.to_string()))?;
    print_bringup(&runner);
    runner.set_sink(Box::new(StatusPrinter::new(args.status_hz)));
    let report = runner.run();
    finish(args, &header, &report)
}
