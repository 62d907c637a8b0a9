//! Catching up after a stall of a real-time plant: how much of the time since its last tick a
//! late tick integrates.
//!
//! A plant thread that did not run for a while (a loaded host, an emulated guest) must not
//! rewrite the past: while it was stalled the controller read feedback that did not move, and
//! integrating the whole gap afterwards would apply the newest command, written at the end of
//! the gap, over all of it, a motion nobody commanded. A late tick therefore integrates at most
//! [`MAX_CATCH_UP_TICKS`] ticks; the rest of the gap is lost plant time, which the plant counts.

use std::time::Duration;

/// The most ticks of elapsed time one late tick integrates.
pub const MAX_CATCH_UP_TICKS: u32 = 20;

/// Of `elapsed` since the last tick of period `tick`, what the plant integrates and what is
/// lost: at most [`MAX_CATCH_UP_TICKS`] ticks are integrated.
pub fn catch_up(elapsed: Duration, tick: Duration) -> (Duration, Duration) {
    let integrated = elapsed.min(tick.saturating_mul(MAX_CATCH_UP_TICKS));
    (integrated, elapsed - integrated)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_late_tick_integrates_at_most_twenty_ticks_and_counts_the_rest_as_lost() {
        let tick = Duration::from_millis(1);
        assert_eq!(
            catch_up(Duration::from_micros(3_500), tick),
            (Duration::from_micros(3_500), Duration::ZERO)
        );
        // A 0.7 s stall: 20 ms integrated (at 10 V, 0.36 mm of lift travel instead of 12.7 mm).
        assert_eq!(
            catch_up(Duration::from_millis(700), tick),
            (Duration::from_millis(20), Duration::from_millis(680))
        );
    }
}
