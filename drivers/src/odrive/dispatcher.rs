//! One bus, one receive loop, several axes: [`OdriveBus`] owns the socket, drains it, decodes every
//! frame once and updates the mirror of the node it came from.
//!
//! Once the handle is built the receive loop ([`OdriveBus::poll`], [`OdriveBus::handle`],
//! [`OdriveBus::silent_nodes`]) allocates nothing and logs nothing, whatever arrives: what it
//! notices is counted ([`RxCounters`]) and kept in a fixed ring of recent [`OdriveEvent`]s for
//! code beside the control cycle to take ([`OdriveBus::pop_event`]) and log.
//!
//! Waiting calls come in two forms: a synchronous one that calls a `pump` between polls (a test
//! advances its simulation there; a real-time caller sleeps) and an async one that waits on the
//! bus with tokio. Both end on the driver's [`Clock`], so a silent device gives a typed timeout,
//! never a hang.

use std::sync::Arc;
use std::time::Duration;

use drivebus_protocol::odrive::can::{
    AxisState, Cmd, Codec, ControlMode, Decoded, Dialect, Message, NodeId, ProcedureResult,
    RequestStyle, SdoOpcode, SdoValue,
};

use super::clock::Clock;
use super::error::OdriveError;
pub use super::event::EVENT_QUEUE_LEN;
use super::event::{EventKind, EventRing, OdriveEvent};
use super::mirror::{AxisMirror, Heartbeat, SdoReply, Stamped};
use super::node_set::NodeSet;
use super::readout::Readout;
use crate::can::{BusEvent, CanBus, Received};

/// Number of node ids of CAN Simple (6 bits, docs/odrive.md §1).
pub const NODE_COUNT: usize = 64;

/// Requests remembered per node after they timed out, to tell a late reply.
const EXPIRED_PER_NODE: usize = 8;

/// How many polls a synchronous wait makes while the clock does not move before it gives up
/// (a pump that never advances a manual clock would otherwise spin forever).
pub const MAX_STALLED_POLLS: u32 = 100_000;

/// Longest single sleep of an async wait between clock checks.
const ASYNC_SLICE: Duration = Duration::from_millis(5);

/// What the driver expects of one axis (docs/odrive.md §4 cyclic defaults).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AxisConfig {
    /// Configured heartbeat period (`heartbeat_rate_ms`, default 100 ms).
    pub heartbeat_period: Duration,
    /// Configured encoder-estimates period (`encoder_rate_ms`, default 10 ms).
    pub encoder_period: Duration,
}

impl Default for AxisConfig {
    fn default() -> Self {
        // docs/odrive.md §4 "Default cyclic rates": heartbeat 100 ms, encoder estimates 10 ms.
        Self {
            heartbeat_period: Duration::from_millis(100),
            encoder_period: Duration::from_millis(10),
        }
    }
}

impl AxisConfig {
    /// The liveness limit: three heartbeat periods (docs/odrive.md §9 "Liveness").
    pub fn silence_limit(&self) -> Duration {
        self.heartbeat_period * 3
    }
}

/// Counters of the receive loop: frames by outcome and events by kind (a plain copy, for the
/// control cycle to read every cycle; serialised as one object of these counts in run reports).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RxCounters {
    /// Frames received (all kinds).
    pub frames: u64,
    /// Device frames from nodes not registered (counted, not errors).
    pub unknown_node_frames: u64,
    /// Frames that did not decode ([`OdriveEvent::BadFrame`] each).
    pub bad_frames: u64,
    /// Host-to-device frames seen on the bus (another host, or a replay).
    pub host_frames: u64,
    /// Error frames ([`OdriveEvent::BusError`] each).
    pub error_frames: u64,
    /// Unregistered nodes heard ([`OdriveEvent::UnknownNode`], once per node).
    pub unknown_nodes: u64,
    /// 0.6 Address replies giving a node id a second serial number
    /// ([`OdriveEvent::NodeIdConflict`]).
    pub node_id_conflicts: u64,
    /// Heartbeats much faster than the period ([`OdriveEvent::SuspectedNodeIdConflict`]).
    pub suspected_node_id_conflicts: u64,
    /// Replies after their request timed out ([`OdriveEvent::LateReply`]).
    pub late_replies: u64,
    /// Registered nodes gone silent ([`OdriveEvent::Silent`]).
    pub silences: u64,
    /// Events dropped from the full ring (the oldest first; they stay counted by kind).
    pub events_dropped: u64,
}

impl RxCounters {
    /// How many events of a kind the loop raised (queued or since dropped).
    pub fn events_of(&self, kind: EventKind) -> u64 {
        match kind {
            EventKind::BadFrame => self.bad_frames,
            EventKind::UnknownNode => self.unknown_nodes,
            EventKind::NodeIdConflict => self.node_id_conflicts,
            EventKind::SuspectedNodeIdConflict => self.suspected_node_id_conflicts,
            EventKind::LateReply => self.late_replies,
            EventKind::Silent => self.silences,
            EventKind::BusError => self.error_frames,
        }
    }

    /// Every event raised, all kinds.
    pub fn events(&self) -> u64 {
        EventKind::ALL.iter().map(|k| self.events_of(*k)).sum()
    }
}

/// A node heard during discovery.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscoveredNode {
    /// Node id.
    pub node: NodeId,
    /// Last heartbeat heard in the window, if any.
    pub heartbeat: Option<Heartbeat>,
    /// 0.6 serial number from the Address reply.
    pub serial_number: Option<u64>,
    /// Firmware version, when asked for and answered (0.6 only).
    pub version: Option<super::mirror::Version>,
}

#[derive(Debug, Default)]
struct NodeSlot {
    config: Option<AxisConfig>,
    mirror: AxisMirror,
    /// Requests that timed out (kind, sent at), the oldest overwritten first.
    expired: [Option<(Cmd, Duration)>; EXPIRED_PER_NODE],
    expired_next: usize,
    /// Entries of `expired` in use (so that a frame costs nothing when none is).
    expired_live: usize,
    silent: bool,
    /// An [`OdriveEvent::UnknownNode`] was raised for this (unregistered) node.
    unknown_reported: bool,
    /// The first serial number a 0.6 Address message gave this node id since the last
    /// discovery (a second one is a conflict).
    address_serial: Option<u64>,
    commanded_mode: Option<ControlMode>,
}

impl NodeSlot {
    /// Remember a request that timed out.
    fn expire(&mut self, cmd: Cmd, sent_at: Duration) {
        if let Some(e) = self.expired.get_mut(self.expired_next % EXPIRED_PER_NODE)
            && e.replace((cmd, sent_at)).is_none()
        {
            self.expired_live += 1;
        }
        self.expired_next = self.expired_next.wrapping_add(1);
    }

    /// Take the oldest timed-out request of kind `cmd`, if one.
    #[inline]
    fn take_expired(&mut self, cmd: Cmd) -> Option<Duration> {
        if self.expired_live == 0 {
            return None;
        }
        let slot = self
            .expired
            .iter_mut()
            .filter(|e| e.is_some_and(|(c, _)| c == cmd))
            .min_by_key(|e| e.map(|(_, at)| at))?;
        self.expired_live -= 1;
        slot.take().map(|(_, at)| at)
    }
}

/// A state request in flight (see [`OdriveBus::begin_request_state`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateRequest {
    /// Node addressed.
    pub node: NodeId,
    /// Requested state.
    pub requested: AxisState,
    /// Bus sequence number when it was sent.
    pub seq: u64,
    /// Clock time when it was sent.
    pub sent_at: Duration,
    /// Heartbeat period that bounds the confirmation.
    pub heartbeat_period: Duration,
}

/// The ODrive side of one CAN bus: socket, codec, clock, mirrors of all 64 node ids.
#[derive(Debug)]
pub struct OdriveBus<B: CanBus> {
    bus: B,
    codec: Codec,
    clock: Arc<dyn Clock>,
    request_style: RequestStyle,
    nodes: Vec<NodeSlot>,
    seq: u64,
    counters: RxCounters,
    events: EventRing,
}

impl<B: CanBus> OdriveBus<B> {
    /// A handle on `bus` for firmware `dialect`, stamping arrivals with `clock`.
    pub fn new(bus: B, dialect: Dialect, clock: Arc<dyn Clock>) -> Self {
        Self::with_codec(bus, Codec::new(dialect), clock)
    }

    /// As [`OdriveBus::new`] with a configured codec (0.6 feed-forward scales).
    pub fn with_codec(bus: B, codec: Codec, clock: Arc<dyn Clock>) -> Self {
        Self {
            bus,
            codec,
            clock,
            request_style: RequestStyle::Remote,
            nodes: (0..NODE_COUNT).map(|_| NodeSlot::default()).collect(),
            seq: 0,
            counters: RxCounters::default(),
            events: EventRing::new(),
        }
    }

    /// Send requests as RTR (default) or DLC-0 data frames (docs/odrive.md §1).
    pub fn set_request_style(&mut self, style: RequestStyle) {
        self.request_style = style;
    }

    /// The firmware dialect.
    pub fn dialect(&self) -> Dialect {
        self.codec.dialect
    }

    /// The codec in use.
    pub fn codec(&self) -> &Codec {
        &self.codec
    }

    /// The driver's clock reading.
    pub fn now(&self) -> Duration {
        self.clock.now()
    }

    /// The clock the driver stamps with (for others that must stamp on the same time base).
    pub fn clock(&self) -> &Arc<dyn Clock> {
        &self.clock
    }

    /// The underlying bus.
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// Register an axis; frames from it update its mirror and count as known.
    pub fn add_axis(&mut self, node: NodeId, config: AxisConfig) -> Result<(), OdriveError> {
        let slot = self.slot_mut(node);
        if slot.config.is_some() {
            return Err(OdriveError::DuplicateAxis { node: node.get() });
        }
        slot.config = Some(config);
        Ok(())
    }

    /// The registered nodes, in id order.
    pub fn axes(&self) -> Vec<NodeId> {
        self.nodes
            .iter()
            .enumerate()
            .filter(|(_, s)| s.config.is_some())
            .filter_map(|(i, _)| u8::try_from(i).ok().and_then(|n| NodeId::new(n).ok()))
            .collect()
    }

    /// The configuration of a registered axis.
    pub fn axis_config(&self, node: NodeId) -> Result<AxisConfig, OdriveError> {
        self.slot(node)
            .config
            .ok_or(OdriveError::UnknownAxis { node: node.get() })
    }

    /// A typed handle on a registered axis.
    pub fn axis(&mut self, node: NodeId) -> Result<super::axis::Axis<'_, B>, OdriveError> {
        self.axis_config(node)?;
        Ok(super::axis::Axis::new(self, node))
    }

    /// The mirror of a node (every node id has one; unregistered nodes' mirrors fill too).
    pub fn mirror(&self, node: NodeId) -> &AxisMirror {
        &self.slot(node).mirror
    }

    /// Receive-loop counters: frames by outcome, events by kind (a copy; does not allocate).
    pub fn counters(&self) -> RxCounters {
        self.counters
    }

    /// Take the oldest queued event, with its arrival time and bus sequence number (does not
    /// allocate: move events this way into a bounded hand-over to the thread that logs them).
    pub fn pop_event(&mut self) -> Option<Stamped<OdriveEvent>> {
        self.events.pop()
    }

    /// Number of events queued (at most [`EVENT_QUEUE_LEN`]).
    pub fn events_queued(&self) -> usize {
        self.events.len()
    }

    /// Take every queued event, oldest first, into a new vector (allocates: for tools and
    /// tests, not for the control cycle; see [`OdriveBus::pop_event`]).
    pub fn take_events(&mut self) -> Vec<OdriveEvent> {
        std::iter::from_fn(|| self.events.pop().map(|e| e.value)).collect()
    }

    /// The bus sequence number (arrivals so far).
    pub fn seq(&self) -> u64 {
        self.seq
    }

    fn slot(&self, node: NodeId) -> &NodeSlot {
        // NodeId is 0..=63 by construction and `nodes` has 64 slots.
        &self.nodes[usize::from(node.get()) % NODE_COUNT]
    }

    fn slot_mut(&mut self, node: NodeId) -> &mut NodeSlot {
        &mut self.nodes[usize::from(node.get()) % NODE_COUNT]
    }

    /// Count an event by kind and queue it; never allocates, never logs.
    fn push_event(&mut self, ev: OdriveEvent) {
        let c = &mut self.counters;
        match ev.kind() {
            // Counted with their frames in `handle`.
            EventKind::BadFrame | EventKind::BusError => {}
            EventKind::UnknownNode => c.unknown_nodes += 1,
            EventKind::NodeIdConflict => c.node_id_conflicts += 1,
            EventKind::SuspectedNodeIdConflict => c.suspected_node_id_conflicts += 1,
            EventKind::LateReply => c.late_replies += 1,
            EventKind::Silent => c.silences += 1,
        }
        let stamped = Stamped {
            value: ev,
            at: self.clock.now(),
            seq: self.seq,
        };
        if self.events.push(stamped) {
            self.counters.events_dropped += 1;
        }
    }

    // ---------------------------------------------------------------------------------------
    // Sending

    /// Encode and send a message to a node.
    pub fn send(&mut self, node: NodeId, msg: &Message) -> Result<(), OdriveError> {
        let frame = self
            .codec
            .encode(node, msg)
            .map_err(|e| OdriveError::encode(node, e))?;
        self.bus.try_send(&frame)?;
        if let Message::SetControllerMode { control_mode, .. } = *msg {
            self.slot_mut(node).commanded_mode = Some(control_mode);
        }
        Ok(())
    }

    /// The control mode last sent to a node with Set_Controller_Mode by this handle.
    pub fn commanded_mode(&self, node: NodeId) -> Option<ControlMode> {
        self.slot(node).commanded_mode
    }

    /// Send a request for a `Get_` message; returns the sequence number replies must exceed.
    pub fn send_request(&mut self, node: NodeId, cmd: Cmd) -> Result<u64, OdriveError> {
        let frame = self
            .codec
            .encode_request(node, cmd, self.request_style)
            .map_err(|e| OdriveError::encode(node, e))?;
        self.bus.try_send(&frame)?;
        Ok(self.seq)
    }

    // ---------------------------------------------------------------------------------------
    // Receiving

    /// Drain every pending frame and update the mirrors; returns how many items were handled.
    pub fn poll(&mut self) -> Result<usize, OdriveError> {
        let mut n = 0;
        while let Some(item) = self.bus.try_recv()? {
            self.handle(item);
            n += 1;
        }
        Ok(n)
    }

    /// Handle one received item (what [`OdriveBus::poll`] does for each).
    pub fn handle(&mut self, item: Received) {
        self.counters.frames += 1;
        let frame = match item.event {
            BusEvent::Frame(f) => f,
            BusEvent::Error(e) => {
                self.counters.error_frames += 1;
                self.push_event(OdriveEvent::BusError(e));
                return;
            }
        };
        match self.codec.decode(&frame) {
            Ok(d) => self.handle_decoded(d),
            Err(error) => {
                self.counters.bad_frames += 1;
                self.push_event(OdriveEvent::BadFrame {
                    raw_id: frame.raw_id(),
                    error,
                });
            }
        }
    }

    fn handle_decoded(&mut self, d: Decoded) {
        let now = self.clock.now();
        let mut node = d.node;
        if let Message::Address {
            node_id,
            serial_number,
            ..
        } = d.message
        {
            // docs/odrive.md §6: match Address replies by cmd id; the node is in the payload.
            node = node_id;
            let slot = self.slot_mut(node_id);
            match slot.address_serial {
                None => slot.address_serial = Some(serial_number),
                Some(other) if other != serial_number && !node_id.is_broadcast() => {
                    self.push_event(OdriveEvent::NodeIdConflict {
                        node: node_id,
                        serials: (other, serial_number),
                    });
                }
                Some(_) => {}
            }
        }
        let prev_hb = self.slot(node).mirror.heartbeat;
        self.seq += 1;
        let seq = self.seq;
        let slot = self.slot_mut(node);
        if !slot.mirror.apply(&d.message, now, seq) {
            self.counters.host_frames += 1;
            return;
        }
        let cmd = d.message.cmd();
        let registered = slot.config;
        let late = slot
            .take_expired(cmd)
            .map(|sent_at| now.saturating_sub(sent_at));
        if matches!(cmd, Cmd::Heartbeat) {
            slot.silent = false;
        }
        let first_unknown = registered.is_none() && !slot.unknown_reported;
        if first_unknown {
            slot.unknown_reported = true;
        }
        if let Some(after) = late {
            self.push_event(OdriveEvent::LateReply { node, cmd, after });
        }
        match registered {
            None => {
                self.counters.unknown_node_frames += 1;
                if first_unknown {
                    self.push_event(OdriveEvent::UnknownNode { node, cmd });
                }
            }
            Some(cfg) => {
                if let (Cmd::Heartbeat, Some(prev)) = (cmd, prev_hb) {
                    let gap = now.saturating_sub(prev.at);
                    if !cfg.heartbeat_period.is_zero() && gap < cfg.heartbeat_period / 4 {
                        self.push_event(OdriveEvent::SuspectedNodeIdConflict {
                            node,
                            gap,
                            period: cfg.heartbeat_period,
                        });
                    }
                }
            }
        }
    }

    /// Registered nodes whose heartbeat is older than three periods now; each is reported once
    /// as an [`OdriveEvent::Silent`] when it goes silent (again after it was heard once more).
    /// Does not allocate.
    pub fn silent_nodes(&mut self) -> NodeSet {
        let now = self.clock.now();
        let mut silent = NodeSet::EMPTY;
        for i in 0..NODE_COUNT {
            let Ok(node) = NodeId::new(i as u8) else {
                continue;
            };
            let slot = self.slot_mut(node);
            let Some(cfg) = slot.config else { continue };
            if !slot.mirror.is_stale(now, cfg.silence_limit()) {
                continue;
            }
            silent.insert(node);
            if !slot.silent {
                slot.silent = true;
                let age = slot.mirror.heartbeat.map_or(now, |h| h.age(now));
                self.push_event(OdriveEvent::Silent { node, age });
            }
        }
        silent
    }

    /// [`OdriveBus::silent_nodes`] as a vector, in id order (allocates: not for the cycle).
    pub fn check_liveness(&mut self) -> Vec<NodeId> {
        self.silent_nodes().iter().collect()
    }

    // ---------------------------------------------------------------------------------------
    // Waiting

    /// Poll, check, pump, until `check` gives an answer or `timeout` passes on the clock.
    pub fn wait_with<T>(
        &mut self,
        node: NodeId,
        what: &'static str,
        timeout: Duration,
        pump: &mut dyn FnMut(),
        mut check: impl FnMut(&Self) -> Option<Result<T, OdriveError>>,
    ) -> Result<T, OdriveError> {
        let deadline = self.clock.now().saturating_add(timeout);
        let mut last = self.clock.now();
        let mut stalled = 0u32;
        loop {
            self.poll()?;
            if let Some(r) = check(self) {
                return r;
            }
            let now = self.clock.now();
            if now >= deadline {
                return Err(OdriveError::Timeout {
                    node: node.get(),
                    what,
                    timeout,
                });
            }
            if now == last {
                stalled += 1;
                if stalled >= MAX_STALLED_POLLS {
                    return Err(OdriveError::ClockStalled {
                        node: node.get(),
                        what,
                        polls: stalled,
                    });
                }
            } else {
                stalled = 0;
                last = now;
            }
            pump();
        }
    }

    /// As [`OdriveBus::wait_with`], waiting on the bus with tokio instead of a pump.
    pub async fn wait_async<T>(
        &mut self,
        node: NodeId,
        what: &'static str,
        timeout: Duration,
        mut check: impl FnMut(&Self) -> Option<Result<T, OdriveError>>,
    ) -> Result<T, OdriveError> {
        let deadline = self.clock.now().saturating_add(timeout);
        loop {
            self.poll()?;
            if let Some(r) = check(self) {
                return r;
            }
            let now = self.clock.now();
            if now >= deadline {
                return Err(OdriveError::Timeout {
                    node: node.get(),
                    what,
                    timeout,
                });
            }
            let slice = (deadline - now).min(ASYNC_SLICE);
            let got = tokio::select! {
                r = self.bus.recv() => Some(r),
                _ = tokio::time::sleep(slice) => None,
            };
            if let Some(r) = got {
                self.handle(r?);
            }
        }
    }

    fn note_timeout<T>(
        &mut self,
        node: NodeId,
        cmd: Cmd,
        sent_at: Duration,
        r: &Result<T, OdriveError>,
    ) {
        if let Err(OdriveError::Timeout { .. }) = r {
            self.slot_mut(node).expire(cmd, sent_at);
        }
    }

    // ---------------------------------------------------------------------------------------
    // Axis state

    /// Send Set_Axis_State and return the token to confirm it with [`OdriveBus::check_state`].
    pub fn begin_request_state(
        &mut self,
        node: NodeId,
        requested: AxisState,
    ) -> Result<StateRequest, OdriveError> {
        let cfg = self.axis_config(node)?;
        self.poll()?;
        self.send(
            node,
            &Message::SetAxisState {
                requested_state: requested,
            },
        )?;
        Ok(StateRequest {
            node,
            requested,
            seq: self.seq,
            sent_at: self.clock.now(),
            heartbeat_period: cfg.heartbeat_period,
        })
    }

    /// The outcome of a state request so far: `None` while undecided; `Ok` with the confirming
    /// heartbeat once one received after the request shows the state; `Err(StateRefused)` once a
    /// heartbeat received at least one period after the request still shows another state
    /// (docs/odrive.md §9 "State-change confirmation").
    pub fn check_state(&self, req: &StateRequest) -> Option<Result<Heartbeat, OdriveError>> {
        let hb = self.mirror(req.node).heartbeat?;
        if hb.seq <= req.seq {
            return None;
        }
        let v = hb.value;
        if v.axis_state == req.requested {
            return Some(Ok(v));
        }
        // 0.6: a procedure still running is not a refusal yet.
        let busy = v.procedure_result == Some(ProcedureResult::Busy);
        if hb.at >= req.sent_at.saturating_add(req.heartbeat_period) && !busy {
            return Some(Err(OdriveError::StateRefused {
                node: req.node.get(),
                requested: req.requested,
                actual: v.axis_state,
                axis_error: v.axis_error,
                procedure_result: v.procedure_result,
            }));
        }
        None
    }

    /// Request a state and wait (pumping) for the heartbeat to confirm or refuse it.
    pub fn request_state(
        &mut self,
        node: NodeId,
        requested: AxisState,
        timeout: Duration,
        pump: &mut dyn FnMut(),
    ) -> Result<Heartbeat, OdriveError> {
        let req = self.begin_request_state(node, requested)?;
        self.wait_with(node, "confirming heartbeat", timeout, pump, |me| {
            me.check_state(&req)
        })
    }

    /// Async form of [`OdriveBus::request_state`].
    pub async fn request_state_async(
        &mut self,
        node: NodeId,
        requested: AxisState,
        timeout: Duration,
    ) -> Result<Heartbeat, OdriveError> {
        let req = self.begin_request_state(node, requested)?;
        self.wait_async(node, "confirming heartbeat", timeout, |me| {
            me.check_state(&req)
        })
        .await
    }

    /// Run a calibration state (e.g. FULL_CALIBRATION_SEQUENCE) to its end: wait until the axis
    /// has entered it and come back to IDLE; refused or failed calibrations give
    /// [`OdriveError::StateRefused`] with the heartbeat's error.
    pub fn run_procedure(
        &mut self,
        node: NodeId,
        procedure: AxisState,
        timeout: Duration,
        pump: &mut dyn FnMut(),
    ) -> Result<Heartbeat, OdriveError> {
        let start = self.clock.now();
        self.request_state(node, procedure, timeout, pump)?;
        let left = timeout.saturating_sub(self.clock.now().saturating_sub(start));
        let seq = self.seq;
        self.wait_with(node, "end of procedure", left, pump, |me| {
            let hb = me.mirror(node).heartbeat?;
            if hb.seq <= seq || hb.value.axis_state == procedure {
                return None;
            }
            let v = hb.value;
            let failed = v.has_error()
                || v.procedure_result
                    .is_some_and(|r| r != ProcedureResult::Success);
            if failed || v.axis_state != AxisState::Idle {
                return Some(Err(OdriveError::StateRefused {
                    node: node.get(),
                    requested: procedure,
                    actual: v.axis_state,
                    axis_error: v.axis_error,
                    procedure_result: v.procedure_result,
                }));
            }
            Some(Ok(v))
        })
    }

    // ---------------------------------------------------------------------------------------
    // Reads

    fn readout_cmd<R: Readout>(&self) -> Result<Cmd, OdriveError> {
        R::cmd(self.dialect()).ok_or(OdriveError::NotInDialect {
            what: R::NAME,
            dialect: self.dialect(),
        })
    }

    fn readout_check<R: Readout>(
        &self,
        node: NodeId,
        seq: u64,
    ) -> Option<Result<Stamped<R>, OdriveError>> {
        R::get(self.mirror(node)).filter(|v| v.seq > seq).map(Ok)
    }

    /// Request a value and wait (pumping) for the reply; a cyclic frame of the same kind
    /// arriving after the request also answers it (docs/odrive.md §9 "Requests").
    pub fn read<R: Readout>(
        &mut self,
        node: NodeId,
        timeout: Duration,
        pump: &mut dyn FnMut(),
    ) -> Result<Stamped<R>, OdriveError> {
        let cmd = self.readout_cmd::<R>()?;
        self.poll()?;
        let sent_at = self.clock.now();
        let seq = self.send_request(node, cmd)?;
        let r = self.wait_with(node, R::NAME, timeout, pump, |me| {
            me.readout_check(node, seq)
        });
        self.note_timeout(node, cmd, sent_at, &r);
        r
    }

    /// Async form of [`OdriveBus::read`].
    pub async fn read_async<R: Readout>(
        &mut self,
        node: NodeId,
        timeout: Duration,
    ) -> Result<Stamped<R>, OdriveError> {
        let cmd = self.readout_cmd::<R>()?;
        self.poll()?;
        let sent_at = self.clock.now();
        let seq = self.send_request(node, cmd)?;
        let r = self
            .wait_async(node, R::NAME, timeout, |me| me.readout_check(node, seq))
            .await;
        self.note_timeout(node, cmd, sent_at, &r);
        r
    }

    fn sdo_check(
        &self,
        node: NodeId,
        seq: u64,
        endpoint_id: u16,
    ) -> Option<Result<SdoReply, OdriveError>> {
        self.mirror(node)
            .sdo
            .filter(|s| s.seq > seq && s.value.endpoint_id == endpoint_id)
            .map(|s| Ok(s.value))
    }

    fn sdo_send(
        &mut self,
        node: NodeId,
        opcode: SdoOpcode,
        endpoint_id: u16,
        value: SdoValue,
    ) -> Result<u64, OdriveError> {
        if self.dialect() != Dialect::V06 {
            return Err(OdriveError::NotInDialect {
                what: "SDO endpoint access",
                dialect: self.dialect(),
            });
        }
        self.poll()?;
        self.send(
            node,
            &Message::RxSdo {
                opcode,
                endpoint_id,
                value,
            },
        )?;
        Ok(self.seq)
    }

    /// 0.6: read an endpoint over SDO (docs/odrive.md §6); the reply's value bytes.
    pub fn sdo_read(
        &mut self,
        node: NodeId,
        endpoint_id: u16,
        timeout: Duration,
        pump: &mut dyn FnMut(),
    ) -> Result<SdoValue, OdriveError> {
        let sent_at = self.clock.now();
        let seq = self.sdo_send(node, SdoOpcode::Read, endpoint_id, SdoValue::EMPTY)?;
        let r = self.wait_with(node, "TxSdo", timeout, pump, |me| {
            me.sdo_check(node, seq, endpoint_id)
        });
        self.note_timeout(node, Cmd::TxSdo, sent_at, &r);
        r.map(|s| s.value)
    }

    /// 0.6: write an endpoint over SDO; with `confirm` (0.6.11+) wait that long for the TxSdo
    /// confirmation, without it return once sent (older firmware is silent).
    pub fn sdo_write(
        &mut self,
        node: NodeId,
        endpoint_id: u16,
        value: SdoValue,
        confirm: Option<Duration>,
        pump: &mut dyn FnMut(),
    ) -> Result<(), OdriveError> {
        let sent_at = self.clock.now();
        let seq = self.sdo_send(node, SdoOpcode::Write, endpoint_id, value)?;
        if let Some(timeout) = confirm {
            let r = self.wait_with(node, "TxSdo confirmation", timeout, pump, |me| {
                me.sdo_check(node, seq, endpoint_id)
            });
            self.note_timeout(node, Cmd::TxSdo, sent_at, &r);
            r?;
        }
        Ok(())
    }

    /// Async form of [`OdriveBus::sdo_read`].
    pub async fn sdo_read_async(
        &mut self,
        node: NodeId,
        endpoint_id: u16,
        timeout: Duration,
    ) -> Result<SdoValue, OdriveError> {
        let sent_at = self.clock.now();
        let seq = self.sdo_send(node, SdoOpcode::Read, endpoint_id, SdoValue::EMPTY)?;
        let r = self
            .wait_async(node, "TxSdo", timeout, |me| {
                me.sdo_check(node, seq, endpoint_id)
            })
            .await;
        self.note_timeout(node, Cmd::TxSdo, sent_at, &r);
        r.map(|s| s.value)
    }

    /// Async form of [`OdriveBus::sdo_write`].
    pub async fn sdo_write_async(
        &mut self,
        node: NodeId,
        endpoint_id: u16,
        value: SdoValue,
        confirm: Option<Duration>,
    ) -> Result<(), OdriveError> {
        let sent_at = self.clock.now();
        let seq = self.sdo_send(node, SdoOpcode::Write, endpoint_id, value)?;
        if let Some(timeout) = confirm {
            let r = self
                .wait_async(node, "TxSdo confirmation", timeout, |me| {
                    me.sdo_check(node, seq, endpoint_id)
                })
                .await;
            self.note_timeout(node, Cmd::TxSdo, sent_at, &r);
            r?;
        }
        Ok(())
    }

    /// 0.6: ask `node` for its Address message (an RTR on its own Address id) and return the
    /// serial number it carries (docs/odrive.md §6).
    pub async fn serial_number_async(
        &mut self,
        node: NodeId,
        timeout: Duration,
    ) -> Result<u64, OdriveError> {
        if self.dialect() != Dialect::V06 {
            return Err(OdriveError::NotInDialect {
                what: "Address (serial number)",
                dialect: self.dialect(),
            });
        }
        self.poll()?;
        let sent_at = self.clock.now();
        let seq = self.send_request(node, Cmd::Address)?;
        let r = self
            .wait_async(node, "Address", timeout, |me| {
                me.mirror(node)
                    .address
                    .filter(|a| a.seq > seq)
                    .map(|a| Ok(a.value.serial_number))
            })
            .await;
        self.note_timeout(node, Cmd::Address, sent_at, &r);
        r
    }

    // ---------------------------------------------------------------------------------------
    // Discovery

    /// List the nodes heard within `window` (heartbeats and any other device frame; on 0.6 also
    /// the replies to an Address query sent to 0x3F first). With `version_timeout`, ask each 0.6
    /// node for its firmware version. Conflicting Address replies raise
    /// [`OdriveEvent::NodeIdConflict`].
    pub fn discover(
        &mut self,
        window: Duration,
        version_timeout: Option<Duration>,
        pump: &mut dyn FnMut(),
    ) -> Result<Vec<DiscoveredNode>, OdriveError> {
        self.poll()?;
        let seq = self.seq;
        self.forget_addresses();
        if self.dialect() == Dialect::V06 {
            self.send_request(NodeId::BROADCAST, Cmd::Address)?;
        }
        let r: Result<(), OdriveError> =
            self.wait_with(NodeId::BROADCAST, "discovery window", window, pump, |_| {
                None
            });
        match r {
            Err(OdriveError::Timeout { .. }) => {}
            Err(e) => return Err(e),
            Ok(()) => {}
        }
        let mut found = self.heard_since(seq);
        if let Some(t) = version_timeout
            && self.dialect() == Dialect::V06
        {
            for d in found.iter_mut() {
                if let Ok(v) = self.read::<super::mirror::Version>(d.node, t, pump) {
                    d.version = Some(v.value);
                }
            }
        }
        Ok(found)
    }

    /// Async form of [`OdriveBus::discover`].
    pub async fn discover_async(
        &mut self,
        window: Duration,
        version_timeout: Option<Duration>,
    ) -> Result<Vec<DiscoveredNode>, OdriveError> {
        self.poll()?;
        let seq = self.seq;
        self.forget_addresses();
        if self.dialect() == Dialect::V06 {
            self.send_request(NodeId::BROADCAST, Cmd::Address)?;
        }
        let r: Result<(), OdriveError> = self
            .wait_async(NodeId::BROADCAST, "discovery window", window, |_| None)
            .await;
        if let Err(e) = r
            && !matches!(e, OdriveError::Timeout { .. })
        {
            return Err(e);
        }
        let mut found = self.heard_since(seq);
        if let Some(t) = version_timeout
            && self.dialect() == Dialect::V06
        {
            for d in found.iter_mut() {
                if let Ok(v) = self.read_async::<super::mirror::Version>(d.node, t).await {
                    d.version = Some(v.value);
                }
            }
        }
        Ok(found)
    }

    /// 0.6: give node id `node` to the device with serial number `serial_number` (an Address
    /// data frame to 0x3F without Connection_ID, DLC 7; RAM only until saved with
    /// Reboot(SAVE_CONFIGURATION), docs/odrive.md §6). Never assigns the broadcast id 0x3F.
    pub fn assign_node_id(&mut self, serial_number: u64, node: NodeId) -> Result<(), OdriveError> {
        if self.dialect() != Dialect::V06 {
            return Err(OdriveError::NotInDialect {
                what: "Address assignment",
                dialect: self.dialect(),
            });
        }
        if node.is_broadcast() {
            return Err(OdriveError::ReservedNodeId { node: node.get() });
        }
        self.send(
            NodeId::BROADCAST,
            &Message::Address {
                node_id: node,
                serial_number,
                connection_id: None,
            },
        )
    }

    /// Start conflict detection afresh: forget the serial numbers the Address messages gave.
    fn forget_addresses(&mut self) {
        for slot in self.nodes.iter_mut() {
            slot.address_serial = None;
        }
    }

    /// Nodes with a frame after bus sequence `seq`.
    pub fn heard_since(&self, seq: u64) -> Vec<DiscoveredNode> {
        self.nodes
            .iter()
            .enumerate()
            .filter(|(_, s)| s.mirror.last_frame.is_some_and(|f| f.seq > seq))
            .filter_map(|(i, s)| {
                let node = NodeId::new(u8::try_from(i).ok()?).ok()?;
                Some(DiscoveredNode {
                    node,
                    heartbeat: s.mirror.heartbeat.filter(|h| h.seq > seq).map(|h| h.value),
                    serial_number: s
                        .mirror
                        .serial_number()
                        .filter(|h| h.seq > seq)
                        .map(|h| h.value),
                    version: None,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::VirtualBus;
    use crate::odrive::ManualClock;
    use drivebus_protocol::CanFrame;
    use proptest::prelude::*;

    proptest! {
        /// Nothing from the wire panics the receive loop: any standard frame of any length,
        /// data or remote, in either dialect, is decoded or counted as bad.
        #[test]
        fn any_frame_is_handled_without_panic(
            frames in proptest::collection::vec(
                (0u16..0x800, proptest::collection::vec(any::<u8>(), 0..=8), any::<bool>()),
                1..64,
            ),
            v06 in any::<bool>(),
        ) {
            let bus = VirtualBus::new("prop");
            let mut dev = bus.socket();
            let dialect = if v06 { Dialect::V06 } else { Dialect::V05 };
            let mut od = OdriveBus::new(bus.socket(), dialect, Arc::new(ManualClock::new()));
            od.add_axis(NodeId::new(0).unwrap(), AxisConfig::default()).unwrap();
            for (id, data, rtr) in &frames {
                let f = if *rtr {
                    CanFrame::new_standard_remote(*id, data.len())
                } else {
                    CanFrame::new_standard(*id, data)
                };
                if let Some(f) = f {
                    dev.try_send(&f).unwrap();
                }
            }
            let handled = od.poll().unwrap();
            prop_assert_eq!(handled, frames.len());
            let c = od.counters();
            prop_assert_eq!(c.frames, frames.len() as u64);
            let _ = od.check_liveness();
        }
    }
}
