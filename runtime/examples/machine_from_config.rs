//! A whole machine from its config: load and check the TOML, bring every device up, run cycles.
//!
//! ```sh
//! cargo run -p drivebus-runtime --example machine_from_config                         # simulated plant
//! DRIVEBUS_HARDWARE=1 cargo run -p drivebus-runtime --example machine_from_config -- my-forklift.toml
//! ```
//!
//! The config defaults to `tools/examples/forklift.toml` (the commented example of a real
//! machine). Without `DRIVEBUS_HARDWARE` it runs on the simulated plant that machine's shape
//! has (mock ODrives on a virtual CAN bus, mock MR-J4s on an in-memory RS-422 line, simulated
//! lift I/O) on simulated time: 4 s of the rectangle drive, deterministic. With
//! `DRIVEBUS_HARDWARE=1` it opens the devices the config names (CAN interface, RS-422 adapter,
//! DAC and counters) and runs on real time for 10 s while `drivebus teleop` drives it; the
//! same runner, the same bring-up checks, the same report.

use std::path::PathBuf;
use std::time::Duration;

use drivebus_runtime::forklift::hardware::{self, HardwareOptions};
use drivebus_runtime::forklift::plant::SimFaults;
use drivebus_runtime::forklift::runner::{
    Devices, QuietSink, RealTime, RunOptions, RunReport, Runner, SimRunner, rectangle_drive,
};
use drivebus_runtime::forklift::{ForkliftConfig, builtin_config};

type Error = Box<dyn std::error::Error>;

fn main() -> Result<(), Error> {
    let path = std::env::args_os().nth(1).map_or_else(
        || {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../tools/examples/forklift.toml"
            ))
        },
        PathBuf::from,
    );
    // Load and check: every value against its range, the CAN bus budget, the detection bounds.
    // A refusal is one line naming the file, the line, the key and the allowed range.
    let mut config = ForkliftConfig::load(&path)?;
    println!(
        "{}: {} wheel axes on {}, {} lift stations on {}, cycle {} Hz",
        path.display(),
        config.can.iter().map(|b| b.nodes.len()).sum::<usize>(),
        config.can.first().map_or("?", |b| b.interface.as_str()),
        config.serial.stations.len(),
        config.serial.port.display(),
        config.rates.wheel_loop_hz.max(config.rates.lift_loop_hz),
    );

    let report = if std::env::var_os("DRIVEBUS_HARDWARE").is_some() {
        // The real machine: open what the config names, bring it up (every axis to closed loop,
        // every station checked) and run the cycle on its own thread until the duration ends.
        let options = HardwareOptions::for_config(&config);
        let hw = hardware::open(&config, &options)?;
        let devices = Devices::from_hardware(hw, &config, options.mrj4.clone())?;
        let run = RunOptions {
            duration: Some(Duration::from_secs(10)),
            ..RunOptions::default()
        };
        let runner = Runner::<RealTime, _, _, _>::bring_up(&config, devices, run)?;
        println!("up; operator link on {}", runner.operator_socket());
        runner.run(Box::new(QuietSink))?
    } else {
        // The operator key file of a real machine is not in the repository: the simulation
        // takes the built-in simulated machine's operator settings (a demo key, loopback).
        config.operator = builtin_config()?.operator;
        let run = RunOptions {
            duration: Some(Duration::from_secs(4)),
            mission: Some(Box::new(rectangle_drive)),
            ..RunOptions::default()
        };
        let mut runner = SimRunner::simulated(&config, SimFaults::default(), run)?;
        for axis in &runner.bringup().axes {
            println!("  axis {}: {}", axis.node, axis.axis_state);
        }
        // Step the machine's cycles yourself, looking at each one's snapshot...
        for _ in 0..4 {
            runner.run_for(0.5);
            let s = runner.step();
            println!(
                "  t {:5.2} s  {:?}  wheels {:+.2} {:+.2} {:+.2} {:+.2} rad/s  lift {:.3} {:.3} mm",
                s.at_s,
                s.state,
                s.wheel_speed_rad_s[0],
                s.wheel_speed_rad_s[1],
                s.wheel_speed_rad_s[2],
                s.wheel_speed_rad_s[3],
                s.lift_mm[0],
                s.lift_mm[1],
            );
        }
        // ...then run to the end of the duration and shut down (axes IDLE, servo off).
        runner.run()
    };
    print_report(&report)
}

/// The figures every run reports, whatever its clock and devices.
fn print_report(report: &RunReport) -> Result<(), Error> {
    let c = &report.counts;
    let o = &report.odometry;
    println!(
        "{} cycles at {:.0} Hz ({}), {} operator commands, {} receive errors",
        c.cycles, c.cycle_hz, report.clock, c.operator_commands, c.rx_errors
    );
    println!(
        "odometry: path {:.3} m, end at x {:.3} m, y {:.3} m; safety at the end: {}",
        o.path_m, o.x_m, o.y_m, report.final_state.safety
    );
    if !report.bringup.ok || c.cycles == 0 {
        return Err("the machine did not come up and run".into());
    }
    Ok(())
}
