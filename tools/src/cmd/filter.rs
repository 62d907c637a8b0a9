//! candump's receive filters: `IF,FILTER,FILTER...` as candump(1) takes them, for `dump`,
//! `decode` and `bus-load` (`--iface can0,123:7FF,400~700,#FFFFFFFF`).
//!
//! Each comma-separated element after the interface is one of (hex, as candump):
//!
//! - `ID:MASK` matches when `received_id & MASK == ID & MASK`;
//! - `ID~MASK` matches when `received_id & MASK != ID & MASK` (inverted);
//! - `#ERRMASK` passes the error frames whose class bits meet ERRMASK;
//! - `j` or `J` joins the id filters (a frame must match all of them, not one).
//!
//! As in the kernel, `received_id` carries the flags `0x80000000` (29-bit id) and `0x40000000`
//! (remote frame), and an `ID` of exactly 8 digits sets the 29-bit flag: `123:7FF` matches id
//! 0x123 as a standard, extended or remote frame, `123:C00007FF` only the standard data frame,
//! `12345678:DFFFFFFF` only the extended id 0x12345678. The error flag `0x20000000` is cleared
//! from every mask. With no filter element everything passes, error frames included (drivebus
//! shows bus-off and the like); once one is given, data frames pass by the id filters (`0:0`,
//! all of them, when only `#ERRMASK` is given) and error frames only through `#ERRMASK`, as with
//! candump. A malformed element is refused, naming it and the character at fault.

use drivebus_drivers::can::bus::{CAN_EFF_FLAG, raw_can_id};
use drivebus_drivers::can::candump::LogFrame;
use drivebus_drivers::can::{BusEvent, Filter};
use drivebus_protocol::CanFrame;
use thiserror::Error;

/// The kernel's flag of an error frame in a `can_id` (never part of a mask).
pub const ERR_FLAG: u32 = 0x2000_0000;

/// What is wrong with a filter element.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FilterError {
    /// A character that is not a hex digit where one is needed.
    #[error("filter {element:?}: {ch:?} at position {position} is not a hex digit")]
    NotHex {
        /// The element.
        element: String,
        /// The character.
        ch: char,
        /// Its 1-based position in the element.
        position: usize,
    },
    /// A number of more than 8 hex digits.
    #[error("filter {element:?}: {part:?} has more than 8 hex digits")]
    TooLong {
        /// The element.
        element: String,
        /// The number.
        part: String,
    },
    /// An element without `:`, `~` or a leading `#`.
    #[error(
        "filter {element:?}: no ':' or '~' (give ID:MASK, ID~MASK, #ERRMASK or j, as candump takes them)"
    )]
    NoSeparator {
        /// The element.
        element: String,
    },
    /// An empty id or mask.
    #[error("filter {element:?}: the {what} is empty")]
    Empty {
        /// The element.
        element: String,
        /// "id", "mask" or "error mask".
        what: &'static str,
    },
}

/// The filters of one `--iface` value.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CanFilter {
    /// The id filters, kernel `struct can_filter` semantics (none: every data frame).
    pub ids: Vec<Filter>,
    /// `#ERRMASK`, when given.
    pub error_mask: Option<u32>,
    /// `j`: every id filter must match.
    pub join: bool,
    /// Whether any element was given (else everything passes).
    pub given: bool,
}

fn hex(element: &str, part: &str, offset: usize, what: &'static str) -> Result<u32, FilterError> {
    if part.is_empty() {
        return Err(FilterError::Empty {
            element: element.to_owned(),
            what,
        });
    }
    if let Some((i, ch)) = part.char_indices().find(|(_, c)| !c.is_ascii_hexdigit()) {
        return Err(FilterError::NotHex {
            element: element.to_owned(),
            ch,
            position: offset + part[..i].chars().count() + 1,
        });
    }
    if part.len() > 8 {
        return Err(FilterError::TooLong {
            element: element.to_owned(),
            part: part.to_owned(),
        });
    }
    // At most 8 hex digits: fits a u32.
    u32::from_str_radix(part, 16).map_err(|_| FilterError::TooLong {
        element: element.to_owned(),
        part: part.to_owned(),
    })
}

impl CanFilter {
    /// Parse the elements after the interface (`123:7FF`, `400~700`, `#FF`, `j`).
    pub fn parse<'a>(elements: impl IntoIterator<Item = &'a str>) -> Result<Self, FilterError> {
        let mut f = CanFilter::default();
        for element in elements {
            f.given = true;
            if element == "j" || element == "J" {
                f.join = true;
            } else if let Some(mask) = element.strip_prefix('#') {
                f.error_mask = Some(hex(element, mask, 1, "error mask")? & !ERR_FLAG);
            } else {
                let Some(at) = element.find([':', '~']) else {
                    // Name a bad character first, as that is usually the mistake.
                    hex(element, element, 0, "id")?;
                    return Err(FilterError::NoSeparator {
                        element: element.to_owned(),
                    });
                };
                let (id_text, rest) = element.split_at(at);
                let inverted = rest.starts_with('~');
                let mask_text = &rest[1..];
                let mut id = hex(element, id_text, 0, "id")?;
                let mask = hex(element, mask_text, at + 1, "mask")? & !ERR_FLAG;
                if id_text.len() == 8 {
                    id |= CAN_EFF_FLAG;
                }
                f.ids.push(Filter { id, mask, inverted });
            }
        }
        Ok(f)
    }

    /// Whether a data or remote frame passes.
    pub fn frame(&self, frame: &CanFrame) -> bool {
        self.ids_match(raw_can_id(frame))
    }

    /// Whether a kernel-style `can_id` passes the id filters (all with `j`, else one).
    fn ids_match(&self, can_id: u32) -> bool {
        if !self.given || self.ids.is_empty() {
            true
        } else if self.join {
            self.ids.iter().all(|f| hit(f, can_id))
        } else {
            self.ids.iter().any(|f| hit(f, can_id))
        }
    }

    /// Whether an error frame with these class bits passes.
    pub fn error(&self, class: u32) -> bool {
        !self.given || self.error_mask.is_some_and(|m| class & m != 0)
    }

    /// Whether a received item passes.
    pub fn event(&self, event: &BusEvent) -> bool {
        match event {
            BusEvent::Frame(f) => self.frame(f),
            BusEvent::Error(e) => self.error(e.can_id() & !ERR_FLAG),
        }
    }

    /// Whether a log record's frame passes (a CAN FD frame by its id, as a data frame).
    pub fn log_frame(&self, frame: &LogFrame) -> bool {
        match frame {
            LogFrame::Classic { frame, .. } => self.frame(frame),
            LogFrame::Error { frame, .. } => self.error(frame.can_id() & !ERR_FLAG),
            LogFrame::Fd(fd) => self.ids_match(match fd.id() {
                embedded_can::Id::Standard(s) => u32::from(s.as_raw()),
                embedded_can::Id::Extended(e) => e.as_raw() | CAN_EFF_FLAG,
            }),
        }
    }
}

/// Whether a `can_id` word passes a kernel filter (as [`Filter::matches`] does for a frame;
/// here also for the id of a CAN FD frame of a log).
fn hit(f: &Filter, can_id: u32) -> bool {
    ((can_id & f.mask) == (f.id & f.mask)) != f.inverted
}

/// An `IF[,FILTER...]` value split: the interface text and its filters.
pub fn split(value: &str) -> Result<(&str, CanFilter), FilterError> {
    let mut parts = value.split(',');
    let iface = parts.next().unwrap_or("");
    Ok((iface, CanFilter::parse(parts)?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivebus_drivers::can::ErrorFrame;
    use drivebus_protocol::frame::new_extended;

    fn std(id: u16) -> CanFrame {
        CanFrame::new_standard(id, &[1, 2]).unwrap()
    }

    fn parse(text: &str) -> CanFilter {
        split(text).unwrap().1
    }

    #[test]
    fn id_and_mask_as_candump_with_the_kernel_flags() {
        let f = parse("can0,123:7FF");
        assert!(f.frame(&std(0x123)));
        assert!(!f.frame(&std(0x124)));
        // 123:7FF matches the extended and the remote frame too (candump's man page).
        assert!(f.frame(&new_extended(0x1000_0123, &[]).unwrap()));
        assert!(f.frame(&CanFrame::new_standard_remote(0x123, 0).unwrap()));
        // C00007FF: standard data frames only.
        let f = parse("can0,123:C00007FF");
        assert!(f.frame(&std(0x123)));
        assert!(!f.frame(&new_extended(0x123, &[]).unwrap()));
        assert!(!f.frame(&CanFrame::new_standard_remote(0x123, 0).unwrap()));
        // Eight digits: the 29-bit flag.
        let f = parse("vcan2,12345678:DFFFFFFF");
        assert!(f.frame(&new_extended(0x1234_5678, &[]).unwrap()));
        assert!(!f.frame(&std(0x678)));
        // Several filters: any of them; 400:700 is 0x400..=0x4FF.
        let f = parse("can0,123:7FF,400:700");
        assert!(f.frame(&std(0x4A0)) && f.frame(&std(0x123)) && !f.frame(&std(0x500)));
    }

    #[test]
    fn inversion_join_and_error_masks() {
        let f = parse("can0,001~01F");
        assert!(!f.frame(&std(0x021)), "heartbeats dropped");
        assert!(f.frame(&std(0x029)));
        // j: all filters must match: not a heartbeat and not an encoder estimate.
        let f = parse("can0,001~01F,009~01F,j");
        assert!(!f.frame(&std(0x001)) && !f.frame(&std(0x009)) && f.frame(&std(0x00D)));
        let f = parse("can0,001~01F,009~01F");
        assert!(f.frame(&std(0x001)), "without j one match is enough");
        // No filter: all, error frames too; a filter: error frames only through #ERRMASK.
        let bus_off = ErrorFrame::from_raw(0x2000_0040, &[0; 8]);
        assert!(parse("can0").event(&BusEvent::Error(bus_off)));
        assert!(!parse("can0,0:0").event(&BusEvent::Error(bus_off)));
        let f = parse("can0,0~0,#FFFFFFFF");
        assert!(f.event(&BusEvent::Error(bus_off)));
        assert!(!f.frame(&std(0x123)), "0~0 drops every data frame");
        let f = parse("can0,#00000040");
        assert!(f.frame(&std(0x123)), "only #ERRMASK: every data frame");
        assert!(f.event(&BusEvent::Error(bus_off)));
        assert!(!parse("can0,#00000004").event(&BusEvent::Error(bus_off)));
    }

    #[test]
    fn a_malformed_filter_names_the_character() {
        let e = split("can0,12G:7FF").unwrap_err();
        assert_eq!(
            e,
            FilterError::NotHex {
                element: "12G:7FF".into(),
                ch: 'G',
                position: 3
            }
        );
        assert!(e.to_string().contains("'G' at position 3"), "{e}");
        let e = split("can0,123:7FX").unwrap_err();
        assert!(e.to_string().contains("'X' at position 7"), "{e}");
        let e = split("can0,123").unwrap_err();
        assert!(matches!(e, FilterError::NoSeparator { .. }), "{e}");
        let e = split("can0,12 3").unwrap_err();
        assert!(e.to_string().contains("' ' at position 3"), "{e}");
        assert!(matches!(
            split("can0,123456789:0").unwrap_err(),
            FilterError::TooLong { .. }
        ));
        assert!(matches!(
            split("can0,:7FF").unwrap_err(),
            FilterError::Empty { what: "id", .. }
        ));
        assert!(matches!(
            split("can0,#").unwrap_err(),
            FilterError::Empty {
                what: "error mask",
                ..
            }
        ));
        assert_eq!(
            split("socketcand://127.0.0.1:29536/vcan0").unwrap().0,
            "socketcand://127.0.0.1:29536/vcan0"
        );
    }
}
