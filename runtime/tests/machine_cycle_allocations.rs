//! The machine's control cycle allocates nothing and logs nothing once running (docs/architecture.md "Where a cycle
//! starts and ends" of one control cycle"): a counting global allocator and a counting log subscriber
//! around the runner's cycle task (`Machine::cycle` and the account and hand-over after it) on
//! the simulated machine on simulated time, in plain running, through an emergency
//! stop, the reset press (Clear_Errors, amplifier alarm reset), the enable that re-arms the axes
//! and the lift servo hand-over, and with bad traffic on the bus during the counted cycles
//! (undecodable frames, frames from unknown nodes, a second device answering for a configured
//! node id, bus error frames) written by a second socket on the virtual bus.

use drivebus_alloc_count::CountingLog;
use drivebus_drivers::can::{CanBus, ErrorClass, ErrorFrame, VirtualBus, VirtualSocket};
use drivebus_protocol::CanFrame;
use drivebus_protocol::frame::new_extended;
use drivebus_protocol::odrive::can::{AxisError05, AxisState, Codec, Dialect, Message, NodeId};
use drivebus_runtime::forklift::machine::CycleSnapshot;
use drivebus_runtime::forklift::plant::{SimFaults, builtin_config};
use drivebus_runtime::forklift::runner::{
    DRIVER_EVENTS_PER_KIND, OperatorScript, RunOptions, SimRunner, drive_and_lift, rectangle_drive,
};
use drivebus_runtime::operator::OperatorIntent;
use drivebus_runtime::safety::StopState;

#[global_allocator]
static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;

/// A second device on the bus writing bad traffic, some every cycle.
struct BadTraffic {
    bus: VirtualBus,
    socket: VirtualSocket,
    codec: Codec,
    /// Also answer for configured node 1 (heartbeats much faster than its period).
    conflict: bool,
    sent: u64,
}

impl BadTraffic {
    fn new(bus: &VirtualBus, conflict: bool) -> Self {
        let mut socket = bus.socket();
        // It only writes: a queue of what it never reads would grow in the machine's sends.
        socket.set_filters(&[]).expect("no filters");
        Self {
            bus: bus.clone(),
            socket,
            codec: Codec::new(Dialect::V05),
            conflict,
            sent: 0,
        }
    }

    fn heartbeat(&self, node: u8, state: AxisState) -> CanFrame {
        let msg = Message::Heartbeat05 {
            axis_error: AxisError05::empty(),
            axis_state: state,
            motor_error_flag: false,
            encoder_error_flag: false,
            controller_error_flag: false,
            trajectory_done: true,
        };
        let node = NodeId::new(node).expect("node id");
        self.codec.encode(node, &msg).expect("heartbeat encodes")
    }

    /// Before the counted cycles: a burst of error frames, which every socket on the bus hears,
    /// so that the in-process bus's receive queues (which grow on demand, unlike a kernel
    /// socket's buffer) have room for the traffic to come.
    fn size_queues(&self) {
        for _ in 0..64 {
            self.bus
                .inject_error(ErrorFrame::new(ErrorClass::CONTROLLER, [0; 8]));
        }
    }

    fn send(&mut self, frame: &CanFrame) {
        self.socket.try_send(frame).expect("bad traffic sent");
        self.sent += 1;
    }

    /// Cycle `i`'s share: every cycle one undecodable frame (a heartbeat with 3 bytes, one with
    /// an axis state no firmware has, or a 29-bit id, each from an id not seen before) and one
    /// valid heartbeat from an unknown node (10..=62); every 20 ms a second heartbeat for node 1
    /// (a node-id conflict: 5 times its period); every 100 ms a bus error frame (RX warning).
    fn cycle(&mut self, i: u32) {
        let n = u8::try_from(i % 53).expect("small") + 10;
        let bad = match i % 3 {
            0 => CanFrame::new_standard(u16::from(n) << 5 | 0x01, &[0, 0, 0]),
            1 => {
                CanFrame::new_standard(u16::from(n % 64) << 5 | 0x01, &[0, 0, 0, 0, 0xEE, 0, 0, 0])
            }
            _ => new_extended(0x0100_0000 + i, &[0; 8]),
        }
        .expect("a frame");
        self.send(&bad);
        let unknown = self.heartbeat(n, AxisState::Idle);
        self.send(&unknown);
        if self.conflict && i.is_multiple_of(20) {
            let twin = self.heartbeat(1, AxisState::ClosedLoopControl);
            self.send(&twin);
        }
        if i.is_multiple_of(100) {
            self.bus.inject_error(ErrorFrame::new(
                ErrorClass::CONTROLLER,
                [0, 0x04, 0, 0, 0, 0, 0, 0],
            ));
            self.sent += 1;
        }
    }
}

/// The first cycle counted: the first cycles may size queues once.
const COUNT_FROM: u32 = 500;

/// The simulated machine on simulated time with `mission` as its operator.
fn runner(mission: OperatorScript) -> SimRunner {
    let config = builtin_config().expect("config");
    let options = RunOptions {
        mission: Some(mission),
        ..RunOptions::default()
    };
    SimRunner::simulated(&config, SimFaults::default(), options).expect("up")
}

/// Run `cycles` cycles of the runner on simulated time (1 ms each, the machine's cycle rate:
/// the plant, the slow side and the mission's operator move before each cycle, outside the
/// count); `traffic` (if any) sizes the bus's queues at cycle 100 and writes from the first
/// counted cycle on (every first sight of an id, a node or a kind is then in the counted
/// cycles). `each` sees every snapshot. Returns the allocations counted around the cycle task
/// (the machine's cycle and its account and hand-over) from [`COUNT_FROM`] on.
fn run_counted(
    run: &mut SimRunner,
    cycles: u32,
    mut traffic: Option<&mut BadTraffic>,
    mut each: impl FnMut(u32, &CycleSnapshot),
) -> (u64, u64) {
    let (mut allocations, mut logs) = (0, 0);
    for i in 0..cycles {
        if let Some(t) = traffic.as_deref_mut() {
            if i == 100 {
                t.size_queues();
            }
            if i >= COUNT_FROM {
                t.cycle(i);
            }
        }
        let (mut n, mut k) = (0, 0);
        let snap = run.step_wrapped(|cycle| {
            let m = drivebus_alloc_count::measure(cycle);
            (n, k) = (m.allocations, m.log_events);
            m.value
        });
        logs += k;
        if i >= COUNT_FROM {
            allocations += n;
        }
        each(i, &snap);
    }
    (allocations, logs)
}

#[test]
fn the_running_cycle_does_not_allocate() {
    let _log = tracing::subscriber::set_default(CountingLog);
    // The counters count.
    let m = drivebus_alloc_count::measure(|| vec![1u8; 3]);
    assert_eq!((m.value.len(), m.allocations), (3, 1));
    let m = drivebus_alloc_count::measure(|| tracing::warn!("counted"));
    assert_eq!(m.log_events, 1);
    let mut run = runner(Box::new(rectangle_drive));
    let (allocations, logs) = run_counted(&mut run, 2000, None, |_, _| {});
    let last = run.machine().last();
    assert_eq!(last.state, Some(StopState::Running));
    assert!(last.lift_ready);
    assert!(last.wheel_speed_rad_s.iter().any(|w| w.abs() > 1.0));
    assert_eq!(
        (allocations, logs),
        (0, 0),
        "(allocations, log events) in 1500 running cycles"
    );
}

#[test]
fn the_cycle_neither_allocates_nor_logs_with_bad_traffic_on_the_bus() {
    let _log = tracing::subscriber::set_default(CountingLog);
    let mut run = runner(Box::new(rectangle_drive));
    let mut traffic = BadTraffic::new(run.plant().medium(), true);
    let (allocations, logs) = run_counted(&mut run, 2000, Some(&mut traffic), |_, _| {});
    // The traffic reached the receive loop (before the counted cycles the bus carried only the
    // devices' own frames and the 64 error frames that sized the queues) ...
    let rx = run.machine().counts().receive;
    assert!(traffic.sent >= 3000, "{}", traffic.sent);
    assert_eq!(rx.bad_frames, 1500, "{rx:?}");
    assert_eq!(rx.unknown_node_frames, 1500, "{rx:?}");
    assert_eq!(rx.error_frames, 64 + 15, "{rx:?}");
    // ... and the machine ran through it ...
    let last = run.machine().last();
    assert_eq!(last.state, Some(StopState::Running));
    assert!(last.wheel_speed_rad_s.iter().any(|w| w.abs() > 1.0));
    assert_eq!(
        (allocations, logs),
        (0, 0),
        "(allocations, log events) in 1500 cycles with bad traffic on the bus"
    );
    // ... while the drivers' events reached the run's events (the first of each kind in
    // detail: a second device answering for node 1, undecodable frames, an unconfigured node,
    // error frames) and its report (every one counted).
    let report = run.finish();
    let shown = |what: &str| {
        report
            .events
            .iter()
            .filter(|e| e.source == "can" && e.event.contains(what))
            .count() as u64
    };
    assert!(
        shown("two devices with one node id") >= 1,
        "{:?}",
        report.events
    );
    assert_eq!(shown("undecodable frame"), DRIVER_EVENTS_PER_KIND);
    assert_eq!(
        shown("from a node not configured on this bus"),
        DRIVER_EVENTS_PER_KIND
    );
    assert_eq!(shown("bus error frame"), DRIVER_EVENTS_PER_KIND);
    let d = report.bus.driver;
    assert_eq!(d.receive.bad_frames, 1500, "{d:?}");
    assert_eq!(d.receive.unknown_nodes, 53, "{d:?}");
    assert_eq!(d.events_shown, shown(""), "{d:?}");
    assert_eq!(report.counts.events_dropped, 0);
}

/// The operator of the restart run: drive and lift, e-stop at 1 s (held 0.3 s), one reset press
/// at 1.5 s, enable again from 2 s.
fn restart_script(t_s: f64) -> Option<OperatorIntent> {
    let mut i = drive_and_lift(t_s)?;
    i.commands.estop = (1.0..1.3).contains(&t_s);
    i.commands.reset = (1.5..1.6).contains(&t_s);
    i.commands.enable = !(1.0..2.0).contains(&t_s);
    Some(i)
}

#[test]
fn the_stop_reset_and_re_arm_paths_do_not_allocate() {
    let _log = tracing::subscriber::set_default(CountingLog);
    let mut run = runner(Box::new(restart_script));
    // Undecodable frames, unknown nodes and bus errors throughout (no second device for a
    // configured node: it would answer the reset for the real one).
    let mut traffic = BadTraffic::new(run.plant().medium(), false);
    let mut states_seen = Vec::with_capacity(8);
    let (allocations, logs) = run_counted(&mut run, 3500, Some(&mut traffic), |_, snap| {
        if states_seen.last() != Some(&snap.state) {
            states_seen.push(snap.state);
        }
    });
    assert_eq!(
        states_seen,
        [
            Some(StopState::Running),
            Some(StopState::EmergencyStop),
            Some(StopState::Disabled),
            Some(StopState::Running)
        ]
    );
    let c = run.machine().counts();
    assert_eq!((c.estops_sent, c.clear_errors_sent), (1, 4));
    assert_eq!((c.arm_requests_sent, c.alarm_resets_requested), (4, 1));
    assert!(run.machine().last().lift_ready);
    assert!(run.machine().last().axes_armed);
    assert_eq!(
        (allocations, logs),
        (0, 0),
        "(allocations, log events) in 3000 cycles through stop, reset and re-arm with bad traffic"
    );
}

/// The stop the run ended in, by its report name.
fn stop_name(run: &SimRunner) -> Option<&'static str> {
    run.machine().safety().record().map(|r| r.reason.name())
}

#[test]
fn the_cycle_does_not_allocate_when_the_can_interface_goes_down() {
    let _log = tracing::subscriber::set_default(CountingLog);
    let mut run = runner(Box::new(rectangle_drive));
    let bus = run.plant().medium().clone();
    // Down at cycle 1000: every receive reports it once, every send (setpoints, the Estop of
    // the stop it ends in) fails with `InterfaceDown`.
    let (allocations, logs) = run_counted(&mut run, 2000, None, |i, _| {
        if i == 1000 {
            bus.set_down();
        }
    });
    let c = run.machine().counts();
    assert!(c.tx_errors > 0 && c.rx_errors > 0, "{c:?}");
    assert_eq!(stop_name(&run), Some("heartbeat_stale"));
    assert_eq!(
        (allocations, logs),
        (0, 0),
        "(allocations, log events) in 1500 cycles, the CAN interface down for the last 1000"
    );
}

#[test]
fn the_cycle_does_not_allocate_when_an_amplifier_falls_silent() {
    let _log = tracing::subscriber::set_default(CountingLog);
    let mut run = runner(Box::new(rectangle_drive));
    let station = std::sync::Arc::clone(&run.plant().stations()[1]);
    // Station 1 stops answering at cycle 1000: the status it reported last goes stale.
    let (allocations, logs) = run_counted(&mut run, 1500, None, |i, _| {
        if i == 1000 {
            drivebus_drivers::sim::mrj4::lock(&station).faults.silent = true;
        }
    });
    assert_eq!(stop_name(&run), Some("amplifier_silent"));
    assert_eq!(
        (allocations, logs),
        (0, 0),
        "(allocations, log events) in 1000 cycles, station 1 silent for the last 500"
    );
}

/// An identification session's cycles (issue 12 item 6): the lift's positioning, settling,
/// excitation and completion (the record handed over), and a wheel session's excitation, all
/// logged into the pre-allocated record without an allocation or a log event.
#[test]
fn identification_sessions_neither_allocate_nor_log() {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;

    use drivebus_runtime::forklift::machine::{IdentEnd, IdentSession};
    use drivebus_runtime::forklift::runner::ident_operator;
    use drivebus_runtime::ident::{ExcitationSpec, IdentPlan};

    let _log = tracing::subscriber::set_default(CountingLog);
    let config = builtin_config().expect("config");
    let short = |mut spec: ExcitationSpec| {
        spec.chirp.duration_s = 2.0;
        spec.chirp.amplitude *= 0.8;
        spec.settle_s = 0.5;
        spec
    };
    let lift =
        IdentPlan::lift_from_config(&config, short(ExcitationSpec::paper_lift()), Some(10.0))
            .expect("lift plan");
    let wheel =
        IdentPlan::wheel_from_config(&config, short(ExcitationSpec::paper_wheel())).expect("plan");
    for plan in [lift, wheel] {
        let mut run = runner(Box::new(ident_operator));
        let (session, end) = IdentSession::new(&plan, Arc::new(AtomicBool::new(false)));
        run.machine_mut().start_ident(session).expect("start");
        let mut ended = None;
        // Travel 10 mm at 5 mm/s, settle 1 s, excite 2.5 s: well within 7 s.
        let (allocations, logs) = run_counted(&mut run, 7000, None, |_, _| {
            if ended.is_none() {
                ended = end.try_take();
            }
        });
        let record = match ended {
            Some(IdentEnd::Completed(r)) => r,
            other => panic!("{:?}: {other:?}", plan.kind()),
        };
        assert!(record.len() + 2 >= plan.cycles(), "{}", record.len());
        assert_eq!(
            (allocations, logs),
            (0, 0),
            "{:?}: (allocations, log events) in the session's cycles",
            plan.kind()
        );
    }
}
