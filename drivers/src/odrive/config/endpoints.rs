//! odrivetool's flat endpoint table (`flat_endpoints.json`, docs/odrive.md §6 and §11): the
//! firmware and hardware version it belongs to and, per property path, its endpoint id and type.

use std::collections::BTreeMap;

use drivebus_protocol::odrive::config::ValueType;
use serde::Deserialize;

use super::error::ConfigError;
use crate::odrive::mirror::Version;

/// One entry of the table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    /// The endpoint id (RxSdo/TxSdo bytes 1..2).
    pub id: u16,
    /// The type text as in the file (`float`, `uint32`, `function`, ...).
    pub type_name: String,
    /// The value type; `None` for functions and other non-values.
    pub ty: Option<ValueType>,
    /// Whether the table marks it writable (`access` containing `w`; true when absent).
    pub writable: bool,
}

/// A flat endpoint table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EndpointTable {
    /// Where it was read from (for messages).
    pub file: String,
    /// Firmware version `major.minor.revision` (a `-suffix` is kept here, ignored in checks).
    pub fw_version: String,
    /// Hardware version `line.minor.variant`, when the table names one.
    pub hw_version: Option<String>,
    /// The endpoints by path.
    pub endpoints: BTreeMap<String, Endpoint>,
}

#[derive(Deserialize)]
struct RawTable {
    fw_version: String,
    #[serde(default)]
    hw_version: Option<String>,
    endpoints: BTreeMap<String, RawEndpoint>,
}

#[derive(Deserialize)]
struct RawEndpoint {
    id: u32,
    #[serde(rename = "type")]
    ty: String,
    #[serde(default)]
    access: Option<String>,
}

impl EndpointTable {
    /// Parse the JSON text of a table read from `file`.
    pub fn from_json(file: &str, text: &str) -> Result<Self, ConfigError> {
        let err = |what: String| ConfigError::EndpointTable {
            file: file.to_owned(),
            what,
        };
        let raw: RawTable = serde_json::from_str(text)
            .map_err(|e| err(format!("not odrivetool's flat endpoints JSON: {e}")))?;
        let mut endpoints = BTreeMap::new();
        for (path, e) in raw.endpoints {
            let id = u16::try_from(e.id)
                .map_err(|_| err(format!("{path}: endpoint id {} is above 65535", e.id)))?;
            endpoints.insert(
                path,
                Endpoint {
                    id,
                    ty: ValueType::from_name(&e.ty),
                    type_name: e.ty,
                    writable: e.access.as_deref().is_none_or(|a| a.contains('w')),
                },
            );
        }
        Ok(Self {
            file: file.to_owned(),
            fw_version: raw.fw_version,
            hw_version: raw.hw_version,
            endpoints,
        })
    }

    /// Check the table against the version the device reports (Get_Version), as the official
    /// example does: the firmware version without its `-suffix`, and the hardware version.
    pub fn check_version(&self, device: &Version) -> Result<(), ConfigError> {
        let fw = format!(
            "{}.{}.{}",
            device.fw_version_major, device.fw_version_minor, device.fw_version_revision
        );
        let table_fw = self.fw_version.split('-').next().unwrap_or_default();
        if table_fw != fw {
            return Err(ConfigError::VersionMismatch {
                file: self.file.clone(),
                what: "firmware",
                table: self.fw_version.clone(),
                device: fw,
            });
        }
        let hw = format!(
            "{}.{}.{}",
            device.hw_version_major, device.hw_version_minor, device.hw_version_variant
        );
        if let Some(t) = &self.hw_version
            && *t != hw
        {
            return Err(ConfigError::VersionMismatch {
                file: self.file.clone(),
                what: "hardware",
                table: t.clone(),
                device: hw,
            });
        }
        Ok(())
    }

    /// The entry of a value property, or why there is none.
    pub fn value(&self, path: &str) -> Result<(u16, ValueType), ConfigError> {
        let e = self
            .endpoints
            .get(path)
            .ok_or_else(|| ConfigError::NoSuchPath {
                path: path.to_owned(),
                why: format!(
                    "not in the endpoint table {} (firmware {})",
                    self.file, self.fw_version
                ),
            })?;
        match e.ty {
            Some(ty) => Ok((e.id, ty)),
            None => Err(ConfigError::NotAValue {
                path: path.to_owned(),
                ty: e.type_name.clone(),
            }),
        }
    }

    /// The configuration properties a backup covers: writable values under a `config` node
    /// that fit an SDO frame.
    pub fn config_paths(&self) -> Vec<(String, ValueType)> {
        self.endpoints
            .iter()
            .filter(|(p, e)| {
                e.writable
                    && (p.starts_with("config.") || p.contains(".config."))
                    && e.ty.is_some_and(|t| t.size_bytes() <= 4)
            })
            .filter_map(|(p, e)| e.ty.map(|t| (p.clone(), t)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn version(fw: (u8, u8, u8)) -> Version {
        Version {
            protocol_version: 2,
            hw_version_major: 4,
            hw_version_minor: 4,
            hw_version_variant: 58,
            fw_version_major: fw.0,
            fw_version_minor: fw.1,
            fw_version_revision: fw.2,
            fw_version_unreleased: 0,
        }
    }

    const TABLE: &str = r#"{"fw_version": "0.6.11-dev", "hw_version": "4.4.58", "endpoints": {
        "axis0.controller.config.vel_limit": {"id": 100, "type": "float", "access": "rw"},
        "vbus_voltage": {"id": 1, "type": "float", "access": "r"},
        "save_configuration": {"id": 2, "type": "function", "inputs": [], "outputs": []}}}"#;

    #[test]
    fn a_table_is_read_and_checked_against_the_device() {
        let t = EndpointTable::from_json("t.json", TABLE).unwrap();
        assert_eq!(
            t.value("axis0.controller.config.vel_limit").unwrap(),
            (100, ValueType::Float)
        );
        assert!(matches!(
            t.value("save_configuration"),
            Err(ConfigError::NotAValue { .. })
        ));
        assert!(matches!(
            t.value("nope"),
            Err(ConfigError::NoSuchPath { .. })
        ));
        assert_eq!(t.config_paths().len(), 1);
        t.check_version(&version((0, 6, 11))).unwrap();
        let e = t.check_version(&version((0, 6, 10))).unwrap_err();
        assert!(e.to_string().contains("firmware 0.6.11-dev"), "{e}");
        assert!(e.to_string().contains("reports 0.6.10"), "{e}");
        assert!(EndpointTable::from_json("x", "{").is_err());
        assert!(EndpointTable::from_json("x", r#"{"endpoints": {}}"#).is_err());
    }
}
