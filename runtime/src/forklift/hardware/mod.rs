//! Real hardware from the config: what a [`ForkliftConfig`] names, opened and checked, ready for
//! bring-up and the real-time runner.
//!
//! - the CAN buses ([`can`]): a [`SocketCanBus`] on each `[[can]]` interface, checked to exist and
//!   be up, and the [`MonotonicClock`] the runner's ODrive drivers stamp with (the runner puts
//!   them on the sockets in each bus's configured dialect; the machine drives bus 0);
//! - the RS-422 line to the MR-J4 amplifiers ([`line`](mod@line)): port path, [`LineFraming`] from the
//!   config's baud and parity, [`LinkSettings`] and codec dialect from the MR-J4 settings, the
//!   stations by carrier; [`Rs422Line::open`] makes the [`SerialLink`];
//! - the lift's fast-loop I/O ([`lift_io`]): an IIO DAC output and a counter encoder input per
//!   carrier for `command = "analog"`, scaled by the MR-J4 electronic gear. `command = "pulse"`
//!   is refused: the machine's lift loop commands volts (torque mode, docs/control.md §4) and no pulse
//!   train is wired to it.
//!
//! - the wheels' ODrive ASCII ports ([`ascii`]) when the config has `[ascii]` instead of CAN
//!   wheels: one link thread per port ([`AsciiWheelBus`]), no CAN socket for the wheels.
//!
//! [`AsciiWheelBus`]: drivebus_drivers::odrive::ascii_link::AsciiWheelBus
//!
//! Every failure is a [`HardwareError`] naming the device and the fix.
//!
//! [`LineFraming`]: drivebus_drivers::serial::LineFraming
//! [`LinkSettings`]: drivebus_drivers::mrj4::settings::LinkSettings
//! [`SerialLink`]: drivebus_drivers::mrj4::SerialLink

pub mod ascii;
pub mod can;
pub mod lift_io;
pub mod line;

use std::path::PathBuf;

use drivebus_drivers::can::{BusError, SocketCanBus};
use drivebus_drivers::mrj4::LinkError;
use drivebus_drivers::mrj4::io::FastIoError;
use drivebus_drivers::mrj4::io::counter::CounterEncoder;
use drivebus_drivers::mrj4::io::iio_dac::IioDac;
use drivebus_drivers::mrj4::io::sysfs::DEFAULT_SYSFS_ROOT;
use drivebus_drivers::mrj4::settings::Mrj4Settings;
use drivebus_drivers::odrive::ascii_link::AsciiLinkError;
use drivebus_drivers::odrive::{MonotonicClock, WheelBus};
use drivebus_drivers::serial::SerialError;
use thiserror::Error;

use super::config::ForkliftConfig;
pub use can::{check_interface, open_can_bus};
pub use lift_io::open_lift_io;
pub use line::{Rs422Line, line_framing};

/// Why the configured hardware could not be opened. Each variant names the device and the fix.
#[derive(Debug, Error)]
pub enum HardwareError {
    /// The config has no CAN bus.
    #[error("the config has no [[can]] bus (fix: add a [[can]] table with the wheel nodes)")]
    NoBus,
    /// The wheels' ODrive ASCII link could not be opened.
    #[error(
        "wheels over ODrive ASCII: {source} (fix: check the board is plugged in and powered (`ls /dev/ttyACM* /dev/ttyUSB*`), the [[ascii.port]] path, and that this user may open it (group dialout))"
    )]
    WheelLink {
        /// The link error (names the port).
        source: AsciiLinkError,
    },
    /// The CAN interface does not exist.
    #[error(
        "CAN interface {iface}: no such interface (fix: plug in / load the adapter's driver and check `ip link show`; then `ip link set {iface} up type can bitrate {bitrate}`)"
    )]
    NoSuchCanInterface {
        /// The interface.
        iface: String,
        /// The configured bit rate, bit/s.
        bitrate: u32,
    },
    /// The CAN interface exists but is down.
    #[error(
        "CAN interface {iface} is down (fix: `ip link set {iface} up type can bitrate {bitrate}`; for a vcan: `ip link set up {iface}`)"
    )]
    CanDown {
        /// The interface.
        iface: String,
        /// The configured bit rate, bit/s.
        bitrate: u32,
    },
    /// The CAN socket could not be opened.
    #[error(
        "CAN interface {iface}: {source} (fix for a real adapter: `ip link set {iface} up type can bitrate {bitrate}`)"
    )]
    CanInterface {
        /// The interface.
        iface: String,
        /// The configured bit rate, bit/s.
        bitrate: u32,
        /// The bus error.
        source: BusError,
    },
    /// The serial line's framing is not one the MR-J4 accepts.
    #[error(
        "RS-422 line {port}: {source} (fix: [serial] baud = one of 9600, 19200, 38400, 57600, 115200 as set in Pr. PC21, parity = \"even\")",
        port = port.display()
    )]
    LineFraming {
        /// The serial device.
        port: PathBuf,
        /// The framing error.
        source: SerialError,
    },
    /// A carrier has no entry in a config section.
    #[error("{section}: carrier {carrier} is missing (fix: configure carriers 1 and 2)")]
    MissingCarrier {
        /// The section (`serial.station` or `lift_io.carrier`).
        section: &'static str,
        /// The carrier.
        carrier: u8,
    },
    /// The RS-422 adapter could not be opened.
    #[error(
        "RS-422 line {port}: {source} (fix: check the adapter is plugged in (`ls /dev/ttyUSB* /dev/ttyS*`), the [serial] port path, and that this user may open it (group dialout))",
        port = port.display()
    )]
    Rs422 {
        /// The serial device.
        port: PathBuf,
        /// The link error.
        source: LinkError,
    },
    /// The lift is configured for pulse-train commands, which the machine does not drive.
    #[error(
        "[lift_io] command = \"pulse\" is not wired: the machine's lift loop commands volts to the amplifiers in torque mode (docs/control.md §2), so position-mode pulse trains have no controller (fix: command = \"analog\" with a dac per carrier)"
    )]
    PulseNotWired,
    /// A carrier in analog mode has no DAC output configured.
    #[error(
        "lift carrier {carrier}: command = \"analog\" needs a DAC output (fix: add dac = {{ device = N, channel = M, range = {{ min_v = -10.0, max_v = 10.0 }} }} to its [[lift_io.carrier]])"
    )]
    NoDac {
        /// The carrier.
        carrier: u8,
    },
    /// The DAC output could not be opened.
    #[error(
        "lift carrier {carrier}: IIO DAC {device}/out_voltage{channel}: {source} (fix: check the DAC driver is loaded (`ls /sys/bus/iio/devices`) and the carrier's dac device/channel)",
        device = device.display()
    )]
    Dac {
        /// The carrier.
        carrier: u8,
        /// The IIO device folder.
        device: PathBuf,
        /// The output channel.
        channel: u32,
        /// The I/O error.
        source: FastIoError,
    },
    /// The electronic gear or lead does not give a valid encoder scaling.
    #[error(
        "lift encoder scaling: {source} (fix: set the MR-J4 gear settings (CMX/CDV, Pr. PA06/PA07) and lead to the amplifiers' values)"
    )]
    Scaling {
        /// The scaling error.
        source: FastIoError,
    },
    /// The counter input could not be opened.
    #[error(
        "lift carrier {carrier}: counter{counter}/count{count}: {source} (fix: check the quadrature counter driver is loaded (`ls /sys/bus/counter/devices`) and the carrier's counter numbers)"
    )]
    Counter {
        /// The carrier.
        carrier: u8,
        /// Counter device number.
        counter: u32,
        /// Count number.
        count: u32,
        /// The I/O error.
        source: FastIoError,
    },
}

/// What opening the hardware needs beyond the config.
#[derive(Debug, Clone, PartialEq)]
pub struct HardwareOptions {
    /// The MR-J4 settings (link timing, codec dialect, electronic gear): the config's `[mrj4]`
    /// (see [`HardwareOptions::for_config`]).
    pub mrj4: Mrj4Settings,
    /// The sysfs root where the CAN interfaces are checked (`/sys`; a temporary tree in tests).
    pub sysfs_root: PathBuf,
}

impl HardwareOptions {
    /// The options of `config`: its `[mrj4]` settings, the system's sysfs.
    pub fn for_config(config: &ForkliftConfig) -> Self {
        Self {
            mrj4: config.mrj4.clone(),
            ..Self::default()
        }
    }
}

impl Default for HardwareOptions {
    fn default() -> Self {
        Self {
            mrj4: Mrj4Settings::default(),
            sysfs_root: PathBuf::from(DEFAULT_SYSFS_ROOT),
        }
    }
}

/// The machine's real devices, opened from the config.
#[derive(Debug)]
pub struct Hardware {
    /// The wheels' bus: the socket on CAN bus 0 (`[[can]]` 0, the machine's wheel axes), or
    /// with `[ascii]` the boards' ODrive ASCII link (then `[[can]]` 0 only names the nodes).
    pub wheels: WheelBus<SocketCanBus>,
    /// The sockets on the other `[[can]]` buses, in config order.
    pub other_buses: Vec<SocketCanBus>,
    /// The clock every ODrive driver stamps arrivals with.
    pub clock: MonotonicClock,
    /// The RS-422 line parameters (open it with [`Rs422Line::open`] inside tokio).
    pub line: Rs422Line,
    /// The lift command outputs, carrier 1 (master) then carrier 2 (slave).
    pub lift_out: [IioDac; 2],
    /// The lift encoder inputs, carrier 1 then carrier 2.
    pub lift_in: [CounterEncoder; 2],
}

/// Open every device `config` names: the wheels' bus (CAN, or the ASCII ports of `[ascii]`),
/// the other CAN buses, the RS-422 line parameters and the lift I/O.
pub fn open(config: &ForkliftConfig, options: &HardwareOptions) -> Result<Hardware, HardwareError> {
    let clock = MonotonicClock::new();
    let mut buses = config.can.iter();
    let first = buses.next().ok_or(HardwareError::NoBus)?;
    let wheels = match ascii::open_wheel_link(config, None)
        .map_err(|source| HardwareError::WheelLink { source })?
    {
        Some(link) => WheelBus::Ascii(Box::new(link)),
        None => WheelBus::Can(open_can_bus(&options.sysfs_root, first)?),
    };
    let other_buses = buses
        .map(|b| open_can_bus(&options.sysfs_root, b))
        .collect::<Result<Vec<_>, _>>()?;
    let line = Rs422Line::from_config(config, &options.mrj4)?;
    let (lift_out, lift_in) = open_lift_io(&config.lift_io, &options.mrj4.gear)?;
    Ok(Hardware {
        wheels,
        other_buses,
        clock,
        line,
        lift_out,
        lift_in,
    })
}

#[cfg(test)]
mod tests;
