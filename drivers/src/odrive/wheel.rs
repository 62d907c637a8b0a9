//! The wheels' bus: the one seam the runtime drives its wheel axes through, whichever transport
//! carries them.
//!
//! The seam is [`CanBus`] under one [`OdriveBus`](super::OdriveBus): the CAN Simple messages
//! are the wheel interface (setpoints, state requests, Estop, Clear_Errors in; heartbeats and
//! encoder estimates out), and the driver's axis mirrors, silence detection and events are
//! written once. On CAN the bus is a socket; over the ODrive ASCII protocol it is
//! [`AsciiWheelBus`], whose link threads translate the same messages into ASCII lines and the
//! answers back into frames, so the control cycle only ever queues and takes frames and never
//! waits on a serial reply. [`WheelBus`] is either, so one machine type runs both.

use drivebus_protocol::CanFrame;

use super::ascii_link::{AsciiLinkHealth, AsciiWheelBus};
use crate::can::{BusError, CanBus, ErrorClass, Filter, Received};

/// The wheels' bus of a machine: CAN sockets of type `C`, or the boards over ODrive ASCII.
#[derive(Debug)]
pub enum WheelBus<C> {
    /// The wheels on a CAN bus.
    Can(C),
    /// The wheels' boards over ODrive ASCII, one serial port per board (boxed: the link's
    /// ends are far larger than a socket).
    Ascii(Box<AsciiWheelBus>),
}

impl<C> WheelBus<C> {
    /// The boards' link counters when the wheels are over ASCII; `None` on CAN.
    pub fn ascii_health(&self) -> Option<std::sync::Arc<AsciiLinkHealth>> {
        match self {
            WheelBus::Can(_) => None,
            WheelBus::Ascii(a) => Some(a.health()),
        }
    }
}

impl<C: CanBus + Send> CanBus for WheelBus<C> {
    fn interface(&self) -> &str {
        match self {
            WheelBus::Can(s) => s.interface(),
            WheelBus::Ascii(s) => s.interface(),
        }
    }

    fn try_send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        match self {
            WheelBus::Can(s) => s.try_send(frame),
            WheelBus::Ascii(s) => s.try_send(frame),
        }
    }

    fn try_recv(&mut self) -> Result<Option<Received>, BusError> {
        match self {
            WheelBus::Can(s) => s.try_recv(),
            WheelBus::Ascii(s) => s.try_recv(),
        }
    }

    async fn recv(&mut self) -> Result<Received, BusError> {
        match self {
            WheelBus::Can(s) => s.recv().await,
            WheelBus::Ascii(s) => s.recv().await,
        }
    }

    fn set_filters(&mut self, filters: &[Filter]) -> Result<(), BusError> {
        match self {
            WheelBus::Can(s) => s.set_filters(filters),
            WheelBus::Ascii(s) => s.set_filters(filters),
        }
    }

    fn set_error_classes(&mut self, classes: ErrorClass) -> Result<(), BusError> {
        match self {
            WheelBus::Can(s) => s.set_error_classes(classes),
            WheelBus::Ascii(s) => s.set_error_classes(classes),
        }
    }
}
