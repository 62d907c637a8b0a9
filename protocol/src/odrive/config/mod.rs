//! ODrive configuration values, sans-IO (docs/odrive.md §11): the value types of odrivetool's
//! flat endpoint table ([`ValueType`]), a checked value ([`ConfigValue`]) parsed from text or
//! taken from JSON, its SDO bytes (0.6 CAN endpoint access) and its ASCII form, and the built-in
//! list of configuration properties a backup covers when no endpoint table is given ([`paths`]).

pub mod paths;
mod value;

pub use paths::{ConfigProperty, builtin_type, config_properties};
pub use value::{ConfigValue, ValueError, ValueType, ascii_float_resolution};
