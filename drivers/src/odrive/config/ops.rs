//! The configuration operations of `drivebus odrive config` on any [`ConfigAccess`]: get, a set
//! that is checked before and read back after, backup, and a restore that refuses bad input
//! before writing anything, verifies every value it writes and says exactly how far it got
//! (docs/odrive.md §11).

use drivebus_protocol::odrive::config::{ConfigValue, ValueType};

use super::access::ConfigAccess;
use super::backup::Backup;
use super::error::ConfigError;

/// A value read.
#[derive(Debug, Clone, PartialEq)]
pub struct Got {
    /// The path.
    pub path: String,
    /// Its type.
    pub ty: ValueType,
    /// The value.
    pub value: ConfigValue,
}

/// A value written and read back.
#[derive(Debug, Clone, PartialEq)]
pub struct SetOutcome {
    /// The path.
    pub path: String,
    /// Its type.
    pub ty: ValueType,
    /// The value before.
    pub before: ConfigValue,
    /// The value read back after the write.
    pub after: ConfigValue,
}

/// A value that read back other than written.
#[derive(Debug, Clone, PartialEq)]
pub struct Mismatch {
    /// The path.
    pub path: String,
    /// Written.
    pub written: ConfigValue,
    /// Read back.
    pub read: ConfigValue,
}

/// What a restore did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RestoreReport {
    /// Values written and read back, in order.
    pub written: Vec<(String, ConfigValue)>,
    /// Values that read back differently.
    pub mismatches: Vec<Mismatch>,
    /// Whether the configuration was saved to flash.
    pub saved: bool,
}

/// A backup and the properties of the list the device does not have.
#[derive(Debug, Clone, PartialEq)]
pub struct BackupOutcome {
    /// The backup.
    pub backup: Backup,
    /// Paths of the list the device answered as unknown (left out).
    pub skipped: Vec<String>,
}

/// Read one property.
pub async fn get(acc: &mut impl ConfigAccess, path: &str) -> Result<Got, ConfigError> {
    let ty = acc.type_of(path).await?;
    let value = acc.get(path, ty).await?;
    Ok(Got {
        path: path.to_owned(),
        ty,
        value,
    })
}

/// Write `text` to `path`: the path must exist and the text be a value of its type (refused
/// before anything is written), then the value is read back and compared.
pub async fn set(
    acc: &mut impl ConfigAccess,
    path: &str,
    text: &str,
) -> Result<SetOutcome, ConfigError> {
    let ty = acc.type_of(path).await?;
    let value = ty.parse(text).map_err(|source| ConfigError::BadValue {
        path: path.to_owned(),
        source,
    })?;
    let before = acc.get(path, ty).await?;
    acc.set(path, ty, value).await?;
    let after = acc.get(path, ty).await?;
    if !value.same_as(after, tolerance(acc, value)) {
        return Err(ConfigError::Mismatch {
            path: path.to_owned(),
            written: value.to_string(),
            read: after.to_string(),
        });
    }
    Ok(SetOutcome {
        path: path.to_owned(),
        ty,
        before,
        after,
    })
}

fn tolerance(acc: &impl ConfigAccess, v: ConfigValue) -> f32 {
    match v {
        ConfigValue::Float(f) => acc.float_tolerance(f),
        _ => 0.0,
    }
}

/// Read every property of the transport's backup list.
pub async fn backup(acc: &mut impl ConfigAccess) -> Result<BackupOutcome, ConfigError> {
    let serial_number = acc.serial_number().await?;
    let fw_version = acc.fw_version().await?;
    let mut values = Vec::new();
    let mut skipped = Vec::new();
    for (path, ty) in acc.backup_paths() {
        match acc.get(&path, ty).await {
            Ok(v) => values.push((path, v)),
            Err(ConfigError::NoSuchPath { .. }) => skipped.push(path),
            Err(e) => return Err(e),
        }
    }
    Ok(BackupOutcome {
        backup: Backup {
            serial_number,
            dialect: acc.dialect(),
            fw_version,
            values,
        },
        skipped,
    })
}

fn list(paths: &[String]) -> String {
    if paths.is_empty() {
        "none".to_owned()
    } else {
        paths.join(", ")
    }
}

/// Restore `backup` (read from `file`): refused before any write when it is from another device
/// or dialect, names a property the device lacks or carries a value its type refuses; then
/// each value is written and read back. A failure midway is [`ConfigError::Interrupted`],
/// naming what was written. With `save`, the configuration is saved when every value read
/// back as written.
pub async fn restore(
    acc: &mut impl ConfigAccess,
    file: &str,
    backup: &Backup,
    save: bool,
) -> Result<RestoreReport, ConfigError> {
    if backup.dialect != acc.dialect() {
        return Err(ConfigError::OtherDialect {
            file: file.to_owned(),
            file_dialect: backup.dialect.to_string(),
            device: acc.dialect(),
        });
    }
    let serial = acc.serial_number().await?;
    if serial != backup.serial_number {
        return Err(ConfigError::OtherDevice {
            file: file.to_owned(),
            file_serial: format!("{:012X}", backup.serial_number),
            device_serial: format!("{serial:012X}"),
        });
    }
    // Every path and value is checked before the first write.
    let mut plan = Vec::with_capacity(backup.values.len());
    for (path, v) in &backup.values {
        let ty = acc.type_of(path).await?;
        let v = ty.check(*v).map_err(|source| ConfigError::BadValue {
            path: path.clone(),
            source,
        })?;
        plan.push((path.clone(), ty, v));
    }
    let mut report = RestoreReport::default();
    for (i, (path, ty, v)) in plan.iter().enumerate() {
        let interrupted = |report: &RestoreReport, unverified: &str, source: ConfigError| {
            let left: Vec<String> = plan
                .iter()
                .skip(i + usize::from(unverified != "none"))
                .map(|(p, _, _)| p.clone())
                .collect();
            let verified: Vec<String> = report.written.iter().map(|(p, _)| p.clone()).collect();
            ConfigError::Interrupted {
                at: path.clone(),
                verified_count: verified.len(),
                verified: list(&verified),
                unverified: unverified.to_owned(),
                left_count: left.len(),
                left: list(&left),
                source: Box::new(source),
            }
        };
        if let Err(e) = acc.set(path, *ty, *v).await {
            return Err(interrupted(&report, "none", e));
        }
        let read = match acc.get(path, *ty).await {
            Ok(r) => r,
            Err(e) => return Err(interrupted(&report, path, e)),
        };
        if !v.same_as(read, tolerance(acc, *v)) {
            report.mismatches.push(Mismatch {
                path: path.clone(),
                written: *v,
                read,
            });
        }
        report.written.push((path.clone(), *v));
    }
    if save && report.mismatches.is_empty() {
        acc.save().await?;
        report.saved = true;
    }
    Ok(report)
}
