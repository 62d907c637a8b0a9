//! The full error dump of one axis (odrivetool's `dump_errors`), over CAN Simple and over ASCII:
//! every error word of the dialect (`drivebus_protocol::odrive::errors`, docs/odrive.md §5
//! "Error words of an axis"), read from the device and decoded by name.

use std::time::Duration;

use drivebus_protocol::odrive::can::{AxisErrorWord, Cmd, Dialect, NodeId, msg};
use drivebus_protocol::odrive::errors::{ErrorReading, ErrorSource, sources};
use tokio::io::{AsyncRead, AsyncWrite};

use super::ascii::{AsciiError, AsciiOdrive};
use super::dispatcher::OdriveBus;
use super::error::OdriveError;
use super::mirror::{ErrorStatus, Heartbeat};
use crate::can::CanBus;

/// Every error word of one axis, in the dialect's order.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorReport {
    /// The firmware dialect.
    pub dialect: Dialect,
    /// One reading per word.
    pub readings: Vec<ErrorReading>,
}

impl ErrorReport {
    /// Whether any word reports an error.
    pub fn has_error(&self) -> bool {
        self.readings.iter().any(ErrorReading::is_error)
    }
}

fn reading(source: &ErrorSource, raw: u64) -> ErrorReading {
    ErrorReading {
        source: *source,
        raw,
    }
}

/// Read every error word of the axis on `node` over CAN: the heartbeat (0.5 axis word, 0.6
/// procedure result; waited for up to `timeout`), then one request per other word.
pub async fn read_errors_can<B: CanBus>(
    od: &mut OdriveBus<B>,
    node: NodeId,
    timeout: Duration,
) -> Result<ErrorReport, OdriveError> {
    let hb: Heartbeat = od
        .wait_async(node, "a heartbeat", timeout, |od| {
            od.mirror(node).heartbeat.map(|h| Ok(h.value))
        })
        .await?;
    let dialect = od.dialect();
    let mut readings = Vec::new();
    let mut error_status: Option<ErrorStatus> = None;
    for s in sources(dialect) {
        let raw = match s.can_cmd {
            Cmd::Heartbeat => match (hb.axis_error, hb.procedure_result) {
                (_, Some(p)) if dialect == Dialect::V06 => u64::from(u32::from(p)),
                (AxisErrorWord::V05(e), _) => u64::from(e.bits()),
                (w, _) => u64::from(w.bits()),
            },
            Cmd::GetMotorError => od
                .read_async::<msg::GetMotorError>(node, timeout)
                .await?
                .value
                .motor_error
                .bits(),
            Cmd::GetEncoderError => u64::from(
                od.read_async::<msg::GetEncoderError>(node, timeout)
                    .await?
                    .value
                    .encoder_error
                    .bits(),
            ),
            Cmd::GetControllerError => u64::from(
                od.read_async::<msg::GetControllerError>(node, timeout)
                    .await?
                    .value
                    .controller_error
                    .bits(),
            ),
            Cmd::GetSensorlessError => u64::from(
                od.read_async::<msg::GetSensorlessError>(node, timeout)
                    .await?
                    .value
                    .sensorless_error
                    .bits(),
            ),
            Cmd::GetError => {
                let st = match error_status {
                    Some(st) => st,
                    None => {
                        let st = od.read_async::<ErrorStatus>(node, timeout).await?.value;
                        error_status = Some(st);
                        st
                    }
                };
                if s.name == "disarm_reason" {
                    u64::from(st.disarm_reason.bits())
                } else {
                    u64::from(st.active_errors.bits())
                }
            }
            _ => continue,
        };
        readings.push(reading(s, raw));
    }
    Ok(ErrorReport { dialect, readings })
}

impl<S: AsyncRead + AsyncWrite + Unpin> AsciiOdrive<S> {
    /// Read every error word of `axis` over ASCII (`r axisN.<word>`, docs/odrive.md §5).
    ///
    /// 0.5 prints at most 9 characters of a value (docs/odrive.md §7 `r`): a motor error with
    /// bits above 0x3B9AC9FF cannot be read whole over ASCII; such a word is shown as read.
    pub async fn read_errors(&mut self, axis: u8) -> Result<ErrorReport, AsciiError> {
        let mut readings = Vec::new();
        for s in sources(self.dialect()) {
            let v = self.read(&format!("axis{axis}.{}", s.ascii_suffix)).await?;
            // Error words print as unsigned decimals; a float or a negative number is a
            // misread word, kept as its bits.
            let raw = v.as_i64().map_or(0, |i| i as u64);
            readings.push(reading(s, raw));
        }
        Ok(ErrorReport {
            dialect: self.dialect(),
            readings,
        })
    }
}
