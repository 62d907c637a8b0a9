//! The machine at the machine level: the one runner on simulated time over the simulated plant
//! (mock ODrive boards on a virtual bus, mock MR-J4 amplifiers behind the real RS-422 link and
//! slow side), driven cycle by cycle, with lift encoder inputs that a test can make fail, freeze
//! or slip.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use drivebus_drivers::can::{CanBus, Filter, VirtualBus, VirtualSocket};
use drivebus_drivers::mrj4::io::simulated::{SimAnalogOut, SimEncoderIn};
use drivebus_drivers::mrj4::io::{EncoderIn, EncoderScaling, FastIoError};
use drivebus_protocol::odrive::can::Cmd;

use crate::forklift::config::ForkliftConfig;
use crate::forklift::machine::{CycleSnapshot, Machine};
use crate::forklift::plant::{SimFaults, SimTimePlant};
use crate::forklift::runner::{Devices, RunClock, RunOptions, Runner, SimTime};
use crate::operator::{Commands, LinkCounts, OperatorIntent};
use crate::safety::{SafetyEvent, StopRecord};

/// What a lift encoder input does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) enum EncoderMode {
    /// Reads the amplifier's A/B count.
    #[default]
    Normal,
    /// Every read fails (a counter device that stopped answering).
    Failing,
    /// Reads the count it had when frozen (a broken A/B cable).
    Frozen(Option<i64>),
    /// Reads the count plus this offset (a miscount: the carrier seems elsewhere).
    Offset(i64),
}

/// The test's handle on one lift encoder input.
#[derive(Debug, Clone, Default)]
pub(super) struct EncoderFault(Arc<Mutex<EncoderMode>>);

impl EncoderFault {
    /// Make the input behave as `mode` from now on.
    pub(super) fn set(&self, mode: EncoderMode) {
        *self.0.lock().expect("encoder mode") = mode;
    }
}

/// A simulated lift encoder input with a fault switch.
#[derive(Debug)]
pub(super) struct FaultyEncoder {
    inner: SimEncoderIn,
    fault: EncoderFault,
}

impl EncoderIn for FaultyEncoder {
    fn read_counts(&mut self) -> Result<i64, FastIoError> {
        let count = self.inner.read_counts()?;
        let mut mode = self.fault.0.lock().expect("encoder mode");
        match &mut *mode {
            EncoderMode::Normal => Ok(count),
            EncoderMode::Failing => Err(FastIoError::Sysfs {
                path: std::path::Path::new("/sys/bus/counter/devices/counter0/count0/count").into(),
                source: std::io::Error::from_raw_os_error(libc::ENODEV),
            }),
            EncoderMode::Frozen(held) => Ok(*held.get_or_insert(count)),
            EncoderMode::Offset(n) => Ok(count + *n),
        }
    }
    fn scaling(&self) -> &EncoderScaling {
        self.inner.scaling()
    }
}

/// The runner of the rig: simulated time, the virtual bus, faulty encoders.
type RigRunner = Runner<SimTime<VirtualBus>, VirtualSocket, SimAnalogOut, FaultyEncoder>;

/// The machine under test on its plant.
pub(super) struct Rig {
    run: RigRunner,
    /// The lift encoder inputs' fault switches (master, slave).
    pub(super) encoders: [EncoderFault; 2],
    /// Every cycle so far: time since the start, s, and the snapshot.
    pub(super) trace: Vec<(f64, CycleSnapshot)>,
}

impl Rig {
    /// The plant and machine for `config`, brought up through the real drivers and the slow
    /// side by the runner on simulated time.
    pub(super) fn new(config: &ForkliftConfig) -> Self {
        let (plant, devices) = SimTimePlant::new(config, SimFaults::default()).expect("plant");
        let Devices {
            odrive,
            clock,
            monitor,
            lift_out,
            lift_in,
            line,
            medium,
            mrj4,
            wheel_link,
        } = Devices::from_plant(devices, config);
        let encoders = [EncoderFault::default(), EncoderFault::default()];
        let [master, slave] = lift_in;
        let lift_in = [
            FaultyEncoder {
                inner: master,
                fault: encoders[0].clone(),
            },
            FaultyEncoder {
                inner: slave,
                fault: encoders[1].clone(),
            },
        ];
        let devices = Devices {
            odrive,
            clock,
            monitor,
            lift_out,
            lift_in,
            line,
            medium,
            mrj4,
            wheel_link,
        };
        let run = RigRunner::bring_up(config, plant, devices, RunOptions::default()).expect("up");
        Self {
            run,
            encoders,
            trace: Vec::new(),
        }
    }

    /// The machine.
    pub(super) fn machine(&self) -> &Machine<VirtualSocket, SimAnalogOut, FaultyEncoder> {
        self.run.machine()
    }

    /// The machine, mutable.
    pub(super) fn machine_mut(
        &mut self,
    ) -> &mut Machine<VirtualSocket, SimAnalogOut, FaultyEncoder> {
        self.run.machine_mut()
    }

    /// The plant.
    pub(super) fn sim(&self) -> &SimTimePlant<VirtualBus> {
        self.run.plant()
    }

    /// The plant, for fault injection.
    pub(super) fn sim_mut(&mut self) -> &mut SimTimePlant<VirtualBus> {
        self.run.plant_mut()
    }

    /// Time since the start of the last cycle run, s.
    pub(super) fn t_s(&self) -> f64 {
        self.trace.last().map_or(0.0, |(t, _)| *t)
    }

    /// The drivers' clock at the last cycle, s.
    pub(super) fn now_s(&self) -> f64 {
        self.machine().last().at_s
    }

    /// Run `duration_s` of cycles with `script` as the operator (it sends every 50 ms).
    pub(super) fn run(
        &mut self,
        duration_s: f64,
        mut script: impl FnMut(f64) -> OperatorIntent + Send + 'static,
    ) {
        self.run
            .set_mission(Some(Box::new(move |t| Some(script(t)))));
        let trace = &mut self.trace;
        self.run.run_observed(duration_s, |_, t_s, snap| {
            trace.push((t_s, *snap));
            true
        });
    }

    /// Run `duration_s` of cycles with the operator silent (no datagram reaches the gate).
    pub(super) fn run_without_operator(&mut self, duration_s: f64) {
        self.run.set_mission(None);
        let trace = &mut self.trace;
        self.run.run_observed(duration_s, |_, t_s, snap| {
            trace.push((t_s, *snap));
            true
        });
    }

    /// Run `duration_s` of cycles with `script` as the operator while `junk_per_cycle` datagrams
    /// from `junk` (called with a running count) go through the operator gate before every
    /// cycle; the link's counts at the end.
    pub(super) fn run_flooded(
        &mut self,
        duration_s: f64,
        junk_per_cycle: u64,
        mut junk: impl FnMut(u64) -> Vec<u8>,
        mut script: impl FnMut(f64) -> OperatorIntent + Send + 'static,
    ) -> LinkCounts {
        self.run
            .set_mission(Some(Box::new(move |t| Some(script(t)))));
        let end_s = self.run.next_cycle_s() + duration_s;
        let mut n = 0;
        while self.run.next_cycle_s() < end_s {
            for _ in 0..junk_per_cycle {
                // Every drop is counted by the gate; none may reach the machine.
                let _ = self.run.operator_datagram(&junk(n));
                n += 1;
            }
            let t_s = self.run.next_cycle_s();
            let snap = self.run.step();
            self.trace.push((t_s, snap));
        }
        self.run.clock().link_counts()
    }

    /// A freeze of the whole process for `freeze_s` (the plant's devices stopped too): the
    /// clock jumps, nothing is stepped or sent, and the next cycle starts `freeze_s` late;
    /// `scheduled`: the schedule's account of that lateness reaches the machine.
    pub(super) fn late_cycle(&mut self, freeze_s: f64, scheduled: bool) -> CycleSnapshot {
        let snap = self
            .run
            .frozen_step(Duration::from_secs_f64(freeze_s), scheduled);
        let t_s = self.run.next_cycle_s() - 1.0 / self.run.machine().params().cycle_hz;
        self.trace.push((t_s, snap));
        snap
    }

    /// The driver stops receiving node `node`'s encoder estimates (its heartbeats still come).
    pub(super) fn drop_encoder_estimates(&mut self, node: u8) {
        let id = u16::from(node) << 5 | u16::from(Cmd::GetEncoderEstimates.id());
        self.machine_mut()
            .odrive_mut()
            .bus_mut()
            .set_filters(&[Filter::standard(id, 0x7FF).inverted()])
            .expect("filters");
    }

    /// The safety events so far, with their times since the start.
    pub(super) fn events(&self) -> Vec<(f64, SafetyEvent)> {
        self.trace
            .iter()
            .filter_map(|(t, s)| s.event.map(|e| (*t, e)))
            .collect()
    }

    /// The first stop entered, with its time since the start.
    pub(super) fn first_stop(&self) -> Option<(f64, StopRecord)> {
        self.events().into_iter().find_map(|(t, e)| match e {
            SafetyEvent::Stopped(r) => Some((t, r)),
            _ => None,
        })
    }
}

/// The operator enables and asks for `vx_m_s` forward and the lift at `lift_mm`.
pub(super) fn drive(vx_m_s: f32, lift_mm: f32) -> OperatorIntent {
    OperatorIntent {
        vx_m_s,
        vy_m_s: 0.0,
        w_rad_s: 0.0,
        lift_target_mm: lift_mm,
        commands: Commands {
            estop: false,
            reset: false,
            enable: true,
        },
    }
}
