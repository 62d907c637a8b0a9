//! Step 2 of the cycle, safety first: what the inputs showed becomes the stop machine's
//! observations (axis errors, amplifier alarms, the sync error, a lift encoder that disagrees
//! with its amplifier's feedback, a late start, the arm timeout,
//! stale wheel feedback, stale lift encoders, a silent amplifier, a wheel link error, the
//! operator's command), and
//! the stop machine decides what the outputs may be.

use drivebus_drivers::can::CanBus;
use drivebus_drivers::mrj4::io::{AnalogOut, EncoderIn};

use super::inputs::Inputs;
use super::rearm::{ArmSlot, Restart};
use super::{Machine, Tick, WHEELS};
use crate::safety::{Observations, SafetyOutputs, StopState};

impl<B: CanBus, A: AnalogOut, E: EncoderIn> Machine<B, A, E> {
    /// Observe, update the stop machine, and start the loops afresh on an enable.
    pub(super) fn check_safety(
        &mut self,
        now_s: f64,
        tick: Tick,
        inputs: &Inputs,
        restart: Restart,
    ) -> SafetyOutputs {
        let overrun = self.overrun.take();
        self.counts.late_starts += u64::from(overrun.is_some());
        let limit_s = self.lift_watch.limit_s();
        if restart.reset_now {
            // The operator has seen the stop: the encoders and amplifiers are compared afresh
            // (an amplifier's counter may have been cleared by its alarm reset or power cycle).
            self.lift_feedback.rebase();
        }
        let obs = Observations {
            axis_error: inputs.axis_error,
            wheel_link_error: self.wheel_link_error(tick.before),
            amplifier_alarm: self.alarms.as_ref().and_then(|a| a.first()),
            sync_error_mm: self.lift_mm[0] - self.lift_mm[1],
            lift_encoder_mismatch: self.lift_feedback.mismatch(),
            overrun,
            operator: restart.operator,
            axis_disarmed: self.time_arming(now_s, tick.before, inputs.armed),
            wheel_feedback_stale: self.wheel_feedback_stale(now_s),
            lift_encoder_stale: self
                .lift_watch
                .stale(now_s)
                .map(|(carrier, fault, for_s)| (carrier, fault, for_s, limit_s)),
            amplifier_silent: self.amplifier_silent(now_s),
            reset_now: restart.reset_now,
        };
        let out = self.safety.update(now_s, &obs, self.requested);
        if out.state == StopState::Running && tick.before != StopState::Running {
            // Enabled: the wheel loops start from rest, every axis is armed afresh.
            self.wheels = self.wheels_at_rest;
            self.arming = [ArmSlot::default(); WHEELS];
        }
        if out.state == StopState::Running {
            for (slot, a) in self.arming.iter_mut().zip(inputs.armed) {
                slot.armed_since_enable |= a;
            }
        }
        out
    }

    /// The first board (in config order) whose ASCII link counted new errors since the last
    /// cycle, as `(its first node, errors so far)`, reported only while the machine runs; the
    /// count is taken in every state, so errors while stopped are counted, never acted on.
    fn wheel_link_error(&mut self, before: StopState) -> Option<(u8, u64)> {
        let health = self.wheel_link.as_ref()?;
        let mut first = None;
        for (seen, (nodes, board)) in self.wheel_link_seen.iter_mut().zip(health.boards()) {
            let errors = board.errors();
            if errors > *seen && first.is_none() {
                first = nodes.first().map(|n| (n.get(), errors));
            }
            *seen = errors;
        }
        first.filter(|_| before == StopState::Running)
    }

    /// The amplifier whose newest status answer is the oldest, when that is beyond the limit:
    /// `(station, age s, limit s)`; one never answered since the machine started is timed from
    /// then.
    fn amplifier_silent(&self, now_s: f64) -> Option<(u8, f64, f64)> {
        let alarms = self.alarms.as_ref()?;
        let (station, age_s) = alarms.stalest(now_s, self.started_s);
        let limit_s = self.params.amplifier_status_limit_s;
        (age_s > limit_s).then_some((station, age_s, limit_s))
    }

    /// The axis whose encoder estimates are the stalest beyond the limit while its heartbeats
    /// arrive: `(node, estimate age s, heartbeat age s, limit s)`; never with velocity
    /// setpoints.
    fn wheel_feedback_stale(&self, now_s: f64) -> Option<(u8, f64, f64, f64)> {
        let watch = self.feedback?;
        let mut worst: Option<(u8, f64, f64, f64)> = None;
        for node in self.nodes {
            let mirror = self.od.mirror(node);
            let estimate_s = mirror.encoder_estimates.map(|e| e.at.as_secs_f64());
            let heartbeat_s = mirror.heartbeat.map(|h| h.at.as_secs_f64());
            if let Some((age_s, hb_age_s)) = watch.stale(now_s, estimate_s, heartbeat_s)
                && worst.is_none_or(|(_, a, _, _)| age_s > a)
            {
                worst = Some((node.get(), age_s, hb_age_s, watch.limit_s()));
            }
        }
        worst
    }
}
