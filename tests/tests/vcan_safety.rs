//! Safety cases where they involve the bus: the simulated machine brought up through the real
//! driver and run through `Machine`, an independent socket watching the wire for ODrive Estop
//! frames (docs/odrive.md §2, cmd 0x02):
//! (a) a node going silent: emergency stop naming the node, Estop to every node on the wire;
//! (b) an operator e-stop published into the mailbox: Estop to every node on the wire;
//! (c) an axis error raised on a mock: emergency stop naming the node and the error word.
//!
//! (d) the same node-silence case on real time: the one runner on its real-time clock over the
//! real-time simulated plant (`forklift::plant::real_time`) on the bus, the amplifiers brought up
//! and switched on over the pseudo-terminal RS-422 line, the operator a UDP client of the link.
//!
//! The `vcan_*` tests run on real SocketCAN (`vcan0`) in the vcan suite (`cargo xtask vcan`);
//! the same cases run on the in-process virtual bus on every `cargo test`. (a)-(c) run on
//! simulated time on the driver's clock; every wait is bounded (simulated seconds for the
//! machine, [`WAIT`] of real time for the wire and the real-time plant).

use std::collections::BTreeSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use drivebus_drivers::can::CanIface;
use drivebus_drivers::can::{CanBus, VirtualBus};
use drivebus_drivers::sim::odrive::{FaultAction, InjectedError};
use drivebus_protocol::odrive::can::{AxisError05, AxisState, Codec, Dialect, NodeId};
use drivebus_runtime::forklift::ForkliftConfig;
use drivebus_runtime::forklift::plant::real_time::{self, PlantBus};
use drivebus_runtime::forklift::plant::{CanMedium, SimFaults, builtin_config};
use drivebus_runtime::forklift::runner::{
    Devices, RealTime, RunEvent, RunEventKind, RunOptions, RunSink, RunStatus, Runner,
};
use drivebus_runtime::operator::OperatorIntent;
use drivebus_runtime::safety::{SafetyEvent, StopKind, StopReason, StopState};
use drivebus_tests::safety_rig::{SafetyRig, enabled, estop_filter, estop_node, estop_pressed};
use drivebus_tests::vcan::{WAIT, runtime};

/// Every node of the built-in machine.
const NODES: [u8; 4] = [0, 1, 2, 3];

/// The built-in machine on `iface`.
fn config(iface: &str) -> ForkliftConfig {
    let mut cfg = builtin_config().expect("built-in config");
    cfg.can[0].interface = iface.to_owned();
    cfg
}

fn rig<M: CanMedium>(iface: &str, medium: M) -> SafetyRig<M> {
    let mut rig = SafetyRig::bring_up(&config(iface), SimFaults::default(), medium)
        .unwrap_or_else(|e| panic!("bring-up on {iface}: {e}"));
    rig.enable().unwrap_or_else(|e| panic!("{e}"));
    rig.run_for(0.5, enabled())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rig.machine().counts().estops_sent, 0);
    rig
}

/// The Estop frames of every node, seen by the independent socket.
fn assert_estops_on_wire<M: CanMedium>(rig: &mut SafetyRig<M>) {
    let seen = runtime()
        .block_on(rig.estops_on_wire(&NODES))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(seen, NODES.into_iter().collect::<BTreeSet<_>>());
    assert_eq!(rig.machine().counts().estops_sent, 1, "one Estop broadcast");
    assert_eq!(rig.machine().safety().state(), StopState::EmergencyStop);
}

/// Cycle (at most 0.5 s simulated) until every axis of the boards still talking is IDLE: they
/// took the Estop from the wire.
fn assert_talking_axes_idle<M: CanMedium>(rig: &mut SafetyRig<M>, talking: &[u8]) {
    let idle = |rig: &SafetyRig<M>| {
        rig.plant().boards().iter().all(|b| {
            b.axes()
                .iter()
                .all(|a| !talking.contains(&a.node_id().get()) || a.state() == AxisState::Idle)
        })
    };
    let end_s = rig.now_s() + 0.5;
    while !idle(rig) {
        assert!(
            rig.now_s() < end_s,
            "axes {talking:?} not IDLE within 0.5 s after the Estop"
        );
        rig.cycle(enabled());
    }
}

fn node_going_silent<M: CanMedium>(iface: &str, medium: M) {
    let mut rig = rig(iface, medium);
    rig.plant_mut()
        .board_of(3)
        .expect("the board of node 3")
        .apply(FaultAction::Silent(true));
    let fault_s = rig.now_s();
    let rec = rig
        .run_until_stopped("a stop after node 3's board went silent", 1.0, enabled())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rec.kind, StopKind::Emergency);
    let StopReason::HeartbeatStale {
        node,
        age_s,
        limit_s,
    } = rec.reason
    else {
        panic!("expected a stale heartbeat, got {}", rec.reason);
    };
    assert!(node == 2 || node == 3, "node {node} is on the silent board");
    assert!(age_s > limit_s, "{rec}");
    // The last heartbeat came at most one 100 ms period before the fault (built-in config).
    assert!(rec.at_s - fault_s <= limit_s + 0.1 + 0.01, "{rec}");
    assert!(
        rec.to_string().contains(&format!("axis node {node}")),
        "{rec}"
    );
    assert_estops_on_wire(&mut rig);
    assert_talking_axes_idle(&mut rig, &[0, 1]);
}

fn operator_estop<M: CanMedium>(iface: &str, medium: M) {
    let mut rig = rig(iface, medium);
    let rec = rig
        .run_until_stopped("a stop after the operator's e-stop", 0.5, estop_pressed())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rec.kind, StopKind::Emergency);
    assert!(
        matches!(rec.reason, StopReason::EstopCommand { seq } if seq > 0),
        "{rec}"
    );
    assert_estops_on_wire(&mut rig);
    assert_talking_axes_idle(&mut rig, &NODES);
}

fn axis_error<M: CanMedium>(iface: &str, medium: M) {
    let mut rig = rig(iface, medium);
    let n1 = NodeId::new(1).expect("node 1");
    rig.plant_mut()
        .board_of(1)
        .expect("the board of node 1")
        .raise_error(n1, InjectedError::MotorOverTemp);
    let rec = rig
        .run_until_stopped(
            "a stop after node 1's motor over-temperature",
            0.5,
            enabled(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rec.kind, StopKind::Emergency);
    // 0.5: an over-temperature disarms the axis with MOTOR_FAILED (docs/odrive.md §5).
    let want = AxisError05::MOTOR_FAILED.bits();
    assert_eq!(
        rec.reason,
        StopReason::AxisError {
            node: 1,
            error_word: want
        },
        "{rec}"
    );
    assert!(
        rec.to_string()
            .contains(&format!("axis node 1: error word 0x{want:08X}")),
        "{rec}"
    );
    assert_estops_on_wire(&mut rig);
}

#[test]
#[ignore = "vcan suite: needs vcan0, run by `cargo xtask vcan`"]
fn vcan_a_node_going_silent_gives_an_emergency_stop_naming_it_and_estop_to_every_node() {
    node_going_silent("vcan0", CanIface::SocketCan("vcan0".into()));
}

#[test]
#[ignore = "vcan suite: needs vcan0, run by `cargo xtask vcan`"]
fn vcan_an_operator_estop_puts_estop_frames_for_every_node_on_the_wire() {
    operator_estop("vcan0", CanIface::SocketCan("vcan0".into()));
}

#[test]
#[ignore = "vcan suite: needs vcan0, run by `cargo xtask vcan`"]
fn vcan_an_axis_error_gives_an_emergency_stop_naming_the_node_and_the_error_word() {
    axis_error("vcan0", CanIface::SocketCan("vcan0".into()));
}

#[test]
fn virtual_bus_a_node_going_silent_gives_an_emergency_stop_and_estop_to_every_node() {
    node_going_silent("vsafe0", VirtualBus::new("vsafe0"));
}

#[test]
fn virtual_bus_an_operator_estop_puts_estop_frames_for_every_node_on_the_wire() {
    operator_estop("vsafe0", VirtualBus::new("vsafe0"));
}

#[test]
fn virtual_bus_an_axis_error_gives_an_emergency_stop_naming_the_node_and_the_error_word() {
    axis_error("vsafe0", VirtualBus::new("vsafe0"));
}

/// What the sink of the real-time run (d) saw.
enum Seen {
    Status(Box<RunStatus>),
    Event(RunEvent),
}

/// Forwards everything to the test thread; the run stops once `stop` is set.
struct ChannelSink(Sender<Seen>);

impl RunSink for ChannelSink {
    fn status(&mut self, status: &RunStatus) {
        let _ = self.0.send(Seen::Status(Box::new(*status)));
    }
    fn event(&mut self, event: &RunEvent) {
        let _ = self.0.send(Seen::Event(event.clone()));
    }
}

/// The bound on the real-time run (d), and so on each of its waits: bring-up, half a second of
/// running and the stale heartbeat's limit on an emulated guest that may be starved.
const REAL_TIME_BOUND: Duration = Duration::from_secs(30);

/// The next thing the sink saw, or a test failure naming `what` after [`REAL_TIME_BOUND`].
fn next_seen(seen: &Receiver<Seen>, what: &str, started: Instant) -> Seen {
    let left = REAL_TIME_BOUND.saturating_sub(started.elapsed());
    seen.recv_timeout(left).unwrap_or_else(|_| {
        panic!(
            "real-time machine: no {what} within {} s",
            REAL_TIME_BOUND.as_secs()
        )
    })
}

/// (d): the real-time plant on `bus`, the runner on its real-time clock; node 3's board goes
/// silent once the machine has been running for half a second.
fn real_time_node_going_silent(iface: &str, bus: PlantBus) {
    let mut cfg = config(iface);
    // The vcan guest is one emulated (TCG) CPU running an unoptimised build, on a host that may
    // be loaded: the cycle runs at 250 Hz and a heartbeat is stale after 20 periods (2 s; the
    // kernel drops a socket's newest frames once a stall filled its queue), so the only stop is
    // the fault's.
    cfg.rates.wheel_loop_hz = 250.0;
    cfg.rates.lift_loop_hz = 250.0;
    cfg.safety.stale_heartbeat_periods = 20;
    // A stall of the host (a few hundred ms on a loaded CI machine) freezes the plant, the
    // machine and the operator together: the enable's arming, the overrun fault and the deadman
    // must not turn it into a stop this test does not ask for (each is tested at its built-in
    // value on simulated time).
    cfg.safety.arm_timeout_ms = 3_000;
    cfg.safety.overrun_fault_ms = 0;
    cfg.safety.amplifier_alarm_bound_ms = 5_000;
    cfg.operator.deadman_timeout_ms = 3_000;
    // The carriers' sync limit stays the default: a starved plant thread loses the time of a
    // stall instead of integrating it at the newest command (`sim::catch_up`, boards and
    // servos alike), so the guest's stalls no longer part the carriers held at the bottom.
    let (plant, devices) = real_time::start(&cfg, bus, SimFaults::default())
        .unwrap_or_else(|e| panic!("real-time plant on {iface}: {e}"));
    let mut wire = plant.open_socket().unwrap_or_else(|e| panic!("{e}"));
    wire.set_filters(&[estop_filter()])
        .unwrap_or_else(|e| panic!("{e}"));
    let mut devices = Devices::from_plant(devices, &cfg);
    // Nor may a host stall become a lost RS-422 reply (docs/mrj4.md §2.6: 300 ms on a real line).
    devices.line.settings.reply_start_timeout_ms = 1_500;
    // The wire watcher is this test's monitor: no bus monitor thread polling beside it (on one
    // emulated CPU every thread that wakes each millisecond takes time from the plant).
    devices.monitor = None;
    let stop = Arc::new(AtomicBool::new(false));
    let options = RunOptions {
        duration: Some(REAL_TIME_BOUND),
        stop: Arc::clone(&stop),
        status_hz: 10.0,
        // The operator holds enable, the chassis still and the lift where bring-up found it.
        mission: Some(Box::new(|_| {
            Some(OperatorIntent {
                commands: enabled(),
                ..OperatorIntent::default()
            })
        })),
        ..RunOptions::default()
    };
    let runner = Runner::<RealTime, _, _, _>::bring_up(&cfg, devices, options)
        .unwrap_or_else(|e| panic!("bring-up on real time: {e}"));
    let (tx, seen) = channel();
    let started = Instant::now();
    let run = std::thread::spawn(move || runner.run(Box::new(ChannelSink(tx))));
    // Half a second of running, then node 3's board goes silent.
    let mut running_since: Option<(f64, u64)> = None;
    let silenced_at_s = loop {
        match next_seen(&seen, "half a second of running", started) {
            Seen::Status(s) if s.cycle.state == Some(StopState::Running) => {
                let (at_s, cycles) =
                    *running_since.get_or_insert((s.cycle.at_s, s.cycle.counts.cycles));
                if s.cycle.counts.cycles > cycles + 125 {
                    plant.silence_node(3, true).expect("silence node 3");
                    break s.cycle.at_s.max(at_s);
                }
            }
            Seen::Event(RunEvent {
                kind: RunEventKind::Safety(SafetyEvent::Stopped(r)),
                ..
            }) => panic!(
                "stopped before the fault was injected: {r} (plant physics: {:?})",
                plant.stats()
            ),
            _ => {}
        }
    };
    let record = loop {
        if let Seen::Event(RunEvent {
            kind: RunEventKind::Safety(SafetyEvent::Stopped(r)),
            ..
        }) = next_seen(&seen, "stop after the silence", started)
        {
            break r;
        }
    };
    stop.store(true, Ordering::SeqCst);
    let report = run
        .join()
        .expect("run thread")
        .unwrap_or_else(|e| panic!("the run ended in error: {e}"));
    assert!(
        record.at_s >= silenced_at_s,
        "{record} before {silenced_at_s} s"
    );
    assert_eq!(record.kind, StopKind::Emergency, "{record}");
    assert!(
        matches!(
            record.reason,
            StopReason::HeartbeatStale { node: 2 | 3, .. }
        ),
        "{record}"
    );
    let codec = Codec::new(Dialect::V05);
    let mut seen_nodes = BTreeSet::new();
    runtime().block_on(async {
        while seen_nodes.len() < NODES.len() {
            let item = tokio::time::timeout(WAIT, wire.recv()).await;
            let item = match item {
                Ok(Ok(item)) => item,
                other => panic!(
                    "Estop frames: only {seen_nodes:?} within {} s ({other:?})",
                    WAIT.as_secs()
                ),
            };
            if let Some(node) = estop_node(&codec, &item) {
                seen_nodes.insert(node);
            }
        }
    });
    assert_eq!(seen_nodes, NODES.into_iter().collect::<BTreeSet<_>>());
    assert_eq!(report.counts.estops_sent, 1);
    // How the plant kept real time here (the report quotes it; nothing is asserted on it).
    // The carriers held at the bottom under the default sync limit: how far they parted.
    eprintln!(
        "{iface}: {record}; largest sync error {:.3} mm (limit {:.1} mm); plant physics {:?}",
        report.final_state.max_sync_mm,
        cfg.safety.sync_error_limit_mm,
        plant.stats()
    );
    plant.stop().unwrap_or_else(|e| panic!("{e}"));
}

#[test]
#[ignore = "vcan suite: needs vcan0, run by `cargo xtask vcan`"]
fn vcan_the_real_time_plant_stops_the_machine_when_a_node_goes_silent() {
    real_time_node_going_silent(
        "vcan0",
        PlantBus::Named(CanIface::SocketCan("vcan0".into())),
    );
}

#[test]
fn virtual_bus_the_real_time_plant_stops_the_machine_when_a_node_goes_silent() {
    real_time_node_going_silent("vsafe1", PlantBus::Virtual);
}
