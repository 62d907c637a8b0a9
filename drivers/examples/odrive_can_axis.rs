//! One ODrive axis over CAN Simple: closed loop, a streamed velocity, estimates and errors.
//!
//! ```sh
//! cargo run -p drivebus-drivers --example odrive_can_axis                        # a mock ODrive
//! DRIVEBUS_IFACE=can0 cargo run -p drivebus-drivers --example odrive_can_axis    # a real one
//! ```
//!
//! Without `DRIVEBUS_IFACE` a mock ODrive (motor physics, real time) answers on an in-process
//! virtual bus. With it, the driver opens that bus (`can0`, `vcan0` or
//! `socketcand://HOST:PORT/CHANNEL`) and talks to the ODrive there, which must be calibrated,
//! with its motor free to turn. `DRIVEBUS_NODE` (default 0) and `DRIVEBUS_DIALECT` (`0.6`, the
//! default, or `0.5` for a v3.6 board) say which axis and which firmware.

use std::sync::Arc;
use std::time::Duration;

use drivebus_drivers::can::{CanBus, CanIface, VirtualBus};
use drivebus_drivers::odrive::{
    AxisConfig, EncoderEstimates, ErrorStatus, MonotonicClock, OdriveBus,
};
use drivebus_drivers::sim::odrive::{MockAxisConfig, MockConfig, MockOdrive, realtime};
use drivebus_protocol::odrive::can::{AxisState, ControlMode, Dialect, InputMode, NodeId, msg};

type Error = Box<dyn std::error::Error>;

/// The velocity streamed, turns/s.
const VEL_TURNS_S: f32 = 2.0;
/// How long every waiting call may take.
const TIMEOUT: Duration = Duration::from_secs(3);

#[tokio::main]
async fn main() -> Result<(), Error> {
    let node = NodeId::new(std::env::var("DRIVEBUS_NODE").map_or(Ok(0), |v| v.parse())?)?;
    let dialect: Dialect =
        std::env::var("DRIVEBUS_DIALECT").map_or(Ok(Dialect::V06), |v| v.parse())?;
    // The driver's clock: every value it receives is stamped with its arrival time on it.
    let clock = Arc::new(MonotonicClock::new());
    match std::env::var("DRIVEBUS_IFACE") {
        Ok(name) => {
            let bus = name.parse::<CanIface>()?.open()?;
            run(OdriveBus::new(bus, dialect, clock), node).await
        }
        Err(_) => {
            // A mock board on the same virtual bus, stepped every millisecond on real time.
            let bus = VirtualBus::new("vsim0");
            let board = MockConfig::board(dialect, node)?.map_axes(MockAxisConfig::calibrated);
            let mock = realtime::spawn(vec![MockOdrive::new(bus.socket(), board)]);
            let result = run(OdriveBus::new(bus.socket(), dialect, clock), node).await;
            mock.stop();
            result
        }
    }
}

/// The application: the same code on a mock and on a real ODrive.
async fn run<B: CanBus>(mut od: OdriveBus<B>, node: NodeId) -> Result<(), Error> {
    // Register the axis: the driver keeps a mirror of everything the node sends.
    od.add_axis(node, AxisConfig::default())?;

    // Velocity control, then CLOSED_LOOP_CONTROL, confirmed by a heartbeat received after the
    // request (a refusal comes back as an error carrying the axis error word).
    od.axis(node)?
        .set_controller_mode(ControlMode::VelocityControl, InputMode::Passthrough)?;
    let hb = od
        .request_state_async(node, AxisState::ClosedLoopControl, TIMEOUT)
        .await?;
    println!(
        "node {node}: {:?}, axis error {}",
        hb.axis_state, hb.axis_error
    );

    // Stream the setpoint at 50 Hz for 2 s, as a control loop would; `poll` drains the bus
    // into the mirror without waiting, and the cyclic encoder estimates arrive there.
    let mut tick = tokio::time::interval(Duration::from_millis(20));
    for i in 0..100 {
        tick.tick().await;
        od.axis(node)?.set_input_vel(VEL_TURNS_S, 0.0)?;
        od.poll()?;
        if i % 25 == 24
            && let Some(est) = od.mirror(node).encoder_estimates
        {
            let age_ms = od.now().saturating_sub(est.at).as_secs_f64() * 1e3;
            println!(
                "  vel {:+.3} turns/s, pos {:+.3} turns ({age_ms:.1} ms old)",
                est.value.vel_estimate_turns_s, est.value.pos_estimate_turns
            );
        }
    }

    // A value on request (an RTR frame; the reply is matched to the request).
    let est = od.read_async::<EncoderEstimates>(node, TIMEOUT).await?;
    let vel = est.value.vel_estimate_turns_s;
    // The errors: the heartbeat's axis word, and the dialect's own error reads.
    let hb = od.mirror(node).heartbeat.ok_or("no heartbeat")?.value;
    println!("axis error: {}", hb.axis_error);
    match od.dialect() {
        Dialect::V06 => {
            let e = od.read_async::<ErrorStatus>(node, TIMEOUT).await?.value;
            println!(
                "active errors: {:?}, disarm reason: {:?}",
                e.active_errors, e.disarm_reason
            );
        }
        Dialect::V05 => {
            let m = od
                .read_async::<msg::GetMotorError>(node, TIMEOUT)
                .await?
                .value;
            let e = od
                .read_async::<msg::GetEncoderError>(node, TIMEOUT)
                .await?
                .value;
            println!(
                "motor error: {:?}, encoder error: {:?}",
                m.motor_error, e.encoder_error
            );
        }
    }

    // Stop the motor and leave the axis idle.
    od.axis(node)?.set_input_vel(0.0, 0.0)?;
    od.request_state_async(node, AxisState::Idle, TIMEOUT)
        .await?;
    if (vel - VEL_TURNS_S).abs() > 0.1 * VEL_TURNS_S || hb.has_error() {
        return Err(format!("the axis ran at {vel:.3} turns/s for {VEL_TURNS_S} asked").into());
    }
    println!("node {node}: tracked {VEL_TURNS_S} turns/s (measured {vel:.3}), now idle");
    Ok(())
}
