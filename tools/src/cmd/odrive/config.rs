//! `drivebus odrive config get|set|save|erase|backup|restore` on either transport.

use drivebus_drivers::odrive::config::backup::value_json;
use drivebus_drivers::odrive::config::{Backup, ConfigAccess, ops};
use serde_json::json;

use super::ConfigAction;
use super::report::{Report, config_error};
use crate::error::ToolError;

/// Run one configuration action on `acc` (`who` names the device in the text).
pub async fn run(
    acc: &mut impl ConfigAccess,
    who: &str,
    action: &ConfigAction,
    out: &mut Report,
) -> Result<(), ToolError> {
    match action {
        ConfigAction::Get { path } => {
            let g = ops::get(acc, path).await.map_err(config_error)?;
            out.done(
                "odrive config get",
                &[format!("{} = {} ({})", g.path, g.value, g.ty)],
                json!({"target": who, "path": g.path, "type": g.ty.name(), "value": value_json(g.value)}),
            )
        }
        ConfigAction::Set { path, value } => {
            let s = ops::set(acc, path, value).await.map_err(config_error)?;
            out.done(
                "odrive config set",
                &[format!(
                    "{who}: {} set to {} (was {}); not saved: `config save` keeps it",
                    s.path, s.after, s.before
                )],
                json!({"target": who, "path": s.path, "type": s.ty.name(),
                       "before": value_json(s.before), "after": value_json(s.after), "saved": false}),
            )
        }
        ConfigAction::Save => {
            acc.save().await.map_err(config_error)?;
            out.done(
                "odrive config save",
                &[format!("{who}: configuration saved; the board reboots")],
                json!({"target": who, "saved": true}),
            )
        }
        ConfigAction::Erase => {
            acc.erase().await.map_err(config_error)?;
            out.done(
                "odrive config erase",
                &[format!(
                    "{who}: configuration erased; the board reboots with defaults"
                )],
                json!({"target": who, "erased": true}),
            )
        }
        ConfigAction::Backup { file } => {
            let b = ops::backup(acc).await.map_err(config_error)?;
            let text = serde_json::to_string_pretty(&b.backup.to_json())
                .map_err(|e| ToolError::Failed(format!("backup: {e}")))?;
            std::fs::write(file, text + "\n").map_err(|source| ToolError::Io {
                what: format!("writing {}", file.display()),
                source,
            })?;
            let mut lines = vec![format!(
                "{who}: {} values of serial {:012X} backed up to {}",
                b.backup.values.len(),
                b.backup.serial_number,
                file.display()
            )];
            if !b.skipped.is_empty() {
                lines.push(format!(
                    "  not on the device (left out): {}",
                    b.skipped.join(", ")
                ));
            }
            out.done(
                "odrive config backup",
                &lines,
                json!({"target": who, "file": file.display().to_string(),
                       "serial_number": format!("{:012X}", b.backup.serial_number),
                       "values": b.backup.values.len(), "skipped": b.skipped}),
            )
        }
        ConfigAction::Restore { file, save } => {
            let name = file.display().to_string();
            let text = std::fs::read_to_string(file).map_err(|source| ToolError::Io {
                what: format!("reading {name}"),
                source,
            })?;
            let backup = Backup::from_json_text(&name, &text).map_err(config_error)?;
            let r = ops::restore(acc, &name, &backup, *save)
                .await
                .map_err(config_error)?;
            let mut lines = vec![format!(
                "{who}: {} values restored from {name} and read back{}",
                r.written.len(),
                if r.saved {
                    "; configuration saved, the board reboots"
                } else {
                    "; not saved (--save saves)"
                }
            )];
            for m in &r.mismatches {
                lines.push(format!(
                    "  MISMATCH {}: wrote {}, read back {}",
                    m.path, m.written, m.read
                ));
            }
            let mismatches: Vec<_> = r
                .mismatches
                .iter()
                .map(|m| json!({"path": m.path, "written": value_json(m.written), "read": value_json(m.read)}))
                .collect();
            out.done(
                "odrive config restore",
                &lines,
                json!({"target": who, "file": name, "written": r.written.len(),
                       "mismatches": mismatches, "saved": r.saved}),
            )?;
            if r.mismatches.is_empty() {
                Ok(())
            } else {
                Err(ToolError::Failed(format!(
                    "{} of {} values read back differently; nothing saved",
                    r.mismatches.len(),
                    r.written.len()
                )))
            }
        }
    }
}
