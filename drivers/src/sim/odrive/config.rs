//! Configuration of a mock ODrive board and its axes: firmware dialect, node ids, cyclic rates,
//! watchdog, controller defaults, motor model and calibration times.

use std::time::Duration;

use drivebus_protocol::odrive::can::{CanError, Dialect, NodeId, SdoValue};

use crate::sim::physics::WheelMotorParams;

/// Internal control/integration step: the ODrive current loop runs at 8 kHz
/// (0.5 firmware `current_meas_hz`), so 125 µs.
pub const DEFAULT_STEP: Duration = Duration::from_micros(125);

/// One axis of the mock.
#[derive(Debug, Clone, PartialEq)]
pub struct MockAxisConfig {
    /// CAN node id.
    pub node_id: NodeId,
    /// Motor and encoder calibrated at power-on (`pre_calibrated` saved in the configuration).
    pub pre_calibrated: bool,
    /// Heartbeat period; zero disables (docs/odrive.md §4 default 100 ms).
    pub heartbeat_period: Duration,
    /// Encoder-estimates period; zero disables (default 10 ms).
    pub encoder_period: Duration,
    /// CAN watchdog: without a frame to the node for this long in closed loop, error and IDLE.
    pub watchdog_timeout: Option<Duration>,
    /// The wheel the motor drives (docs/control.md §3.2 nominal by default).
    pub wheel: WheelMotorParams,
    /// Motor torque constant, N m/A [inf: a hub motor of the forklift's size].
    pub torque_constant_nm_per_a: f64,
    /// Initial `controller.config.vel_limit`, turns/s.
    pub vel_limit_turns_s: f32,
    /// Overspeed error above `vel_limit × tolerance` (0.5 `vel_limit_tolerance` default 1.2).
    pub vel_limit_tolerance: f32,
    /// Initial current limit, A (0.5 `motor.config.current_lim` default 10 A).
    pub current_limit_a: f32,
    /// Initial position gain, (turns/s)/turn (firmware default 20).
    pub pos_gain: f32,
    /// Initial velocity gain, N m/(turn/s) [inf: tuned for the paper's wheel].
    pub vel_gain: f32,
    /// Initial velocity integrator gain, N m/turn [inf: tuned for the paper's wheel].
    pub vel_integrator_gain: f32,
    /// Encoder PLL bandwidth, rad/s (firmware `encoder.config.bandwidth` default 1000).
    pub encoder_bandwidth_rad_s: f64,
    /// Time MOTOR_CALIBRATION takes.
    pub motor_calibration_time: Duration,
    /// Time ENCODER_OFFSET_CALIBRATION takes.
    pub encoder_calibration_time: Duration,
}

impl MockAxisConfig {
    /// An axis on `node_id` with the firmware defaults above, not calibrated.
    pub fn new(node_id: NodeId) -> Self {
        Self {
            node_id,
            pre_calibrated: false,
            heartbeat_period: Duration::from_millis(100),
            encoder_period: Duration::from_millis(10),
            watchdog_timeout: None,
            wheel: WheelMotorParams::paper_nominal(),
            torque_constant_nm_per_a: 0.5,
            vel_limit_turns_s: 10.0,
            vel_limit_tolerance: 1.2,
            current_limit_a: 10.0,
            pos_gain: 20.0,
            vel_gain: 0.5,
            vel_integrator_gain: 2.0,
            encoder_bandwidth_rad_s: 1000.0,
            motor_calibration_time: Duration::from_millis(400),
            encoder_calibration_time: Duration::from_millis(600),
        }
    }

    /// The same, calibrated at power-on.
    pub fn calibrated(mut self) -> Self {
        self.pre_calibrated = true;
        self
    }
}

/// One mock board.
#[derive(Debug, Clone, PartialEq)]
pub struct MockConfig {
    /// Firmware dialect the board speaks.
    pub dialect: Dialect,
    /// Its axes (0.5 boards have two, 0.6 boards one; not enforced, so a test can model more).
    pub axes: Vec<MockAxisConfig>,
    /// 48-bit serial number (0.6 Address reply).
    pub serial_number: u64,
    /// Hardware version (product line, minor, variant) for Get_Version.
    pub hw_version: (u8, u8, u8),
    /// Firmware version (major, minor, revision) for Get_Version.
    pub fw_version: (u8, u8, u8),
    /// Whether SDO writes are confirmed by a TxSdo (0.6.11+, docs/odrive.md §6).
    pub sdo_write_confirms: bool,
    /// SDO endpoints and their initial values.
    pub sdo_endpoints: Vec<(u16, SdoValue)>,
    /// DC bus voltage reported, V.
    pub bus_voltage_v: f32,
    /// Time a reboot keeps the board off the bus.
    pub boot_time: Duration,
    /// Internal fixed step.
    pub step: Duration,
    /// Seed of the fault-injection random generator.
    pub seed: u64,
}

impl MockConfig {
    /// A 0.5.6 ODrive v3.6 with two axes on `node_a`, `node_b`.
    pub fn v05(node_a: NodeId, node_b: NodeId) -> Self {
        Self::with_axes(
            Dialect::V05,
            vec![MockAxisConfig::new(node_a), MockAxisConfig::new(node_b)],
        )
        .hw((3, 6, 56))
        .fw((0, 5, 6))
    }

    /// A 0.6.11 ODrive Pro with one axis on `node`.
    pub fn v06(node: NodeId) -> Self {
        Self::with_axes(Dialect::V06, vec![MockAxisConfig::new(node)])
    }

    /// The usual board of `dialect` with its first axis on `first`: a v3.6 on 0.5 (two axes,
    /// `first` and `first + 1`, refused when that passes node 63), a Pro on 0.6 (one axis).
    pub fn board(dialect: Dialect, first: NodeId) -> Result<Self, CanError> {
        Ok(match dialect {
            Dialect::V05 => Self::v05(first, NodeId::new(first.get().saturating_add(1))?),
            Dialect::V06 => Self::v06(first),
        })
    }

    /// A board of `dialect` with the given axes.
    pub fn with_axes(dialect: Dialect, axes: Vec<MockAxisConfig>) -> Self {
        Self {
            dialect,
            axes,
            serial_number: 0x3A5F_1234_5678,
            hw_version: (4, 4, 58),
            fw_version: (0, 6, 11),
            sdo_write_confirms: true,
            sdo_endpoints: Vec::new(),
            bus_voltage_v: 24.0,
            boot_time: Duration::from_millis(50),
            step: DEFAULT_STEP,
            seed: 1,
        }
    }

    /// Set the hardware version.
    pub fn hw(mut self, v: (u8, u8, u8)) -> Self {
        self.hw_version = v;
        self
    }

    /// Set the firmware version.
    pub fn fw(mut self, v: (u8, u8, u8)) -> Self {
        self.fw_version = v;
        self
    }

    /// Change every axis with `f`.
    pub fn map_axes(mut self, f: impl Fn(MockAxisConfig) -> MockAxisConfig) -> Self {
        self.axes = self.axes.into_iter().map(f).collect();
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).expect("node id")
    }

    #[test]
    fn the_usual_board_of_each_dialect() {
        let v05 = MockConfig::board(Dialect::V05, n(4)).expect("v3.6");
        assert_eq!(v05.dialect, Dialect::V05);
        let nodes: Vec<u8> = v05.axes.iter().map(|a| a.node_id.get()).collect();
        assert_eq!(nodes, vec![4, 5]);
        assert_eq!(v05.fw_version, (0, 5, 6));
        let v06 = MockConfig::board(Dialect::V06, n(63)).expect("Pro");
        assert_eq!(v06.axes.len(), 1);
        assert_eq!(v06.fw_version, (0, 6, 11));
        // A v3.6's second axis would be node 64.
        assert_eq!(
            MockConfig::board(Dialect::V05, n(63)).map(|c| c.axes.len()),
            Err(CanError::NodeIdOutOfRange { node_id: 64 })
        );
    }
}
