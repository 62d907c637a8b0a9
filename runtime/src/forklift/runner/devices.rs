//! The devices a run drives, whatever they are: a plant's mocks (on either clock) or the real
//! hardware a config names. The runner is generic over the wheels' bus `B` (a virtual-bus or
//! SocketCAN socket, or a [`WheelBus`]: CAN or the ODrive ASCII link), the lift command output `A` and encoder input `E`; the RS-422 line's medium is
//! a [`LineMedium`] (a serial device, or an in-memory line to mock stations).

use std::sync::Arc;

use drivebus_drivers::can::{BusError, CanBus, SocketCanBus};
use drivebus_drivers::mrj4::io::counter::CounterEncoder;
use drivebus_drivers::mrj4::io::iio_dac::IioDac;
use drivebus_drivers::mrj4::io::simulated::{SimAnalogOut, SimEncoderIn};
use drivebus_drivers::mrj4::io::{AnalogOut, EncoderIn};
use drivebus_drivers::mrj4::settings::Mrj4Settings;
use drivebus_drivers::odrive::ascii_link::{AsciiLinkError, AsciiLinkHealth, AsciiWheelBus};
use drivebus_drivers::odrive::{Clock, OdriveBus, WheelBus};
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

impl<S: CanBus + Send> Devices<WheelBus<S>, SimAnalogOut, SimEncoderIn> {
    /// A plant's devices on the machine's [`WheelBus`]: with `[ascii]` in `config`, the ODrive
    /// driver on the wheel link to the plant's boards at `ascii_ports` (their pseudo-terminals,
    /// board by board) and no bus monitor (there is no CAN bus); without it, as
    /// [`Devices::from_plant`] on the plant's CAN sockets.
    pub fn from_plant_wheels(
        devices: PlantDevices<S>,
        config: &ForkliftConfig,
        ascii_ports: &[std::path::PathBuf],
    ) -> Result<Self, AsciiLinkError> {
        let link = open_wheel_link(config, Some(ascii_ports))?;
        Ok(Self::with_wheels(devices, config, link))
    }

    /// A plant's devices with the wheels on `link` (the ODrive ASCII link to the plant's boards)
    /// when given, else on the plant's CAN sockets (and a bus monitor on the second).
    pub fn with_wheels(
        devices: PlantDevices<S>,
        config: &ForkliftConfig,
        link: Option<AsciiWheelBus>,
    ) -> Self {
        let (bus, monitor) = match link {
            Some(link) => (WheelBus::Ascii(Box::new(link)), None),
            None => (
                WheelBus::Can(devices.can),
                Some(WheelBus::Can(devices.monitor)),
            ),
        };
        Self {
            wheel_link: bus.ascii_health(),
            odrive: OdriveBus::new(bus, dialect_of(config), Arc::clone(&devices.clock)),
            clock: devices.clock,
            monitor,
            lift_out: devices.lift_out,
            lift_in: devices.lift_in,
            line: devices.line,
            medium: devices.medium,
            mrj4: config.mrj4.clone(),
        }
    }
}

impl Devices<WheelBus<SocketCanBus>, IioDac, CounterEncoder> {
    /// The opened hardware of `config`: the ODrive driver on its wheel bus (the socket of its
    /// first `[[can]]` bus, or the ODrive ASCII link of `[ascii]`) in that bus's dialect,
    /// stamping with the hardware clock, and on CAN a monitor socket on the same interface;
    /// `mrj4` are the settings the hardware was opened with.
    pub fn from_hardware(
        hardware: Hardware,
        config: &ForkliftConfig,
        mrj4: Mrj4Settings,
    ) -> Result<Self, BusError> {
        let clock: Arc<dyn Clock> = Arc::new(hardware.clock);
        let monitor = match &hardware.wheels {
            WheelBus::Can(can) => Some(WheelBus::Can(SocketCanBus::open(can.interface())?)),
            WheelBus::Ascii(_) => None,
        };
        Ok(Self {
            wheel_link: hardware.wheels.ascii_health(),
            odrive: OdriveBus::new(hardware.wheels, dialect_of(config), Arc::clone(&clock)),
            clock,
            monitor,
            lift_out: hardware.lift_out,
            lift_in: hardware.lift_in,
            line: hardware.line,
            medium: LineMedium::Serial,
            mrj4,
        })
    }
}
