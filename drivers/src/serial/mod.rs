//! Serial ports over tokio-serial, with the line framing held and checked in our own layer.
//!
//! [`open_port`] opens a device with a [`LineFraming`], reads the framing back from the OS and
//! refuses a port that did not take it. The one tolerated difference is parity on a Linux
//! pseudo-terminal: a pty accepts a request for even parity and silently keeps none (8E1 reads back
//! as 8N1), so over a pty parity is recorded as "not on the wire" ([`OpenedPort::parity_on_wire`])
//! instead of failing. Proving 8E1 framing on the wire needs a real adapter.
//!
//! [`pty_pair`] opens a pseudo-terminal pair for the mock amplifier: the mock serves one end and a
//! link (in-process, or another process through [`PtyPair::path`]) uses the other.

mod framing;

pub use framing::{LineFraming, MRJ4_BAUD_RATES, Parity};
/// The async serial stream (tokio-serial), re-exported so users need no direct dependency.
pub use tokio_serial::SerialStream;

use std::path::{Path, PathBuf};

use tokio_serial::{SerialPort, SerialPortBuilderExt};

/// Errors of opening and configuring a serial port.
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    /// The framing has a value no port or no MR-J4 accepts.
    #[error("line framing {framing} is invalid: {reason}")]
    InvalidFraming {
        /// The framing.
        framing: LineFraming,
        /// What is wrong.
        reason: String,
    },
    /// The port could not be opened or configured.
    #[error("serial port {path}: {source}")]
    Open {
        /// The device path.
        path: PathBuf,
        /// The error from tokio-serial.
        source: tokio_serial::Error,
    },
    /// The port reads back a framing other than the one requested (on a real serial device).
    #[error("serial port {path}: requested {wanted}, the device reports {got}")]
    FramingNotApplied {
        /// The device path.
        path: PathBuf,
        /// The requested framing.
        wanted: LineFraming,
        /// What the OS reports.
        got: LineFraming,
    },
    /// A pseudo-terminal pair could not be created.
    #[error("pseudo-terminal pair: {0}")]
    Pty(tokio_serial::Error),
}

/// An open port with what the OS reported back.
#[derive(Debug)]
pub struct OpenedPort {
    /// The async stream.
    pub stream: SerialStream,
    /// The framing requested (and held by this layer).
    pub framing: LineFraming,
    /// The framing the OS reports after configuration.
    pub readback: LineFraming,
    /// Whether the device is a pseudo-terminal.
    pub is_pseudo_terminal: bool,
    /// Whether the requested parity is actually generated and checked on the wire (false on a pty).
    pub parity_on_wire: bool,
}

/// Open `path` with `framing` (no flow control). Must be called inside a tokio runtime.
pub fn open_port(path: &Path, framing: &LineFraming) -> Result<OpenedPort, SerialError> {
    framing.validate()?;
    let open_err = |source| SerialError::Open {
        path: path.to_owned(),
        source,
    };
    let stream = tokio_serial::new(path.to_string_lossy(), framing.baud)
        .data_bits(framing.to_data_bits())
        .parity(framing.to_parity())
        .stop_bits(framing.to_stop_bits())
        .flow_control(tokio_serial::FlowControl::None)
        .open_native_async()
        .map_err(open_err)?;
    let readback = read_framing(&stream).map_err(open_err)?;
    let is_pseudo_terminal = is_pseudo_terminal(path);
    let parity_on_wire = check_readback(path, framing, &readback, is_pseudo_terminal)?;
    Ok(OpenedPort {
        stream,
        framing: *framing,
        readback,
        is_pseudo_terminal,
        parity_on_wire,
    })
}

/// The framing an open port reports.
pub fn read_framing(port: &SerialStream) -> Result<LineFraming, tokio_serial::Error> {
    Ok(LineFraming::from_port(
        port.baud_rate()?,
        port.data_bits()?,
        port.parity()?,
        port.stop_bits()?,
    ))
}

/// Compare the requested framing with the read-back one. Returns whether parity is on the wire.
///
/// Any difference is an error, except a parity that a pseudo-terminal dropped (expected of a pty,
/// so logged at debug level: `--log-level debug` shows it).
pub fn check_readback(
    path: &Path,
    wanted: &LineFraming,
    got: &LineFraming,
    is_pseudo_terminal: bool,
) -> Result<bool, SerialError> {
    let same_but_parity = LineFraming {
        parity: wanted.parity,
        ..*got
    } == *wanted;
    if got == wanted {
        return Ok(true);
    }
    if same_but_parity && is_pseudo_terminal && got.parity == Parity::None {
        tracing::debug!(
            path = %path.display(),
            wanted = %wanted,
            got = %got,
            "pseudo-terminal dropped the parity bit; parity is not checked on this line"
        );
        return Ok(false);
    }
    Err(SerialError::FramingNotApplied {
        path: path.to_owned(),
        wanted: *wanted,
        got: *got,
    })
}

/// Whether `path` is a Unix98 pseudo-terminal slave (Linux character major 136..=143).
pub fn is_pseudo_terminal(path: &Path) -> bool {
    use std::os::unix::fs::{FileTypeExt, MetadataExt};
    match std::fs::metadata(path) {
        Ok(meta) if meta.file_type().is_char_device() => {
            (136..=143).contains(&libc::major(meta.rdev()))
        }
        _ => false,
    }
}

/// Both ends of a pseudo-terminal pair.
#[derive(Debug)]
pub struct PtyPair {
    /// The controlling (master) end: the mock amplifier serves it.
    pub device_end: SerialStream,
    /// The terminal (slave) end: an in-process link uses it directly.
    pub host_end: SerialStream,
    /// Path of the terminal end (e.g. `/dev/pts/3`): another process opens it with [`open_port`].
    pub path: PathBuf,
}

/// Open a pseudo-terminal pair (raw mode). Must be called inside a tokio runtime.
///
/// The pair carries bytes only: even parity requested on either end is not kept (see the module docs).
pub fn pty_pair() -> Result<PtyPair, SerialError> {
    let (device_end, host_end) = SerialStream::pair().map_err(SerialError::Pty)?;
    let path = host_end.name().map(PathBuf::from).unwrap_or_default();
    Ok(PtyPair {
        device_end,
        host_end,
        path,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    #[test]
    fn readback_rules() {
        let p = Path::new("/dev/ttyUSB0");
        let want = LineFraming::mrj4(115_200);
        assert!(check_readback(p, &want, &want, false).expect("same"));
        let no_parity = LineFraming {
            parity: Parity::None,
            ..want
        };
        assert!(!check_readback(p, &want, &no_parity, true).expect("pty drops parity"));
        assert!(matches!(
            check_readback(p, &want, &no_parity, false),
            Err(SerialError::FramingNotApplied { .. })
        ));
        let other_baud = LineFraming {
            baud: 9600,
            parity: Parity::None,
            ..want
        };
        assert!(
            check_readback(p, &want, &other_baud, true).is_err(),
            "only parity is tolerated on a pty"
        );
    }

    #[tokio::test]
    async fn pty_drops_even_parity_and_open_port_records_it() {
        let pair = pty_pair().expect("pty pair");
        assert!(
            is_pseudo_terminal(&pair.path),
            "{} is a pty",
            pair.path.display()
        );
        let framing = LineFraming::mrj4(115_200);
        let opened = open_port(&pair.path, &framing).expect("open the terminal end");
        assert!(opened.is_pseudo_terminal);
        assert_eq!(opened.framing, framing);
        // The documented pty behaviour: the request for even parity reads back as none.
        assert_eq!(opened.readback.parity, Parity::None);
        assert_eq!(opened.readback.data_bits, 8);
        assert_eq!(opened.readback.stop_bits, 1);
        assert!(!opened.parity_on_wire);
    }

    #[tokio::test]
    async fn pty_pair_carries_bytes_both_ways() {
        let mut pair = pty_pair().expect("pty pair");
        pair.host_end
            .write_all(b"\x01012\x0280\x0300")
            .await
            .expect("write");
        let mut buf = [0u8; 10];
        pair.device_end.read_exact(&mut buf).await.expect("read");
        assert_eq!(&buf, b"\x01012\x0280\x0300");
        pair.device_end
            .write_all(b"\x020A\x0374")
            .await
            .expect("write back");
        let mut back = [0u8; 6];
        pair.host_end
            .read_exact(&mut back)
            .await
            .expect("read back");
        assert_eq!(&back, b"\x020A\x0374");
    }

    #[test]
    fn opening_a_missing_device_names_it() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        let err = rt
            .block_on(async {
                open_port(
                    Path::new("/dev/does-not-exist-mrj4"),
                    &LineFraming::default(),
                )
            })
            .expect_err("no such device");
        assert!(
            err.to_string().contains("/dev/does-not-exist-mrj4"),
            "{err}"
        );
    }
}
