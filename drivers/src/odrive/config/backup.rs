//! The backup file of `drivebus odrive config backup` (docs/json/odrive.md "config backup
//! file"): the device's serial number and dialect, and every configuration value by path.

use drivebus_protocol::odrive::can::Dialect;
use drivebus_protocol::odrive::config::ConfigValue;
use serde_json::{Map, Value, json};

use super::error::ConfigError;

/// What the file's `kind` says.
pub const BACKUP_KIND: &str = "drivebus.odrive.config-backup";
/// The file format's schema number.
pub const BACKUP_SCHEMA: u64 = 1;

/// A configuration backup.
#[derive(Debug, Clone, PartialEq)]
pub struct Backup {
    /// The device's serial number (48 bits, shown as 12 upper-case hex digits).
    pub serial_number: u64,
    /// The firmware dialect.
    pub dialect: Dialect,
    /// The firmware version the device reported, when known (`major.minor.revision`).
    pub fw_version: Option<String>,
    /// The values, in the order they were read.
    pub values: Vec<(String, ConfigValue)>,
}

/// A value as JSON: floats by their shortest decimal form (0.1, not 0.10000000149).
pub fn value_json(v: ConfigValue) -> Value {
    match v {
        ConfigValue::Bool(b) => Value::Bool(b),
        ConfigValue::Int(i) => json!(i),
        ConfigValue::Float(f) => format!("{f}")
            .parse::<f64>()
            .ok()
            .and_then(serde_json::Number::from_f64)
            .map_or(Value::Null, Value::Number),
    }
}

/// A JSON value as a value (type-checked later against the property).
pub fn from_json(v: &Value) -> Option<ConfigValue> {
    match v {
        Value::Bool(b) => Some(ConfigValue::Bool(*b)),
        Value::Number(n) => n
            .as_i64()
            .map(ConfigValue::Int)
            .or_else(|| n.as_f64().map(|f| ConfigValue::Float(f as f32))),
        _ => None,
    }
}

impl Backup {
    /// The file's JSON document.
    pub fn to_json(&self) -> Value {
        let mut values = Map::new();
        for (p, v) in &self.values {
            values.insert(p.clone(), value_json(*v));
        }
        json!({
            "schema": BACKUP_SCHEMA,
            "kind": BACKUP_KIND,
            "serial_number": format!("{:012X}", self.serial_number),
            "dialect": self.dialect.to_string(),
            "fw_version": self.fw_version,
            "values": values,
        })
    }

    /// Read a backup file's text (`file` names it in errors).
    pub fn from_json_text(file: &str, text: &str) -> Result<Self, ConfigError> {
        let err = |what: String| ConfigError::Backup {
            file: file.to_owned(),
            what,
        };
        let doc: Value =
            serde_json::from_str(text).map_err(|e| err(format!("not valid JSON: {e}")))?;
        if doc.get("kind").and_then(Value::as_str) != Some(BACKUP_KIND) {
            return Err(err(format!(
                "not a drivebus ODrive backup (no \"kind\": \"{BACKUP_KIND}\")"
            )));
        }
        let schema = doc.get("schema").and_then(Value::as_u64);
        if schema != Some(BACKUP_SCHEMA) {
            return Err(err(format!(
                "schema {schema:?}, this drivebus reads schema {BACKUP_SCHEMA}"
            )));
        }
        let serial_text = doc
            .get("serial_number")
            .and_then(Value::as_str)
            .ok_or_else(|| err("no \"serial_number\" text".into()))?;
        let serial_number = u64::from_str_radix(serial_text, 16)
            .map_err(|e| err(format!("serial_number '{serial_text}': {e}")))?;
        let dialect_text = doc
            .get("dialect")
            .and_then(Value::as_str)
            .ok_or_else(|| err("no \"dialect\" text".into()))?;
        let dialect = dialect_text
            .parse::<Dialect>()
            .map_err(|e| err(format!("dialect: {e}")))?;
        let fw_version = doc
            .get("fw_version")
            .and_then(Value::as_str)
            .map(str::to_owned);
        let map = doc
            .get("values")
            .and_then(Value::as_object)
            .ok_or_else(|| err("no \"values\" object".into()))?;
        let mut values = Vec::with_capacity(map.len());
        for (p, v) in map {
            let cv = from_json(v)
                .ok_or_else(|| err(format!("{p}: {v} is not a number or a boolean")))?;
            values.push((p.clone(), cv));
        }
        Ok(Self {
            serial_number,
            dialect,
            fw_version,
            values,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_backup_round_trips_and_bad_files_are_refused() {
        let b = Backup {
            serial_number: 0x3A5F_1234_5678,
            dialect: Dialect::V06,
            fw_version: Some("0.6.11".into()),
            values: vec![
                ("a.config.x".into(), ConfigValue::Float(0.1)),
                ("a.config.y".into(), ConfigValue::Int(7)),
                ("a.config.z".into(), ConfigValue::Bool(true)),
            ],
        };
        let text = b.to_json().to_string();
        assert!(text.contains("\"a.config.x\":0.1"), "{text}");
        assert!(
            text.contains("\"serial_number\":\"3A5F12345678\""),
            "{text}"
        );
        assert_eq!(Backup::from_json_text("f", &text).unwrap(), b);
        for bad in [
            "not json",
            "{}",
            r#"{"kind": "drivebus.odrive.config-backup", "schema": 2}"#,
            r#"{"kind": "drivebus.odrive.config-backup", "schema": 1, "serial_number": "XYZ", "dialect": "0.6", "values": {}}"#,
            r#"{"kind": "drivebus.odrive.config-backup", "schema": 1, "serial_number": "01", "dialect": "0.6", "values": {"p": "s"}}"#,
        ] {
            let e = Backup::from_json_text("f", bad).unwrap_err();
            assert!(matches!(e, ConfigError::Backup { .. }), "{bad}: {e}");
        }
    }
}
