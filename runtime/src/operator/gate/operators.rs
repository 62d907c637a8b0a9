//! One sequence per operator: each operator's client numbers its own datagrams, so two
//! operators sending at once never replay each other's numbers. A fixed table of
//! [`OPERATOR_SLOTS`] operators; an operator new when it is full takes the slot of the one
//! heard least recently. Only authenticated, well-formed datagrams reach this table; an
//! evicted operator's captured datagrams are still refused by the timestamp window, and its
//! sequence starts again like a restarted client's (see `sequence`).

use super::sequence::Sequence;

/// How many operators' sequences the gate tracks at once.
pub const OPERATOR_SLOTS: usize = 16;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Slot {
    operator: u16,
    sequence: Sequence,
    last_seen_s: f64,
}

/// The sequences of the operators heard.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct OperatorSequences {
    slots: [Option<Slot>; OPERATOR_SLOTS],
}

impl Default for OperatorSequences {
    fn default() -> Self {
        Self {
            slots: [None; OPERATOR_SLOTS],
        }
    }
}

impl OperatorSequences {
    /// The sequence of `operator` (a fresh one when it was not heard or was evicted).
    pub(super) fn get(&self, operator: u16) -> Sequence {
        self.slots
            .iter()
            .flatten()
            .find(|s| s.operator == operator)
            .map(|s| s.sequence)
            .unwrap_or_default()
    }

    /// Store `sequence` of `operator`, heard at `now_s`.
    pub(super) fn put(&mut self, operator: u16, sequence: Sequence, now_s: f64) {
        let index = self
            .slots
            .iter()
            .position(|s| s.is_some_and(|s| s.operator == operator))
            .or_else(|| self.slots.iter().position(Option::is_none))
            .or_else(|| {
                self.slots
                    .iter()
                    .enumerate()
                    .min_by(|(_, a), (_, b)| {
                        let seen =
                            |s: &Option<Slot>| s.map_or(f64::NEG_INFINITY, |s| s.last_seen_s);
                        seen(a).total_cmp(&seen(b))
                    })
                    .map(|(i, _)| i)
            });
        if let Some(slot) = index.and_then(|i| self.slots.get_mut(i)) {
            *slot = Some(Slot {
                operator,
                sequence,
                last_seen_s: now_s,
            });
        }
    }

    /// The newest sequence number accepted of any operator.
    pub(super) fn last(&self) -> Option<u64> {
        self.slots
            .iter()
            .flatten()
            .filter_map(|s| s.sequence.last())
            .max()
    }
}
