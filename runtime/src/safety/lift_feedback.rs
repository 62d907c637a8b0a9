//! The lift encoders against the amplifiers' own feedback: each carrier's A/B count (the
//! host's counter input) and its amplifier's cumulative feedback pulses (`01`/`80` over
//! RS-422, read by the slow side's status poll, docs/mrj4.md §3.3) measure the same motor
//! shaft. Their difference is constant while both work; an A/B count that freezes (a broken
//! cable, a counter that stopped) while the carrier moves makes it grow by the distance the
//! carrier moved, whatever the lift reference does: at a hold too, where a healthy count is
//! as still as a frozen one and [`super::LiftEncoderWatch`] cannot tell them apart.
//!
//! The watch takes the difference at the first amplifier sample (and again after each reset,
//! [`LiftFeedbackWatch::rebase`]) as the reference; at every newer sample it compares the
//! difference with that reference. The amplifier read its counter before the cycle saw the
//! sample, by the sample's age, while the A/B count is the cycle's: the allowance is the
//! tolerance plus the lift's speed limit times that age, so a moving carrier is no false stop.
//!
//! Pure logic, no allocation.

/// The lift's carriers (master, slave).
const CARRIERS: usize = super::lift_encoder::CARRIERS;

/// One amplifier feedback reading as the cycle sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedbackSample {
    /// The cumulative feedback pulses, as the amplifier's 32-bit counter (it wraps).
    pub pulses: i32,
    /// When the slow side read it, s on the cycle's clock.
    pub at_s: f64,
}

/// One carrier's comparison.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Slot {
    /// The newest sample taken, to tell a new one.
    last: Option<FeedbackSample>,
    /// The amplifier's position, unwrapped over the samples, mm.
    amplifier_mm: f64,
    /// The encoder's and the amplifier's positions at the reference sample, mm (`None`: take
    /// them at the next sample).
    reference_mm: Option<(f64, f64)>,
    /// The disagreement, when beyond the allowance at the newest sample.
    mismatch: Option<Mismatch>,
}

/// A carrier whose encoder and amplifier disagree beyond the allowance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mismatch {
    /// The carrier (1 master, 2 slave).
    pub carrier: u8,
    /// What the A/B count moved since the reference, mm.
    pub encoder_mm: f64,
    /// What the amplifier's feedback moved since the reference, mm.
    pub amplifier_mm: f64,
    /// The allowance it was beyond, mm.
    pub allowance_mm: f64,
}

/// The watch over both carriers (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftFeedbackWatch {
    tolerance_mm: f64,
    speed_limit_mm_s: f64,
    mm_per_pulse: [f64; CARRIERS],
    slots: [Slot; CARRIERS],
}

impl LiftFeedbackWatch {
    /// A watch allowing `tolerance_mm` of disagreement (plus `speed_limit_mm_s` times a
    /// sample's age), each carrier's feedback pulse being `mm_per_pulse` of travel.
    pub fn new(tolerance_mm: f64, speed_limit_mm_s: f64, mm_per_pulse: [f64; CARRIERS]) -> Self {
        Self {
            tolerance_mm,
            speed_limit_mm_s,
            mm_per_pulse,
            slots: [Slot::default(); CARRIERS],
        }
    }

    /// The tolerance, mm.
    pub fn tolerance_mm(&self) -> f64 {
        self.tolerance_mm
    }

    /// Take the next samples' difference as the reference again (a reset: the amplifier may
    /// have cleared its counter, the operator has seen the stop).
    pub fn rebase(&mut self) {
        for slot in &mut self.slots {
            slot.reference_mm = None;
            slot.mismatch = None;
        }
    }

    /// Carrier index `carrier` (0 master, 1 slave) at `now_s`: its encoder at `encoder_mm`
    /// (the cycle's reading) and its amplifier's newest `sample`, if any.
    pub fn observe(
        &mut self,
        carrier: usize,
        now_s: f64,
        encoder_mm: f64,
        sample: Option<FeedbackSample>,
    ) {
        let (Some(slot), Some(mm_per_pulse), Some(sample)) = (
            self.slots.get_mut(carrier),
            self.mm_per_pulse.get(carrier).copied(),
            sample,
        ) else {
            return;
        };
        match slot.last {
            Some(last) if last == sample => return,
            Some(last) => {
                // The 32-bit counter wraps: the step between two samples is the short way.
                let step = sample.pulses.wrapping_sub(last.pulses);
                slot.amplifier_mm += f64::from(step) * mm_per_pulse;
            }
            None => slot.amplifier_mm = f64::from(sample.pulses) * mm_per_pulse,
        }
        slot.last = Some(sample);
        let Some((encoder_ref_mm, amplifier_ref_mm)) = slot.reference_mm else {
            slot.reference_mm = Some((encoder_mm, slot.amplifier_mm));
            slot.mismatch = None;
            return;
        };
        let encoder_travel_mm = encoder_mm - encoder_ref_mm;
        let amplifier_travel_mm = slot.amplifier_mm - amplifier_ref_mm;
        let age_s = (now_s - sample.at_s).max(0.0);
        let allowance_mm = self.tolerance_mm + self.speed_limit_mm_s * age_s;
        let off_mm = encoder_travel_mm - amplifier_travel_mm;
        // NaN (an encoder position that is not a number) is beyond any allowance.
        let within = off_mm.abs() <= allowance_mm;
        slot.mismatch = (!within).then(|| Mismatch {
            carrier: u8::try_from(carrier + 1).unwrap_or(u8::MAX),
            encoder_mm: encoder_travel_mm,
            amplifier_mm: amplifier_travel_mm,
            allowance_mm,
        });
    }

    /// The first carrier whose encoder disagrees with its amplifier beyond the allowance.
    pub fn mismatch(&self) -> Option<Mismatch> {
        self.slots.iter().find_map(|s| s.mismatch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 0.001 mm per feedback pulse on both carriers.
    const MM_PER_PULSE: f64 = 0.001;

    fn watch() -> LiftFeedbackWatch {
        LiftFeedbackWatch::new(1.0, 12.0, [MM_PER_PULSE; CARRIERS])
    }

    fn sample(mm: f64, at_s: f64) -> Option<FeedbackSample> {
        Some(FeedbackSample {
            pulses: (mm / MM_PER_PULSE).round() as i32,
            at_s,
        })
    }

    #[test]
    fn a_healthy_hold_and_a_healthy_move_read_late_are_no_mismatch() {
        let mut w = watch();
        // An hour of holding, sampled at 10 Hz, the encoder with an offset of its own.
        for k in 0..36_000 {
            let t = f64::from(k) * 0.1;
            w.observe(0, t, 40.0 + 3.0, sample(40.0, t));
            w.observe(1, t, 40.0 - 7.0, sample(40.0, t));
            assert_eq!(w.mismatch(), None, "at {t} s");
        }
        // Moving at the speed limit, 12 mm/s; each sample reaches the cycle 50 ms after it was
        // read, by which time the encoder has moved on by 0.6 mm (+ tolerance 1 mm: within).
        for k in 1..100 {
            let t = 3600.0 + f64::from(k) * 0.1;
            let read_mm = 40.0 + 12.0 * (t - 3600.0);
            let now_mm = read_mm + 12.0 * 0.05;
            w.observe(0, t + 0.05, now_mm + 3.0, sample(read_mm, t));
            assert_eq!(w.mismatch(), None, "at {t} s");
        }
        assert_eq!(w.tolerance_mm(), 1.0);
    }

    #[test]
    fn a_frozen_count_is_a_mismatch_once_the_carrier_moves_beyond_the_tolerance_even_at_a_hold() {
        let mut w = watch();
        w.observe(1, 0.0, 20.0, sample(20.0, 0.0));
        // The slave's count freezes at 20 mm; the carrier sags by 0.15 mm a sample.
        let mut first = None;
        for k in 1..=14 {
            let t = f64::from(k) * 0.1;
            let carrier_mm = 20.0 - 0.15 * f64::from(k);
            w.observe(1, t, 20.0, sample(carrier_mm, t));
            if let Some(m) = w.mismatch() {
                first.get_or_insert((k, m));
            }
        }
        let (k, m) = first.expect("a mismatch");
        // 1.05 mm of sag is the first beyond 1 mm.
        assert_eq!(k, 7);
        assert_eq!(m.carrier, 2);
        assert_eq!(m.encoder_mm, 0.0);
        assert!((m.amplifier_mm + 1.05).abs() < 1e-9, "{m:?}");
        assert_eq!(m.allowance_mm, 1.0);
        // A reset takes the difference again: no mismatch until it grows once more.
        w.rebase();
        assert_eq!(w.mismatch(), None);
        w.observe(1, 2.1, 20.0, sample(17.9, 2.1));
        assert_eq!(w.mismatch(), None);
        w.observe(1, 2.2, 20.0, sample(17.8, 2.2));
        assert_eq!(w.mismatch(), None);
        w.observe(1, 2.3, 20.0, sample(16.8, 2.3));
        assert_eq!(w.mismatch().map(|m| m.carrier), Some(2));
    }

    #[test]
    fn the_amplifier_counter_wrapping_is_no_mismatch_and_a_nan_encoder_is_one() {
        let mut w = watch();
        let near_max = i32::MAX - 100;
        w.observe(
            0,
            0.0,
            0.0,
            Some(FeedbackSample {
                pulses: near_max,
                at_s: 0.0,
            }),
        );
        // 300 pulses forward (0.3 mm): the counter wraps to the negative end.
        let wrapped = near_max.wrapping_add(300);
        assert!(wrapped < 0);
        w.observe(
            0,
            0.1,
            0.3,
            Some(FeedbackSample {
                pulses: wrapped,
                at_s: 0.1,
            }),
        );
        assert_eq!(w.mismatch(), None);
        // The same sample again changes nothing; a NaN position at the next one is a mismatch.
        w.observe(
            0,
            0.15,
            f64::NAN,
            Some(FeedbackSample {
                pulses: wrapped,
                at_s: 0.1,
            }),
        );
        assert_eq!(w.mismatch(), None);
        w.observe(
            0,
            0.2,
            f64::NAN,
            Some(FeedbackSample {
                pulses: wrapped,
                at_s: 0.2,
            }),
        );
        assert_eq!(w.mismatch().map(|m| m.carrier), Some(1));
        // No sample yet, or no such carrier: nothing.
        let mut fresh = watch();
        fresh.observe(0, 0.0, 5.0, None);
        fresh.observe(7, 0.0, 5.0, sample(5.0, 0.0));
        assert_eq!(fresh.mismatch(), None);
    }
}
