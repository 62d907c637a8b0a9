//! The plant on simulated time: the built-in machine's mock devices, stepped by the runner to
//! each cycle's time (never backwards), so a run on the virtual bus is deterministic.
//!
//! [`SimTimePlant::new`] puts the boards on an in-process [`VirtualBus`];
//! [`SimTimePlant::on_medium`] on any other [`CanMedium`], such as the SocketCAN interface
//! `vcan0` named by a `CanIface` (one socket per board, one for the driver, one for the monitor). The driver's clock is a [`ManualClock`]
//! the plant moves as it steps; on SocketCAN the run is as deterministic as the kernel's
//! delivery (a frame written by a board is normally queued on the other sockets before the
//! write returns). The MR-J4 stations sit behind a [`MockLine`] that the runner serves on an
//! in-memory line at the other end of the slow side's link.

pub mod ascii;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use drivebus_drivers::can::VirtualBus;
use drivebus_drivers::odrive::ManualClock;
use drivebus_drivers::sim::mrj4::{MockLine, MockStation, StationHandle};
use drivebus_drivers::sim::odrive::MockOdrive;
use drivebus_protocol::odrive::can::NodeId;

use super::coupling::COUPLING_STEP;
use super::{
    CanMedium, Couplings, Plant, PlantDevices, PlantError, SimFaults, build_boards, build_stations,
    bus_err, plant_line, sim_bus,
};
use crate::forklift::config::ForkliftConfig;
use crate::forklift::slow_side::LineMedium;

/// What the in-memory line's port is called in messages.
const IN_MEMORY_PORT: &str = "in-memory RS-422 line";

/// The simulated-time plant: mock boards and amplifiers, stepped by the runner.
#[derive(Debug)]
pub struct SimTimePlant<M: CanMedium = VirtualBus> {
    medium: M,
    clock: ManualClock,
    boards: Vec<MockOdrive<M::Socket>>,
    line: Arc<MockLine>,
    couplings: Couplings,
    now: Duration,
}

impl SimTimePlant<VirtualBus> {
    /// The mock devices for `config` (one bus of four 0.5 nodes, two stations) with `faults`,
    /// on a new in-process virtual bus named after the config's interface.
    pub fn new(
        config: &ForkliftConfig,
        faults: SimFaults,
    ) -> Result<(Self, PlantDevices<drivebus_drivers::can::VirtualSocket>), PlantError> {
        let bus_cfg = sim_bus(config)?;
        Self::on_medium(config, faults, VirtualBus::new(&bus_cfg.interface))
    }
}

impl<M: CanMedium> SimTimePlant<M> {
    /// The mock devices for `config` with `faults` on sockets of `medium`: the driver's and the
    /// monitor's sockets open first, so they hear every frame.
    pub fn on_medium(
        config: &ForkliftConfig,
        faults: SimFaults,
        medium: M,
    ) -> Result<(Self, PlantDevices<M::Socket>), PlantError> {
        let bus_cfg = sim_bus(config)?;
        let can = medium.open_socket().map_err(bus_err(&medium))?;
        let monitor = medium.open_socket().map_err(bus_err(&medium))?;
        let clock = ManualClock::new();
        let plants = config.sim_plants();
        let boards = build_boards(&plants, bus_cfg, faults, &medium, Some(&clock))?;
        let couplings = Couplings::new(&plants, bus_cfg);
        let (stations, lift_out, lift_in) = build_stations(config, &plants)?;
        let line = plant_line(config, PathBuf::from(IN_MEMORY_PORT), &stations);
        let mock_line = Arc::new(MockLine::new(stations));
        let devices = PlantDevices {
            can,
            monitor,
            clock: Arc::new(clock.clone()),
            line,
            medium: LineMedium::InMemory(Arc::clone(&mock_line)),
            lift_out,
            lift_in,
        };
        Ok((
            Self {
                medium,
                clock,
                boards,
                line: mock_line,
                couplings,
                now: Duration::ZERO,
            },
            devices,
        ))
    }

    /// Simulated time.
    pub fn now(&self) -> Duration {
        self.now
    }

    /// The driver's clock (moved by the plant as it steps).
    pub fn clock(&self) -> &ManualClock {
        &self.clock
    }

    /// The medium the boards and the driver sit on (open more sockets on it).
    pub fn medium(&self) -> &M {
        &self.medium
    }

    /// Open another socket on the plant's bus (a watcher, a second host).
    pub fn open_socket(&self) -> Result<M::Socket, PlantError> {
        self.medium.open_socket().map_err(bus_err(&self.medium))
    }

    /// The mock boards (board A: first two configured nodes, board B: the other two).
    pub fn boards(&self) -> &[MockOdrive<M::Socket>] {
        &self.boards
    }

    /// The mock boards, for fault injection.
    pub fn boards_mut(&mut self) -> &mut [MockOdrive<M::Socket>] {
        &mut self.boards
    }

    /// The boards themselves, for a runner that lends them to their ASCII lines
    /// ([`ascii::SimAsciiBoards::swap`]) while its runtime runs.
    pub(crate) fn boards_vec_mut(&mut self) -> &mut Vec<MockOdrive<M::Socket>> {
        &mut self.boards
    }

    /// The board carrying `node`, for fault injection.
    pub fn board_of(&mut self, node_id: u8) -> Option<&mut MockOdrive<M::Socket>> {
        let n = NodeId::new(node_id).ok()?;
        self.boards.iter_mut().find(|b| b.axis(n).is_some())
    }

    /// The mock amplifiers' handles, master (carrier 1) then slave (carrier 2).
    pub fn stations(&self) -> &[StationHandle] {
        self.line.stations()
    }

    /// The chassis and the pallet (the chassis' own pose and motion).
    pub fn couplings(&self) -> &Couplings {
        &self.couplings
    }

    /// Run every device up to simulated time `t` (never backwards), in steps of at most
    /// `COUPLING_STEP`: the pallet's forces, the amplifiers, the boards, the chassis.
    pub fn step_to(&mut self, t: Duration) {
        while self.now < t {
            let next = self.now.saturating_add(COUPLING_STEP).min(t);
            let dt_s = (next - self.now).as_secs_f64();
            self.couplings.load_carriers(&self.line);
            self.line.step(dt_s);
            for b in &mut self.boards {
                b.step_to(next);
            }
            self.couplings.couple_wheels(&mut self.boards, dt_s);
            self.now = next;
        }
        self.clock.set(self.now);
    }

    /// Run every device for `dt` more.
    pub fn advance(&mut self, dt: Duration) {
        self.step_to(self.now.saturating_add(dt));
    }
}

impl<M: CanMedium> Plant for SimTimePlant<M> {
    type Socket = M::Socket;

    fn now(&self) -> Duration {
        self.now
    }

    fn with_board<T>(
        &mut self,
        node: u8,
        f: impl FnOnce(&mut MockOdrive<M::Socket>) -> T,
    ) -> Result<T, PlantError> {
        self.board_of(node)
            .map(f)
            .ok_or(PlantError::UnknownNode(node))
    }

    fn with_station<T>(
        &mut self,
        station: u8,
        f: impl FnOnce(&mut MockStation) -> T,
    ) -> Result<T, PlantError> {
        let handle = self
            .line
            .station(station)
            .ok_or(PlantError::UnknownStation(station))?;
        let mut st = drivebus_drivers::sim::mrj4::lock(&handle);
        Ok(f(&mut st))
    }
}
