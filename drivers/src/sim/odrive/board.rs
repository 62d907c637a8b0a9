//! The mock ODrive board on a CAN bus: decodes host frames, runs its axes at a fixed internal
//! step driven by simulated time, sends cyclic messages and replies through the fault filter.

use std::collections::VecDeque;
use std::time::Duration;

use drivebus_protocol::CanFrame;
use drivebus_protocol::odrive::can::{
    Cmd, Codec, Dialect, Message, NodeId, RebootAction, SdoOpcode, SdoValue,
};
use drivebus_protocol::odrive::config::{ConfigValue, ValueType};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::axis::MockAxis;
use super::config::MockConfig;
use super::faults::{FaultAction, InjectedError, TxFaults};
use super::properties::PropertyTree;
use crate::can::{BusEvent, CanBus};
use crate::odrive::ManualClock;
use crate::sim::catch_up::catch_up;

/// Counters of what the mock did, for tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MockCounters {
    /// Frames sent on the bus.
    pub sent: u64,
    /// Frames dropped by the drop fault.
    pub dropped: u64,
    /// Frames not sent because the board was silent or booting.
    pub suppressed: u64,
    /// Frames the bus refused (queue full).
    pub tx_refused: u64,
    /// Host frames received for this board's nodes.
    pub received: u64,
    /// Frames that did not decode.
    pub bad_frames: u64,
    /// Reboots.
    pub reboots: u64,
}

/// A mock ODrive board.
#[derive(Debug)]
pub struct MockOdrive<B: CanBus> {
    bus: B,
    cfg: MockConfig,
    codec: Codec,
    axes: Vec<MockAxis>,
    now: Duration,
    clock: Option<ManualClock>,
    faults: TxFaults,
    schedule: Vec<(Duration, FaultAction)>,
    rng: ChaCha8Rng,
    delayed: VecDeque<(Duration, CanFrame)>,
    booting_until: Option<Duration>,
    sdo: Vec<(u16, SdoValue)>,
    props: PropertyTree,
    bus_voltage_v: f32,
    counters: MockCounters,
}

impl<B: CanBus> MockOdrive<B> {
    /// A powered-up board on `bus` at simulated time zero.
    pub fn new(bus: B, cfg: MockConfig) -> Self {
        let codec = Codec::new(cfg.dialect);
        let axes: Vec<MockAxis> = cfg
            .axes
            .iter()
            .map(|a| MockAxis::new(a.clone(), cfg.dialect, Duration::ZERO))
            .collect();
        let props = PropertyTree::new(&cfg, &axes);
        Self {
            props,
            bus,
            codec,
            axes,
            now: Duration::ZERO,
            clock: None,
            faults: TxFaults::default(),
            schedule: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            delayed: VecDeque::new(),
            booting_until: None,
            sdo: cfg.sdo_endpoints.clone(),
            bus_voltage_v: cfg.bus_voltage_v,
            counters: MockCounters::default(),
            cfg,
        }
    }

    /// Keep `clock` at the board's simulated time (the driver under test reads it).
    pub fn with_clock(mut self, clock: ManualClock) -> Self {
        clock.set(self.now);
        self.clock = Some(clock);
        self
    }

    /// Simulated time.
    pub fn now(&self) -> Duration {
        self.now
    }

    /// The board's configuration.
    pub fn config(&self) -> &MockConfig {
        &self.cfg
    }

    /// The axes.
    pub fn axes(&self) -> &[MockAxis] {
        &self.axes
    }

    /// The axis currently on `node`.
    pub fn axis(&self, node: NodeId) -> Option<&MockAxis> {
        self.axes.iter().find(|a| a.node_id() == node)
    }

    /// Mutable access to the axis on `node` (to script its state directly).
    pub fn axis_mut(&mut self, node: NodeId) -> Option<&mut MockAxis> {
        self.axes.iter_mut().find(|a| a.node_id() == node)
    }

    /// Mutable access to all axes, in configuration order (ASCII axis index).
    pub fn axes_mut(&mut self) -> &mut [MockAxis] {
        &mut self.axes
    }

    /// The DC bus voltage reported, V.
    pub fn bus_voltage_v(&self) -> f32 {
        self.bus_voltage_v
    }

    /// Clear the errors of every axis (ASCII `sc`) and the board's bus condition.
    pub fn clear_all_errors(&mut self) {
        for a in self.axes.iter_mut() {
            a.clear_errors();
        }
        self.bus_voltage_v = self.cfg.bus_voltage_v;
    }

    /// Counters.
    pub fn counters(&self) -> MockCounters {
        self.counters
    }

    /// The transmit faults in force.
    pub fn faults(&self) -> TxFaults {
        self.faults
    }

    /// Apply a fault action now.
    pub fn apply(&mut self, action: FaultAction) {
        match action {
            FaultAction::DropFraction(f) => self.faults.drop_fraction = f.clamp(0.0, 1.0),
            FaultAction::Delay(d) => self.faults.delay = d,
            FaultAction::Silent(on) => self.faults.silent = on,
            FaultAction::StopHeartbeats(on) => self.faults.heartbeats_stopped = on,
            FaultAction::Reboot => self.reboot(),
            FaultAction::RaiseError { node, error } => self.raise_error(node, error),
        }
    }

    /// Apply a fault action when simulated time reaches `at`.
    pub fn schedule(&mut self, at: Duration, action: FaultAction) {
        self.schedule.push((at, action));
        self.schedule.sort_by_key(|(t, _)| *t);
    }

    /// Raise an error on the axis on `node` (ignored if the board has no such node).
    pub fn raise_error(&mut self, node: NodeId, error: InjectedError) {
        if error == InjectedError::DcBusOverVoltage {
            // docs/odrive.md §5: over-voltage is a board condition; report a high bus voltage.
            self.bus_voltage_v = self.cfg.bus_voltage_v * 2.5;
        }
        if let Some(a) = self.axis_mut(node) {
            a.raise(error);
        }
    }

    /// Reboot: off the bus for `boot_time`, then power-on state (calibration kept only if
    /// pre-calibrated, position reset, errors cleared, node ids from the configuration).
    pub fn reboot(&mut self) {
        self.counters.reboots += 1;
        let until = self.now.saturating_add(self.cfg.boot_time);
        self.axes = self
            .cfg
            .axes
            .iter()
            .map(|a| MockAxis::new(a.clone(), self.cfg.dialect, until))
            .collect();
        self.booting_until = Some(until);
        self.delayed.clear();
        self.bus_voltage_v = self.cfg.bus_voltage_v;
        self.props.boot(&mut self.axes, until);
    }

    /// The type and current value of a configuration property (docs/odrive.md §11).
    pub fn property(&self, path: &str) -> Option<(ValueType, ConfigValue)> {
        self.props.get(&self.axes, path)
    }

    /// Write a configuration property; false when there is none or the value does not fit.
    pub fn set_property(&mut self, path: &str, v: ConfigValue) -> bool {
        let now = self.now;
        self.props.set(&mut self.axes, path, v, now)
    }

    /// Save the configuration and reboot (ASCII `ss`, 0.6 Reboot action 1).
    pub fn save_configuration(&mut self) {
        self.props.save(&self.axes);
        self.reboot();
    }

    /// Erase the saved configuration and reboot with defaults (ASCII `se`, Reboot action 2).
    pub fn erase_configuration(&mut self) {
        self.props.erase();
        self.reboot();
    }

    /// The mock's flat endpoint table (odrivetool's format) for CAN endpoint access.
    pub fn endpoints_json(&self) -> String {
        self.props.endpoints_json()
    }

    /// Run the board up to simulated time `t` in fixed steps.
    pub fn step_to(&mut self, t: Duration) {
        let step = self.step();
        while self.now.saturating_add(step) <= t && self.now < t {
            self.now = self.now.saturating_add(step);
            self.step_once(step);
        }
        if let Some(c) = &self.clock {
            c.set(self.now);
        }
    }

    /// Run the board to `t` on real time, stepped every `tick` by a thread that may have been
    /// stalled: of the time since the board's last step it integrates at most
    /// [`MAX_CATCH_UP_TICKS`](crate::sim::catch_up::MAX_CATCH_UP_TICKS) ticks ([`catch_up`]);
    /// the time before is skipped (the axes do not move through it, the host frames that
    /// arrived in it are handled at the first step after it). Returns the time skipped, a whole
    /// number of internal steps.
    pub fn catch_up_to(&mut self, t: Duration, tick: Duration) -> Duration {
        let (_, lost) = catch_up(t.saturating_sub(self.now), tick);
        let step = self.step();
        let whole_steps = lost.as_nanos() / step.as_nanos().max(1);
        let skipped = step.saturating_mul(u32::try_from(whole_steps).unwrap_or(u32::MAX));
        self.now = self.now.saturating_add(skipped);
        self.step_to(t);
        skipped
    }

    /// The internal step.
    fn step(&self) -> Duration {
        if self.cfg.step.is_zero() {
            super::config::DEFAULT_STEP
        } else {
            self.cfg.step
        }
    }

    /// Run the board for `dt` more.
    pub fn advance(&mut self, dt: Duration) {
        let t = self.now.saturating_add(dt);
        self.step_to(t);
    }

    fn step_once(&mut self, dt: Duration) {
        let now = self.now;
        if let Some(c) = &self.clock {
            c.set(now);
        }
        while let Some((at, action)) = self.schedule.first().copied() {
            if at > now {
                break;
            }
            self.schedule.remove(0);
            self.apply(action);
        }
        let booting = self.booting_until.is_some_and(|u| now < u);
        if !booting {
            self.booting_until = None;
        }
        // Receive everything that arrived (while booting the MCU hears nothing).
        while let Ok(Some(item)) = self.bus.try_recv() {
            if booting {
                continue;
            }
            if let BusEvent::Frame(f) = item.event {
                self.on_frame(&f);
            }
        }
        if booting {
            return;
        }
        for a in self.axes.iter_mut() {
            a.step(dt, now);
        }
        // Cyclic messages.
        for i in 0..self.axes.len() {
            let Some(a) = self.axes.get_mut(i) else {
                continue;
            };
            let node = a.node_id();
            let hb_period = a.config().heartbeat_period;
            let enc_period = a.config().encoder_period;
            let mut out = Vec::new();
            if !hb_period.is_zero() && now >= a.next_heartbeat {
                a.next_heartbeat = now.saturating_add(hb_period);
                out.push((true, a.heartbeat()));
            }
            if !enc_period.is_zero() && now >= a.next_encoder {
                a.next_encoder = now.saturating_add(enc_period);
                out.push((false, a.encoder_estimates()));
            }
            for (is_hb, m) in out {
                if is_hb && self.faults.heartbeats_stopped {
                    continue;
                }
                self.transmit(node, &m);
            }
        }
        self.release_delayed();
    }

    fn release_delayed(&mut self) {
        while let Some((at, frame)) = self.delayed.front().copied() {
            if at > self.now {
                break;
            }
            self.delayed.pop_front();
            self.put_on_bus(&frame);
        }
    }

    fn put_on_bus(&mut self, frame: &CanFrame) {
        match self.bus.try_send(frame) {
            Ok(()) => self.counters.sent += 1,
            Err(_) => self.counters.tx_refused += 1,
        }
    }

    /// Send a message through the fault filter.
    fn transmit(&mut self, node: NodeId, msg: &Message) {
        let Ok(frame) = self.codec.encode(node, msg) else {
            return;
        };
        if self.faults.silent {
            self.counters.suppressed += 1;
            return;
        }
        if self.faults.drop_fraction > 0.0 && self.rng.random::<f64>() < self.faults.drop_fraction {
            self.counters.dropped += 1;
            return;
        }
        if self.faults.delay.is_zero() {
            self.put_on_bus(&frame);
        } else {
            self.delayed
                .push_back((self.now.saturating_add(self.faults.delay), frame));
        }
    }

    fn on_frame(&mut self, frame: &CanFrame) {
        let decoded = match self.codec.decode(frame) {
            Ok(d) => d,
            Err(_) => {
                self.counters.bad_frames += 1;
                return;
            }
        };
        let node = decoded.node;
        let now = self.now;
        // Broadcast / addressing messages (0.6, docs/odrive.md §6).
        if self.cfg.dialect == Dialect::V06 {
            match decoded.message {
                Message::Request(Cmd::Address) => {
                    if node.is_broadcast() || self.axes.iter().any(|a| a.node_id() == node) {
                        self.counters.received += 1;
                        let replies: Vec<(NodeId, Message)> = self
                            .axes
                            .iter()
                            .map(|a| {
                                (
                                    a.node_id(),
                                    Message::Address {
                                        node_id: a.node_id(),
                                        serial_number: self.cfg.serial_number,
                                        // Replies carry byte 7 (DLC 8), host assignments
                                        // may not (DLC 7); that tells them apart [inf].
                                        connection_id: Some(0),
                                    },
                                )
                            })
                            .collect();
                        for (n, m) in replies {
                            self.transmit(n, &m);
                        }
                    }
                    return;
                }
                Message::Address {
                    node_id,
                    serial_number,
                    connection_id: None,
                } => {
                    self.counters.received += 1;
                    let mine = serial_number == self.cfg.serial_number;
                    for a in self.axes.iter_mut() {
                        if mine {
                            a.set_node_id(node_id);
                        } else if a.node_id() == node_id {
                            a.set_node_id(NodeId::BROADCAST);
                        }
                    }
                    return;
                }
                _ => {}
            }
        }
        let broadcast = node.is_broadcast() && self.cfg.dialect == Dialect::V06;
        let Some(idx) = self.axes.iter().position(|a| a.node_id() == node) else {
            if broadcast {
                match decoded.message {
                    Message::Reboot06 { .. } => self.reboot(),
                    Message::ClearErrors06 { .. } => {
                        for a in self.axes.iter_mut() {
                            a.clear_errors();
                        }
                    }
                    _ => {}
                }
            }
            return;
        };
        self.counters.received += 1;
        if let Some(a) = self.axes.get_mut(idx) {
            a.feed_watchdog(now);
        }
        match decoded.message {
            Message::Request(cmd) => {
                if let Some(reply) = self.reply(idx, cmd) {
                    self.transmit(node, &reply);
                }
            }
            Message::ClearErrors05 => {
                // 0.5: odrv.clear_errors() clears both axes of the board (docs/odrive.md §2, 0x18).
                for a in self.axes.iter_mut() {
                    a.clear_errors();
                }
                self.bus_voltage_v = self.cfg.bus_voltage_v;
            }
            Message::ClearErrors06 { .. } => {
                if let Some(a) = self.axes.get_mut(idx) {
                    a.clear_errors();
                }
                self.bus_voltage_v = self.cfg.bus_voltage_v;
            }
            Message::Reboot05 => self.reboot(),
            Message::Reboot06 { action } => match action {
                RebootAction::Reboot => self.reboot(),
                RebootAction::SaveConfiguration => self.save_configuration(),
                RebootAction::EraseConfiguration => self.erase_configuration(),
                RebootAction::EnterDfuMode => self.go_dfu(),
            },
            Message::EnterDfuMode => self.go_dfu(),
            Message::SetAxisNodeId { node_id } => {
                if let Some(a) = self.axes.get_mut(idx) {
                    a.set_node_id(node_id);
                }
            }
            Message::RxSdo {
                opcode,
                endpoint_id,
                value,
            } => self.on_sdo(node, opcode, endpoint_id, value),
            Message::GetAdcVoltageRequest { gpio } => {
                // 0.5.6: no reply for GPIO numbers the board does not have (v3: 8 GPIOs).
                if gpio < 8 {
                    let m = Message::GetAdcVoltage {
                        adc_voltage_v: 1.65,
                    };
                    self.transmit(node, &m);
                }
            }
            ref m => {
                if let Some(a) = self.axes.get_mut(idx) {
                    a.handle(m, now);
                }
            }
        }
    }

    fn go_dfu(&mut self) {
        // A board in DFU mode is off the CAN bus until reset; model as a very long boot.
        self.reboot();
        self.booting_until = Some(Duration::MAX);
    }

    fn on_sdo(&mut self, node: NodeId, opcode: SdoOpcode, endpoint_id: u16, value: SdoValue) {
        // The property tree's endpoints first (docs/odrive.md §11), then the configured extras;
        // an endpoint in neither is not answered.
        let reply = match opcode {
            SdoOpcode::Read => self.sdo_read_value(endpoint_id),
            SdoOpcode::Write => (self.sdo_write_value(endpoint_id, value)
                && self.cfg.sdo_write_confirms)
                .then_some(value),
        };
        if let Some(value) = reply {
            self.transmit(node, &Message::TxSdo { endpoint_id, value });
        }
    }

    /// The bytes of endpoint `id`, if the board has it.
    fn sdo_read_value(&self, id: u16) -> Option<SdoValue> {
        match self.props.endpoint(id) {
            Some((path, ty)) => Some(
                self.property(path)
                    .and_then(|(_, v)| ty.to_sdo(v).ok())
                    .unwrap_or(SdoValue::EMPTY),
            ),
            None => self.sdo_value(id),
        }
    }

    /// Write endpoint `id`; false when the board has no such endpoint or refuses the bytes.
    fn sdo_write_value(&mut self, id: u16, value: SdoValue) -> bool {
        if let Some((path, ty)) = self.props.endpoint(id) {
            let path = path.to_owned();
            return ty
                .from_sdo(&value)
                .is_ok_and(|v| self.set_property(&path, v));
        }
        match self.sdo.iter_mut().find(|(e, _)| *e == id) {
            Some(slot) => {
                slot.1 = value;
                true
            }
            None => false,
        }
    }

    /// The current value of an SDO endpoint.
    pub fn sdo_value(&self, endpoint_id: u16) -> Option<SdoValue> {
        self.sdo
            .iter()
            .find(|(id, _)| *id == endpoint_id)
            .map(|(_, v)| *v)
    }

    fn reply(&self, idx: usize, cmd: Cmd) -> Option<Message> {
        match cmd {
            Cmd::GetVersion => Some(Message::GetVersion {
                protocol_version: 2,
                hw_version_major: self.cfg.hw_version.0,
                hw_version_minor: self.cfg.hw_version.1,
                hw_version_variant: self.cfg.hw_version.2,
                fw_version_major: self.cfg.fw_version.0,
                fw_version_minor: self.cfg.fw_version.1,
                fw_version_revision: self.cfg.fw_version.2,
                fw_version_unreleased: 0,
            }),
            Cmd::GetBusVoltageCurrent => {
                let current_a = self
                    .axes
                    .iter()
                    .map(|a| {
                        (a.torque_target_nm() * a.wheel().speed_rad_s()).abs() as f32
                            / self.bus_voltage_v.max(1.0)
                    })
                    .sum();
                Some(Message::GetBusVoltageCurrent {
                    bus_voltage_v: self.bus_voltage_v,
                    bus_current_a: current_a,
                })
            }
            _ => self.axes.get(idx)?.reply_axis(cmd),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::VirtualBus;
    use crate::sim::odrive::MockAxisConfig;
    use drivebus_protocol::odrive::can::AxisState;
    use proptest::prelude::*;

    /// A calibrated v0.5 board on `bus` with node 0 in closed-loop velocity control at
    /// `vel_turns_s`, run for 1 s of simulated time.
    fn spinning_board(bus: &VirtualBus, vel_turns_s: f32) -> MockOdrive<crate::can::VirtualSocket> {
        let n0 = NodeId::new(0).unwrap();
        let cfg = MockConfig::v05(n0, NodeId::new(1).unwrap()).map_axes(MockAxisConfig::calibrated);
        let mut board = MockOdrive::new(bus.socket(), cfg);
        let axis = board.axis_mut(n0).unwrap();
        axis.request_state(AxisState::ClosedLoopControl, Duration::ZERO);
        axis.handle(
            &Message::SetInputVel {
                vel_turns_s,
                torque_ff_nm: 0.0,
            },
            Duration::ZERO,
        );
        board.step_to(Duration::from_secs(1));
        board
    }

    #[test]
    fn a_stalled_real_time_step_integrates_twenty_ticks_of_the_gap_and_skips_the_rest() {
        let bus = VirtualBus::new("stall");
        let mut host = bus.socket();
        let n0 = NodeId::new(0).unwrap();
        let tick = Duration::from_millis(1);
        let mut board = spinning_board(&bus, 2.0);
        assert_eq!(
            board.axis(n0).unwrap().state(),
            AxisState::ClosedLoopControl
        );
        let vel = board.axis(n0).unwrap().true_vel_turns_s();
        assert!(vel > 1.5 && vel <= 2.0 + 1e-9, "{vel}");
        // An on-time tick integrates all of its (short) gap.
        assert_eq!(
            board.catch_up_to(Duration::from_millis(1_003), tick),
            Duration::ZERO
        );
        assert_eq!(board.now(), Duration::from_millis(1_003));
        // The thread stalls for 5 s; the host reversed the wheel just before it ran again.
        let before_turns = board.axis(n0).unwrap().wheel().angle_rad() / std::f64::consts::TAU;
        let reverse = Codec::new(Dialect::V05)
            .encode(
                n0,
                &Message::SetInputVel {
                    vel_turns_s: -2.0,
                    torque_ff_nm: 0.0,
                },
            )
            .unwrap();
        host.try_send(&reverse).unwrap();
        let resumed = Duration::from_millis(6_003);
        let skipped = board.catch_up_to(resumed, tick);
        assert_eq!(board.now(), resumed);
        assert_eq!(skipped, Duration::from_millis(5_000 - 20));
        let moved_turns =
            board.axis(n0).unwrap().wheel().angle_rad() / std::f64::consts::TAU - before_turns;
        // 20 ms at no more than 2 turns/s: at most 0.04 turns, where integrating the gap with
        // the reversed setpoint would have turned the wheel back by about 10 turns.
        assert!(moved_turns.abs() <= 0.04 + 1e-9, "{moved_turns}");
        assert!(board.axis(n0).unwrap().true_vel_turns_s() < 2.0);
        // Simulated time (step_to) still integrates every step of a long advance: 5 s at no
        // less than the speed reached after the first second.
        let mut sim = spinning_board(&bus, 2.0);
        let start_turns = sim.axis(n0).unwrap().wheel().angle_rad() / std::f64::consts::TAU;
        sim.step_to(Duration::from_secs(6));
        let sim_turns = sim.axis(n0).unwrap().wheel().angle_rad() / std::f64::consts::TAU;
        let turned = sim_turns - start_turns;
        assert!(
            turned >= 5.0 * vel - 1e-6 && turned <= 10.0 + 1e-6,
            "{turned}"
        );
    }

    proptest! {
        /// A mock board survives any host frame (NaN setpoints included) without panicking.
        #[test]
        fn any_host_frame_is_survived(
            frames in proptest::collection::vec(
                (0u16..0x800, proptest::collection::vec(any::<u8>(), 0..=8), any::<bool>()),
                1..64,
            ),
            v06 in any::<bool>(),
        ) {
            let bus = VirtualBus::new("prop");
            let mut host = bus.socket();
            let n0 = NodeId::new(0).unwrap();
            let cfg = if v06 {
                MockConfig::v06(n0)
            } else {
                MockConfig::v05(n0, NodeId::new(1).unwrap())
            }
            .map_axes(MockAxisConfig::calibrated);
            let mut mock = MockOdrive::new(bus.socket(), cfg);
            for (id, data, rtr) in &frames {
                let f = if *rtr {
                    CanFrame::new_standard_remote(*id, data.len())
                } else {
                    CanFrame::new_standard(*id, data)
                };
                if let Some(f) = f {
                    host.try_send(&f).unwrap();
                }
                mock.advance(Duration::from_millis(1));
            }
            prop_assert!(mock.now() >= Duration::from_millis(frames.len() as u64));
        }
    }
}
