//! Value types and checked values of ODrive properties (docs/odrive.md §11).

use core::fmt;

use thiserror::Error;

use crate::odrive::ascii::PropertyValue;
use crate::odrive::can::SdoValue;

/// The type of a property, as odrivetool's flat endpoint table names it (docs/odrive.md §11).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ValueType {
    /// `bool`: one byte, 0 or 1.
    Bool,
    /// `uint8`.
    U8,
    /// `int8`.
    I8,
    /// `uint16`.
    U16,
    /// `int16`.
    I16,
    /// `uint32`.
    U32,
    /// `int32`.
    I32,
    /// `uint64`.
    U64,
    /// `int64`.
    I64,
    /// `float`: IEEE-754 binary32.
    Float,
}

/// A value refused for a property.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ValueError {
    /// Text that is not a value of the type.
    #[error("'{text}' is not a {ty} value")]
    WrongType {
        /// The text given.
        text: String,
        /// The property's type.
        ty: ValueType,
    },
    /// An integer outside the type's range.
    #[error("{value} is out of range for {ty} ({min}..={max})")]
    OutOfRange {
        /// The value given.
        value: i128,
        /// The property's type.
        ty: ValueType,
        /// Smallest value of the type.
        min: i128,
        /// Largest value of the type.
        max: i128,
    },
    /// A float that is NaN or infinite, or beyond the f32 range.
    #[error("{value} is not a finite float32")]
    NotFinite {
        /// The value given.
        value: f64,
    },
    /// A value wider than the 4 bytes an SDO frame carries (docs/odrive.md §6).
    #[error("a {ty} value does not fit a classic CAN SDO frame (4 value bytes)")]
    TooWideForCan {
        /// The property's type.
        ty: ValueType,
    },
    /// SDO reply bytes of the wrong length for the type.
    #[error("a {ty} value needs {want} bytes, the reply carried {got}")]
    WrongLength {
        /// The property's type.
        ty: ValueType,
        /// Bytes the type needs.
        want: usize,
        /// Bytes received.
        got: usize,
    },
}

/// A checked property value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConfigValue {
    /// A boolean.
    Bool(bool),
    /// An integer (every integer type; u64 values above `i64::MAX` are not representable).
    Int(i64),
    /// A float.
    Float(f32),
}

impl fmt::Display for ConfigValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigValue::Bool(b) => write!(f, "{b}"),
            ConfigValue::Int(i) => write!(f, "{i}"),
            ConfigValue::Float(v) => write!(f, "{v}"),
        }
    }
}

impl fmt::Display for ValueType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl ValueType {
    /// Every type.
    pub const ALL: [ValueType; 10] = [
        ValueType::Bool,
        ValueType::U8,
        ValueType::I8,
        ValueType::U16,
        ValueType::I16,
        ValueType::U32,
        ValueType::I32,
        ValueType::U64,
        ValueType::I64,
        ValueType::Float,
    ];

    /// The flat endpoint table's name: `bool`, `uint8` ... `int64`, `float`.
    pub const fn name(self) -> &'static str {
        match self {
            ValueType::Bool => "bool",
            ValueType::U8 => "uint8",
            ValueType::I8 => "int8",
            ValueType::U16 => "uint16",
            ValueType::I16 => "int16",
            ValueType::U32 => "uint32",
            ValueType::I32 => "int32",
            ValueType::U64 => "uint64",
            ValueType::I64 => "int64",
            ValueType::Float => "float",
        }
    }

    /// The type of a flat endpoint table name; `None` for functions and anything else.
    pub fn from_name(name: &str) -> Option<ValueType> {
        ValueType::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Bytes on the wire (SDO value).
    pub const fn size_bytes(self) -> usize {
        match self {
            ValueType::Bool | ValueType::U8 | ValueType::I8 => 1,
            ValueType::U16 | ValueType::I16 => 2,
            ValueType::U32 | ValueType::I32 | ValueType::Float => 4,
            ValueType::U64 | ValueType::I64 => 8,
        }
    }

    /// The integer range (bools 0..=1); `None` for floats.
    pub const fn int_range(self) -> Option<(i128, i128)> {
        Some(match self {
            ValueType::Bool => (0, 1),
            ValueType::U8 => (0, u8::MAX as i128),
            ValueType::I8 => (i8::MIN as i128, i8::MAX as i128),
            ValueType::U16 => (0, u16::MAX as i128),
            ValueType::I16 => (i16::MIN as i128, i16::MAX as i128),
            ValueType::U32 => (0, u32::MAX as i128),
            ValueType::I32 => (i32::MIN as i128, i32::MAX as i128),
            // u64 values are carried in an i64 (see ConfigValue::Int).
            ValueType::U64 => (0, i64::MAX as i128),
            ValueType::I64 => (i64::MIN as i128, i64::MAX as i128),
            ValueType::Float => return None,
        })
    }

    fn int(self, value: i128) -> Result<ConfigValue, ValueError> {
        let (min, max) = self.int_range().unwrap_or((0, 0));
        if value < min || value > max {
            return Err(ValueError::OutOfRange {
                value,
                ty: self,
                min,
                max,
            });
        }
        let v = i64::try_from(value).map_err(|_| ValueError::OutOfRange {
            value,
            ty: self,
            min,
            max,
        })?;
        Ok(if self == ValueType::Bool {
            ConfigValue::Bool(v == 1)
        } else {
            ConfigValue::Int(v)
        })
    }

    fn float(value: f64) -> Result<ConfigValue, ValueError> {
        let f = value as f32;
        if value.is_finite() && f.is_finite() {
            Ok(ConfigValue::Float(f))
        } else {
            Err(ValueError::NotFinite { value })
        }
    }

    /// Parse command-line text: `true`/`false` or `0`/`1` for bools, decimal integers in range
    /// for integer types, finite decimal numbers for floats.
    pub fn parse(self, text: &str) -> Result<ConfigValue, ValueError> {
        let t = text.trim();
        let wrong = || ValueError::WrongType {
            text: text.to_owned(),
            ty: self,
        };
        match self {
            ValueType::Bool => match t {
                "true" | "True" => Ok(ConfigValue::Bool(true)),
                "false" | "False" => Ok(ConfigValue::Bool(false)),
                _ => self.int(t.parse::<i128>().map_err(|_| wrong())?),
            },
            ValueType::Float => ValueType::float(t.parse::<f64>().map_err(|_| wrong())?),
            _ => self.int(t.parse::<i128>().map_err(|_| wrong())?),
        }
    }

    /// Check a value of any kind against the type: an integer for a float property is converted,
    /// a float for an integer property must be a whole number in range, bools only for bools
    /// (or integer 0/1).
    pub fn check(self, value: ConfigValue) -> Result<ConfigValue, ValueError> {
        match (self, value) {
            (ValueType::Bool, ConfigValue::Bool(b)) => Ok(ConfigValue::Bool(b)),
            (ValueType::Float, ConfigValue::Float(f)) => ValueType::float(f64::from(f)),
            (ValueType::Float, ConfigValue::Int(i)) => ValueType::float(i as f64),
            (ValueType::Float, ConfigValue::Bool(_)) => Err(ValueError::WrongType {
                text: value.to_string(),
                ty: self,
            }),
            (_, ConfigValue::Int(i)) => self.int(i128::from(i)),
            (_, ConfigValue::Float(f)) if f.fract() == 0.0 && f.is_finite() => self.int(f as i128),
            _ => Err(ValueError::WrongType {
                text: value.to_string(),
                ty: self,
            }),
        }
    }

    /// The SDO value bytes (little-endian, as wide as the type; docs/odrive.md §6).
    pub fn to_sdo(self, value: ConfigValue) -> Result<SdoValue, ValueError> {
        let v = self.check(value)?;
        let bytes: [u8; 8] = match v {
            ConfigValue::Bool(b) => [u8::from(b), 0, 0, 0, 0, 0, 0, 0],
            ConfigValue::Int(i) => i.to_le_bytes(),
            ConfigValue::Float(f) => {
                let b = f.to_le_bytes();
                [b[0], b[1], b[2], b[3], 0, 0, 0, 0]
            }
        };
        let n = self.size_bytes();
        bytes
            .get(..n)
            .and_then(SdoValue::from_slice)
            .ok_or(ValueError::TooWideForCan { ty: self })
    }

    /// The value of SDO reply bytes (exactly as wide as the type).
    pub fn from_sdo(self, value: &SdoValue) -> Result<ConfigValue, ValueError> {
        let b = value.as_bytes();
        let want = self.size_bytes();
        if want > SdoValue::MAX_LEN {
            return Err(ValueError::TooWideForCan { ty: self });
        }
        // A reply may carry more bytes than the type (a full frame); the type's come first.
        let Some(b) = b.get(..want) else {
            return Err(ValueError::WrongLength {
                ty: self,
                want,
                got: b.len(),
            });
        };
        let mut w = [0u8; 4];
        if let Some(dst) = w.get_mut(..want) {
            dst.copy_from_slice(b);
        }
        let u = u32::from_le_bytes(w);
        Ok(match self {
            ValueType::Bool => ConfigValue::Bool(u != 0),
            ValueType::U8 | ValueType::U16 | ValueType::U32 => ConfigValue::Int(i64::from(u)),
            ValueType::I8 => ConfigValue::Int(i64::from(u as u8 as i8)),
            ValueType::I16 => ConfigValue::Int(i64::from(u as u16 as i16)),
            ValueType::I32 => ConfigValue::Int(i64::from(u as i32)),
            ValueType::Float => ConfigValue::Float(f32::from_bits(u)),
            ValueType::U64 | ValueType::I64 => return Err(ValueError::TooWideForCan { ty: self }),
        })
    }

    /// A value read over ASCII (integers, bools as 0/1, floats) as a value of this type.
    pub fn from_property(self, value: PropertyValue) -> Result<ConfigValue, ValueError> {
        match value {
            PropertyValue::Int(i) => self.check(ConfigValue::Int(i)),
            PropertyValue::Float(f) => self.check(ConfigValue::Float(f)),
        }
    }
}

impl ConfigValue {
    /// The ASCII form (`w` command): bools as 0/1.
    pub fn to_property(self) -> PropertyValue {
        match self {
            ConfigValue::Bool(b) => PropertyValue::from(b),
            ConfigValue::Int(i) => PropertyValue::Int(i),
            ConfigValue::Float(f) => PropertyValue::Float(f),
        }
    }

    /// Whether a value read back equals the one written, floats within `float_tolerance`
    /// (the resolution of the text the device prints, or 0 for exact bytes).
    pub fn same_as(self, read: ConfigValue, float_tolerance: f32) -> bool {
        match (self, read) {
            (ConfigValue::Float(a), ConfigValue::Float(b)) => {
                a == b || (a - b).abs() <= float_tolerance
            }
            (a, b) => a == b,
        }
    }
}

/// The resolution of a float as the ASCII protocol prints it: `%f` (6 decimals), and on 0.5 cut
/// to 9 characters (docs/odrive.md §7 `r`): half a unit of the last printed digit when
/// rounded, a whole unit when cut.
pub fn ascii_float_resolution(value: f32, cut_to_9: bool) -> f32 {
    let decimals = 6i32;
    if cut_to_9 {
        let mut digits = 1i32;
        let mut rest = value.abs().trunc();
        while rest >= 10.0 && digits < 40 {
            rest /= 10.0;
            digits += 1;
        }
        let int_chars = digits + i32::from(value.is_sign_negative());
        // The integer part, the point, then what is left of the 9 characters.
        let kept = (9 - int_chars - 1).max(0);
        if kept < decimals {
            // Cut, not rounded: up to one unit of the last digit kept.
            return 10f32.powi(-kept) + f32::EPSILON * value.abs();
        }
    }
    0.5 * 10f32.powi(-decimals) + f32::EPSILON * value.abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_parsed_and_checked_against_the_type() {
        assert_eq!(ValueType::Float.parse("2.5"), Ok(ConfigValue::Float(2.5)));
        assert_eq!(ValueType::Bool.parse("true"), Ok(ConfigValue::Bool(true)));
        assert_eq!(ValueType::Bool.parse("0"), Ok(ConfigValue::Bool(false)));
        assert!(matches!(
            ValueType::Float.parse("fast"),
            Err(ValueError::WrongType { .. })
        ));
        assert!(matches!(
            ValueType::U8.parse("300"),
            Err(ValueError::OutOfRange { max: 255, .. })
        ));
        assert!(matches!(
            ValueType::U32.parse("-1"),
            Err(ValueError::OutOfRange { .. })
        ));
        assert!(matches!(
            ValueType::I32.parse("1.5"),
            Err(ValueError::WrongType { .. })
        ));
        assert!(matches!(
            ValueType::Float.parse("1e40"),
            Err(ValueError::NotFinite { .. })
        ));
        assert!(matches!(
            ValueType::Float.parse("nan"),
            Err(ValueError::NotFinite { .. })
        ));
        assert_eq!(
            ValueType::U8.check(ConfigValue::Float(3.0)),
            Ok(ConfigValue::Int(3))
        );
        assert!(ValueType::Float.check(ConfigValue::Bool(true)).is_err());
        assert_eq!(ValueType::from_name("uint16"), Some(ValueType::U16));
        assert_eq!(ValueType::from_name("function"), None);
    }

    #[test]
    fn sdo_bytes_round_trip_for_every_type_that_fits() {
        for (ty, v) in [
            (ValueType::Bool, ConfigValue::Bool(true)),
            (ValueType::U8, ConfigValue::Int(200)),
            (ValueType::I8, ConfigValue::Int(-5)),
            (ValueType::U16, ConfigValue::Int(65_000)),
            (ValueType::I16, ConfigValue::Int(-30_000)),
            (ValueType::U32, ConfigValue::Int(4_000_000_000)),
            (ValueType::I32, ConfigValue::Int(-2_000_000_000)),
            (ValueType::Float, ConfigValue::Float(-1.25)),
        ] {
            let sdo = ty.to_sdo(v).unwrap();
            assert_eq!(sdo.len(), ty.size_bytes(), "{ty}");
            assert_eq!(ty.from_sdo(&sdo), Ok(v), "{ty}");
        }
        assert_eq!(
            ValueType::Float
                .to_sdo(ConfigValue::Float(1.0))
                .unwrap()
                .as_bytes(),
            &[0x00, 0x00, 0x80, 0x3f]
        );
        assert!(matches!(
            ValueType::U64.to_sdo(ConfigValue::Int(1)),
            Err(ValueError::TooWideForCan { .. })
        ));
        assert!(matches!(
            ValueType::U32.from_sdo(&SdoValue::from_u8(1)),
            Err(ValueError::WrongLength {
                want: 4,
                got: 1,
                ..
            })
        ));
    }

    #[test]
    fn read_back_floats_compare_at_the_printed_resolution() {
        let r = ascii_float_resolution(-1_234.567_9, true);
        assert!(ConfigValue::Float(-1_234.567_9).same_as(ConfigValue::Float(-1234.567), r));
        assert!(!ConfigValue::Float(-1_234.567_9).same_as(ConfigValue::Float(-1234.5), r));
        let r6 = ascii_float_resolution(2.5, false);
        assert!(ConfigValue::Float(2.123_456_7).same_as(ConfigValue::Float(2.123_457), r6));
        assert!(!ConfigValue::Int(3).same_as(ConfigValue::Int(4), 1.0));
    }
}
