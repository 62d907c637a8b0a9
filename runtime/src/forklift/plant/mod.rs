//! The plants: the built-in machine's mock devices, which a runner drives exactly as it would
//! drive hardware, through the real drivers. Two clocks, one device construction:
//!
//! - [`simulated_time`]: the mocks stepped by the runner to each cycle's time
//!   ([`SimTimePlant`]); the MR-J4 stations behind an in-memory RS-422 line; deterministic.
//! - [`real_time`]: the mocks stepped by a physics thread on the monotonic clock
//!   ([`RealTimePlant`]); the stations behind a pseudo-terminal.
//!
//! Both build the same devices from the config (`build_boards`, `build_stations`): two mock
//! ODrive v3.6 boards (firmware 0.5) of two axes, each on its own socket of a [`CanMedium`] (the
//! in-process virtual bus or a SocketCAN interface such as `vcan0`), and two mock MR-J4
//! amplifiers in the mode the config's lift commands need (analog: speed control, whose VC
//! command-to-angle response is the identified `1 / (j_n s^2 + b_n s)`) with their simulated
//! analog command outputs and A/B encoder inputs; both hand the runner the same
//! [`PlantDevices`] and take the same faults ([`SimFaults`] before bring-up, [`Plant`] while
//! running). Every plant is the config's `[sim]` ([`ForkliftConfig::sim_plants`]: each wheel's
//! and each carrier's identified model, the loads, the effects), the same the twin realises;
//! the wheels share a chassis and the carriers a pallet ([`Couplings`]).

mod ascii_line;
pub mod builtin;
pub mod coupling;
pub mod real_time;
pub mod simulated_time;

use std::time::Duration;

use drivebus_drivers::can::{
    BusError, CanBus, CanIface, Filter, IfaceBus, VirtualBus, VirtualSocket,
};
use drivebus_drivers::mrj4::io::simulated::{SimAnalogOut, SimEncoderIn};
use drivebus_drivers::odrive::{Clock, ManualClock};
use drivebus_drivers::serial::LineFraming;
use drivebus_drivers::sim::mrj4::{MockStation, MockStationConfig};
use drivebus_drivers::sim::odrive::{
    FaultAction, InjectedError, MockAxisConfig, MockConfig, MockOdrive,
};
use drivebus_protocol::mrj4::alarm::AlarmNo;
use drivebus_protocol::mrj4::io::InputPins;
use drivebus_protocol::odrive::can::{Dialect, NodeId};
use thiserror::Error;

pub use builtin::{BUILTIN_CONFIG_TOML, builtin_config};
pub use coupling::Couplings;
pub use real_time::RealTimePlant;
pub use simulated_time::SimTimePlant;

use super::config::{self, ForkliftConfig};
use super::hardware::Rs422Line;
use super::slow_side::LineMedium;
use crate::twin::plant::SimPlants;

/// Axes per mock board (an ODrive v3.6 drives two motors).
const AXES_PER_BOARD: usize = 2;

/// The lift's two carriers (master, slave).
pub const CARRIERS: usize = 2;

/// Where the carriers start, mm above the bottom end stop of their stroke: the machine's 0 mm
/// (its encoder counters start there), clear of the hard stop so that holding 0 mm never pushes
/// a carrier into it (an amplifier in speed control would wind its torque up against the stop).
pub const START_HEIGHT_MM: f64 = 1.0;

/// CAN Simple arbitration id = node id << 5 | command (docs/odrive.md §1): the mask of the node bits.
const NODE_ID_MASK: u16 = 0x7E0;

/// Why a plant could not be built or started, or a fault could not be injected.
#[derive(Debug, Error)]
pub enum PlantError {
    /// The simulation models exactly one CAN bus of four axes.
    #[error(
        "the simulated machine has one CAN bus with 4 axes; the config has {buses} bus(es) with {axes} axes (fix: one [[can]] with four [[can.node]])"
    )]
    Shape {
        /// Configured buses.
        buses: usize,
        /// Configured axes in total.
        axes: usize,
    },
    /// The simulation models exactly two amplifiers.
    #[error(
        "the simulated machine has 2 MR-J4 stations; the config has {0} (fix: two [[serial.station]])"
    )]
    Stations(usize),
    /// A configured node id is not a CAN Simple node id.
    #[error("node id {0} is not a CAN Simple node id 0..=62")]
    NodeId(u8),
    /// The config names a firmware dialect the mock boards do not speak.
    #[error(
        "simulated plant: the mock ODrive boards speak firmware 0.5; the config's [[can]] says {0:?} (fix: dialect = \"0.5\")"
    )]
    Dialect(Dialect),
    /// A mock amplifier could not be built.
    #[error("mock MR-J4 station {station}: {reason}")]
    Station {
        /// The station number.
        station: u8,
        /// What went wrong.
        reason: String,
    },
    /// A socket for a mock board or the driver could not be opened or set up.
    #[error("simulated machine on CAN interface {iface}: {source}")]
    Bus {
        /// The interface (or virtual bus) name.
        iface: String,
        /// The bus error, which names the fix.
        source: BusError,
    },
    /// The physics tick is not usable.
    #[error("simulated plant: physics tick {0:?} must be between 100 us and 100 ms")]
    Tick(Duration),
    /// A plant thread could not be started.
    #[error("simulated plant: cannot start the {what} thread: {source}")]
    Thread {
        /// Which thread.
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// The RS-422 line server failed.
    #[error("simulated plant: RS-422 line: {0}")]
    Line(String),
    /// No mock board carries this node.
    #[error("simulated plant: no mock board carries node {0} (the config's nodes are the plant's)")]
    UnknownNode(u8),
    /// No mock amplifier answers to this station number.
    #[error("simulated plant: no mock amplifier is station {0}")]
    UnknownStation(u8),
    /// A plant thread panicked.
    #[error("simulated plant: the {0} thread panicked")]
    Panicked(&'static str),
}

/// Something CAN sockets are opened on: the in-process [`VirtualBus`] or a named SocketCAN
/// interface or a socketcand server ([`CanIface`]). A plant opens one socket per mock board, one for the
/// driver and one for the bus monitor.
pub trait CanMedium: std::fmt::Debug + Send {
    /// The socket type opened on this medium.
    type Socket: CanBus + Send + 'static;
    /// The medium's name (interface or virtual bus name), for errors and logs.
    fn name(&self) -> String;
    /// Open a new socket on the medium.
    fn open_socket(&self) -> Result<Self::Socket, BusError>;
}

impl CanMedium for VirtualBus {
    type Socket = VirtualSocket;
    fn name(&self) -> String {
        // Every socket on the bus reports the bus's name as its interface.
        self.socket().interface().to_owned()
    }
    fn open_socket(&self) -> Result<VirtualSocket, BusError> {
        Ok(self.socket())
    }
}

/// A bus by name: a SocketCAN interface (`vcan0`, `can0`), where each
/// [`CanMedium::open_socket`] is a new raw socket bound to it, or a bus served over socketcand
/// (`socketcand://HOST:PORT/CHANNEL`), where each is a new connection to the server.
impl CanMedium for CanIface {
    type Socket = IfaceBus;
    fn name(&self) -> String {
        self.to_string()
    }
    fn open_socket(&self) -> Result<IfaceBus, BusError> {
        self.open()
    }
}

/// What to break in the simulated machine before bring-up (fault injection for tests and demos).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimFaults {
    /// This node's mock axis starts uncalibrated (CLOSED_LOOP_CONTROL is refused).
    pub uncalibrated_node: Option<u8>,
    /// This node's board never sends (no heartbeat at all).
    pub silent_node: Option<u8>,
    /// This node's mock axis starts with a latched encoder error.
    pub error_node: Option<u8>,
}

/// What a plant hands the runner: the devices behind the real drivers.
#[derive(Debug)]
pub struct PlantDevices<S: CanBus> {
    /// The driver's socket on the plant's bus (opened before the boards', so it hears their
    /// first frames). The mocks speak firmware 0.5.
    pub can: S,
    /// A second socket on the same bus, for the bus monitor (load, candump record).
    pub monitor: S,
    /// The clock the mock boards step on; the driver must stamp with it.
    pub clock: std::sync::Arc<dyn Clock>,
    /// The RS-422 line: 8E1 at the config's baud, the config's MR-J4 link settings and
    /// dialect, the stations by carrier.
    pub line: Rs422Line,
    /// Where the line's bytes go (a pseudo-terminal, or the in-memory line).
    pub medium: LineMedium,
    /// The lift command outputs, carrier 1 (master) then carrier 2 (slave).
    pub lift_out: [SimAnalogOut; CARRIERS],
    /// The lift encoder inputs, carrier 1 then carrier 2.
    pub lift_in: [SimEncoderIn; CARRIERS],
}

/// Fault injection while a plant runs, the same on both clocks.
pub trait Plant {
    /// The socket type of the plant's mock boards.
    type Socket: CanBus;

    /// The plant's time (the drivers' clock).
    fn now(&self) -> Duration;

    /// Run `f` on the mock board carrying `node` (both of its axes).
    fn with_board<T>(
        &mut self,
        node: u8,
        f: impl FnOnce(&mut MockOdrive<Self::Socket>) -> T,
    ) -> Result<T, PlantError>;

    /// Run `f` on the mock amplifier that is `station`.
    fn with_station<T>(
        &mut self,
        station: u8,
        f: impl FnOnce(&mut MockStation) -> T,
    ) -> Result<T, PlantError>;

    /// Silence (or un-silence) the board carrying `node`: both of its axes stop sending.
    fn silence_node(&mut self, node: u8, silent: bool) -> Result<(), PlantError> {
        self.with_board(node, |b| b.apply(FaultAction::Silent(silent)))
    }

    /// Raise `error` on the axis `node` (it latches until Clear_Errors).
    fn raise_axis_error(&mut self, node: u8, error: InjectedError) -> Result<(), PlantError> {
        let n = NodeId::new(node).map_err(|_| PlantError::UnknownNode(node))?;
        self.with_board(node, |b| b.raise_error(n, error))
    }

    /// Freeze (or release) the A/B encoder output of the amplifier `station`: the host's
    /// counter keeps the count it had while the amplifier's own feedback (its cumulative
    /// feedback pulses) follows the motor on, as with a broken encoder cable.
    fn freeze_encoder_output(&mut self, station: u8, frozen: bool) -> Result<(), PlantError> {
        self.with_station(station, |s| s.faults.encoder_output_cut = frozen)
    }

    /// Raise `alarm` on the amplifier `station` (it latches until reset or power cycle).
    fn raise_amplifier_alarm(&mut self, station: u8, alarm: AlarmNo) -> Result<(), PlantError> {
        self.with_station(station, |s| s.raise_alarm(alarm))
    }
}

fn node(id: u8) -> Result<NodeId, PlantError> {
    NodeId::new(id).map_err(|_| PlantError::NodeId(id))
}

/// The error of a socket of `medium` that could not be opened or set up.
pub(crate) fn bus_err(medium: &impl CanMedium) -> impl FnOnce(BusError) -> PlantError + '_ {
    move |source| PlantError::Bus {
        iface: medium.name(),
        source,
    }
}

/// The config's one bus of four nodes in firmware 0.5, or why the plant cannot model it.
pub(crate) fn sim_bus(config: &ForkliftConfig) -> Result<&config::CanBus, PlantError> {
    let axes: usize = config.can.iter().map(|b| b.nodes.len()).sum();
    let [bus_cfg] = config.can.as_slice() else {
        return Err(PlantError::Shape {
            buses: config.can.len(),
            axes,
        });
    };
    if bus_cfg.nodes.len() != 2 * AXES_PER_BOARD {
        return Err(PlantError::Shape { buses: 1, axes });
    }
    let dialect = bus_cfg.dialect.dialect();
    if dialect != Dialect::V05 {
        return Err(PlantError::Dialect(dialect));
    }
    Ok(bus_cfg)
}

/// The two mock boards (firmware 0.5 on ODrive v3.6) for `bus_cfg`'s four nodes, each on its own
/// socket of `medium` with receive filters for its own nodes, `faults` applied; on `clock` when
/// given (simulated time), else on their own time from zero.
pub(crate) fn build_boards<M: CanMedium>(
    plants: &SimPlants,
    bus_cfg: &config::CanBus,
    faults: SimFaults,
    medium: &M,
    clock: Option<&ManualClock>,
) -> Result<Vec<MockOdrive<M::Socket>>, PlantError> {
    // Each wheel realises its `[sim.plant.wheel]` model around the shared chassis.
    let wheels = plants.chassis.wheel_params(&plants.wheels);
    let heartbeat = Duration::from_millis(u64::from(bus_cfg.heartbeat_rate_ms));
    let encoder = Duration::from_millis(u64::from(bus_cfg.encoder_rate_ms));
    let mut boards = Vec::with_capacity(2);
    for pair in bus_cfg.nodes.chunks(AXES_PER_BOARD) {
        let mut axes = Vec::with_capacity(AXES_PER_BOARD);
        let mut filters = Vec::with_capacity(AXES_PER_BOARD);
        for n in pair {
            let mut a = MockAxisConfig::new(node(n.id)?);
            a.pre_calibrated = faults.uncalibrated_node != Some(n.id);
            a.heartbeat_period = heartbeat;
            a.encoder_period = encoder;
            if let Some(w) = wheels.get(n.wheel.index()) {
                a.wheel = *w;
            }
            axes.push(a);
            // The board hears only frames for its own nodes (what a real board's CAN filter
            // passes to its axes; docs/odrive.md §1 id layout).
            filters.push(Filter::standard(u16::from(n.id) << 5, NODE_ID_MASK));
        }
        let mut socket = medium.open_socket().map_err(bus_err(medium))?;
        socket.set_filters(&filters).map_err(bus_err(medium))?;
        // docs/odrive.md §1: ODrive v3.6 with firmware 0.5.6.
        let cfg = MockConfig::with_axes(Dialect::V05, axes)
            .hw((3, 6, 56))
            .fw((0, 5, 6));
        let mut board = MockOdrive::new(socket, cfg);
        if let Some(c) = clock {
            board = board.with_clock(c.clone());
        }
        if let Some(n) = pair.iter().find(|n| faults.error_node == Some(n.id)) {
            board.raise_error(node(n.id)?, InjectedError::EncoderFailure);
        }
        if pair.iter().any(|n| faults.silent_node == Some(n.id)) {
            board.apply(FaultAction::Silent(true));
        }
        boards.push(board);
    }
    Ok(boards)
}

/// The mock amplifiers (carrier 1 then carrier 2) and the controller's halves of their
/// analog command outputs and encoder inputs.
pub(crate) type SimStations = (
    Vec<MockStation>,
    [SimAnalogOut; CARRIERS],
    [SimEncoderIn; CARRIERS],
);

/// The two mock amplifiers in the mode the config's lift commands need, ordered by carrier
/// (1 master, 2 slave), each realising its carrier's `[sim]` plant, and the controller's halves
/// of their analog command outputs and encoder inputs.
pub(crate) fn build_stations(
    config: &ForkliftConfig,
    plants: &SimPlants,
) -> Result<SimStations, PlantError> {
    let mut configured = config.serial.stations.clone();
    if configured.len() != CARRIERS {
        return Err(PlantError::Stations(configured.len()));
    }
    configured.sort_by_key(|st| st.carrier);
    let mode = crate::forklift::bringup::amplifier_mode(config);
    let mut stations = Vec::with_capacity(CARRIERS);
    let mut outs = Vec::with_capacity(CARRIERS);
    let mut ins = Vec::with_capacity(CARRIERS);
    for (st, plant) in configured.iter().zip(plants.lift.iter()) {
        let mut sc = MockStationConfig::new(st.station, mode);
        sc.plant = *plant;
        sc.height_mm = START_HEIGHT_MM;
        sc.baud = config.serial.baud;
        // The mock answers by the same [F]/[A] settings the driver uses (config `[mrj4]`).
        sc.settings = config.mrj4.clone();
        let (mut mock, io) = MockStation::new(sc).map_err(|e| PlantError::Station {
            station: st.station,
            reason: e.to_string(),
        })?;
        // The stroke-end switches are closed (wired) mid-stroke.
        mock.set_input_pins(InputPins::CN1_43 | InputPins::CN1_44);
        stations.push(mock);
        outs.push(io.analog);
        ins.push(io.encoder);
    }
    let (Ok(lift_out), Ok(lift_in)) = (
        <[SimAnalogOut; CARRIERS]>::try_from(outs),
        <[SimEncoderIn; CARRIERS]>::try_from(ins),
    ) else {
        return Err(PlantError::Stations(configured.len()));
    };
    Ok((stations, lift_out, lift_in))
}

/// The RS-422 line of the plant's stations at `port`: 8E1 at the config's baud, the config's
/// MR-J4 link settings and dialect, the stations by carrier.
pub(crate) fn plant_line(
    config: &ForkliftConfig,
    port: std::path::PathBuf,
    stations: &[MockStation],
) -> Rs422Line {
    Rs422Line {
        port,
        framing: LineFraming::mrj4(config.serial.baud),
        settings: config.mrj4.link.clone(),
        dialect: config.mrj4.dialect.to_dialect(),
        stations: [0, 1].map(|i| stations.get(i).map_or(0, |s| s.station().number())),
    }
}
