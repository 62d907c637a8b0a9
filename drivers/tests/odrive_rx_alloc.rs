//! The ODrive receive loop allocates nothing once the bus handle is built, also on bad input: a
//! counting global allocator around `OdriveBus::poll` (and the calls the control cycle and the
//! event drain beside it make: `counters`, `silent_nodes`, `pop_event`) while the bus carries,
//! every cycle, good frames, undecodable frames, frames from an unknown node, a node-id
//! conflict (0.6 Address replies with two serials), heartbeats much faster than their period,
//! a late reply, host frames and bus error frames.

use std::sync::Arc;
use std::time::Duration;

use drivebus_drivers::can::{CanBus, ErrorClass, ErrorFrame, VirtualBus, VirtualSocket};
use drivebus_drivers::odrive::{
    AxisConfig, EventKind, Iq, ManualClock, OdriveBus, OdriveError, OdriveEvent,
};
use drivebus_protocol::CanFrame;
use drivebus_protocol::frame::new_extended;
use drivebus_protocol::odrive::can::{
    AxisState, Codec, Dialect, Message, NodeId, ODriveError06, ProcedureResult,
};

#[global_allocator]
static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;

/// Run `f`; its result and how many allocations it made on this thread.
fn count_allocs<T>(f: impl FnOnce() -> T) -> (T, u64) {
    drivebus_alloc_count::allocations(f)
}

fn n(id: u8) -> NodeId {
    NodeId::new(id).expect("node id")
}

/// The registered axes (0..=3 send; 5 is registered but never heard, so it goes silent).
const AXES: [u8; 5] = [0, 1, 2, 3, 5];
/// A node that sends but is not registered.
const STRANGER: u8 = 9;
/// The node id two devices claim in their Address replies.
const CLAIMED: u8 = 4;

/// One cycle's worth of traffic (1 ms), as the devices put it on the bus.
fn cycle_frames(codec: &Codec, i: u32) -> Vec<CanFrame> {
    let enc = |node: u8, m: &Message| codec.encode(n(node), m).expect("encode");
    let hb = Message::Heartbeat06 {
        axis_error: ODriveError06::empty(),
        axis_state: AxisState::ClosedLoopControl,
        procedure_result: ProcedureResult::Success,
        trajectory_done: true,
    };
    let est = Message::GetEncoderEstimates {
        pos_estimate_turns: i as f32 * 0.002,
        vel_estimate_turns_s: 2.0,
    };
    let mut f = Vec::new();
    // Good frames: encoder estimates every cycle, heartbeats every 100 cycles.
    for node in 0..4 {
        f.push(enc(node, &est));
        if i.is_multiple_of(100) {
            f.push(enc(node, &hb));
        }
    }
    // Node 0's heartbeat twice in a row: faster than a quarter period (suspected conflict).
    if i % 100 == 50 {
        f.push(enc(0, &hb));
        f.push(enc(0, &hb));
    }
    // Undecodable: an unused cmd id, a truncated estimate, a heartbeat state outside the table,
    // an extended id, an RTR on the (not requestable) heartbeat id.
    f.push(CanFrame::new_standard(0x01E, &[0; 8]).expect("frame"));
    f.push(CanFrame::new_standard(0x029, &[1, 2, 3]).expect("frame"));
    f.push(CanFrame::new_standard(0x041, &[0, 0, 0, 0, 5, 0, 0, 0]).expect("frame"));
    f.push(new_extended(0x0123_4567, &[0; 8]).expect("frame"));
    f.push(CanFrame::new_standard_remote(0x021, 0).expect("frame"));
    // A node that is not registered.
    f.push(enc(STRANGER, &est));
    f.push(enc(STRANGER, &hb));
    // Two devices answer the 0.6 discovery for one node id, with different serials.
    for serial in [0xAAAA, 0xBBBB] {
        let reply = Message::Address {
            node_id: n(CLAIMED),
            serial_number: serial,
            connection_id: Some(1),
        };
        f.push(enc(CLAIMED, &reply));
    }
    // Another host's setpoint seen on the bus.
    f.push(enc(
        1,
        &Message::SetInputVel {
            vel_turns_s: 1.0,
            torque_ff_nm: 0.0,
        },
    ));
    f
}

fn bus_error() -> ErrorFrame {
    ErrorFrame::new(
        ErrorClass::CONTROLLER | ErrorClass::BUS_ERROR,
        [0, 0x04, 0, 0, 0, 0, 0, 0],
    )
}

struct Rig {
    bus: VirtualBus,
    dev: VirtualSocket,
    od: OdriveBus<VirtualSocket>,
    clock: ManualClock,
    codec: Codec,
}

fn rig() -> Rig {
    let bus = VirtualBus::new("alloc");
    let dev = bus.socket();
    let clock = ManualClock::new();
    let mut od = OdriveBus::new(bus.socket(), Dialect::V06, Arc::new(clock.clone()));
    for id in AXES {
        od.add_axis(n(id), AxisConfig::default()).expect("axis");
    }
    Rig {
        bus,
        dev,
        od,
        clock,
        codec: Codec::new(Dialect::V06),
    }
}

/// Put one cycle's frames and a bus error on the bus (not counted: that is the devices' side).
fn feed(r: &mut Rig, i: u32) {
    for f in cycle_frames(&r.codec, i) {
        r.dev.try_send(&f).expect("send");
    }
    r.bus.inject_error(bus_error());
}

#[test]
fn the_counter_sees_allocations() {
    let (v, n) = count_allocs(|| Vec::<u8>::with_capacity(16));
    assert_eq!((v.capacity() >= 16, n), (true, 1));
}

#[test]
fn the_receive_loop_allocates_nothing_on_any_frame_mix() {
    let mut r = rig();
    // A read that times out before the run: its reply, arriving during the run, is late.
    let clock = r.clock.clone();
    let mut pump = move || clock.advance(Duration::from_millis(1));
    let late = r.od.read::<Iq>(n(2), Duration::from_millis(5), &mut pump);
    assert!(matches!(late, Err(OdriveError::Timeout { .. })), "{late:?}");
    let iq = r
        .codec
        .encode(
            n(2),
            &Message::GetIq {
                iq_setpoint_a: 0.5,
                iq_measured_a: 0.4,
            },
        )
        .expect("encode");

    let mut allocations = 0;
    let mut seen = Vec::with_capacity(64);
    let mut handled_total = 0;
    for i in 0..2000u32 {
        r.clock.advance(Duration::from_millis(1));
        feed(&mut r, i);
        if i == 1200 {
            r.dev.try_send(&iq).expect("send");
        }
        // Cycles 600..900 drain nothing: the ring fills and drops its oldest.
        let drain = !(600..900).contains(&i);
        let ((handled, counters, silent), allocs) = count_allocs(|| {
            let handled = r.od.poll().expect("poll");
            let counters = r.od.counters();
            let silent = r.od.silent_nodes();
            if drain {
                while let Some(e) = r.od.pop_event() {
                    let kind = e.value.kind();
                    if !seen.contains(&kind) && seen.len() < seen.capacity() {
                        seen.push(kind);
                    }
                }
            }
            (handled, counters, silent)
        });
        // Warm-up: the first 100 cycles are not counted (nothing is sized lazily, so they
        // would pass too).
        if i >= 100 {
            allocations += allocs;
        }
        handled_total += handled;
        assert!(silent.contains(n(5)), "node 5 is never heard");
        assert_eq!(silent.len(), 1, "nodes 0..=3 are heard every 100 ms");
        assert_eq!(counters.frames, r.od.counters().frames);
    }
    assert_eq!(
        allocations, 0,
        "allocations in 1900 cycles of the receive loop"
    );

    // Everything in the mix was seen, counted by kind.
    let c = r.od.counters();
    assert_eq!(c.frames, handled_total as u64);
    assert_eq!(c.bad_frames, 5 * 2000, "{c:?}");
    assert_eq!(c.error_frames, 2000, "{c:?}");
    // The stranger, and the unregistered node the two Address replies claim.
    assert_eq!(c.unknown_nodes, 2, "{c:?}");
    assert_eq!(c.unknown_node_frames, 4 * 2000, "{c:?}");
    assert_eq!(c.node_id_conflicts, 2000, "{c:?}");
    assert_eq!(c.suspected_node_id_conflicts, 20, "{c:?}");
    assert_eq!(c.late_replies, 1, "{c:?}");
    assert_eq!(c.silences, 1, "{c:?}");
    assert_eq!(c.host_frames, 2000, "{c:?}");
    assert!(
        c.events_dropped > 0,
        "the undrained ring dropped its oldest: {c:?}"
    );
    let others = [2, 2000, 20, 1, 1, 2000];
    assert_eq!(c.events(), c.bad_frames + others.iter().sum::<u64>());
    seen.sort();
    assert_eq!(seen, EventKind::ALL, "every kind reached the drain");
    // The mirrors filled from the good frames alone.
    let est = r.od.mirror(n(3)).encoder_estimates.expect("estimates");
    assert_eq!(est.value.vel_estimate_turns_s, 2.0);
    assert_eq!(
        r.od.mirror(n(2)).iq.map(|s| s.value.iq_measured_a),
        Some(0.4)
    );
}

#[test]
fn events_drained_beside_the_cycle_keep_their_time_and_order() {
    let mut r = rig();
    r.clock.advance(Duration::from_millis(7));
    r.dev
        .try_send(&CanFrame::new_standard(0x01E, &[0; 8]).expect("frame"))
        .expect("send");
    r.bus.inject_error(bus_error());
    r.od.poll().expect("poll");
    let first = r.od.pop_event().expect("bad frame");
    assert!(matches!(
        first.value,
        OdriveEvent::BadFrame { raw_id: 0x01E, .. }
    ));
    assert_eq!(first.at, Duration::from_millis(7));
    let second = r.od.pop_event().expect("bus error");
    assert_eq!(second.value.kind(), EventKind::BusError);
    assert!(second.value.to_string().contains("bus error"));
    assert!(r.od.pop_event().is_none());
    assert_eq!(r.od.events_queued(), 0);
}
