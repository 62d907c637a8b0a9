//! The cycle at the faster loop rate: setpoint frames per second are the wheel rate, lift
//! output writes per second the lift rate, counted at the devices (frames on the bus heard by
//! another socket, writes seen by the output), not read off the divider.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use drivebus_drivers::can::VirtualBus;
use drivebus_drivers::can::bus::raw_can_id;
use drivebus_drivers::mrj4::io::simulated::SimAnalogOut;
use drivebus_drivers::mrj4::io::{AnalogOut, FastIoError, VoltRange};

use super::*;
use crate::forklift::plant::SimTimePlant;
use crate::forklift::runner::{Devices, Runner, SimTime};

/// A command output that counts the writes reaching it.
struct CountingOut {
    inner: SimAnalogOut,
    writes: Arc<AtomicU64>,
}

impl AnalogOut for CountingOut {
    fn set_volts(&mut self, volts_v: f64) -> Result<f64, FastIoError> {
        self.writes.fetch_add(1, Ordering::Relaxed);
        self.inner.set_volts(volts_v)
    }
    fn range(&self) -> VoltRange {
        self.inner.range()
    }
    fn volts(&self) -> f64 {
        self.inner.volts()
    }
}

/// What one run at `wheel_hz` / `lift_hz` put on the devices, per second: Set_Input_Torque
/// frames of each node, writes of each lift output.
fn device_rates(wheel_hz: f64, lift_hz: f64, duration_s: f64) -> ([f64; 4], [f64; 2]) {
    let mut cfg = config();
    cfg.rates.wheel_loop_hz = wheel_hz;
    cfg.rates.lift_loop_hz = lift_hz;
    let (plant, devices) = SimTimePlant::new(&cfg, SimFaults::default()).expect("plant");
    let devices = Devices::from_plant(devices, &cfg);
    let writes = [(); 2].map(|_| Arc::new(AtomicU64::new(0)));
    let [m, s] = devices.lift_out;
    let outs = [
        CountingOut {
            inner: m,
            writes: Arc::clone(&writes[0]),
        },
        CountingOut {
            inner: s,
            writes: Arc::clone(&writes[1]),
        },
    ];
    let devices = Devices {
        odrive: devices.odrive,
        clock: devices.clock,
        monitor: devices.monitor,
        lift_out: outs,
        lift_in: devices.lift_in,
        line: devices.line,
        medium: devices.medium,
        mrj4: devices.mrj4,
        wheel_link: devices.wheel_link,
    };
    let options = RunOptions {
        record_frames: Some(100_000),
        ..with_mission(Box::new(lift_cycle))
    };
    let mut run = Runner::<SimTime<VirtualBus>, _, _, _>::bring_up(&cfg, plant, devices, options)
        .expect("bring-up");
    for w in &writes {
        w.store(0, Ordering::Relaxed);
    }
    let recorded = |run: &Runner<SimTime<VirtualBus>, _, CountingOut, _>| {
        run.clock()
            .monitor()
            .and_then(|m| m.record())
            .map_or(0, |r| r.frames.len())
    };
    let first_frame = recorded(&run);
    run.run_for(duration_s);
    assert_eq!(run.machine().safety().state(), StopState::Running);
    let record = run
        .clock()
        .monitor()
        .and_then(|m| m.record())
        .expect("record");
    let frames = record.frames.get(first_frame..).unwrap_or(&[]);
    // docs/odrive.md §2: Set_Input_Torque is cmd 0x00E, id = node << 5 | cmd.
    let per_node = [0u32, 1, 2, 3].map(|node| {
        let id = node << 5 | 0x00E;
        frames.iter().filter(|(_, f)| raw_can_id(f) == id).count() as f64 / duration_s
    });
    let per_output = [0, 1].map(|i| writes[i].load(Ordering::Relaxed) as f64 / duration_s);
    (per_node, per_output)
}

#[test]
fn setpoints_go_out_at_the_wheel_rate_and_lift_commands_at_the_lift_rate() {
    // The defaults: wheel 500 Hz, lift 1 kHz (a 1 kHz cycle, the wheel loop every second one).
    let (setpoints, writes) = device_rates(500.0, 1000.0, 2.0);
    assert_eq!(setpoints, [500.0; 4]);
    assert_eq!(writes, [1000.0; 2]);
    // And the other way round: wheel 500 Hz, lift 250 Hz (a 500 Hz cycle).
    let (setpoints, writes) = device_rates(500.0, 250.0, 2.0);
    assert_eq!(setpoints, [500.0; 4]);
    assert_eq!(writes, [250.0; 2]);
}

#[test]
fn the_simulated_run_cycles_at_the_faster_rate_and_runs_each_loop_at_its_own() {
    let mut run = run_with(SimFaults::default(), Box::new(drive_and_lift)).expect("bring-up");
    let mut trace = Vec::new();
    traced(&mut run, 1.0, &mut trace);
    assert_eq!(trace.len(), 1000);
    let wheel = trace.iter().filter(|(_, s)| s.wheel_cycle).count();
    let lift = trace.iter().filter(|(_, s)| s.lift_cycle).count();
    assert_eq!((wheel, lift), (500, 1000));
    let c = run.machine().counts();
    assert_eq!((c.cycles, c.wheel_cycles, c.lift_cycles), (1000, 500, 1000));
}
