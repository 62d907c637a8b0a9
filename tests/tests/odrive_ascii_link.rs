//! The wheels' ASCII link ([`AsciiWheelBus`]) against the ASCII mock on a pseudo-terminal: the
//! CAN Simple driver on top of it brings an axis to closed loop and drives it as on CAN; a
//! silent board sends no heartbeat; garbled replies are counted. Real time, bounded waits.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use drivebus_drivers::odrive::ascii::ODRIVE_FRAMING;
use drivebus_drivers::odrive::ascii_link::{AsciiLinkSettings, AsciiPortSpec, AsciiWheelBus};
use drivebus_drivers::odrive::{AxisConfig, MonotonicClock, OdriveBus};
use drivebus_drivers::serial::pty_pair;
use drivebus_drivers::sim::odrive::{AsciiFaults, AsciiMock, MockAxisConfig, MockConfig};
use drivebus_protocol::odrive::can::{AxisState, Dialect, NodeId};

/// The longest any wait here may take.
const WAIT: Duration = Duration::from_secs(10);

fn n(id: u8) -> NodeId {
    NodeId::new(id).unwrap()
}

struct Rig {
    od: OdriveBus<AsciiWheelBus>,
    health: Arc<drivebus_drivers::odrive::ascii_link::AsciiLinkHealth>,
    mock: Arc<Mutex<AsciiMock>>,
    _rt: tokio::runtime::Runtime,
}

/// One mock v3.6 board (nodes 4 and 5 on axis0 and axis1) served on a pty, the link on it.
fn rig() -> Rig {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let cfg = MockConfig::v05(n(0), n(1)).map_axes(MockAxisConfig::calibrated);
    let mock = Arc::new(Mutex::new(AsciiMock::new(cfg)));
    let path = rt.block_on(async {
        let pair = pty_pair().unwrap();
        drivebus_drivers::sim::odrive::ascii::serve(Arc::clone(&mock), pair.device_end);
        // The host end is opened by path by the link thread.
        std::mem::forget(pair.host_end);
        pair.path
    });
    let bus = AsciiWheelBus::open(
        "ascii-test",
        &[AsciiPortSpec {
            path,
            framing: ODRIVE_FRAMING,
            nodes: vec![n(4), n(5)],
        }],
        AsciiLinkSettings {
            dialect: Dialect::V05,
            reply_timeout: Duration::from_millis(100),
            feedback_period: Duration::from_millis(5),
            state_period: Duration::from_millis(20),
        },
    )
    .unwrap();
    let health = bus.health();
    let mut od = OdriveBus::new(bus, Dialect::V05, Arc::new(MonotonicClock::new()));
    for id in [4, 5] {
        od.add_axis(
            n(id),
            AxisConfig {
                heartbeat_period: Duration::from_millis(20),
                ..AxisConfig::default()
            },
        )
        .unwrap();
    }
    Rig {
        od,
        health,
        mock,
        _rt: rt,
    }
}

/// Poll until `done` holds, at most [`WAIT`]; the panic names what was waited for.
fn until(
    od: &mut OdriveBus<AsciiWheelBus>,
    what: &str,
    mut done: impl FnMut(&mut OdriveBus<AsciiWheelBus>) -> bool,
) {
    let end = Instant::now() + WAIT;
    loop {
        od.poll().unwrap();
        if done(od) {
            return;
        }
        assert!(Instant::now() < end, "no {what} within {WAIT:?}");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn an_axis_armed_and_driven_through_the_can_driver() {
    let mut r = rig();
    until(&mut r.od, "heartbeats of both axes", |od| {
        od.mirror(n(4)).heartbeat.is_some() && od.mirror(n(5)).heartbeat.is_some()
    });
    r.od.axis(n(5))
        .unwrap()
        .set_axis_state(AxisState::ClosedLoopControl)
        .unwrap();
    until(&mut r.od, "closed loop on node 5", |od| {
        od.mirror(n(5)).axis_state() == Some(AxisState::ClosedLoopControl)
    });
    // Axis1 of the board, not axis0, was armed: the node-to-axis route holds.
    let states: Vec<AxisState> = r
        .mock
        .lock()
        .unwrap()
        .board()
        .axes()
        .iter()
        .map(|a| a.state())
        .collect();
    assert_eq!(states, [AxisState::Idle, AxisState::ClosedLoopControl]);
    r.od.axis(n(5)).unwrap().set_input_vel(1.5, 0.0).unwrap();
    until(&mut r.od, "node 5 at 1.5 turns/s", |od| {
        od.mirror(n(5))
            .encoder_estimates
            .is_some_and(|e| (e.value.vel_estimate_turns_s - 1.5).abs() < 0.05)
    });
    // The Estop disarms the axis.
    r.od.axis(n(5)).unwrap().estop().unwrap();
    until(&mut r.od, "node 5 back in IDLE", |od| {
        od.mirror(n(5)).axis_state() == Some(AxisState::Idle)
    });
    let c = r.health.total();
    assert_eq!(c.errors(), 0, "{c:?}");
    assert!(c.replies > 10 && c.lines_sent > c.replies, "{c:?}");
}

#[test]
fn a_silent_board_sends_no_heartbeat_and_garbled_replies_are_counted() {
    let mut r = rig();
    until(&mut r.od, "a heartbeat", |od| {
        od.mirror(n(4)).heartbeat.is_some()
    });
    r.mock.lock().unwrap().faults = AsciiFaults {
        garbled_replies: true,
        ..AsciiFaults::default()
    };
    let health = Arc::clone(&r.health);
    until(&mut r.od, "garbled replies counted", |_| {
        health.total().garbled >= 3
    });
    r.mock.lock().unwrap().faults = AsciiFaults {
        silent: true,
        ..AsciiFaults::default()
    };
    until(&mut r.od, "timeouts counted", |_| {
        health.total().timeouts >= 2
    });
    let seq = r.od.mirror(n(4)).heartbeat.map(|h| h.seq);
    let before = health.total().timeouts;
    until(&mut r.od, "more timeouts", |_| {
        health.total().timeouts >= before + 4
    });
    assert_eq!(
        r.od.mirror(n(4)).heartbeat.map(|h| h.seq),
        seq,
        "a silent board must send no heartbeat"
    );
}
