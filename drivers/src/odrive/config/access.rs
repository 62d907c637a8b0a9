//! Reading and writing configuration properties by path, over ASCII (any firmware) or over CAN
//! (0.6 endpoint access with the device's endpoint table), behind one trait
//! ([`ConfigAccess`]) that the operations of `ops.rs` use (docs/odrive.md §11).

use std::time::Duration;

use drivebus_protocol::odrive::ascii::{DeviceError, PropertyValue};
use drivebus_protocol::odrive::can::{AxisState, Dialect, NodeId, RebootAction};
use drivebus_protocol::odrive::config::{
    ConfigValue, ValueType, ascii_float_resolution, builtin_type, config_properties,
};
use tokio::io::{AsyncRead, AsyncWrite};

use super::endpoints::EndpointTable;
use super::error::ConfigError;
use crate::can::CanBus;
use crate::odrive::ascii::{AsciiError, AsciiOdrive};
use crate::odrive::dispatcher::OdriveBus;
use crate::odrive::mirror::Version;

/// Access to a device's configuration by property path.
// The callers run on one thread (the CLI's current-thread runtime): no Send bound is needed on
// the futures, which is what the lint warns about.
#[allow(async_fn_in_trait)]
pub trait ConfigAccess {
    /// The firmware dialect.
    fn dialect(&self) -> Dialect;
    /// `ASCII` or `CAN`.
    fn transport(&self) -> &'static str;
    /// The property's type; [`ConfigError::NoSuchPath`] when the device has no such value.
    async fn type_of(&mut self, path: &str) -> Result<ValueType, ConfigError>;
    /// Read a value of type `ty`.
    async fn get(&mut self, path: &str, ty: ValueType) -> Result<ConfigValue, ConfigError>;
    /// Write a value already checked against `ty`.
    async fn set(&mut self, path: &str, ty: ValueType, v: ConfigValue) -> Result<(), ConfigError>;
    /// Save the configuration to flash (the board reboots).
    async fn save(&mut self) -> Result<(), ConfigError>;
    /// Erase the saved configuration (the board reboots with defaults).
    async fn erase(&mut self) -> Result<(), ConfigError>;
    /// The device's serial number.
    async fn serial_number(&mut self) -> Result<u64, ConfigError>;
    /// The firmware version `major.minor.revision`, when the transport can tell.
    async fn fw_version(&mut self) -> Result<Option<String>, ConfigError>;
    /// How far a float read back may be from the one written (the transport's resolution).
    fn float_tolerance(&self, written: f32) -> f32;
    /// The configuration properties a backup covers.
    fn backup_paths(&self) -> Vec<(String, ValueType)>;
}

/// Configuration over the ASCII protocol (`r`, `w`, `ss`, `se`; docs/odrive.md §7).
#[derive(Debug)]
pub struct AsciiConfig<'a, S> {
    od: &'a mut AsciiOdrive<S>,
}

impl<'a, S: AsyncRead + AsyncWrite + Unpin> AsciiConfig<'a, S> {
    /// Configuration access on an ASCII link.
    pub fn new(od: &'a mut AsciiOdrive<S>) -> Self {
        Self { od }
    }

    fn axes(&self) -> u8 {
        match self.od.dialect() {
            Dialect::V05 => 2,
            Dialect::V06 => 1,
        }
    }

    async fn read(&mut self, path: &str) -> Result<PropertyValue, ConfigError> {
        match self.od.read(path).await {
            Ok(v) => Ok(v),
            Err(AsciiError::Device {
                error: DeviceError::InvalidProperty,
                ..
            }) => Err(ConfigError::NoSuchPath {
                path: path.to_owned(),
                why: "the device answers 'invalid property'".into(),
            }),
            Err(AsciiError::Build(source)) => Err(ConfigError::BadPath {
                path: path.to_owned(),
                source,
            }),
            Err(e) => Err(e.into()),
        }
    }
}

impl<S: AsyncRead + AsyncWrite + Unpin> ConfigAccess for AsciiConfig<'_, S> {
    fn dialect(&self) -> Dialect {
        self.od.dialect()
    }

    fn transport(&self) -> &'static str {
        "ASCII"
    }

    async fn type_of(&mut self, path: &str) -> Result<ValueType, ConfigError> {
        // The device is asked in every case: the path must exist on it.
        let v = self.read(path).await?;
        Ok(builtin_type(self.od.dialect(), path).unwrap_or(match v {
            PropertyValue::Int(_) => ValueType::I64,
            PropertyValue::Float(_) => ValueType::Float,
        }))
    }

    async fn get(&mut self, path: &str, ty: ValueType) -> Result<ConfigValue, ConfigError> {
        let v = self.read(path).await?;
        ty.from_property(v).map_err(|source| ConfigError::BadValue {
            path: path.to_owned(),
            source,
        })
    }

    async fn set(&mut self, path: &str, _ty: ValueType, v: ConfigValue) -> Result<(), ConfigError> {
        self.od
            .write(path, v.to_property())
            .await
            .map_err(ConfigError::from)
    }

    async fn save(&mut self) -> Result<(), ConfigError> {
        if self.od.dialect() == Dialect::V05 {
            for axis in 0..self.axes() {
                let raw = self
                    .read(&format!("axis{axis}.current_state"))
                    .await?
                    .as_i64()
                    .unwrap_or(-1);
                let state = u32::try_from(raw)
                    .ok()
                    .and_then(|r| AxisState::try_from(r).ok());
                if state != Some(AxisState::Idle) {
                    return Err(ConfigError::ArmedWhileSaving {
                        axis,
                        state: state.map_or(raw.to_string(), |s| s.name().to_owned()),
                    });
                }
            }
        }
        Ok(self.od.save_configuration().await?)
    }

    async fn erase(&mut self) -> Result<(), ConfigError> {
        Ok(self.od.erase_configuration().await?)
    }

    async fn serial_number(&mut self) -> Result<u64, ConfigError> {
        Ok(self.od.serial_number().await?)
    }

    async fn fw_version(&mut self) -> Result<Option<String>, ConfigError> {
        Ok(None)
    }

    fn float_tolerance(&self, written: f32) -> f32 {
        ascii_float_resolution(written, self.od.dialect() == Dialect::V05)
    }

    fn backup_paths(&self) -> Vec<(String, ValueType)> {
        config_properties(self.od.dialect(), self.axes())
            .into_iter()
            .map(|p| (p.path, p.ty))
            .collect()
    }
}

/// Configuration over CAN: 0.6 endpoint access (RxSdo/TxSdo, docs/odrive.md §6) with the
/// device's endpoint table, checked against the version the device reports.
#[derive(Debug)]
pub struct CanConfig<'a, B: CanBus> {
    od: &'a mut OdriveBus<B>,
    node: NodeId,
    table: EndpointTable,
    version: Version,
    timeout: Duration,
}

impl<'a, B: CanBus> CanConfig<'a, B> {
    /// Configuration access to `node`: refused on 0.5 (no endpoint access over CAN), and when
    /// `table` is for another firmware or hardware than the device reports (Get_Version).
    pub async fn open(
        od: &'a mut OdriveBus<B>,
        node: NodeId,
        table: Option<EndpointTable>,
        timeout: Duration,
    ) -> Result<Self, ConfigError> {
        if od.dialect() != Dialect::V06 {
            return Err(ConfigError::Unsupported {
                what: "configuration access",
                dialect: od.dialect(),
                transport: "CAN",
                hint: " (0.5 CAN Simple has no endpoint access): use --serial PATH (ASCII)",
            });
        }
        let table = table.ok_or(ConfigError::NeedsEndpointTable)?;
        let version = od.read_async::<Version>(node, timeout).await?.value;
        table.check_version(&version)?;
        Ok(Self {
            od,
            node,
            table,
            version,
            timeout,
        })
    }

    /// Whether the firmware confirms SDO writes (0.6.11 on, docs/odrive.md §6).
    fn confirms_writes(&self) -> bool {
        (
            self.version.fw_version_major,
            self.version.fw_version_minor,
            self.version.fw_version_revision,
        ) >= (0, 6, 11)
    }
}

impl<B: CanBus> ConfigAccess for CanConfig<'_, B> {
    fn dialect(&self) -> Dialect {
        Dialect::V06
    }

    fn transport(&self) -> &'static str {
        "CAN"
    }

    async fn type_of(&mut self, path: &str) -> Result<ValueType, ConfigError> {
        let (_, ty) = self.table.value(path)?;
        if ty.size_bytes() > 4 {
            return Err(ConfigError::Unsupported {
                what: "a value wider than 4 bytes",
                dialect: Dialect::V06,
                transport: "CAN",
                hint: " (an SDO frame carries 4 value bytes): use --serial PATH (ASCII)",
            });
        }
        Ok(ty)
    }

    async fn get(&mut self, path: &str, ty: ValueType) -> Result<ConfigValue, ConfigError> {
        let (id, _) = self.table.value(path)?;
        let v = self.od.sdo_read_async(self.node, id, self.timeout).await?;
        ty.from_sdo(&v).map_err(|source| ConfigError::BadValue {
            path: path.to_owned(),
            source,
        })
    }

    async fn set(&mut self, path: &str, ty: ValueType, v: ConfigValue) -> Result<(), ConfigError> {
        let (id, _) = self.table.value(path)?;
        let bytes = ty.to_sdo(v).map_err(|source| ConfigError::BadValue {
            path: path.to_owned(),
            source,
        })?;
        let confirm = self.confirms_writes().then_some(self.timeout);
        Ok(self
            .od
            .sdo_write_async(self.node, id, bytes, confirm)
            .await?)
    }

    async fn save(&mut self) -> Result<(), ConfigError> {
        Ok(self
            .od
            .axis(self.node)?
            .reboot_with(RebootAction::SaveConfiguration)?)
    }

    async fn erase(&mut self) -> Result<(), ConfigError> {
        Ok(self
            .od
            .axis(self.node)?
            .reboot_with(RebootAction::EraseConfiguration)?)
    }

    async fn serial_number(&mut self) -> Result<u64, ConfigError> {
        Ok(self.od.serial_number_async(self.node, self.timeout).await?)
    }

    async fn fw_version(&mut self) -> Result<Option<String>, ConfigError> {
        Ok(Some(format!(
            "{}.{}.{}",
            self.version.fw_version_major,
            self.version.fw_version_minor,
            self.version.fw_version_revision
        )))
    }

    fn float_tolerance(&self, _written: f32) -> f32 {
        // SDO carries the float's bytes: a value reads back exactly.
        0.0
    }

    fn backup_paths(&self) -> Vec<(String, ValueType)> {
        self.table.config_paths()
    }
}
