//! The configuration properties drivebus knows without an endpoint table: what `config backup`
//! covers over ASCII when no table is given, and the types `config set` checks values against
//! (docs/odrive.md §11 "Built-in configuration list"). Paths as odrivetool names them, without
//! `odrvN.`; `axis0` stands for every axis (`config_properties` expands it).

use super::value::ValueType;
use crate::odrive::can::Dialect;

/// One configuration property.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ConfigProperty {
    /// The path, e.g. `axis1.controller.config.vel_limit`.
    pub path: String,
    /// Its type.
    pub ty: ValueType,
}

use ValueType::{Bool, Float, U8, U32};

/// Board-level properties of 0.5.x (`Firmware/odrive-interface.yaml`, `ODrive.Config`, `ODrive.Can`).
const BOARD_05: &[(&str, ValueType)] = &[
    ("config.brake_resistance", Float),
    ("config.dc_bus_undervoltage_trip_level", Float),
    ("config.dc_bus_overvoltage_trip_level", Float),
    ("config.uart_a_baudrate", U32),
    ("can.config.baud_rate", U32),
];

/// Per-axis properties of 0.5.x (`ODrive.Axis.Config`, `.CanConfig`, `Motor.Config`,
/// `Encoder.Config`, `Controller.Config`, `TrapezoidalTrajectory.Config`).
const AXIS_05: &[(&str, ValueType)] = &[
    ("config.startup_closed_loop_control", Bool),
    ("config.enable_watchdog", Bool),
    ("config.watchdog_timeout", Float),
    ("config.can.node_id", U32),
    ("config.can.heartbeat_rate_ms", U32),
    ("config.can.encoder_rate_ms", U32),
    ("motor.config.pole_pairs", U32),
    ("motor.config.current_lim", Float),
    ("motor.config.calibration_current", Float),
    ("motor.config.torque_constant", Float),
    ("motor.config.pre_calibrated", Bool),
    ("encoder.config.cpr", U32),
    ("encoder.config.bandwidth", Float),
    ("encoder.config.pre_calibrated", Bool),
    ("controller.config.control_mode", U8),
    ("controller.config.input_mode", U8),
    ("controller.config.vel_limit", Float),
    ("controller.config.vel_limit_tolerance", Float),
    ("controller.config.pos_gain", Float),
    ("controller.config.vel_gain", Float),
    ("controller.config.vel_integrator_gain", Float),
    ("trap_traj.config.vel_limit", Float),
    ("trap_traj.config.accel_limit", Float),
    ("trap_traj.config.decel_limit", Float),
];

/// Board-level properties of 0.6.x (the `odrive` 0.6.11 package's API names, a fresh Pro
/// configuration export \[3p\]).
const BOARD_06: &[(&str, ValueType)] = &[
    ("config.dc_bus_undervoltage_trip_level", Float),
    ("config.dc_bus_overvoltage_trip_level", Float),
    ("config.dc_max_positive_current", Float),
    ("config.dc_max_negative_current", Float),
    ("config.uart_a_baudrate", U32),
    ("can.config.baud_rate", U32),
];

/// Per-axis properties of 0.6.x (same sources).
const AXIS_06: &[(&str, ValueType)] = &[
    ("config.enable_watchdog", Bool),
    ("config.watchdog_timeout", Float),
    ("config.can.node_id", U32),
    ("config.can.heartbeat_msg_rate_ms", U32),
    ("config.can.encoder_msg_rate_ms", U32),
    ("config.motor.pole_pairs", U32),
    ("config.motor.torque_constant", Float),
    ("config.motor.current_soft_max", Float),
    ("config.motor.current_hard_max", Float),
    ("config.motor.calibration_current", Float),
    ("controller.config.control_mode", U8),
    ("controller.config.input_mode", U8),
    ("controller.config.vel_limit", Float),
    ("controller.config.vel_limit_tolerance", Float),
    ("controller.config.pos_gain", Float),
    ("controller.config.vel_gain", Float),
    ("controller.config.vel_integrator_gain", Float),
    ("trap_traj.config.vel_limit", Float),
    ("trap_traj.config.accel_limit", Float),
    ("trap_traj.config.decel_limit", Float),
];

/// The built-in configuration properties of a board of `dialect` with `axes` axes, board-level
/// first, then axis by axis.
pub fn config_properties(dialect: Dialect, axes: u8) -> Vec<ConfigProperty> {
    let (board, axis) = match dialect {
        Dialect::V05 => (BOARD_05, AXIS_05),
        Dialect::V06 => (BOARD_06, AXIS_06),
    };
    let mut out: Vec<ConfigProperty> = board
        .iter()
        .map(|(p, ty)| ConfigProperty {
            path: (*p).to_owned(),
            ty: *ty,
        })
        .collect();
    for n in 0..axes {
        out.extend(axis.iter().map(|(p, ty)| ConfigProperty {
            path: format!("axis{n}.{p}"),
            ty: *ty,
        }));
    }
    out
}

/// The type of a built-in property, if `path` is one.
pub fn builtin_type(dialect: Dialect, path: &str) -> Option<ValueType> {
    let (board, axis) = match dialect {
        Dialect::V05 => (BOARD_05, AXIS_05),
        Dialect::V06 => (BOARD_06, AXIS_06),
    };
    if let Some((_, ty)) = board.iter().find(|(p, _)| *p == path) {
        return Some(*ty);
    }
    let rest = path.strip_prefix("axis")?;
    let dot = rest.find('.')?;
    rest.get(..dot)?.parse::<u8>().ok()?;
    let suffix = rest.get(dot + 1..)?;
    axis.iter().find(|(p, _)| *p == suffix).map(|(_, ty)| *ty)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_list_expands_per_axis_and_types_are_found_by_path() {
        let v05 = config_properties(Dialect::V05, 2);
        assert_eq!(v05.len(), BOARD_05.len() + 2 * AXIS_05.len());
        assert!(
            v05.iter()
                .any(|p| p.path == "axis1.controller.config.vel_limit")
        );
        assert_eq!(
            builtin_type(Dialect::V06, "axis0.config.can.node_id"),
            Some(U32)
        );
        assert_eq!(
            builtin_type(Dialect::V05, "can.config.baud_rate"),
            Some(U32)
        );
        assert_eq!(builtin_type(Dialect::V05, "axis0.no.such"), None);
        assert_eq!(builtin_type(Dialect::V05, "axisX.config.can.node_id"), None);
    }
}
