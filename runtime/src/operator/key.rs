//! The pre-shared operator link key and the HMAC-SHA256 over a datagram.
//!
//! A key is 32 bytes written as 64 hex digits (e.g. `openssl rand -hex 32 > operator.key`),
//! inline in the config or in a key file readable by its owner only (`chmod 600`).

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

use hmac::{Hmac, KeyInit, Mac};
use sha2::Sha256;
use thiserror::Error;

use super::datagram::{BODY_LEN, DATAGRAM_LEN, Envelope, OperatorCommand, TAG_LEN, encode_body_as};

/// The key length, bytes (the SHA-256 output size, RFC 2104 §3's recommended minimum).
pub const KEY_LEN: usize = 32;

/// A key file larger than this is refused before reading (64 hex digits plus a newline fit).
const MAX_KEY_FILE_BYTES: u64 = 256;

/// Why a key was refused.
#[derive(Debug, Error)]
pub enum KeyError {
    /// The key file could not be opened or read.
    #[error("key file {path}: {source}")]
    Io {
        /// The key file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The key file can be read or written by group or others.
    #[error(
        "key file {path}: mode {mode:04o} gives group/other access; fix: chmod 600 {path}",
        path = path.display()
    )]
    Permissions {
        /// The key file.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// The key is not 64 hex digits.
    #[error(
        "{source_name}: key has {digits} hex digits, expected {expected} ({KEY_LEN} bytes); \
         fix: openssl rand -hex {KEY_LEN}",
        expected = 2 * KEY_LEN
    )]
    Length {
        /// Where the key came from (file path or `config key`).
        source_name: String,
        /// How many characters it had.
        digits: usize,
    },
    /// The key contains a character that is not a hex digit.
    #[error("{source_name}: key character {index} is not a hex digit")]
    NotHex {
        /// Where the key came from.
        source_name: String,
        /// The offending character's position (0-based).
        index: usize,
    },
    /// The key is all zero bytes: a placeholder, not a secret.
    #[error(
        "{source_name}: the key is all zeros (a placeholder anyone can guess); \
         fix: openssl rand -hex {KEY_LEN} > operator.key && chmod 600 operator.key"
    )]
    AllZero {
        /// Where the key came from.
        source_name: String,
    },
    /// The key file is not a regular file (refused before opening: a FIFO would block the
    /// read forever, a device would never end).
    #[error(
        "key file {path}: is {kind}, not a regular file; fix: point key_file at a regular file \
         holding 64 hex digits (openssl rand -hex {KEY_LEN} > operator.key && chmod 600 operator.key)",
        path = path.display()
    )]
    NotRegularFile {
        /// The key file.
        path: PathBuf,
        /// What it is instead (`a FIFO (named pipe)`, `a directory`, `a character device`, ...).
        kind: &'static str,
    },
}

/// What a file type is, in words, for errors about non-regular files.
fn file_kind(t: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else if t.is_symlink() {
        "a symbolic link"
    } else if t.is_file() {
        "a regular file"
    } else {
        "not a regular file"
    }
}

/// The pre-shared key of the operator link. Its `Debug` never shows the key.
#[derive(Clone)]
pub struct LinkKey {
    bytes: [u8; KEY_LEN],
    /// The HMAC keyed once (its inner and outer pads hashed): each tag then costs two SHA-256
    /// blocks instead of four, which halves what a flood of well-formed forgeries costs.
    keyed: Hmac<Sha256>,
}

impl PartialEq for LinkKey {
    fn eq(&self, other: &Self) -> bool {
        self.bytes == other.bytes
    }
}

impl Eq for LinkKey {}

impl fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("LinkKey(<redacted>)")
    }
}

impl LinkKey {
    /// A key from its raw bytes; all zeros is refused ([`KeyError::AllZero`]).
    pub fn from_bytes(bytes: [u8; KEY_LEN]) -> Result<Self, KeyError> {
        Self::checked(bytes, "key bytes")
    }

    fn checked(bytes: [u8; KEY_LEN], source_name: &str) -> Result<Self, KeyError> {
        if bytes.iter().all(|&b| b == 0) {
            return Err(KeyError::AllZero {
                source_name: source_name.to_string(),
            });
        }
        // HMAC accepts keys of any length, so this cannot fail for 32 bytes.
        let keyed = match <Hmac<Sha256> as KeyInit>::new_from_slice(&bytes) {
            Ok(mac) => mac,
            Err(_) => unreachable!("HMAC takes any key length"),
        };
        Ok(Self { bytes, keyed })
    }

    /// A key from 64 hex digits (surrounding whitespace ignored); `source_name` names the
    /// origin in errors.
    pub fn from_hex(text: &str, source_name: &str) -> Result<Self, KeyError> {
        let text = text.trim();
        if text.len() != 2 * KEY_LEN {
            return Err(KeyError::Length {
                source_name: source_name.to_string(),
                digits: text.chars().count(),
            });
        }
        let mut key = [0u8; KEY_LEN];
        let digits = text.as_bytes();
        for (i, byte) in key.iter_mut().enumerate() {
            let nibble = |at: usize| {
                digits
                    .get(at)
                    .and_then(|&c| (c as char).to_digit(16))
                    .ok_or_else(|| KeyError::NotHex {
                        source_name: source_name.to_string(),
                        index: at,
                    })
            };
            // to_digit(16) < 16, so the value fits a byte.
            *byte = u8::try_from(nibble(2 * i)? << 4 | nibble(2 * i + 1)?).unwrap_or(0);
        }
        Self::checked(key, source_name)
    }

    /// Load a key file: refused when it is not a regular file (checked before opening, so a
    /// FIFO or a device never blocks start-up), when group/other have any access, or when it is
    /// not 64 hex digits.
    pub fn load_file(path: &Path) -> Result<Self, KeyError> {
        let io = |source| KeyError::Io {
            path: path.to_path_buf(),
            source,
        };
        let not_regular = |meta: &std::fs::Metadata| {
            (!meta.is_file()).then(|| KeyError::NotRegularFile {
                path: path.to_path_buf(),
                kind: file_kind(meta.file_type()),
            })
        };
        // Follows a symbolic link: a link to a regular key file is fine.
        if let Some(e) = not_regular(&std::fs::metadata(path).map_err(io)?) {
            return Err(e);
        }
        let file = open_without_blocking(path).map_err(io)?;
        // Checked again on the open file: the path may have been swapped in between.
        let meta = file.metadata().map_err(io)?;
        if let Some(e) = not_regular(&meta) {
            return Err(e);
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = meta.permissions().mode() & 0o7777;
            if mode & 0o077 != 0 {
                return Err(KeyError::Permissions {
                    path: path.to_path_buf(),
                    mode,
                });
            }
        }
        let source_name = path.display().to_string();
        if meta.len() > MAX_KEY_FILE_BYTES {
            return Err(KeyError::Length {
                source_name,
                digits: usize::try_from(meta.len()).unwrap_or(usize::MAX),
            });
        }
        let mut text = String::new();
        file.take(MAX_KEY_FILE_BYTES)
            .read_to_string(&mut text)
            .map_err(io)?;
        Self::from_hex(&text, &source_name)
    }

    fn mac(&self) -> Hmac<Sha256> {
        self.keyed.clone()
    }

    /// A key derived from this one for `context` (HMAC-SHA256 of the context under this key):
    /// the fleet signs each machine's commands with the key derived for that machine's name, so
    /// a command captured on one machine's key is forged on every other's. `None` only if the
    /// derived bytes are all zero (probability 2^-256).
    pub fn derive(&self, context: &str) -> Option<LinkKey> {
        let mut mac = self.mac();
        mac.update(context.as_bytes());
        let mut bytes = [0u8; KEY_LEN];
        bytes.copy_from_slice(&mac.finalize().into_bytes());
        LinkKey::from_bytes(bytes).ok()
    }

    /// The HMAC-SHA256 tag of a datagram body.
    pub fn tag(&self, body: &[u8; BODY_LEN]) -> [u8; TAG_LEN] {
        let mut mac = self.mac();
        mac.update(body);
        let mut tag = [0u8; TAG_LEN];
        tag.copy_from_slice(&mac.finalize().into_bytes());
        tag
    }

    /// Whether `tag` is the body's tag, compared in constant time.
    pub fn verify(&self, body: &[u8; BODY_LEN], tag: &[u8]) -> bool {
        let mut mac = self.mac();
        mac.update(body);
        mac.verify_slice(tag).is_ok()
    }

    /// The complete signed datagram of `cmd` (version 1: the anonymous operator).
    pub fn seal(&self, cmd: &OperatorCommand) -> [u8; DATAGRAM_LEN] {
        self.seal_as(cmd, Envelope::default())
    }

    /// The complete signed datagram of `cmd` sent by `envelope.operator` (version 2 unless the
    /// operator is 0).
    pub fn seal_as(&self, cmd: &OperatorCommand, envelope: Envelope) -> [u8; DATAGRAM_LEN] {
        let mut body = [0u8; BODY_LEN];
        encode_body_as(cmd, envelope, &mut body);
        let mut out = [0u8; DATAGRAM_LEN];
        out[..BODY_LEN].copy_from_slice(&body);
        out[BODY_LEN..].copy_from_slice(&self.tag(&body));
        out
    }
}

/// Open for reading without ever blocking in `open` (a FIFO swapped in after the type check
/// would otherwise wait for a writer); reads of a regular file ignore the flag.
fn open_without_blocking(path: &Path) -> std::io::Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY);
    }
    options.open(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    const HEX: &str = "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f";

    fn write_key(text: &str, mode: u32) -> tempfile::NamedTempFile {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(text.as_bytes()).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(f.path(), std::fs::Permissions::from_mode(mode)).unwrap();
        }
        f
    }

    #[test]
    fn hex_key_parses() {
        let k = LinkKey::from_hex(&format!("  {HEX}\n"), "test").unwrap();
        let mut expect = [0u8; 32];
        for (i, b) in expect.iter_mut().enumerate() {
            *b = i as u8;
        }
        assert_eq!(k, LinkKey::from_bytes(expect).unwrap());
        assert_eq!(format!("{k:?}"), "LinkKey(<redacted>)");
    }

    #[test]
    fn wrong_length_and_non_hex_refused() {
        let e = LinkKey::from_hex(&HEX[..62], "config key").unwrap_err();
        assert_eq!(
            e.to_string(),
            "config key: key has 62 hex digits, expected 64 (32 bytes); fix: openssl rand -hex 32"
        );
        let bad = format!("{}zz", &HEX[..62]);
        assert!(matches!(
            LinkKey::from_hex(&bad, "k"),
            Err(KeyError::NotHex { index: 62, .. })
        ));
        let multibyte = format!("{}é", &HEX[..62]);
        assert!(LinkKey::from_hex(&multibyte, "k").is_err());
    }

    #[cfg(unix)]
    #[test]
    fn key_file_with_group_or_other_access_refused() {
        for mode in [0o640, 0o604, 0o644, 0o660] {
            let f = write_key(HEX, mode);
            let e = LinkKey::load_file(f.path()).unwrap_err();
            match &e {
                KeyError::Permissions { mode: m, .. } => assert_eq!(*m, mode),
                other => panic!("mode {mode:o}: expected Permissions, got {other:?}"),
            }
            assert!(e.to_string().contains("fix: chmod 600"), "{e}");
        }
        let f = write_key(&format!("{HEX}\n"), 0o600);
        assert!(LinkKey::load_file(f.path()).is_ok());
        let f = write_key(&HEX[..10], 0o400);
        assert!(matches!(
            LinkKey::load_file(f.path()),
            Err(KeyError::Length { digits: 10, .. })
        ));
        let f = write_key(&"a".repeat(1000), 0o600);
        assert!(matches!(
            LinkKey::load_file(f.path()),
            Err(KeyError::Length { digits: 1000, .. })
        ));
    }

    #[test]
    fn all_zero_key_refused_on_every_path() {
        let zeros = "0".repeat(64);
        let e = LinkKey::from_hex(&zeros, "config operator.key").unwrap_err();
        assert!(
            matches!(&e, KeyError::AllZero { source_name } if source_name == "config operator.key"),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            "config operator.key: the key is all zeros (a placeholder anyone can guess); \
             fix: openssl rand -hex 32 > operator.key && chmod 600 operator.key"
        );
        assert!(matches!(
            LinkKey::from_bytes([0; KEY_LEN]),
            Err(KeyError::AllZero { .. })
        ));
        let f = write_key(&format!("{zeros}\n"), 0o600);
        match LinkKey::load_file(f.path()) {
            Err(KeyError::AllZero { source_name }) => {
                assert_eq!(source_name, f.path().display().to_string());
            }
            other => panic!("expected AllZero, got {other:?}"),
        }
        // one non-zero bit is a (weak but) real key
        let mut one = [0u8; KEY_LEN];
        one[31] = 1;
        assert!(LinkKey::from_bytes(one).is_ok());
    }

    /// The refusal names the path, what it is and the fix.
    fn assert_not_regular(path: &Path, kind: &str) {
        let e = LinkKey::load_file(path).unwrap_err();
        match &e {
            KeyError::NotRegularFile { path: p, kind: k } => {
                assert_eq!(p, path);
                assert_eq!(*k, kind);
            }
            other => panic!("{}: expected NotRegularFile, got {other:?}", path.display()),
        }
        let text = e.to_string();
        assert!(text.contains(&path.display().to_string()), "{text}");
        assert!(text.contains(kind), "{text}");
        assert!(
            text.contains("fix: point key_file at a regular file"),
            "{text}"
        );
    }

    /// A FIFO is refused at once: no writer exists, so opening it for read would block forever.
    #[cfg(unix)]
    #[test]
    fn fifo_key_file_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("operator.key");
        let c_path = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path; mkfifo only creates the node.
        let rc = unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) };
        assert_eq!(rc, 0, "mkfifo: {}", std::io::Error::last_os_error());
        assert_not_regular(&fifo, "a FIFO (named pipe)");
    }

    #[test]
    fn directory_key_file_refused() {
        let dir = tempfile::tempdir().unwrap();
        assert_not_regular(dir.path(), "a directory");
    }

    #[cfg(unix)]
    #[test]
    fn device_key_file_refused() {
        assert_not_regular(Path::new("/dev/null"), "a character device");
    }

    #[cfg(unix)]
    #[test]
    fn symlink_to_a_regular_key_file_accepted_and_missing_file_is_io() {
        let f = write_key(HEX, 0o600);
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("operator.key");
        std::os::unix::fs::symlink(f.path(), &link).unwrap();
        assert!(LinkKey::load_file(&link).is_ok());
        let missing = dir.path().join("missing.key");
        let e = LinkKey::load_file(&missing).unwrap_err();
        assert!(matches!(e, KeyError::Io { .. }), "{e:?}");
        assert!(e.to_string().contains("missing.key"), "{e}");
    }

    #[test]
    fn tag_verifies_and_any_bit_flip_fails() {
        let k = LinkKey::from_hex(HEX, "t").unwrap();
        let d = k.seal(&OperatorCommand::default());
        let mut body = [0u8; BODY_LEN];
        body.copy_from_slice(&d[..BODY_LEN]);
        assert!(k.verify(&body, &d[BODY_LEN..]));
        for bit in 0..(DATAGRAM_LEN * 8) {
            let mut bad = d;
            bad[bit / 8] ^= 1 << (bit % 8);
            body.copy_from_slice(&bad[..BODY_LEN]);
            assert!(!k.verify(&body, &bad[BODY_LEN..]), "bit {bit}");
        }
        let other = LinkKey::from_bytes([7; 32]).unwrap();
        body.copy_from_slice(&d[..BODY_LEN]);
        assert!(!other.verify(&body, &d[BODY_LEN..]));
    }

    /// RFC 4231 test case 2 checks the HMAC wiring against a published vector.
    #[test]
    fn hmac_sha256_matches_rfc4231_case2() {
        let mut mac = <Hmac<Sha256> as KeyInit>::new_from_slice(b"Jefe").unwrap();
        mac.update(b"what do ya want for nothing?");
        let out = mac.finalize().into_bytes();
        let hex: String = out.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            hex,
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"
        );
    }
}
