//! `drivebus odrive` over CAN Simple.

use std::sync::Arc;
use std::time::Duration;

use drivebus_drivers::can::IfaceBus;
use drivebus_drivers::odrive::config::{CanConfig, EndpointTable};
use drivebus_drivers::odrive::{
    AxisConfig, BusVoltageCurrent, MonotonicClock, OdriveBus, Version, read_errors_can,
};
use drivebus_protocol::odrive::can::{ControlMode, Dialect, InputMode, NodeId};
use serde_json::json;

use super::report::{Report, config_error};
use super::{OdriveAction, OdriveArgs, finite, parse_state};
use crate::cmd::dialect::LiveDialect;
use crate::cmd::iface;
use crate::error::ToolError;

/// Read `--endpoints FILE` when given.
fn endpoint_table(args: &OdriveArgs) -> Result<Option<EndpointTable>, ToolError> {
    let Some(path) = &args.endpoints else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(path).map_err(|source| ToolError::Io {
        what: format!("reading {}", path.display()),
        source,
    })?;
    EndpointTable::from_json(&path.display().to_string(), &text)
        .map(Some)
        .map_err(config_error)
}

/// Run one action on `node`.
pub async fn run(
    args: &OdriveArgs,
    node: NodeId,
    timeout: Duration,
    out: &mut Report,
) -> Result<(), ToolError> {
    let mut live = LiveDialect::open("drivebus odrive", &args.iface)?;
    let (dialect, _) = live.decide(args.dialect, timeout).await?;
    let bus = iface::open(&args.iface)?;
    let mut od = OdriveBus::new(bus, dialect, Arc::new(MonotonicClock::new()));
    let result = act(args, dialect, &mut od, node, timeout, out).await;
    // Whatever the action's outcome: the traffic heard meanwhile checks the dialect.
    let checked = live.check("using", dialect);
    result?;
    checked.map(|_| ())
}

/// Run the action of `args` on `node` of `od` (in `dialect`).
async fn act(
    args: &OdriveArgs,
    dialect: Dialect,
    od: &mut OdriveBus<IfaceBus>,
    node: NodeId,
    timeout: Duration,
    out: &mut Report,
) -> Result<(), ToolError> {
    od.add_axis(node, AxisConfig::default())?;
    let n = node.get();
    let who = format!("node {n}");
    match &args.action {
        OdriveAction::Status => {
            // Listen for the cyclic messages until a heartbeat is in, at most --timeout-ms
            // (a heartbeat comes every 100 ms by default; a loaded host may need longer).
            let hb = od
                .wait_async(node, "a heartbeat", timeout, |od| {
                    od.mirror(node).heartbeat.map(|h| Ok(h.value))
                })
                .await?;
            let m = od.mirror(node).clone();
            let flags: Vec<&str> = match hb.axis_error {
                drivebus_protocol::odrive::can::AxisErrorWord::V05(e) => {
                    e.iter_names().map(|(n, _)| n).collect()
                }
                drivebus_protocol::odrive::can::AxisErrorWord::V06(e) => {
                    e.iter_names().map(|(n, _)| n).collect()
                }
            };
            let errors = if flags.is_empty() {
                "none".to_owned()
            } else {
                flags.join(" | ")
            };
            let mut text = vec![format!(
                "{who}: state {}  errors {errors}{}  trajectory done {}",
                hb.axis_state,
                hb.procedure_result
                    .map_or(String::new(), |p| format!("  procedure {}", p.name())),
                hb.trajectory_done
            )];
            let mut doc = json!({
                "target": who, "node": n, "dialect": dialect.to_string(),
                "state": hb.axis_state.name(),
                "axis_error": hb.axis_error.bits(), "axis_error_names": flags,
                "procedure_result": hb.procedure_result.map(|p| p.name()),
                "trajectory_done": hb.trajectory_done,
            });
            if let Some(e) = m.encoder_estimates {
                text.push(format!(
                    "  pos {:.4} turns  vel {:.4} turns/s",
                    e.value.pos_estimate_turns, e.value.vel_estimate_turns_s
                ));
                doc["pos_turns"] = json!(e.value.pos_estimate_turns);
                doc["vel_turns_s"] = json!(e.value.vel_estimate_turns_s);
            }
            let b = od.read_async::<BusVoltageCurrent>(node, timeout).await?;
            text.push(format!(
                "  bus {:.2} V {:.3} A",
                b.value.bus_voltage_v, b.value.bus_current_a
            ));
            doc["bus_voltage_v"] = json!(b.value.bus_voltage_v);
            doc["bus_current_a"] = json!(b.value.bus_current_a);
            if dialect == Dialect::V06 {
                let v = od.read_async::<Version>(node, timeout).await?;
                text.push(format!("  {}", v.value));
                doc["version"] = json!(v.value.to_string());
            }
            out.done("odrive status", &text, doc)
        }
        OdriveAction::State { state } => {
            let st = parse_state(state)?;
            let hb = od.request_state_async(node, st, timeout).await?;
            out.done(
                "odrive state",
                &[format!("{who}: {}", hb.axis_state)],
                json!({"target": who, "node": n, "state": hb.axis_state.name()}),
            )
        }
        OdriveAction::ClearErrors => {
            od.axis(node)?.clear_errors()?;
            let note = if dialect == Dialect::V05 {
                " (0.5: both axes of the board)"
            } else {
                ""
            };
            out.done(
                "odrive clear-errors",
                &[format!("{who}: Clear_Errors sent{note}")],
                json!({"target": who, "node": n, "sent": "Clear_Errors"}),
            )
        }
        OdriveAction::Vel { vel_turns_s } => {
            finite("vel", *vel_turns_s)?;
            let mut ax = od.axis(node)?;
            ax.set_controller_mode(ControlMode::VelocityControl, InputMode::Passthrough)?;
            ax.set_input_vel(*vel_turns_s, 0.0)?;
            out.done(
                "odrive vel",
                &[format!(
                    "{who}: VELOCITY_CONTROL, input_vel {vel_turns_s} turns/s sent"
                )],
                json!({"target": who, "node": n, "vel_turns_s": vel_turns_s}),
            )
        }
        OdriveAction::Torque { torque_nm } => {
            finite("torque", *torque_nm)?;
            let mut ax = od.axis(node)?;
            ax.set_controller_mode(ControlMode::TorqueControl, InputMode::Passthrough)?;
            ax.set_input_torque(*torque_nm)?;
            out.done(
                "odrive torque",
                &[format!(
                    "{who}: TORQUE_CONTROL, input_torque {torque_nm} N m sent"
                )],
                json!({"target": who, "node": n, "torque_nm": torque_nm}),
            )
        }
        OdriveAction::Reboot => {
            od.axis(node)?.reboot()?;
            out.done(
                "odrive reboot",
                &[format!("{who}: Reboot sent")],
                json!({"target": who, "node": n, "sent": "Reboot"}),
            )
        }
        OdriveAction::Errors => {
            let report = read_errors_can(od, node, timeout).await?;
            super::errors::print(out, &who, &report)
        }
        OdriveAction::Config { action } => {
            let table = endpoint_table(args)?;
            let mut acc = CanConfig::open(od, node, table, timeout)
                .await
                .map_err(config_error)?;
            super::config::run(&mut acc, &who, action, out).await
        }
    }
}
