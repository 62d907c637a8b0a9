//! Every error word of an ODrive axis, by dialect: where it is read (ASCII property path, CAN
//! Simple message) and which name table decodes it (docs/odrive.md §5 "Error words of an axis").
//!
//! The name tables are the bitflags of [`crate::odrive::can`] ([`FlagKind`]) and the 0.6
//! [`ProcedureResult`] enumeration. An [`ErrorReading`] is one word as read from the device;
//! [`ErrorReading::names`] decodes it without allocation.

use super::can::{Cmd, Dialect, FlagKind, FlagNames, ProcedureResult};

/// How a word is decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WordKind {
    /// Bit flags of a name table; zero is no error.
    Flags(FlagKind),
    /// The 0.6 procedure result (an enumeration; SUCCESS, BUSY and CANCELLED are no error).
    ProcedureResult,
}

/// Where one error word of an axis lives (docs/odrive.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ErrorSource {
    /// Short name as odrivetool's `dump_errors` groups them: `"axis"`, `"motor"`, ...
    pub name: &'static str,
    /// Property path below `axisN.` read over ASCII, e.g. `"motor.error"`.
    pub ascii_suffix: &'static str,
    /// The CAN Simple message that carries it (the heartbeat for the axis word and the
    /// procedure result).
    pub can_cmd: Cmd,
    /// The decoding.
    pub kind: WordKind,
}

/// Firmware 0.5.x: the axis word and the four component words (docs/odrive.md §5).
pub const SOURCES_05: [ErrorSource; 5] = [
    ErrorSource {
        name: "axis",
        ascii_suffix: "error",
        can_cmd: Cmd::Heartbeat,
        kind: WordKind::Flags(FlagKind::AxisError05),
    },
    ErrorSource {
        name: "motor",
        ascii_suffix: "motor.error",
        can_cmd: Cmd::GetMotorError,
        kind: WordKind::Flags(FlagKind::MotorError05),
    },
    ErrorSource {
        name: "encoder",
        ascii_suffix: "encoder.error",
        can_cmd: Cmd::GetEncoderError,
        kind: WordKind::Flags(FlagKind::EncoderError05),
    },
    ErrorSource {
        name: "controller",
        ascii_suffix: "controller.error",
        can_cmd: Cmd::GetControllerError,
        kind: WordKind::Flags(FlagKind::ControllerError05),
    },
    ErrorSource {
        name: "sensorless",
        ascii_suffix: "sensorless_estimator.error",
        can_cmd: Cmd::GetSensorlessError,
        kind: WordKind::Flags(FlagKind::SensorlessError05),
    },
];

/// Firmware 0.6.x: active errors, disarm reason and procedure result (docs/odrive.md §5).
pub const SOURCES_06: [ErrorSource; 3] = [
    ErrorSource {
        name: "active_errors",
        ascii_suffix: "active_errors",
        can_cmd: Cmd::GetError,
        kind: WordKind::Flags(FlagKind::ODriveError06),
    },
    ErrorSource {
        name: "disarm_reason",
        ascii_suffix: "disarm_reason",
        can_cmd: Cmd::GetError,
        kind: WordKind::Flags(FlagKind::ODriveError06),
    },
    ErrorSource {
        name: "procedure_result",
        ascii_suffix: "procedure_result",
        can_cmd: Cmd::Heartbeat,
        kind: WordKind::ProcedureResult,
    },
];

/// The error words of an axis in `dialect`, in the order they are shown.
pub fn sources(dialect: Dialect) -> &'static [ErrorSource] {
    match dialect {
        Dialect::V05 => &SOURCES_05,
        Dialect::V06 => &SOURCES_06,
    }
}

/// One error word as read from a device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ErrorReading {
    /// Which word.
    pub source: ErrorSource,
    /// The raw value (flags zero-extended; the procedure result's number).
    pub raw: u64,
}

/// The names of what an [`ErrorReading`] shows, without allocation.
#[derive(Debug, Clone)]
pub enum ReadingNames {
    /// Names of the set flags.
    Flags(FlagNames),
    /// The procedure result's name (none when the number is not in the table).
    One(Option<&'static str>),
}

impl Iterator for ReadingNames {
    type Item = &'static str;

    fn next(&mut self) -> Option<&'static str> {
        match self {
            ReadingNames::Flags(f) => f.next(),
            ReadingNames::One(n) => n.take(),
        }
    }
}

impl ErrorReading {
    /// Whether the word reports an error: a flag set, or a procedure result other than
    /// SUCCESS, BUSY and CANCELLED (a procedure the user stopped) (docs/odrive.md tag \[inf\]).
    pub fn is_error(&self) -> bool {
        match self.source.kind {
            WordKind::Flags(_) => self.raw != 0,
            WordKind::ProcedureResult => !matches!(
                u32::try_from(self.raw)
                    .ok()
                    .and_then(|r| ProcedureResult::try_from(r).ok()),
                Some(ProcedureResult::Success | ProcedureResult::Busy | ProcedureResult::Cancelled)
            ),
        }
    }

    /// The names the word shows (set flags, or the procedure result).
    pub fn names(&self) -> ReadingNames {
        match self.source.kind {
            WordKind::Flags(k) => ReadingNames::Flags(k.names(self.raw)),
            WordKind::ProcedureResult => ReadingNames::One(
                u32::try_from(self.raw)
                    .ok()
                    .and_then(ProcedureResult::name_of),
            ),
        }
    }

    /// Bits (flags) or a number (procedure result) that have no name in the table.
    pub fn unknown(&self) -> Option<u64> {
        match self.source.kind {
            WordKind::Flags(k) => Some(k.unknown_bits(self.raw)).filter(|b| *b != 0),
            WordKind::ProcedureResult => self.names().next().is_none().then_some(self.raw),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_word_decodes_by_name_and_keeps_unknown_bits() {
        let motor = ErrorReading {
            source: SOURCES_05[1],
            raw: 0x20000 | 0x1_0000_0000 | (1 << 40),
        };
        assert!(motor.is_error());
        assert_eq!(
            motor.names().collect::<Vec<_>>(),
            ["MOTOR_THERMISTOR_OVER_TEMP", "UNKNOWN_VOLTAGE_COMMAND"]
        );
        assert_eq!(motor.unknown(), Some(1 << 40));
        let ok = ErrorReading {
            source: SOURCES_06[2],
            raw: 0,
        };
        assert!(!ok.is_error());
        assert_eq!(ok.names().collect::<Vec<_>>(), ["SUCCESS"]);
        let failed = ErrorReading {
            source: SOURCES_06[2],
            raw: 14,
        };
        assert!(failed.is_error());
        assert_eq!(failed.names().collect::<Vec<_>>(), ["NOT_CALIBRATED"]);
        let odd = ErrorReading {
            source: SOURCES_06[2],
            raw: 200,
        };
        assert!(odd.is_error());
        assert_eq!(odd.unknown(), Some(200));
    }

    #[test]
    fn each_dialect_lists_its_words() {
        let names: Vec<_> = sources(Dialect::V05).iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            ["axis", "motor", "encoder", "controller", "sensorless"]
        );
        assert!(
            sources(Dialect::V06)
                .iter()
                .all(|s| s.can_cmd.in_dialect(Dialect::V06))
        );
        assert!(
            sources(Dialect::V05)
                .iter()
                .all(|s| s.can_cmd.in_dialect(Dialect::V05))
        );
    }
}
