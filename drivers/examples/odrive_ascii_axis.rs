//! One ODrive axis over the ASCII protocol (USB or UART): closed loop, a streamed velocity,
//! estimates and errors.
//!
//! ```sh
//! cargo run -p drivebus-drivers --example odrive_ascii_axis                                 # a mock ODrive
//! DRIVEBUS_PORT=/dev/ttyACM0 cargo run -p drivebus-drivers --example odrive_ascii_axis      # a real one
//! ```
//!
//! Without `DRIVEBUS_PORT` a mock ODrive (motor physics, real time) serves one end of a
//! pseudo-terminal and the driver opens the other end by its path, as it opens a real port
//! (115200 8N1; the baud rate does not matter over USB). `DRIVEBUS_AXIS` (default 0) and
//! `DRIVEBUS_DIALECT` (`0.6`, the default, or `0.5` for a v3.6 board) say which axis and which
//! firmware. A real axis must be calibrated, with its motor free to turn.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use drivebus_drivers::odrive::ascii::{AsciiOdrive, ODRIVE_FRAMING};
use drivebus_drivers::serial::{open_port, pty_pair};
use drivebus_drivers::sim::odrive::{AsciiMock, MockAxisConfig, MockConfig, ascii};
use drivebus_protocol::odrive::can::{AxisState, Dialect, FlagKind, NodeId};

type Error = Box<dyn std::error::Error>;

/// The velocity streamed, turns/s.
const VEL_TURNS_S: f32 = 2.0;
/// How long a state change may take.
const TIMEOUT: Duration = Duration::from_secs(3);

#[tokio::main]
async fn main() -> Result<(), Error> {
    let axis: u8 = std::env::var("DRIVEBUS_AXIS").map_or(Ok(0), |v| v.parse())?;
    let dialect: Dialect =
        std::env::var("DRIVEBUS_DIALECT").map_or(Ok(Dialect::V06), |v| v.parse())?;
    // The mock, unless a real port is named.
    let path = match std::env::var_os("DRIVEBUS_PORT") {
        Some(path) => PathBuf::from(path),
        None => {
            let pty = pty_pair()?;
            let board = MockConfig::board(dialect, NodeId::new(0)?)?;
            let mock = AsciiMock::new(board.map_axes(MockAxisConfig::calibrated));
            ascii::serve(Arc::new(Mutex::new(mock)), pty.device_end);
            pty.path
        }
    };

    // Open the port and read its framing back (a port that did not take it is refused).
    let port = open_port(&path, &ODRIVE_FRAMING)?;
    let mut od = AsciiOdrive::new(port.stream, dialect);
    od.set_reply_timeout(Duration::from_millis(500));
    println!("{}: bus {:.1} V", path.display(), od.bus_voltage_v().await?);

    // `w axisN.requested_state 8`, then `current_state` polled until it shows it.
    od.request_state(axis, AxisState::ClosedLoopControl, TIMEOUT)
        .await?;

    // Stream the setpoint (`v`, which also selects velocity control) at 50 Hz for 2 s and read
    // the estimates back (`f`): every line is one request and one reply, each with a timeout.
    let mut tick = tokio::time::interval(Duration::from_millis(20));
    let mut vel = f32::NAN;
    for i in 0..100 {
        tick.tick().await;
        od.set_input_vel(axis, VEL_TURNS_S, 0.0).await?;
        let est = od.feedback(axis).await?;
        vel = est.vel_estimate_turns_s;
        if i % 25 == 24 {
            println!(
                "  vel {vel:+.3} turns/s, pos {:+.3} turns",
                est.pos_estimate_turns
            );
        }
    }

    // The error word (0.5 `axisN.error`, 0.6 `active_errors | disarm_reason`), by name.
    let error = od.axis_error(axis).await?;
    let kind = match dialect {
        Dialect::V05 => FlagKind::AxisError05,
        Dialect::V06 => FlagKind::ODriveError06,
    };
    let names: Vec<&str> = kind.names(error as u64).collect();
    let names = if names.is_empty() {
        "none".to_owned()
    } else {
        names.join(" | ")
    };
    println!("axis{axis} error 0x{error:08X}: {names}");

    od.set_input_vel(axis, 0.0, 0.0).await?;
    od.request_state(axis, AxisState::Idle, TIMEOUT).await?;
    let c = od.counters();
    println!(
        "lines sent {}, received {}, timeouts {}",
        c.lines_sent, c.lines_received, c.timeouts
    );
    if (vel - VEL_TURNS_S).abs() > 0.1 * VEL_TURNS_S || error != 0 {
        return Err(format!("axis{axis} ran at {vel:.3} turns/s for {VEL_TURNS_S} asked").into());
    }
    println!("axis{axis}: tracked {VEL_TURNS_S} turns/s (measured {vel:.3}), now idle");
    Ok(())
}
