//! The lines the wheel link writes and reads, and their worst-case lengths (what a link budget
//! counts).
//!
//! Setpoints are quantised to [`SETPOINT_QUANTUM`] and held within [`SETPOINT_LIMIT`] before
//! they are written, so a setpoint number is at most 10 characters (`-9999.9999`): the
//! protocol writes floats in shortest round-trip form, which for an unquantised value near zero
//! (a torque of 3.2e-9 N m) would be 40-odd characters. Replies are counted as the firmware
//! prints them (docs/odrive.md §7): `f` answers two `%f` floats (6 decimals; positions below
//! 10^6 turns, speeds below 10^4 turns/s), `r` an integer (a state below 100; a 0.5 error word cut
//! to 9 characters, a 0.6 one up to 10 digits), every answer with `*<checksum>\r\n`.

use drivebus_protocol::odrive::ascii::{BuildError, BuildOptions, Command, PropertyPath};
use drivebus_protocol::odrive::can::Dialect;

/// The resolution setpoints are written with (turns/s, N m).
pub const SETPOINT_QUANTUM: f64 = 1e-4;

/// The largest setpoint magnitude written (turns/s, N m); larger values are held at it (the
/// drives' own velocity and current limits are far below).
pub const SETPOINT_LIMIT: f64 = 9999.9999;

/// A checksum is 1 to 3 decimal digits; counted as 3.
const CHECKSUM_DIGITS: usize = 3;

/// The most characters a quantised setpoint takes (`-9999.9999`: the 4-decimal form reads back
/// as the same f32, so its shortest round-trip form is no longer).
pub const SETPOINT_CHARS: usize = 10;

/// `v` as written: clamped to [`SETPOINT_LIMIT`], rounded to [`SETPOINT_QUANTUM`]; NaN is 0.
pub fn quantise(x: f32) -> f32 {
    let x = f64::from(x);
    if x.is_nan() {
        return 0.0;
    }
    ((x.clamp(-SETPOINT_LIMIT, SETPOINT_LIMIT) / SETPOINT_QUANTUM).round() * SETPOINT_QUANTUM)
        as f32
}

/// The properties one state poll reads of an axis, after `axisN.` (the heartbeat is built
/// from them): the state, then the error word(s) (and on 0.6 the procedure result).
pub const fn state_properties(dialect: Dialect) -> &'static [&'static str] {
    match dialect {
        Dialect::V05 => &["current_state", "error"],
        Dialect::V06 => &[
            "current_state",
            "active_errors",
            "disarm_reason",
            "procedure_result",
        ],
    }
}

/// The build options of a board of `dialect` (checksums on).
pub const fn build_options(dialect: Dialect) -> BuildOptions {
    match dialect {
        Dialect::V05 => BuildOptions::V05,
        Dialect::V06 => BuildOptions::V06,
    }
}

/// The worst-case bytes of each line of the wheel link, end of line included.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WorstCaseLines {
    /// `c AXIS TORQUE *CK\n`.
    pub torque_setpoint: usize,
    /// `v AXIS VEL TORQUE_FF *CK\n`.
    pub velocity_setpoint: usize,
    /// `f AXIS *CK\n`.
    pub feedback_query: usize,
    /// `POS VEL*CK\r\n`.
    pub feedback_reply: usize,
    /// Every `r axisN.PROPERTY *CK\n` of one state poll, summed.
    pub state_queries: usize,
    /// Their answers, summed.
    pub state_replies: usize,
    /// The reads of one state poll.
    pub state_reads: usize,
}

/// A query line's length with a 3-digit checksum.
fn query_len(cmd: &Command<'_>, dialect: Dialect) -> Result<usize, BuildError> {
    let plain = BuildOptions {
        checksum: false,
        ..build_options(dialect)
    };
    // "<body>\n" -> "<body> *NNN\n"
    Ok(cmd.to_line(&plain)?.len() + 2 + CHECKSUM_DIGITS)
}

/// An answer of `text_chars` characters with its checksum and `\r\n`.
const fn reply_len(text_chars: usize) -> usize {
    text_chars + 1 + CHECKSUM_DIGITS + 2
}

/// The worst-case lines of a board of `dialect` (its highest axis number).
pub fn worst_case_lines(dialect: Dialect) -> Result<WorstCaseLines, BuildError> {
    let axis = build_options(dialect).axis_count.saturating_sub(1);
    // Built with a number of one character and counted at SETPOINT_CHARS.
    let wide = SETPOINT_CHARS - 1;
    let torque_setpoint = query_len(
        &Command::Torque {
            axis,
            torque_nm: 0.0,
        },
        dialect,
    )? + wide;
    let velocity_setpoint = query_len(
        &Command::Velocity {
            axis,
            vel_turns_s: 0.0,
            torque_ff_nm: Some(0.0),
        },
        dialect,
    )? + 2 * wide;
    let feedback_query = query_len(&Command::Feedback { axis }, dialect)?;
    // "%f %f": -999999.999999 -9999.999999
    let feedback_reply = reply_len(format!("{:.6} {:.6}", -999_999.999_999, -9_999.999_999).len());
    let mut state_queries = 0;
    let mut state_replies = 0;
    let props = state_properties(dialect);
    for p in props {
        let path = format!("axis{axis}.{p}");
        state_queries += query_len(
            &Command::Read {
                path: PropertyPath::new(&path)?,
            },
            dialect,
        )?;
        state_replies += reply_len(match (*p, dialect) {
            ("current_state" | "procedure_result", _) => 2,
            (_, Dialect::V05) => 9,
            (_, Dialect::V06) => 10,
        });
    }
    Ok(WorstCaseLines {
        torque_setpoint,
        velocity_setpoint,
        feedback_query,
        feedback_reply,
        state_queries,
        state_replies,
        state_reads: props.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantised_setpoints_stay_short() {
        for x in [
            3.2e-9_f32,
            -1.0e-5,
            0.123_456_79,
            -1_234.567_9,
            1.0e9,
            f32::NAN,
        ] {
            let q = quantise(x);
            assert!(format!("{q}").len() <= 10, "{x} -> {q}");
        }
        assert_eq!(quantise(3.2e-9), 0.0);
        assert_eq!(quantise(0.123_456_79), 0.1235);
        assert_eq!(quantise(1.0e9), 9999.9999);
    }

    #[test]
    fn worst_case_lines_of_a_v36_board() {
        let w = worst_case_lines(Dialect::V05).unwrap();
        // "c 1 -9999.9999 *NNN\n"
        assert_eq!(w.torque_setpoint, 20);
        // "v 1 -9999.9999 -9999.9999 *NNN\n"
        assert_eq!(w.velocity_setpoint, 31);
        // "f 1 *NNN\n"
        assert_eq!(w.feedback_query, 9);
        // "-999999.999999 -9999.999999*NNN\r\n"
        assert_eq!(w.feedback_reply, 33);
        // "r axis1.current_state *NNN\n" + "r axis1.error *NNN\n"
        assert_eq!(w.state_queries, 27 + 19);
        // "NN*NNN\r\n" + "NNNNNNNNN*NNN\r\n"
        assert_eq!(w.state_replies, 8 + 15);
        assert_eq!(w.state_reads, 2);
    }
}
