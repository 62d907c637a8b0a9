//! One MR-J4-_A station on an RS-422 line: status display, alarms and one parameter.
//!
//! ```sh
//! cargo run -p drivebus-drivers --example mrj4_status                                # a mock amplifier
//! DRIVEBUS_PORT=/dev/ttyUSB0 cargo run -p drivebus-drivers --example mrj4_status     # a real one
//! ```
//!
//! Without `DRIVEBUS_PORT` a mock amplifier (station 0, speed control) serves one end of a
//! pseudo-terminal and the link opens the other end by its path, as it opens a real RS-422
//! adapter. `DRIVEBUS_STATION` (default 0, `Pr. PC20`) and `DRIVEBUS_BAUD` (default 57600,
//! `Pr. PC21`) must match the amplifier. Nothing is written to the amplifier.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use drivebus_drivers::mrj4::settings::{ControlMode, LinkSettings, Mrj4Settings};
use drivebus_drivers::mrj4::{Amplifier, ParamId, SerialLink};
use drivebus_drivers::serial::{LineFraming, pty_pair};
use drivebus_drivers::sim::mrj4::{MockLine, MockStation, MockStationConfig};
use drivebus_protocol::mrj4::{Station, StatusItem};

type Error = Box<dyn std::error::Error>;

#[tokio::main]
async fn main() -> Result<(), Error> {
    let station = Station::new(std::env::var("DRIVEBUS_STATION").map_or(Ok(0), |v| v.parse())?)?;
    let baud: u32 = std::env::var("DRIVEBUS_BAUD").map_or(Ok(57_600), |v| v.parse())?;
    // The documented timing and dialect (docs/mrj4.md); a forklift config's `[mrj4]` table
    // holds the same settings (`ForkliftConfig::load(path)?.mrj4`).
    let settings = Mrj4Settings::default();

    // The mock, unless a real port is named; `_mock` keeps its line and I/O alive.
    let (path, _mock) = match std::env::var_os("DRIVEBUS_PORT") {
        Some(path) => (PathBuf::from(path), None),
        None => {
            let config = MockStationConfig::new(station.number(), ControlMode::Speed);
            let (mock, fast_io) = MockStation::new(config)?;
            let line = Arc::new(MockLine::new(vec![mock]));
            let pty = pty_pair()?;
            line.spawn(pty.device_end);
            line.spawn_clock(Duration::from_millis(1));
            (pty.path, Some((line, fast_io)))
        }
    };

    // The link master of the line: 8E1 at the amplifier's rate, one request at a time, with the
    // reply timeouts and resends of `LinkSettings`.
    let link = SerialLink::open(
        &path,
        LineFraming::mrj4(baud),
        LinkSettings::default(),
        settings.dialect.to_dialect(),
    )?;
    let amp = Amplifier::new(Arc::new(link), station);

    // After power-on an amplifier answers only after its start-up wait: retry the harmless
    // software-version read within it.
    let version = amp.await_ready().await?;
    println!(
        "{} station {}: software {version}",
        path.display(),
        station.number()
    );

    // A few status display items, scaled and with their units.
    for item in [
        StatusItem::CumulativeFeedbackPulses,
        StatusItem::MotorSpeed,
        StatusItem::EffectiveLoadRatio,
    ] {
        let r = amp.status(item).await?;
        println!("  {:<36} {:>12} {}", item.name(), r.value, r.unit.symbol());
    }

    // The current alarm and the alarm history (16 entries, most recent first).
    match amp.current_alarm().await? {
        Some(a) => println!("current alarm: {a} {}", a.name().unwrap_or("")),
        None => println!("current alarm: none"),
    }
    let history = amp.alarm_history().await?;
    let latched: Vec<String> = history
        .iter()
        .filter_map(|e| e.alarm.map(|a| format!("{a} at {} h", e.hours)))
        .collect();
    println!(
        "alarm history: {} entries, {} alarms {latched:?}",
        history.len(),
        latched.len()
    );

    // One parameter with its symbol and limits: Pr. PA01, the operation mode.
    let pa01: ParamId = "PA01".parse()?;
    let value = amp.read_param(pa01).await?;
    let symbol = amp.param_symbol(pa01).await?;
    println!(
        "{pa01} {symbol} = {} [{} ..= {}]",
        value.display(),
        value.lower_display(),
        value.upper_display()
    );
    Ok(())
}
