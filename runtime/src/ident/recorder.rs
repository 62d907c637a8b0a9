//! The identification log: a recorder allocated before the run and filled once per cycle,
//! synchronously at the loop rate, without allocation.

use super::error::{ChannelCountError, RecordError};
use super::excitation::ChannelSample;

/// A pre-allocated log of (time, per channel: reference, command, measured).
#[derive(Debug, Clone, PartialEq)]
pub struct Recorder {
    channels: usize,
    capacity: usize,
    times_s: Vec<f64>,
    samples: Vec<ChannelSample>,
    loop_cycles: usize,
}

impl Recorder {
    /// A recorder for `channels` channels and at most `capacity` cycles (allocates now, never in
    /// [`Recorder::push`]).
    pub fn new(channels: usize, capacity: usize) -> Self {
        Self {
            channels,
            capacity,
            times_s: Vec::with_capacity(capacity),
            samples: Vec::with_capacity(capacity * channels),
            loop_cycles: 0,
        }
    }

    /// Log one cycle at `t_s` (seconds since the excitation started; strictly increasing).
    /// Allocation-free, also when it refuses the sample.
    #[inline]
    pub fn push(&mut self, t_s: f64, samples: &[ChannelSample]) -> Result<(), RecordError> {
        if samples.len() != self.channels {
            return Err(ChannelCountError {
                expected: self.channels,
                got: samples.len(),
            }
            .into());
        }
        if self.times_s.len() >= self.capacity {
            return Err(RecordError::Full {
                capacity: self.capacity,
            });
        }
        let previous_s = self.times_s.last().copied().unwrap_or(f64::NEG_INFINITY);
        if !(t_s.is_finite() && t_s > previous_s) {
            return Err(RecordError::Time { t_s, previous_s });
        }
        if let Some(channel) = samples.iter().position(|s| {
            !(s.reference.is_finite() && s.command.is_finite() && s.measured.is_finite())
        }) {
            return Err(RecordError::NotFinite { channel, t_s });
        }
        self.times_s.push(t_s);
        self.samples.extend_from_slice(samples);
        Ok(())
    }

    /// Forget every sample (keeps the allocation): a run that was stopped is discarded.
    pub fn clear(&mut self) {
        self.times_s.clear();
        self.samples.clear();
        self.loop_cycles = 0;
    }

    /// Note that the loop ran `cycles` cycles while the excitation was logged (counted by the
    /// machine's cycle counter, not by the log): equal to [`Recorder::len`] when every cycle
    /// that ran was logged.
    pub fn set_loop_cycles(&mut self, cycles: usize) {
        self.loop_cycles = cycles;
    }

    /// The loop cycles that ran while the excitation was logged (0 until the session ends).
    pub fn loop_cycles(&self) -> usize {
        self.loop_cycles
    }

    /// The number of channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// The most cycles it holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The cycles logged.
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    /// Whether nothing is logged.
    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }

    /// The cycles' times, s.
    pub fn times_s(&self) -> &[f64] {
        &self.times_s
    }

    /// Cycle `k`'s samples, one per channel.
    pub fn cycle(&self, k: usize) -> Option<&[ChannelSample]> {
        let start = k.checked_mul(self.channels)?;
        self.samples.get(start..start + self.channels)
    }

    /// Channel `channel`'s samples, in time order.
    pub fn channel(&self, channel: usize) -> impl Iterator<Item = &ChannelSample> + '_ {
        self.samples
            .iter()
            .skip(channel)
            .step_by(self.channels.max(1))
            .take(if channel < self.channels {
                self.len()
            } else {
                0
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(x: f64) -> ChannelSample {
        ChannelSample {
            reference: x,
            command: 2.0 * x,
            measured: 3.0 * x,
        }
    }

    #[test]
    fn pushes_in_order_until_full_then_refuses() {
        let mut r = Recorder::new(2, 3);
        for k in 0..3 {
            let t = f64::from(k) * 1e-3;
            r.push(t, &[s(t), s(-t)]).unwrap();
        }
        assert_eq!(
            r.push(1.0, &[s(0.0), s(0.0)]),
            Err(RecordError::Full { capacity: 3 })
        );
        assert_eq!(r.len(), 3);
        let slave: Vec<f64> = r.channel(1).map(|c| c.measured).collect();
        assert_eq!(slave, vec![0.0, -3e-3, -6e-3]);
        assert_eq!(r.cycle(2).unwrap()[0].command, 4e-3);
        assert!(r.cycle(3).is_none());
        assert_eq!(r.channel(2).count(), 0);
        r.clear();
        assert!(r.is_empty());
        assert_eq!(r.capacity(), 3);
    }

    #[test]
    fn refuses_bad_samples_with_their_values() {
        let mut r = Recorder::new(1, 10);
        r.push(0.5, &[s(1.0)]).unwrap();
        assert_eq!(
            r.push(0.5, &[s(1.0)]),
            Err(RecordError::Time {
                t_s: 0.5,
                previous_s: 0.5
            })
        );
        assert!(matches!(
            r.push(0.6, &[s(1.0), s(1.0)]),
            Err(RecordError::Channels(_))
        ));
        assert_eq!(
            r.push(0.6, &[s(f64::NAN)]),
            Err(RecordError::NotFinite {
                channel: 0,
                t_s: 0.6
            })
        );
        assert_eq!(r.len(), 1);
    }
}
