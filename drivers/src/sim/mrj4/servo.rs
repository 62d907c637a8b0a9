//! The mock amplifier's servo: control loops in the mode PA01 selects, around the shared lift
//! mechanics ([`crate::sim::physics::LiftMechanics`]), with the supervision that raises alarms.
//!
//! How the amplifier realises the paper's identified lift model (docs/control.md §4): the paper's
//! controller commanded the MR-J4 with an analog voltage and identified `1 / (j_n s^2 + b_n s)`
//! from volts to motor angle, i.e. `(1 / b_n) / (s (tau s + 1))` with `tau = j_n / b_n` = 17 ms:
//! a speed command of `1 / b_n` rad/s per volt and a first-order speed response. That is the
//! amplifier in **speed control** (VC input, ST1 on): PC12 (VCM) sets the speed at full-scale VC,
//! so `b_n = full scale / VCM`, and the speed loop's response is `tau`. The mock's speed loop is
//! model following (Mitsubishi's "model adaptive control"): a reference model `1 / (tau s + 1)` of
//! the speed command gives the model speed and acceleration, the torque is the acceleration times
//! the amplifier's inertia estimate plus a PI on the model speed error (proportional gain the
//! speed loop gain VG2 times the rotor inertia, so the loop responds at `VG2 / (1 + load to motor
//! inertia ratio)`, docs/mrj4.md §5 "Speed loop gain"; `1 / tau` when the plant has no VG2;
//! integral corner a quarter of the response), limited to the motor's maximum torque. With the
//! inertia estimate right and nothing but gravity on the carrier (held by the integrator), the
//! motor follows the model exactly, so volts to angle is `1 / (j_n s^2 + b_n s)` whatever the
//! load; friction, a wrong inertia estimate, the torque limit and the pallet are what make the
//! true machine differ.
//!
//! - speed mode: VC volts → speed command (`[mrj4.analog]` full scale, PC12, PC37 offset; ST1
//!   forward / ST2 reverse) → the speed loop above;
//! - torque mode: TC volts → torque (max torque at `torque_command_full_scale_v`, PC13, PC38
//!   offset; RS1/RS2 select the direction, docs/mrj4.md §5 \[C\]) straight onto the mechanics;
//! - position mode: command pulses × CMX/CDV → position command in encoder pulses, a P position
//!   loop → speed command → the speed loop; droop = command − feedback.
//!
//! While the base circuit is off (servo off, alarm) the motor's brake holds the shaft
//! (`[mrj4.motor] has_brake`, the HG-KR73(B) of the paper).
//!
//! The analog input sees the effects of the plant ([`LiftEffects`]: the controller's DAC step, an
//! offset and Gaussian noise). Supervision: droop beyond PC43 → AL.52; the electronic thermal
//! ([`super::overload`]) → AL.50 / AL.51; speed above the maximum → AL.31; command pulse rate above
//! the input filter → AL.35; at a stroke end (LSP/LSN off) the drive refuses motion toward it
//! (speed-commanded modes: it stops and holds; torque mode: no torque toward it) and shows
//! warning AL.99. The loop gains are the mock's own tuning, not amplifier facts
//! ([`ServoTuning`]).

use std::f64::consts::TAU;

use drivebus_protocol::mrj4::alarm::AlarmNo;

use super::overload::ElectronicThermal;
use crate::mrj4::settings::{ControlMode, Mrj4Settings};
use crate::sim::physics::{Encoder, GaussianNoise, LiftEffects, LiftMechanics, LiftPlant};

/// Gains of the mock's loops (a plausible MR-J4 tuning, not manual values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoTuning {
    /// Speed loop gain (Pr. PB09 VG2), rad/s; `None`: the plant's
    /// ([`LiftPlant::speed_loop_gain_rad_s`], by default VG2's initial value).
    pub speed_loop_gain_rad_s: Option<f64>,
    /// Speed loop integral corner as a fraction of the loop's response as the amplifier reckons
    /// it (`VG2 / (1 + its inertia ratio estimate)`): 1/4, a speed integral compensation (Pr.
    /// PB10 VIC) of `4000 / response` ms, above the manual's guideline minimum of 2000 to 3000
    /// over the response (docs/mrj4.md §5 "Speed loop gain").
    pub speed_integral_fraction: f64,
    /// Position loop gain, 1/s.
    pub position_gain_per_s: f64,
    /// The loops' sampling period, ns: the servo runs its loops and integrates the mechanics on
    /// this fixed grid whatever steps its caller takes (see [`Servo::step`]).
    pub sample_period_ns: u64,
}

impl Default for ServoTuning {
    fn default() -> Self {
        Self {
            speed_loop_gain_rad_s: None,
            speed_integral_fraction: 0.25,
            position_gain_per_s: 40.0,
            sample_period_ns: Servo::SAMPLE_PERIOD_NS,
        }
    }
}

/// What the servo sees at its inputs during one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoInputs {
    /// Base circuit on (SON, no alarm, not forced stopped).
    pub servo_on: bool,
    /// Forward stroke end closed (travel in + allowed).
    pub lsp: bool,
    /// Reverse stroke end closed (travel in − allowed).
    pub lsn: bool,
    /// ST1 (speed: forward start) / RS2 (torque: CW selection).
    pub st1: bool,
    /// ST2 (speed: reverse start) / RS1 (torque: CCW selection).
    pub st2: bool,
    /// CR: clear droop pulses.
    pub clear_droop: bool,
    /// Voltage at the analog command input (VC or TC), V.
    pub analog_v: f64,
    /// Command pulse rate at PP/NP, command pulses per second.
    pub pulse_rate_pps: f64,
    /// A speed command that overrides the analog one (JOG test operation), rad/s.
    pub speed_override_rad_s: Option<f64>,
}

/// Live parameter values the servo uses (read from the table each step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoParams {
    /// Control mode (PA01, power-on copy).
    pub mode: ControlMode,
    /// Electronic gear numerator (PA06).
    pub cmx: u32,
    /// Electronic gear denominator (PA07).
    pub cdv: u32,
    /// In-position range, command pulses (PA10).
    pub in_position_pulses: u32,
    /// Speed at full-scale VC, r/min; 0 = rated (PC12).
    pub vcm_rpm: f64,
    /// Torque at full-scale TC as a fraction of maximum (PC13).
    pub tlc_fraction: f64,
    /// VC offset, mV (PC37).
    pub vc_offset_mv: f64,
    /// TC offset, mV (PC38).
    pub tc_offset_mv: f64,
    /// Error excessive level, rev (PC43; 0 = the settings' default).
    pub error_excessive_rev: f64,
}

impl ServoParams {
    /// Speed control with VCM `vcm_rpm` (no offsets, unity gear, PC43 from the settings): how
    /// the paper used the amplifier, for callers without a parameter table (the digital twin).
    pub fn speed_mode(vcm_rpm: f64) -> Self {
        Self {
            mode: ControlMode::Speed,
            cmx: 1,
            cdv: 1,
            in_position_pulses: 100,
            vcm_rpm,
            tlc_fraction: 1.0,
            vc_offset_mv: 0.0,
            tc_offset_mv: 0.0,
            error_excessive_rev: 0.0,
        }
    }
}

/// The servo's state.
#[derive(Debug, Clone)]
pub struct Servo {
    settings: Mrj4Settings,
    tuning: ServoTuning,
    plant: LiftPlant,
    mech: LiftMechanics,
    encoder: Encoder,
    inertia_estimate_kgm2: f64,
    model_speed_rad_s: f64,
    speed_integral_nm: f64,
    command_enc: f64,
    cumulative_command_pulses: f64,
    command_rate_pps: f64,
    torque_nm: f64,
    thermal: ElectronicThermal,
    stroke_warning: bool,
    base_on: bool,
    origin_counts: i64,
    noise: GaussianNoise,
    input_v: f64,
    pending_ns: u64,
}

/// A snapshot of the servo for the status display.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoState {
    /// Motor speed, r/min.
    pub speed_rpm: f64,
    /// Feedback position, encoder pulses from power-on.
    pub feedback_pulses: i64,
    /// Droop, encoder pulses.
    pub droop_pulses: f64,
    /// Cumulative command pulses.
    pub cumulative_command_pulses: f64,
    /// Command pulse rate, pulses/s.
    pub command_rate_pps: f64,
    /// Motor torque, N m.
    pub torque_nm: f64,
    /// Torque in % of rated.
    pub torque_percent: f64,
    /// Effective load ratio: RMS torque over the display window, % of rated.
    pub effective_load_percent: f64,
    /// Peak load ratio, % of rated.
    pub peak_load_percent: f64,
    /// Accumulated overload, % of the AL.50 trip level.
    pub overload_percent: f64,
    /// Carrier height, mm.
    pub height_mm: f64,
    /// Motor angle, rad.
    pub angle_rad: f64,
    /// The voltage the amplifier reads at its analog input (after the plant's effects), V.
    pub input_v: f64,
    /// Whether the base circuit is on.
    pub base_on: bool,
    /// Whether a stroke end is active in the direction of the command.
    pub stroke_warning: bool,
}

impl Servo {
    /// The loops' default sampling period, ns (10 kHz \[A\]: a digital amplifier's speed loop
    /// is sampled; the MR-J4's own rate is not in docs/mrj4.md). The twin steps by exactly this
    /// and the simulated machine by 250 us between its 1 ms cycles, so at every controller
    /// cycle both have sampled the same instants and drawn the same analog noise: one plant
    /// whatever clock steps it.
    pub const SAMPLE_PERIOD_NS: u64 = 100_000;

    /// A servo on `plant` (the identified model with its parts, load and effects), the carrier
    /// resting at `height_mm`.
    pub fn new(settings: &Mrj4Settings, plant: &LiftPlant, height_mm: f64) -> Self {
        let encoder = Encoder {
            counts_per_rev: settings.gear.encoder_pulses_per_rev,
        };
        let mut plant = *plant;
        plant.lead_mm = settings.gear.lead_mm;
        let mech_params = plant.mechanics(settings.motor.rotor_inertia_kgm2, encoder);
        let mech = LiftMechanics::new(mech_params, height_mm);
        let inertia_estimate_kgm2 = match plant.effects.speed_loop_tuned_for_kg {
            Some(kg) => {
                let mut tuned = mech_params;
                tuned.load_kg = kg.max(0.0);
                tuned.total_inertia_kgm2()
            }
            None => mech_params.total_inertia_kgm2(),
        };
        let origin_counts = encoder.counts(mech.angle_rad());
        Self {
            settings: settings.clone(),
            tuning: ServoTuning::default(),
            noise: GaussianNoise::new(plant.effects.seed),
            plant,
            mech,
            encoder,
            inertia_estimate_kgm2,
            model_speed_rad_s: 0.0,
            speed_integral_nm: 0.0,
            command_enc: origin_counts as f64,
            cumulative_command_pulses: 0.0,
            command_rate_pps: 0.0,
            torque_nm: 0.0,
            thermal: ElectronicThermal::default(),
            stroke_warning: false,
            base_on: false,
            origin_counts,
            input_v: 0.0,
            pending_ns: 0,
        }
    }

    /// PC12 (VCM, r/min) that makes `plant`'s speed per volt at the VC full scale of `settings`:
    /// `full scale / b_n` in r/min (10 V / 0.43571 V s/rad = 22.95 rad/s = 219.2 r/min).
    pub fn vcm_rpm_for(settings: &Mrj4Settings, plant: &LiftPlant) -> f64 {
        settings.analog.speed_command_full_scale_v * plant.speed_per_volt_rad_s() * 60.0 / TAU
    }

    /// Replace the loop tuning.
    pub fn set_tuning(&mut self, tuning: ServoTuning) {
        self.tuning = tuning;
    }

    /// The plant this servo realises.
    pub fn plant(&self) -> &LiftPlant {
        &self.plant
    }

    /// The mechanics.
    pub fn mechanics(&self) -> &LiftMechanics {
        &self.mech
    }

    /// Hold an upward force on the carrier from outside (the pallet spanning both carriers), N.
    pub fn set_external_force_n(&mut self, force_n: f64) {
        self.mech.set_external_force_n(force_n);
    }

    /// The load over motor inertia ratio (what the amplifier's display shows as GD2).
    pub fn load_to_motor_inertia_ratio(&self) -> f64 {
        let p = self.mech.params();
        let rotor = self.settings.motor.rotor_inertia_kgm2.max(1e-12);
        p.total_inertia_kgm2() / rotor - 1.0
    }

    /// Start as a servo that has been holding the carrier where it is: the speed integrator
    /// carries the holding torque (the twin starts from rest under control; a mock starts from
    /// servo off and catches the load instead).
    pub fn settle_holding(&mut self) {
        self.speed_integral_nm = self.mech.holding_torque_nm();
        self.model_speed_rad_s = 0.0;
    }

    /// Feedback position in encoder pulses since power-on.
    pub fn feedback_pulses(&self) -> i64 {
        self.encoder.counts(self.mech.angle_rad()) - self.origin_counts
    }

    fn droop(&self) -> f64 {
        self.command_enc - self.encoder.counts(self.mech.angle_rad()) as f64
    }

    /// Clear the droop (CR input, or servo off in position mode: the command follows the motor).
    fn follow(&mut self) {
        self.command_enc = self.encoder.counts(self.mech.angle_rad()) as f64;
    }

    /// Advance by `dt_s`; returns an alarm the supervision raised in this step, if any. The
    /// loops run on the fixed grid of [`ServoTuning::sample_period_ns`]: a step covers the
    /// samples that fall within it and carries the remainder (under one period) to the next
    /// step, so the sampled loops, the mechanics' integration and the noise's draws do not
    /// depend on how the caller divides time.
    pub fn step(
        &mut self,
        dt_s: f64,
        inputs: &ServoInputs,
        params: &ServoParams,
    ) -> Option<AlarmNo> {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return None;
        }
        let period_ns = self.tuning.sample_period_ns.max(1);
        // Whole nanoseconds: a caller's 250 us is two samples and a remainder carried exactly.
        self.pending_ns = self.pending_ns.saturating_add((dt_s * 1e9).round() as u64);
        let n = self.pending_ns / period_ns;
        self.pending_ns %= period_ns;
        let h = period_ns as f64 * 1e-9;
        for _ in 0..n {
            if let Some(alarm) = self.substep(h, inputs, params) {
                return Some(alarm);
            }
        }
        None
    }

    /// The analog input as the amplifier reads it: the DAC step, the offset and the noise of
    /// the plant's effects.
    fn analog_input_v(&mut self, analog_v: f64) -> f64 {
        let e: LiftEffects = self.plant.effects;
        let stepped = if e.command_resolution_v > 0.0 {
            (analog_v / e.command_resolution_v).round() * e.command_resolution_v
        } else {
            analog_v
        };
        stepped + e.command_offset_v + self.noise.sample(e.command_noise_v)
    }

    /// The model-following speed loop: torque for speed command `w_cmd` over a step of `h`.
    fn speed_loop(&mut self, h: f64, w_cmd: f64, max_torque: f64) -> f64 {
        let w = self.mech.speed_rad_s();
        let tau = self.plant.response_time_constant_s();
        let decay = (-h / tau).exp();
        let model_old = self.model_speed_rad_s;
        let model_new = w_cmd + (model_old - w_cmd) * decay;
        self.model_speed_rad_s = model_new;
        let accel = (model_new - model_old) / h;
        // VG2 is the loop's gain on the motor's own inertia: with the load on, the loop responds
        // at VG2 / (1 + load to motor inertia ratio) (docs/mrj4.md §5 "Speed loop gain").
        let kp = match self
            .tuning
            .speed_loop_gain_rad_s
            .or(self.plant.speed_loop_gain_rad_s)
        {
            Some(vg2) => self.settings.motor.rotor_inertia_kgm2 * vg2,
            None => self.inertia_estimate_kgm2 / tau,
        };
        let response = kp / self.inertia_estimate_kgm2.max(1e-12);
        let ki = kp * response * self.tuning.speed_integral_fraction;
        let err = model_old - w;
        let unclamped =
            self.inertia_estimate_kgm2 * accel + kp * err + self.speed_integral_nm + ki * err * h;
        if unclamped.abs() < max_torque {
            self.speed_integral_nm += ki * err * h;
        }
        unclamped
    }

    fn substep(&mut self, h: f64, inputs: &ServoInputs, p: &ServoParams) -> Option<AlarmNo> {
        let max_torque = self.settings.motor.max_torque_nm();
        let gear = f64::from(p.cmx.max(1)) / f64::from(p.cdv.max(1));
        self.base_on = inputs.servo_on;
        self.command_rate_pps = if p.mode == ControlMode::Position {
            inputs.pulse_rate_pps
        } else {
            0.0
        };

        // Over-frequency (AL.35) in position mode, docs/mrj4.md §4.
        if p.mode == ControlMode::Position
            && inputs.pulse_rate_pps.abs() > self.settings.pulse_input.max_rate_pps()
        {
            return Some(AlarmNo(0x35));
        }

        self.input_v = self.analog_input_v(inputs.analog_v);
        self.stroke_warning = false;
        let mut torque = 0.0;
        if self.base_on {
            let speed_cmd = match (p.mode, inputs.speed_override_rad_s) {
                (_, Some(w_cmd)) => Some(w_cmd),
                (ControlMode::Speed, None) => {
                    let a = &self.settings.analog;
                    let full_rpm = if p.vcm_rpm > 0.0 {
                        p.vcm_rpm
                    } else {
                        a.speed_at_full_scale_rpm
                    };
                    let v = self.input_v + p.vc_offset_mv * 1e-3;
                    let rpm = v / a.speed_command_full_scale_v * full_rpm;
                    // ST1 forward, ST2 reverse; both or none: zero speed (docs/mrj4.md §3.5, §6.3 [A]).
                    let dir = match (inputs.st1, inputs.st2) {
                        (true, false) => 1.0,
                        (false, true) => -1.0,
                        _ => 0.0,
                    };
                    Some(dir * rpm * TAU / 60.0)
                }
                (ControlMode::Position, None) => {
                    if inputs.clear_droop {
                        self.follow();
                    } else {
                        let dpulses = inputs.pulse_rate_pps * h;
                        self.cumulative_command_pulses += dpulses;
                        self.command_enc += dpulses * gear;
                    }
                    let droop_rad = self.droop() / f64::from(self.encoder.counts_per_rev) * TAU;
                    Some(self.tuning.position_gain_per_s * droop_rad)
                }
                (ControlMode::Torque, None) => None,
            };
            // At an open stroke end the amplifier stops and holds (servo lock): no speed toward
            // it (docs/mrj4.md §6.3 [A]).
            let speed_cmd = speed_cmd.map(|w_cmd| {
                let blocked = (w_cmd > 0.0 && !inputs.lsp) || (w_cmd < 0.0 && !inputs.lsn);
                self.stroke_warning = blocked;
                if blocked { 0.0 } else { w_cmd }
            });
            torque = match speed_cmd {
                Some(w_cmd) => self.speed_loop(h, w_cmd, max_torque),
                None => {
                    self.model_speed_rad_s = self.mech.speed_rad_s();
                    let v = self.input_v + p.tc_offset_mv * 1e-3;
                    // RS1 (bit 12, our st2): +V → CCW (forward); RS2 (bit 11, our st1): +V → CW (docs/mrj4.md §5 [C]).
                    let dir = match (inputs.st2, inputs.st1) {
                        (true, false) => 1.0,
                        (false, true) => -1.0,
                        _ => 0.0,
                    };
                    dir * v / self.settings.analog.torque_command_full_scale_v
                        * max_torque
                        * p.tlc_fraction
                }
            };
        } else {
            self.speed_integral_nm = 0.0;
            self.model_speed_rad_s = self.mech.speed_rad_s();
            if p.mode == ControlMode::Position {
                self.follow();
            }
        }
        torque = torque.clamp(-max_torque, max_torque);
        // Stroke ends in torque control: no torque toward an open limit (docs/mrj4.md §6.3 [A]).
        if p.mode == ControlMode::Torque && inputs.speed_override_rad_s.is_none() {
            self.stroke_warning = false;
            if (torque > 0.0 && !inputs.lsp) || (torque < 0.0 && !inputs.lsn) {
                self.stroke_warning = true;
                torque = 0.0;
            }
        }
        self.torque_nm = torque;
        if !self.base_on && self.settings.motor.has_brake {
            // Base circuit off: the electromagnetic brake holds the shaft.
            self.mech.hold();
        } else {
            self.mech.step(h, torque);
        }

        let speed_rpm = self.mech.speed_rad_s() * 60.0 / TAU;
        let m = &self.settings.motor;
        if let Some(alarm) = self.thermal.step(
            h,
            torque,
            speed_rpm,
            m.rated_torque_nm,
            max_torque,
            &self.settings.alarms,
        ) {
            return Some(alarm);
        }
        if speed_rpm.abs() > m.max_speed_rpm {
            return Some(AlarmNo(0x31));
        }
        if p.mode == ControlMode::Position && self.base_on {
            let level_rev = if p.error_excessive_rev > 0.0 {
                p.error_excessive_rev
            } else {
                self.settings.position_loop.error_excessive_rev
            };
            if self.droop().abs() > level_rev * f64::from(self.encoder.counts_per_rev) {
                return Some(AlarmNo(0x52));
            }
        }
        None
    }

    /// Whether the droop is within the in-position range (PA10, command pulses).
    pub fn in_position(&self, params: &ServoParams) -> bool {
        let gear = f64::from(params.cmx.max(1)) / f64::from(params.cdv.max(1));
        self.droop().abs() / gear <= f64::from(params.in_position_pulses)
    }

    /// Cooling for a thermal alarm: whether the accumulated overload is low enough for a reset.
    pub fn cooled_down(&self) -> bool {
        self.thermal.cooled_down(&self.settings.alarms)
    }

    /// Let the motor cool (used by a simulated power cycle).
    pub fn reset_thermal(&mut self) {
        self.thermal.reset();
    }

    /// Reset the cumulative command pulses.
    pub fn clear_cumulative_command_pulses(&mut self) {
        self.cumulative_command_pulses = 0.0;
    }

    /// Set the feedback origin to the current position (clears cumulative feedback pulses).
    pub fn clear_feedback_origin(&mut self) {
        self.origin_counts = self.encoder.counts(self.mech.angle_rad());
    }

    /// Move the position command by `encoder_pulses` (test-mode positioning).
    pub fn add_command_encoder_pulses(&mut self, encoder_pulses: f64) {
        self.command_enc += encoder_pulses;
    }

    /// A snapshot for the status display.
    pub fn state(&self) -> ServoState {
        let rated = self.settings.motor.rated_torque_nm;
        ServoState {
            speed_rpm: self.mech.speed_rad_s() * 60.0 / TAU,
            feedback_pulses: self.feedback_pulses(),
            droop_pulses: self.droop(),
            cumulative_command_pulses: self.cumulative_command_pulses,
            command_rate_pps: self.command_rate_pps,
            torque_nm: self.torque_nm,
            torque_percent: self.torque_nm / rated * 100.0,
            effective_load_percent: self.thermal.effective_load_percent(),
            peak_load_percent: self.thermal.peak_load_percent(),
            overload_percent: self.thermal.accumulated_percent(),
            height_mm: self.mech.height_mm(),
            angle_rad: self.mech.angle_rad(),
            input_v: self.input_v,
            base_on: self.base_on,
            stroke_warning: self.stroke_warning,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(mode: ControlMode) -> ServoParams {
        ServoParams {
            mode,
            cmx: 1,
            cdv: 1,
            in_position_pulses: 100,
            vcm_rpm: 0.0,
            tlc_fraction: 1.0,
            vc_offset_mv: 0.0,
            tc_offset_mv: 0.0,
            error_excessive_rev: 3.0,
        }
    }

    fn servo(load_kg: f64) -> Servo {
        servo_at(load_kg, 50.0)
    }

    fn servo_at(load_kg: f64, height_mm: f64) -> Servo {
        let s = Mrj4Settings::default();
        Servo::new(&s, &LiftPlant::paper(load_kg), height_mm)
    }

    fn on() -> ServoInputs {
        ServoInputs {
            servo_on: true,
            lsp: true,
            lsn: true,
            ..ServoInputs::default()
        }
    }

    #[test]
    fn speed_mode_follows_the_analog_command() {
        let mut sv = servo(50.0);
        // 0.5 V of 10 V full scale = 150 r/min forward.
        let inputs = ServoInputs {
            analog_v: 0.5,
            st1: true,
            ..on()
        };
        for _ in 0..1000 {
            assert_eq!(sv.step(1e-3, &inputs, &params(ControlMode::Speed)), None);
        }
        let rpm = sv.state().speed_rpm;
        assert!((rpm - 150.0).abs() < 1.0, "{rpm}");
    }

    #[test]
    fn volts_to_angle_is_the_identified_model_whatever_the_load() {
        // Speed mode with PC12 from b_n: a volt step from rest held by the integrator gives
        // theta(t) = (u / b) (t - tau (1 - exp(-t / tau))), the step response of 1/(j s^2 + b s).
        let s = Mrj4Settings::default();
        for load in [0.0, 140.0] {
            let plant = LiftPlant::paper(load);
            let mut sv = Servo::new(&s, &plant, 20.0);
            sv.settle_holding();
            let p = ServoParams::speed_mode(Servo::vcm_rpm_for(&s, &plant));
            let inputs = ServoInputs {
                analog_v: 2.0,
                st1: true,
                ..on()
            };
            let start = sv.mechanics().angle_rad();
            let (b, tau) = (plant.b_n, plant.response_time_constant_s());
            for k in 1..=2000 {
                assert_eq!(sv.step(1e-4, &inputs, &p), None);
                let t = f64::from(k) * 1e-4;
                let exact = 2.0 / b * (t - tau * (1.0 - (-t / tau).exp()));
                let got = sv.mechanics().angle_rad() - start;
                assert!(
                    (got - exact).abs() < 1e-4 * exact.max(1e-3),
                    "load {load}, t = {t}: {got} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn the_speed_loop_responds_at_vg2_over_one_plus_the_inertia_ratio() {
        // docs/mrj4.md §5: the loop's gain is VG2 on the rotor's inertia, so a force on the
        // carrier (integral off) makes the motor droop at F r / (J_rotor VG2) whatever the load,
        // approached with the time constant (1 + load to motor inertia ratio) / VG2.
        let s = Mrj4Settings::default();
        let vg2 = 823.0;
        for load in [0.0, 140.0] {
            let plant = LiftPlant::paper(load);
            let mut sv = Servo::new(&s, &plant, 50.0);
            sv.set_tuning(ServoTuning {
                speed_loop_gain_rad_s: Some(vg2),
                speed_integral_fraction: 0.0,
                ..ServoTuning::default()
            });
            sv.settle_holding();
            let p = ServoParams::speed_mode(Servo::vcm_rpm_for(&s, &plant));
            let inputs = ServoInputs {
                analog_v: 0.0,
                st1: true,
                ..on()
            };
            let force_n = 200.0;
            sv.set_external_force_n(force_n);
            let r_m = sv.mechanics().params().screw_radius_m();
            let droop = force_n * r_m / (s.motor.rotor_inertia_kgm2 * vg2);
            let tc_s = (1.0 + sv.load_to_motor_inertia_ratio()) / vg2;
            // Find when the speed reaches 1 - 1/e of its droop, then let it settle.
            let mut t63 = None;
            for k in 1..=1000 {
                assert_eq!(sv.step(1e-4, &inputs, &p), None);
                if t63.is_none() && sv.mechanics().speed_rad_s() >= droop * (1.0 - (-1.0f64).exp())
                {
                    t63 = Some(f64::from(k) * 1e-4);
                }
            }
            let w = sv.mechanics().speed_rad_s();
            assert!(
                (w - droop).abs() < 0.01 * droop,
                "load {load}: {w} vs {droop} rad/s"
            );
            let t63 = t63.expect("the speed reached 63 % of its droop");
            // The loop samples every 0.1 ms: within a sample and 10 %.
            assert!(
                (t63 - tc_s).abs() < 0.1 * tc_s + 1e-4,
                "load {load}: {t63} s vs {tc_s} s"
            );
        }
    }

    #[test]
    fn the_loops_sample_the_same_instants_however_the_caller_steps() {
        // The twin steps by 100 us, the simulated machine by 250 us: with effects on (noise,
        // stick-slip, the DAC step) both reach the same state at each 500 us they share.
        let s = Mrj4Settings::default();
        let mut plant = LiftPlant::paper(100.0);
        plant.effects = LiftEffects {
            friction_nm: 0.08,
            static_friction_ratio: 1.5,
            stribeck_speed_mm_s: 0.5,
            command_noise_v: 0.002,
            command_offset_v: 0.005,
            command_resolution_v: 20.0 / 4096.0,
            seed: 3,
            ..LiftEffects::none()
        };
        let p = ServoParams::speed_mode(Servo::vcm_rpm_for(&s, &plant));
        let [mut a, mut b] = [0, 1].map(|_| {
            let mut sv = Servo::new(&s, &plant, 20.0);
            sv.settle_holding();
            sv
        });
        let inputs = ServoInputs {
            analog_v: 1.3,
            st1: true,
            ..on()
        };
        for _ in 0..400 {
            for _ in 0..5 {
                assert_eq!(a.step(1e-4, &inputs, &p), None);
            }
            for _ in 0..2 {
                assert_eq!(b.step(2.5e-4, &inputs, &p), None);
            }
            assert_eq!(a.mechanics().angle_rad(), b.mechanics().angle_rad());
        }
        // Moving (1.3 V is about 3 rad/s): the samples did run.
        assert!(a.state().speed_rpm > 20.0, "{:?}", a.state());
    }

    #[test]
    fn position_mode_reaches_the_commanded_pulses_through_the_gear() {
        let mut sv = servo(50.0);
        // 10 000 command pulses per revolution.
        let p = ServoParams {
            cmx: 4_194_304,
            cdv: 10_000,
            ..params(ControlMode::Position)
        };
        let moving = ServoInputs {
            pulse_rate_pps: 5_000.0,
            ..on()
        };
        for _ in 0..2000 {
            assert_eq!(sv.step(1e-3, &moving, &p), None);
        }
        let hold = on();
        for _ in 0..2000 {
            assert_eq!(sv.step(1e-3, &hold, &p), None);
        }
        let st = sv.state();
        // 2 s at 5000 pps = 10 000 command pulses = one revolution = 5 mm.
        assert!(
            (st.cumulative_command_pulses - 10_000.0).abs() < 1e-6,
            "{st:?}"
        );
        assert!(
            (st.feedback_pulses as f64 - 4_194_304.0).abs() < 1000.0,
            "{st:?}"
        );
        assert!((st.height_mm - 55.0).abs() < 0.01, "{st:?}");
        assert!(sv.in_position(&p));
    }

    #[test]
    fn blocked_motion_raises_error_excessive() {
        let mut sv = servo(0.0);
        let p = params(ControlMode::Position);
        // LSP open: no forward torque, so the droop grows past 3 revolutions.
        let inputs = ServoInputs {
            pulse_rate_pps: 1.0e6,
            lsp: false,
            ..on()
        };
        let mut alarm = None;
        for _ in 0..20_000 {
            alarm = sv.step(1e-3, &inputs, &p);
            if alarm.is_some() {
                break;
            }
        }
        assert_eq!(alarm, Some(AlarmNo(0x52)));
        assert!(sv.state().stroke_warning);
    }

    #[test]
    fn sustained_overtorque_raises_overload() {
        let mut sv = servo_at(0.0, 0.0);
        let p = params(ControlMode::Torque);
        // Full torque (3.5 x rated) against the bottom stop: reverse torque with RS2 and +8 V,
        // at standstill: the servo-lock curve (1.2 s at 350 %) before AL.51 (3 s).
        let inputs = ServoInputs {
            analog_v: 8.0,
            st1: true,
            ..on()
        };
        let mut alarm = None;
        let mut t = 0.0;
        for _ in 0..60_000 {
            alarm = sv.step(1e-3, &inputs, &p);
            t += 1e-3;
            if alarm.is_some() {
                break;
            }
        }
        assert_eq!(alarm, Some(AlarmNo(0x50)));
        assert!(t > 1.0 && t < 1.5, "{t}");
    }

    #[test]
    fn the_torque_is_limited_to_the_motors_maximum() {
        // Speed mode against the top stop: the speed loop's integrator asks for ever more
        // torque; the motor gives at most its 8.4 N m.
        let mut sv = servo_at(140.0, 100.0);
        let p = ServoParams::speed_mode(219.0);
        let inputs = ServoInputs {
            analog_v: 5.0,
            st1: true,
            ..on()
        };
        let mut peak: f64 = 0.0;
        let mut alarm = None;
        for _ in 0..60_000 {
            alarm = sv.step(1e-4, &inputs, &p);
            peak = peak.max(sv.state().torque_nm.abs());
            if alarm.is_some() {
                break;
            }
        }
        assert!((peak - 8.4).abs() < 1e-9, "{peak}");
        assert!((sv.state().height_mm - 100.0).abs() < 1e-9);
        // Held at the maximum at standstill, the overload protection ends it.
        assert!(matches!(alarm, Some(AlarmNo(0x50 | 0x51))), "{alarm:?}");
    }

    #[test]
    fn overspeed_raises_al31() {
        // 8 V of torque on the bare carrier: 8.4 N m on 1.7e-4 kg m^2 passes 6000 r/min in
        // about 13 ms.
        let mut sv = servo(0.0);
        let inputs = ServoInputs {
            analog_v: 8.0,
            st2: true,
            ..on()
        };
        let mut alarm = None;
        for _ in 0..1000 {
            alarm = sv.step(1e-4, &inputs, &params(ControlMode::Torque));
            if alarm.is_some() {
                break;
            }
        }
        assert_eq!(alarm, Some(AlarmNo(0x31)));
    }
}
