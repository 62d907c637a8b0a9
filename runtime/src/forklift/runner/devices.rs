//! The devices a run drives, whatever they are: a plant's mocks (on either clock) or the real
//! hardware a config names. The runner is generic over the CAN socket `B` (virtual bus or
//! SocketCAN), the lift command output `A` and encoder input `E`; the RS-422 line's medium is
//! a [`LineMedium`] (a serial device, or an in-memory line to mock stations).

use std::sync::Arc;

use drivebus_drivers::can::{BusError, CanBus, SocketCanBus};
use drivebus_drivers::mrj4::io::counter::CounterEncoder;
use drivebus_drivers::mrj4::io::iio_dac::IioDac;
use drivebus_drivers::mrj4::io::simulated::{SimAnalogOut, SimEncoderIn};
use drivebus_drivers::mrj4::io::{AnalogOut, EncoderIn};
use drivebus_drivers::mrj4::settings::Mrj4Settings;
use drivebus_drivers::odrive::ascii_link::{AsciiLinkError, AsciiLinkHealth, AsciiWheelBus};
use drivebus_drivers::odrive::{Clock, OdriveBus};
use drivebus_protocol::odrive::can::Dialect;

use crate::forklift::config::ForkliftConfig;
use crate::forklift::hardware::ascii::open_wheel_link;
use crate::forklift::hardware::{Hardware, Rs422Line};
use crate::forklift::plant::PlantDevices;
use crate::forklift::slow_side::LineMedium;

/// The devices of one machine.
#[derive(Debug)]
pub struct Devices<B: CanBus, A: AnalogOut, E: EncoderIn> {
    /// The ODrive driver of the machine's CAN bus.
    pub odrive: OdriveBus<B>,
    /// The clock the driver stamps with (the cycle's `now_s` and every event time).
    pub clock: Arc<dyn Clock>,
    /// A second socket on the same bus for the bus monitor (load, candump record), if any.
    pub monitor: Option<B>,
    /// The lift command outputs, carrier 1 (master) then carrier 2 (slave).
    pub lift_out: [A; 2],
    /// The lift encoder inputs, carrier 1 then carrier 2.
    pub lift_in: [E; 2],
    /// The RS-422 line to the amplifiers.
    pub line: Rs422Line,
    /// Where the line's bytes go.
    pub medium: LineMedium,
    /// The MR-J4 facts drivebus assumes (PA01 codes, electronic gear), checked at bring-up.
    pub mrj4: Mrj4Settings,
    /// The wheels' ODrive ASCII link counters when the wheels run over `[ascii]` (the machine
    /// stops on a new link error while it runs); `None` on CAN.
    pub wheel_link: Option<Arc<AsciiLinkHealth>>,
}

fn dialect_of(config: &ForkliftConfig) -> Dialect {
    config
        .can
        .first()
        .map_or(Dialect::V05, |b| b.dialect.dialect())
}

impl<S: CanBus> Devices<S, SimAnalogOut, SimEncoderIn> {
    /// A plant's devices: the ODrive driver on the plant's driver socket in the dialect of
    /// `config`'s first bus, stamping with the plant's clock, and the plant's monitor socket.
    pub fn from_plant(devices: PlantDevices<S>, config: &ForkliftConfig) -> Self {
        Self {
            odrive: OdriveBus::new(devices.can, dialect_of(config), Arc::clone(&devices.clock)),
            clock: devices.clock,
            monitor: Some(devices.monitor),
            lift_out: devices.lift_out,
            lift_in: devices.lift_in,
            line: devices.line,
            medium: devices.medium,
            mrj4: config.mrj4.clone(),
            wheel_link: None,
        }
    }
}

impl Devices<AsciiWheelBus, SimAnalogOut, SimEncoderIn> {
    /// A plant's devices with the wheels over ODrive ASCII (`config` has `[ascii]`): the ODrive
    /// driver on the wheel link to the plant's boards at `ports` (their pseudo-terminals, board
    /// by board), stamping with the plant's clock; no bus monitor (there is no CAN bus).
    pub fn from_ascii_plant<S: CanBus>(
        devices: PlantDevices<S>,
        config: &ForkliftConfig,
        ports: &[std::path::PathBuf],
    ) -> Result<Self, AsciiLinkError> {
        let bus = open_wheel_link(config, Some(ports))?.ok_or_else(|| AsciiLinkError::Nodes {
            path: std::path::PathBuf::from("[ascii]"),
            problem: "the config has no [ascii] table".into(),
        })?;
        let wheel_link = Some(bus.health());
        Ok(Self {
            odrive: OdriveBus::new(bus, dialect_of(config), Arc::clone(&devices.clock)),
            clock: devices.clock,
            monitor: None,
            lift_out: devices.lift_out,
            lift_in: devices.lift_in,
            line: devices.line,
            medium: devices.medium,
            mrj4: config.mrj4.clone(),
            wheel_link,
        })
    }
}

impl Devices<SocketCanBus, IioDac, CounterEncoder> {
    /// The opened hardware of `config`: the ODrive driver on the socket of its first bus in
    /// that bus's dialect, stamping with the hardware clock, and a monitor socket on the same
    /// interface; `mrj4` are the settings the hardware was opened with.
    pub fn from_hardware(
        hardware: Hardware,
        config: &ForkliftConfig,
        mrj4: Mrj4Settings,
    ) -> Result<Self, BusError> {
        let interface = config.can.first().map_or("can0", |b| b.interface.as_str());
        let clock: Arc<dyn Clock> = Arc::new(hardware.clock);
        Ok(Self {
            odrive: OdriveBus::new(hardware.can, dialect_of(config), Arc::clone(&clock)),
            clock,
            monitor: Some(SocketCanBus::open(interface)?),
            lift_out: hardware.lift_out,
            lift_in: hardware.lift_in,
            line: hardware.line,
            medium: LineMedium::Serial,
            mrj4,
            wheel_link: None,
        })
    }
}
