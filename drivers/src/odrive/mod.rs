//! ODrive drivers: CAN Simple over the [`crate::can::CanBus`] trait (firmware 0.5 and 0.6).
//!
//! * [`OdriveBus`] owns one bus socket and runs the one receive loop for every axis on it:
//!   [`OdriveBus::poll`] drains the bus, decodes each frame once and updates the [`AxisMirror`]
//!   of its node. Frames from unregistered nodes are counted ([`RxCounters`]), bad frames and
//!   conflicts become [`OdriveEvent`]s, counted by kind and kept in a fixed ring that code
//!   beside the control cycle drains ([`OdriveBus::pop_event`]) and logs; never a panic, and
//!   no allocation or log line in the loop once the handle is built.
//! * [`Axis`] (from [`OdriveBus::axis`]) has one typed call per host-to-device message and the
//!   waiting calls: `request_state` (confirmed by a heartbeat received after the request),
//!   `read::<R>` for every `Get_` value ([`Readout`]), SDO endpoint reads/writes (0.6).
//! * Every value in the mirror is [`Stamped`] with its arrival time on the driver's [`Clock`]:
//!   staleness is asked with `is_stale(now, max_age)`. Tests use a [`ManualClock`] moved by
//!   the simulation, so they are deterministic.
//! * Waiting calls are synchronous with a `pump` closure called between polls (advance a
//!   simulation, or sleep), or async (`*_async`) on tokio. Both time out on the clock; a pump
//!   that never moves a manual clock gives [`OdriveError::ClockStalled`], not a hang.
//! * Liveness: [`OdriveBus::silent_nodes`] lists registered nodes whose heartbeat is older
//!   than three periods ([`AxisConfig::silence_limit`]) and queues one [`OdriveEvent::Silent`]
//!   per silence. Discovery: [`OdriveBus::discover`] (heartbeats; 0.6 Address query to 0x3F,
//!   firmware version on request); conflicting Address replies give
//!   [`OdriveEvent::NodeIdConflict`], heartbeats much faster than the period
//!   [`OdriveEvent::SuspectedNodeIdConflict`].
//! * [`ascii::AsciiOdrive`]: the same axis operations over the ASCII protocol on any async byte
//!   stream (serial port, pty), timeouts on every reply (tools and bring-up; it waits).
//! * [`ascii_link::AsciiWheelBus`]: the wheels' boards over ASCII as one CAN Simple bus, one link
//!   thread per serial port, so the runtime's driver and cycle are the same on both protocols;
//!   [`WheelBus`] is either transport: the one seam ([`crate::can::CanBus`] under
//!   [`OdriveBus`]) the runtime drives its wheels through.
//! * [`replay`]: run the driver against a recorded candump log, checking its frames byte for byte.
//! * [`errors`]: every error word of an axis by name, over CAN ([`read_errors_can`]) or ASCII
//!   ([`AsciiOdrive::read_errors`]); [`config`]: the configuration by property path, over ASCII or
//!   0.6 CAN endpoint access, with checked set, backup and a verified restore.
//!
//! ```text
//! let mut od = OdriveBus::new(socket, Dialect::V06, clock);
//! od.add_axis(NodeId::new(0)?, AxisConfig::default())?;
//! od.axis(n0)?.request_state(AxisState::ClosedLoopControl, timeout, &mut pump)?;
//! od.axis(n0)?.set_input_vel(2.0, 0.0)?;
//! let pos = od.mirror(n0).encoder_estimates;
//!
//! // In the control cycle: nothing here allocates or logs.
//! od.poll()?;
//! let rx: RxCounters = od.counters();            // frames by outcome, events by kind
//! let silent: NodeSet = od.silent_nodes();
//! while let Some(ev) = od.pop_event() {           // Stamped<OdriveEvent>: at, seq, value
//!     let _ = events_tx.try_send(ev);             // a bounded std::sync::mpsc::sync_channel
//! }
//! // Beside the cycle (the thread that logs): one line per event, `Display`.
//! for ev in events_rx.try_iter() { log(ev.at, ev.value.kind(), &ev.value) }
//! ```

pub mod ascii;
pub mod ascii_link;
pub mod axis;
pub mod clock;
pub mod config;
pub mod dispatcher;
pub mod error;
pub mod errors;
pub mod event;
pub mod mirror;
pub mod node_set;
pub mod readout;
pub mod replay;
pub mod wheel;

pub use ascii::{AsciiError, AsciiOdrive};
pub use axis::Axis;
pub use clock::{Clock, ManualClock, MonotonicClock};
pub use dispatcher::{AxisConfig, DiscoveredNode, OdriveBus, RxCounters, StateRequest};
pub use error::OdriveError;
pub use errors::{ErrorReport, read_errors_can};
pub use event::{EVENT_QUEUE_LEN, EventKind, OdriveEvent};
pub use mirror::{
    AxisErrorWord, AxisMirror, BusVoltageCurrent, EncoderCount, EncoderEstimates, ErrorStatus,
    Heartbeat, Iq, Powers, SdoReply, SensorlessEstimates, Stamped, Temperature, Torques, Version,
};
pub use node_set::NodeSet;
pub use readout::Readout;
pub use wheel::WheelBus;
