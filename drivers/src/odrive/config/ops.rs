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

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use drivebus_protocol::odrive::can::Dialect;

    use super::*;

    /// An in-memory device: `clamp` caps what it stores for one path (a value the device
    /// changes), `saved` counts saves.
    struct Fake {
        values: BTreeMap<String, (ValueType, ConfigValue)>,
        clamp: Option<(&'static str, f32)>,
        saved: u32,
        serial: u64,
    }

    impl ConfigAccess for Fake {
        fn dialect(&self) -> Dialect {
            Dialect::V06
        }
        fn transport(&self) -> &'static str {
            "fake"
        }
        async fn type_of(&mut self, path: &str) -> Result<ValueType, ConfigError> {
            self.values
                .get(path)
                .map(|(t, _)| *t)
                .ok_or_else(|| ConfigError::NoSuchPath {
                    path: path.into(),
                    why: "fake".into(),
                })
        }
        async fn get(&mut self, path: &str, _ty: ValueType) -> Result<ConfigValue, ConfigError> {
            let ty = self.type_of(path).await?;
            Ok(self
                .values
                .get(path)
                .map_or(ConfigValue::Bool(false), |(_, v)| *v))
            .and_then(|v| {
                ty.check(v).map_err(|source| ConfigError::BadValue {
                    path: path.into(),
                    source,
                })
            })
        }
        async fn set(
            &mut self,
            path: &str,
            ty: ValueType,
            v: ConfigValue,
        ) -> Result<(), ConfigError> {
            let v = match (self.clamp, v) {
                (Some((p, max)), ConfigValue::Float(f)) if p == path => {
                    ConfigValue::Float(f.min(max))
                }
                _ => v,
            };
            self.values.insert(path.into(), (ty, v));
            Ok(())
        }
        async fn save(&mut self) -> Result<(), ConfigError> {
            self.saved += 1;
            Ok(())
        }
        async fn erase(&mut self) -> Result<(), ConfigError> {
            Ok(())
        }
        async fn serial_number(&mut self) -> Result<u64, ConfigError> {
            Ok(self.serial)
        }
        async fn fw_version(&mut self) -> Result<Option<String>, ConfigError> {
            Ok(None)
        }
        fn float_tolerance(&self, _written: f32) -> f32 {
            0.0
        }
        fn backup_paths(&self) -> Vec<(String, ValueType)> {
            self.values
                .iter()
                .map(|(p, (t, _))| (p.clone(), *t))
                .chain([("not.there".to_owned(), ValueType::U8)])
                .collect()
        }
    }

    fn fake() -> Fake {
        let mut values = BTreeMap::new();
        values.insert(
            "a.config.lim".into(),
            (ValueType::Float, ConfigValue::Float(5.0)),
        );
        values.insert("a.config.id".into(), (ValueType::U8, ConfigValue::Int(3)));
        Fake {
            values,
            clamp: None,
            saved: 0,
            serial: 0xAB,
        }
    }

    #[tokio::test]
    async fn a_value_that_reads_back_otherwise_is_a_mismatch_and_nothing_is_saved() {
        let mut dev = fake();
        let b = backup(&mut dev).await.unwrap();
        assert_eq!(b.skipped, ["not.there"]);
        assert_eq!(b.backup.values.len(), 2);
        let mut backup_file = b.backup.clone();
        backup_file.values[1].1 = ConfigValue::Float(50.0);
        dev.clamp = Some(("a.config.lim", 20.0));
        let r = restore(&mut dev, "f", &backup_file, true).await.unwrap();
        assert_eq!(r.written.len(), 2);
        assert_eq!(
            r.mismatches,
            [Mismatch {
                path: "a.config.lim".into(),
                written: ConfigValue::Float(50.0),
                read: ConfigValue::Float(20.0),
            }]
        );
        assert!(!r.saved);
        assert_eq!(dev.saved, 0);
        // Without the clamp it is saved when asked.
        dev.clamp = None;
        let r = restore(&mut dev, "f", &backup_file, true).await.unwrap();
        assert!(r.saved && r.mismatches.is_empty());
        assert_eq!(dev.saved, 1);
    }

    #[tokio::test]
    async fn bad_input_is_refused_before_the_first_write() {
        let mut dev = fake();
        let mut b = backup(&mut dev).await.unwrap().backup;
        b.values.push(("a.config.id".into(), ConfigValue::Int(300)));
        b.values
            .insert(0, ("a.config.lim".into(), ConfigValue::Float(1.0)));
        let e = restore(&mut dev, "f", &b, false).await.unwrap_err();
        assert!(matches!(e, ConfigError::BadValue { .. }), "{e}");
        assert_eq!(
            dev.values.get("a.config.lim").map(|(_, v)| *v),
            Some(ConfigValue::Float(5.0)),
            "nothing written"
        );
        let mut other = backup(&mut dev).await.unwrap().backup;
        other.serial_number = 0xCD;
        let e = restore(&mut dev, "f", &other, false).await.unwrap_err();
        assert!(e.to_string().contains("0000000000CD"), "{e}");
        let e = set(&mut dev, "a.config.id", "-1").await.unwrap_err();
        assert!(e.is_bad_input(), "{e}");
    }
}
