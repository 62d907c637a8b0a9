//! The operator datagram: a fixed binary layout, little-endian, 72 bytes.
//!
//! | offset | size | field | notes |
//! | ---: | ---: | --- | --- |
//! | 0 | 4 | magic | ASCII `DBOP` |
//! | 4 | 1 | version | 1 (anonymous) or 2 (names its operator) |
//! | 5 | 1 | commands | bit 0 e-stop, bit 1 reset, bit 2 enable; version 2 also bit 3 take the control lease, bit 4 release it; other bits must be 0 |
//! | 6 | 2 | operator | version 1: reserved, must be 0; version 2: the operator's id, u16, not 0 |
//! | 8 | 8 | seq | u64, strictly increasing per sender |
//! | 16 | 8 | timestamp_us | u64, sender's UNIX time in microseconds |
//! | 24 | 4 | vx_m_s | f32 body surge velocity, m/s |
//! | 28 | 4 | vy_m_s | f32 body sway velocity, m/s |
//! | 32 | 4 | w_rad_s | f32 yaw rate, rad/s, counter-clockwise |
//! | 36 | 4 | lift_target_mm | f32 lift target, mm |
//! | 40 | 32 | tag | HMAC-SHA256 over bytes 0..40 with the pre-shared key |
//!
//! Any other length, magic, version, a set reserved bit or a non-finite number is malformed.
//!
//! Version 2 extends version 1 compatibly (docs/safety.md, the control lease): the same length
//! and fields, the reserved bytes carry the operator's id and two more command bits ask for the
//! control lease. A version 1 datagram is the anonymous operator 0, which can never hold the
//! lease; receivers accept both versions.

use thiserror::Error;

/// The datagram length, bytes.
pub const DATAGRAM_LEN: usize = 72;
/// The length of the authenticated part (everything before the tag), bytes.
pub const BODY_LEN: usize = 40;
/// The HMAC-SHA256 tag length, bytes.
pub const TAG_LEN: usize = 32;
/// The magic at offset 0.
pub const MAGIC: [u8; 4] = *b"DBOP";
/// The layout version at offset 4 of an anonymous datagram.
pub const VERSION: u8 = 1;
/// The layout version at offset 4 of a datagram naming its operator.
pub const VERSION_NAMED: u8 = 2;

const ESTOP_BIT: u8 = 1 << 0;
const RESET_BIT: u8 = 1 << 1;
const ENABLE_BIT: u8 = 1 << 2;
const KNOWN_BITS: u8 = ESTOP_BIT | RESET_BIT | ENABLE_BIT;
const TAKE_LEASE_BIT: u8 = 1 << 3;
const RELEASE_LEASE_BIT: u8 = 1 << 4;
const LEASE_BITS: u8 = TAKE_LEASE_BIT | RELEASE_LEASE_BIT;

/// What a datagram asks of the control lease (version 2 only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LeaseRequest {
    /// Nothing: a command under the lease as it stands.
    #[default]
    None,
    /// Take the lease (or renew it, for its holder).
    Take,
    /// Give the lease back.
    Release,
}

/// Who sent a datagram and what it asks of the lease: the version 2 part of the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Envelope {
    /// The operator's id; 0 is the anonymous operator of a version 1 datagram.
    pub operator: u16,
    /// The lease request.
    pub lease: LeaseRequest,
}

/// The command flags of a datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Commands {
    /// E-stop is pressed (held as long as set).
    pub estop: bool,
    /// Reset a latched stop.
    pub reset: bool,
    /// Enable the machine.
    pub enable: bool,
}

impl Commands {
    /// The flags as the commands byte.
    pub fn to_byte(self) -> u8 {
        let bit = |on: bool, bit: u8| if on { bit } else { 0 };
        bit(self.estop, ESTOP_BIT) | bit(self.reset, RESET_BIT) | bit(self.enable, ENABLE_BIT)
    }

    /// The flags of a commands byte, or `None` when an unknown bit is set.
    pub const fn from_byte(b: u8) -> Option<Self> {
        if b & !KNOWN_BITS != 0 {
            return None;
        }
        Some(Self {
            estop: b & ESTOP_BIT != 0,
            reset: b & RESET_BIT != 0,
            enable: b & ENABLE_BIT != 0,
        })
    }
}

/// What the operator asks for (the sender adds the sequence number and timestamp).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OperatorIntent {
    /// Body surge velocity, m/s.
    pub vx_m_s: f32,
    /// Body sway velocity, m/s.
    pub vy_m_s: f32,
    /// Yaw rate, rad/s.
    pub w_rad_s: f32,
    /// Lift target, mm.
    pub lift_target_mm: f32,
    /// The command flags.
    pub commands: Commands,
}

/// One decoded, authenticated operator command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OperatorCommand {
    /// The sender's sequence number.
    pub seq: u64,
    /// The sender's UNIX time, µs.
    pub timestamp_us: u64,
    /// The operator's intent.
    pub intent: OperatorIntent,
}

/// Why a datagram's content is malformed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum MalformedError {
    /// Not exactly [`DATAGRAM_LEN`] bytes.
    #[error("datagram of {0} bytes, expected {DATAGRAM_LEN}")]
    Length(usize),
    /// Bytes 0..4 are not `DBOP` or byte 4 is not version 1.
    #[error("bad magic or version")]
    Header,
    /// An unknown command bit or a reserved byte is set.
    #[error("reserved bits set")]
    Reserved,
    /// A velocity or lift target is NaN or infinite.
    #[error("non-finite number in field {0}")]
    NotFinite(&'static str),
    /// A version 2 datagram names operator 0 (reserved for version 1), or asks to take and
    /// release the lease at once.
    #[error("version 2 datagram with operator 0 or both lease bits")]
    Envelope,
}

/// Write the authenticated body (bytes 0..40) of `cmd` into `out` (version 1, anonymous).
pub fn encode_body(cmd: &OperatorCommand, out: &mut [u8; BODY_LEN]) {
    encode_body_as(cmd, Envelope::default(), out);
}

/// Write the authenticated body of `cmd` sent by `envelope.operator` into `out`: version 2
/// when it names an operator, version 1 for the anonymous operator 0 (whose lease request
/// cannot be written and is left out).
pub fn encode_body_as(cmd: &OperatorCommand, envelope: Envelope, out: &mut [u8; BODY_LEN]) {
    let i = &cmd.intent;
    out[0..4].copy_from_slice(&MAGIC);
    let lease = match envelope.lease {
        LeaseRequest::None => 0,
        LeaseRequest::Take => TAKE_LEASE_BIT,
        LeaseRequest::Release => RELEASE_LEASE_BIT,
    };
    if envelope.operator == 0 {
        out[4] = VERSION;
        out[5] = i.commands.to_byte();
    } else {
        out[4] = VERSION_NAMED;
        out[5] = i.commands.to_byte() | lease;
    }
    out[6..8].copy_from_slice(&envelope.operator.to_le_bytes());
    out[8..16].copy_from_slice(&cmd.seq.to_le_bytes());
    out[16..24].copy_from_slice(&cmd.timestamp_us.to_le_bytes());
    out[24..28].copy_from_slice(&i.vx_m_s.to_le_bytes());
    out[28..32].copy_from_slice(&i.vy_m_s.to_le_bytes());
    out[32..36].copy_from_slice(&i.w_rad_s.to_le_bytes());
    out[36..40].copy_from_slice(&i.lift_target_mm.to_le_bytes());
}

/// Check the header of a datagram (cheap, before the HMAC).
pub fn check_header(datagram: &[u8]) -> Result<(), MalformedError> {
    if datagram.len() != DATAGRAM_LEN {
        return Err(MalformedError::Length(datagram.len()));
    }
    let version_known = matches!(datagram.get(4), Some(&VERSION | &VERSION_NAMED));
    if datagram.get(0..4) != Some(&MAGIC[..]) || !version_known {
        return Err(MalformedError::Header);
    }
    Ok(())
}

/// Decode the authenticated body (after the tag was verified).
pub fn decode_body(body: &[u8; BODY_LEN]) -> Result<OperatorCommand, MalformedError> {
    decode_body_as(body).map(|(cmd, _)| cmd)
}

/// Decode the authenticated body and its envelope (operator 0 for version 1).
pub fn decode_body_as(
    body: &[u8; BODY_LEN],
) -> Result<(OperatorCommand, Envelope), MalformedError> {
    if body[0..4] != MAGIC {
        return Err(MalformedError::Header);
    }
    let operator = u16::from_le_bytes([body[6], body[7]]);
    let envelope = match body[4] {
        VERSION => {
            if operator != 0 {
                return Err(MalformedError::Reserved);
            }
            Envelope::default()
        }
        VERSION_NAMED => {
            let lease = match body[5] & LEASE_BITS {
                0 => LeaseRequest::None,
                TAKE_LEASE_BIT => LeaseRequest::Take,
                RELEASE_LEASE_BIT => LeaseRequest::Release,
                _ => return Err(MalformedError::Envelope),
            };
            if operator == 0 {
                return Err(MalformedError::Envelope);
            }
            Envelope { operator, lease }
        }
        _ => return Err(MalformedError::Header),
    };
    let flags = if body[4] == VERSION_NAMED {
        body[5] & !LEASE_BITS
    } else {
        body[5]
    };
    let commands = Commands::from_byte(flags).ok_or(MalformedError::Reserved)?;
    let u64_at = |at: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&body[at..at + 8]);
        u64::from_le_bytes(b)
    };
    let f32_at = |at: usize, name: &'static str| {
        let mut b = [0u8; 4];
        b.copy_from_slice(&body[at..at + 4]);
        let v = f32::from_le_bytes(b);
        if v.is_finite() {
            Ok(v)
        } else {
            Err(MalformedError::NotFinite(name))
        }
    };
    let cmd = OperatorCommand {
        seq: u64_at(8),
        timestamp_us: u64_at(16),
        intent: OperatorIntent {
            vx_m_s: f32_at(24, "vx_m_s")?,
            vy_m_s: f32_at(28, "vy_m_s")?,
            w_rad_s: f32_at(32, "w_rad_s")?,
            lift_target_mm: f32_at(36, "lift_target_mm")?,
            commands,
        },
    };
    Ok((cmd, envelope))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> OperatorCommand {
        OperatorCommand {
            seq: 0x0102_0304_0506_0708,
            timestamp_us: 1_700_000_000_000_000,
            intent: OperatorIntent {
                vx_m_s: 0.5,
                vy_m_s: -0.25,
                w_rad_s: 0.125,
                lift_target_mm: 42.0,
                commands: Commands {
                    estop: false,
                    reset: true,
                    enable: true,
                },
            },
        }
    }

    #[test]
    fn body_layout_is_as_documented() {
        let mut b = [0u8; BODY_LEN];
        encode_body(&sample(), &mut b);
        assert_eq!(&b[0..4], b"DBOP");
        assert_eq!(b[4], 1);
        assert_eq!(b[5], 0b110);
        assert_eq!(&b[8..16], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&b[24..28], &0.5f32.to_le_bytes());
        assert_eq!(&b[36..40], &42.0f32.to_le_bytes());
        assert_eq!(decode_body(&b), Ok(sample()));
    }

    #[test]
    fn malformed_content_is_refused() {
        let mut b = [0u8; BODY_LEN];
        encode_body(&sample(), &mut b);
        let mut bad = b;
        bad[5] = 0x08;
        assert_eq!(decode_body(&bad), Err(MalformedError::Reserved));
        let mut bad = b;
        bad[7] = 1;
        assert_eq!(decode_body(&bad), Err(MalformedError::Reserved));
        let mut bad = b;
        bad[28..32].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(decode_body(&bad), Err(MalformedError::NotFinite("vy_m_s")));
        let mut bad = b;
        bad[4] = 3;
        assert_eq!(decode_body(&bad), Err(MalformedError::Header));
        assert_eq!(check_header(&[0u8; 71]), Err(MalformedError::Length(71)));
        assert_eq!(check_header(&[0u8; 72]), Err(MalformedError::Header));
    }

    #[test]
    fn version_2_names_its_operator_and_the_lease_request() {
        let mut b = [0u8; BODY_LEN];
        let envelope = Envelope {
            operator: 0x0203,
            lease: LeaseRequest::Take,
        };
        encode_body_as(&sample(), envelope, &mut b);
        assert_eq!(b[4], 2);
        assert_eq!(b[5], 0b1110);
        assert_eq!(&b[6..8], &[3, 2]);
        assert_eq!(decode_body_as(&b), Ok((sample(), envelope)));
        let mut both = b;
        both[5] |= 0b1_1000;
        assert_eq!(decode_body_as(&both), Err(MalformedError::Envelope));
        let mut anonymous = b;
        anonymous[6..8].copy_from_slice(&[0, 0]);
        assert_eq!(decode_body_as(&anonymous), Err(MalformedError::Envelope));
        // version 1 is operator 0 and has no lease bits
        let mut v1 = [0u8; BODY_LEN];
        encode_body_as(&sample(), Envelope::default(), &mut v1);
        assert_eq!(v1[4], 1);
        assert_eq!(decode_body_as(&v1), Ok((sample(), Envelope::default())));
        let mut v1_lease = v1;
        v1_lease[5] |= 0b1000;
        assert_eq!(decode_body_as(&v1_lease), Err(MalformedError::Reserved));
    }
}
