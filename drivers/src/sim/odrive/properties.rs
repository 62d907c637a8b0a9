//! The mock board's configuration property tree (docs/odrive.md §11): the built-in
//! configuration list of its dialect (`drivebus_protocol::odrive::config::config_properties`),
//! each property with its type, default, current and saved value and an endpoint id (the mock's
//! own flat endpoint table, [`PropertyTree::endpoints_json`]). Properties the axis model uses
//! (limits, gains, modes, node id) are linked to it: read from it and applied to it.

use drivebus_protocol::odrive::can::{Dialect, Message, NodeId};
use drivebus_protocol::odrive::config::{ConfigValue, ValueType, config_properties};

use super::axis::MockAxis;
use super::config::MockConfig;

/// First endpoint id of the tree [inf: ids are the mock's own; a real table has others].
pub const FIRST_ENDPOINT_ID: u16 = 100;

/// What an axis-linked property is in the axis model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Link {
    VelLimit,
    CurrentLimit,
    ControlMode,
    InputMode,
    PosGain,
    VelGain,
    VelIntegratorGain,
    NodeId,
}

#[derive(Debug, Clone, PartialEq)]
struct Entry {
    path: String,
    ty: ValueType,
    default: ConfigValue,
    value: ConfigValue,
    saved: ConfigValue,
    link: Option<(usize, Link)>,
}

/// The property tree.
#[derive(Debug, Clone, PartialEq)]
pub struct PropertyTree {
    entries: Vec<Entry>,
    fw_version: (u8, u8, u8),
    hw_version: (u8, u8, u8),
}

fn link_of(suffix: &str) -> Option<Link> {
    Some(match suffix {
        "controller.config.vel_limit" => Link::VelLimit,
        "motor.config.current_lim" | "config.motor.current_soft_max" => Link::CurrentLimit,
        "controller.config.control_mode" => Link::ControlMode,
        "controller.config.input_mode" => Link::InputMode,
        "controller.config.pos_gain" => Link::PosGain,
        "controller.config.vel_gain" => Link::VelGain,
        "controller.config.vel_integrator_gain" => Link::VelIntegratorGain,
        "config.can.node_id" => Link::NodeId,
        _ => return None,
    })
}

/// Split `axisN.rest` into (N, rest).
fn split_axis(path: &str) -> Option<(usize, &str)> {
    let rest = path.strip_prefix("axis")?;
    let dot = rest.find('.')?;
    let n = rest.get(..dot)?.parse().ok()?;
    Some((n, rest.get(dot + 1..)?))
}

/// The power-on default of a property of `cfg` (firmware defaults where the axis model has
/// none \[inf\]).
fn default_of(cfg: &MockConfig, path: &str, ty: ValueType) -> ConfigValue {
    use ConfigValue::{Bool, Float, Int};
    let axis = split_axis(path).and_then(|(i, rest)| Some((cfg.axes.get(i)?, rest)));
    let ms = |d: std::time::Duration| Int(i64::try_from(d.as_millis()).unwrap_or(i64::MAX));
    let v = match axis {
        Some((a, rest)) => match rest {
            "config.can.node_id" => Int(i64::from(a.node_id.get())),
            "config.can.heartbeat_rate_ms" | "config.can.heartbeat_msg_rate_ms" => {
                ms(a.heartbeat_period)
            }
            "config.can.encoder_rate_ms" | "config.can.encoder_msg_rate_ms" => ms(a.encoder_period),
            "config.enable_watchdog" => Bool(a.watchdog_timeout.is_some()),
            "config.watchdog_timeout" => Float(a.watchdog_timeout.map_or(0.0, |d| d.as_secs_f32())),
            "motor.config.current_lim" | "config.motor.current_soft_max" => {
                Float(a.current_limit_a)
            }
            "config.motor.current_hard_max" => Float(a.current_limit_a * 1.5),
            "motor.config.torque_constant" | "config.motor.torque_constant" => {
                Float(a.torque_constant_nm_per_a as f32)
            }
            "motor.config.pre_calibrated" | "encoder.config.pre_calibrated" => {
                Bool(a.pre_calibrated)
            }
            "motor.config.pole_pairs" | "config.motor.pole_pairs" => Int(7),
            "motor.config.calibration_current" | "config.motor.calibration_current" => Float(10.0),
            "encoder.config.cpr" => Int(i64::from(a.wheel.encoder.counts_per_rev)),
            "encoder.config.bandwidth" => Float(a.encoder_bandwidth_rad_s as f32),
            "controller.config.vel_limit" => Float(a.vel_limit_turns_s),
            "controller.config.vel_limit_tolerance" => Float(a.vel_limit_tolerance),
            "controller.config.pos_gain" => Float(a.pos_gain),
            "controller.config.vel_gain" => Float(a.vel_gain),
            "controller.config.vel_integrator_gain" => Float(a.vel_integrator_gain),
            "controller.config.control_mode" => Int(3),
            "controller.config.input_mode" => Int(1),
            "trap_traj.config.vel_limit" => Float(2.0),
            "trap_traj.config.accel_limit" | "trap_traj.config.decel_limit" => Float(0.5),
            _ => Int(0),
        },
        None => match path {
            "config.brake_resistance" => Float(2.0),
            "config.dc_bus_undervoltage_trip_level" => Float(8.0),
            "config.dc_bus_overvoltage_trip_level" => Float(match cfg.dialect {
                Dialect::V05 => 59.92,
                Dialect::V06 => 52.0,
            }),
            "config.dc_max_positive_current" => Float(10.0),
            "config.dc_max_negative_current" => Float(-1.0),
            "config.uart_a_baudrate" => Int(115_200),
            "can.config.baud_rate" => Int(250_000),
            _ => Int(0),
        },
    };
    ty.check(v).unwrap_or(match ty {
        ValueType::Bool => Bool(false),
        ValueType::Float => Float(0.0),
        _ => Int(0),
    })
}

impl PropertyTree {
    /// The tree of a board configured as `cfg` with its power-on `axes`, every property at its
    /// default (linked ones as the axis model starts).
    pub fn new(cfg: &MockConfig, axes: &[MockAxis]) -> Self {
        let count = u8::try_from(cfg.axes.len()).unwrap_or(u8::MAX);
        let entries = config_properties(cfg.dialect, count)
            .into_iter()
            .map(|p| {
                let link = split_axis(&p.path).and_then(|(i, rest)| Some((i, link_of(rest)?)));
                let default = link
                    .and_then(|(i, l)| Some(read_link(axes.get(i)?, l)))
                    .and_then(|v| p.ty.check(v).ok())
                    .unwrap_or_else(|| default_of(cfg, &p.path, p.ty));
                Entry {
                    path: p.path,
                    ty: p.ty,
                    default,
                    value: default,
                    saved: default,
                    link,
                }
            })
            .collect();
        Self {
            entries,
            fw_version: cfg.fw_version,
            hw_version: cfg.hw_version,
        }
    }

    fn index(&self, path: &str) -> Option<usize> {
        self.entries.iter().position(|e| e.path == path)
    }

    /// The path and type of endpoint `id`.
    pub fn endpoint(&self, id: u16) -> Option<(&str, ValueType)> {
        let i = usize::from(id.checked_sub(FIRST_ENDPOINT_ID)?);
        self.entries.get(i).map(|e| (e.path.as_str(), e.ty))
    }

    /// The type and current value of `path` (linked ones from the axes).
    pub fn get(&self, axes: &[MockAxis], path: &str) -> Option<(ValueType, ConfigValue)> {
        let e = self.entries.get(self.index(path)?)?;
        let v = e
            .link
            .and_then(|(i, l)| Some(read_link(axes.get(i)?, l)))
            .unwrap_or(e.value);
        Some((e.ty, e.ty.check(v).unwrap_or(e.value)))
    }

    /// Write `path`: false when there is no such property or the value does not fit its type.
    pub fn set(
        &mut self,
        axes: &mut [MockAxis],
        path: &str,
        v: ConfigValue,
        now: std::time::Duration,
    ) -> bool {
        let Some(e) = self.index(path).and_then(|i| self.entries.get_mut(i)) else {
            return false;
        };
        let Ok(v) = e.ty.check(v) else {
            return false;
        };
        e.value = v;
        if let Some((i, l)) = e.link
            && let Some(a) = axes.get_mut(i)
        {
            apply_link(a, l, v, now);
        }
        true
    }

    /// Save every current value (what `ss` / Reboot(save) do before rebooting).
    pub fn save(&mut self, axes: &[MockAxis]) {
        for i in 0..self.entries.len() {
            let v = self
                .entries
                .get(i)
                .and_then(|e| self.get(axes, &e.path))
                .map(|(_, v)| v);
            if let (Some(e), Some(v)) = (self.entries.get_mut(i), v) {
                e.saved = v;
            }
        }
    }

    /// Erase the saved configuration (back to the defaults).
    pub fn erase(&mut self) {
        for e in &mut self.entries {
            e.saved = e.default;
        }
    }

    /// After a reboot: every value from the saved configuration, applied to the new axes.
    pub fn boot(&mut self, axes: &mut [MockAxis], now: std::time::Duration) {
        for e in &mut self.entries {
            e.value = e.saved;
            if let Some((i, l)) = e.link
                && let Some(a) = axes.get_mut(i)
            {
                apply_link(a, l, e.value, now);
            }
        }
    }

    /// The tree as odrivetool's flat endpoints JSON (the table a host needs for CAN access).
    pub fn endpoints_json(&self) -> String {
        let (f0, f1, f2) = self.fw_version;
        let (h0, h1, h2) = self.hw_version;
        let entries: Vec<String> = self
            .entries
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let id = usize::from(FIRST_ENDPOINT_ID) + i;
                format!(
                    "    \"{}\": {{\"id\": {id}, \"type\": \"{}\", \"access\": \"rw\"}}",
                    e.path,
                    e.ty.name()
                )
            })
            .collect();
        format!(
            "{{\n  \"fw_version\": \"{f0}.{f1}.{f2}\",\n  \"hw_version\": \"{h0}.{h1}.{h2}\",\n  \"endpoints\": {{\n{}\n  }}\n}}\n",
            entries.join(",\n")
        )
    }
}

fn read_link(a: &MockAxis, l: Link) -> ConfigValue {
    use ConfigValue::{Float, Int};
    let (vel, cur) = a.limits();
    let (pg, vg, vig) = a.gains();
    let (cm, im) = a.modes();
    match l {
        Link::VelLimit => Float(vel),
        Link::CurrentLimit => Float(cur),
        Link::ControlMode => Int(i64::from(u8::from(cm))),
        Link::InputMode => Int(i64::from(u8::from(im))),
        Link::PosGain => Float(pg),
        Link::VelGain => Float(vg),
        Link::VelIntegratorGain => Float(vig),
        Link::NodeId => Int(i64::from(a.node_id().get())),
    }
}

fn apply_link(a: &mut MockAxis, l: Link, v: ConfigValue, now: std::time::Duration) {
    let f = match v {
        ConfigValue::Float(f) => f,
        ConfigValue::Int(i) => i as f32,
        ConfigValue::Bool(b) => f32::from(u8::from(b)),
    };
    let int = match v {
        ConfigValue::Int(i) => u32::try_from(i).ok(),
        ConfigValue::Bool(b) => Some(u32::from(b)),
        ConfigValue::Float(_) => None,
    };
    let (vel, cur) = a.limits();
    let (_, vg, vig) = a.gains();
    let (cm, im) = a.modes();
    let msg = match l {
        Link::VelLimit => Message::SetLimits {
            vel_limit_turns_s: f,
            current_limit_a: cur,
        },
        Link::CurrentLimit => Message::SetLimits {
            vel_limit_turns_s: vel,
            current_limit_a: f,
        },
        Link::ControlMode => match int.and_then(|m| m.try_into().ok()) {
            Some(control_mode) => Message::SetControllerMode {
                control_mode,
                input_mode: im,
            },
            None => return,
        },
        Link::InputMode => match int.and_then(|m| m.try_into().ok()) {
            Some(input_mode) => Message::SetControllerMode {
                control_mode: cm,
                input_mode,
            },
            None => return,
        },
        Link::PosGain => Message::SetPosGain {
            pos_gain_turns_s_per_turn: f,
        },
        Link::VelGain => Message::SetVelGains {
            vel_gain_nm_per_turn_s: f,
            vel_integrator_gain_nm_per_turn: vig,
        },
        Link::VelIntegratorGain => Message::SetVelGains {
            vel_gain_nm_per_turn_s: vg,
            vel_integrator_gain_nm_per_turn: f,
        },
        Link::NodeId => {
            if let Some(n) = int
                .and_then(|n| u8::try_from(n).ok())
                .and_then(|n| NodeId::new(n).ok())
            {
                a.set_node_id(n);
            }
            return;
        }
    };
    a.handle(&msg, now);
}
