//! `drivebus odrive errors`: the error report of an axis as text and JSON.

use drivebus_drivers::odrive::ErrorReport;
use serde_json::{Value, json};

use super::report::Report;
use crate::error::ToolError;

/// Print `report` for `who` (`node 0` / `axis0`); exit 1 when a word shows an error.
pub fn print(out: &mut Report, who: &str, report: &ErrorReport) -> Result<(), ToolError> {
    let mut text = vec![format!("{who}: errors (firmware {})", report.dialect)];
    let mut words = Vec::new();
    for r in &report.readings {
        let names: Vec<&str> = r.names().collect();
        let shown = match (names.is_empty(), r.unknown()) {
            (true, None) => "none".to_owned(),
            (_, unknown) => {
                let mut s = names.join(" | ");
                if let Some(u) = unknown {
                    if !s.is_empty() {
                        s.push_str(" | ");
                    }
                    s.push_str(&format!("unknown 0x{u:X}"));
                }
                s
            }
        };
        text.push(format!("  {:<16} 0x{:08X}  {shown}", r.source.name, r.raw));
        words.push(json!({
            "word": r.source.name,
            "raw": r.raw,
            "names": names,
            "unknown_bits": r.unknown(),
            "is_error": r.is_error(),
        }));
    }
    let has_error = report.has_error();
    out.done(
        "odrive errors",
        &text,
        json!({
            "target": who,
            "dialect": report.dialect.to_string(),
            "has_error": has_error,
            "words": Value::Array(words),
        }),
    )?;
    if has_error {
        let bad: Vec<&str> = report
            .readings
            .iter()
            .filter(|r| r.is_error())
            .map(|r| r.source.name)
            .collect();
        return Err(ToolError::Failed(format!(
            "{who} reports errors in: {}",
            bad.join(", ")
        )));
    }
    Ok(())
}
