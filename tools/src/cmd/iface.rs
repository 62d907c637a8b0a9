//! The `--iface` value of every bus command: a SocketCAN interface (`can0`, `vcan0`) or a bus
//! served over socketcand (`socketcand://HOST:PORT/CHANNEL`, e.g. by `drivebus bus serve`).
//!
//! [`parse`] checks the value (a malformed one is bad usage, exit 2, naming the character or the
//! part that is wrong); [`open`] also opens a socket on the bus (a bus that cannot be reached is
//! an I/O error, exit 3, naming the fix). Each call of [`open`] gives another socket on the same
//! bus, as the mock boards (one socket per board) need.

use drivebus_drivers::can::{CanIface, IfaceBus};

use crate::cmd::filter::{self, CanFilter};
use crate::error::ToolError;

/// Parse an `--iface` value.
pub fn parse(value: &str) -> Result<CanIface, ToolError> {
    value
        .parse()
        .map_err(|e| ToolError::Usage(format!("--iface: {e}")))
}

/// Split an `--iface IF[,FILTER]...` value (candump's filters, `cmd::filter`): the bus text,
/// checked, and the filters.
pub fn parse_filtered(value: &str) -> Result<(&str, CanFilter), ToolError> {
    let (bus, filter) =
        filter::split(value).map_err(|e| ToolError::Usage(format!("--iface: {e}")))?;
    parse(bus)?;
    Ok((bus, filter))
}

/// Parse an `--iface` value and open a socket on that bus.
pub fn open(value: &str) -> Result<IfaceBus, ToolError> {
    Ok(parse(value)?.open()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malformed_values_are_bad_usage_and_unreachable_buses_are_io() {
        let e = parse("can 0").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().starts_with("--iface: "), "{e}");
        let e = parse("socketcand://127.0.0.1:0/vcan0").unwrap_err();
        assert!(e.to_string().contains("port \"0\""), "{e}");
        assert!(matches!(parse("vcan0"), Ok(CanIface::SocketCan(_))));
        // Nothing listens on a port just freed: an I/O error naming the fix.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let e = open(&format!("socketcand://127.0.0.1:{port}/vcan0")).unwrap_err();
        assert_eq!(e.exit_code(), 3, "{e}");
        assert!(e.to_string().contains("drivebus bus serve"), "{e}");
    }

    #[test]
    fn filters_follow_the_interface_as_with_candump() {
        let (bus, f) = parse_filtered("vcan0,123:7FF,400~700").unwrap();
        assert_eq!(bus, "vcan0");
        assert_eq!(f.ids.len(), 2);
        let (bus, f) = parse_filtered("socketcand://127.0.0.1:29536/vcan0,#FF").unwrap();
        assert_eq!(bus, "socketcand://127.0.0.1:29536/vcan0");
        assert_eq!(f.error_mask, Some(0xFF));
        let e = parse_filtered("vcan0,12Z:7FF").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("'Z' at position 3"), "{e}");
        assert!(parse_filtered("can 0,123:7FF").is_err());
    }
}
