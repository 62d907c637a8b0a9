//! One lift carrier: the identified command-to-angle model ([`LiftPlant`]) and the mechanics it
//! is realised around ([`LiftMechanics`]): a PMSM turning a ball screw that raises a pallet carrier
//! with its load.
//!
//! The paper identified each carrier from command volts to motor angle, `1 / (j_n s^2 + b_n s)`
//! (J_n = 0.0073969, B_n = 0.43571, 95.32 % fit). Those are not SI inertia and friction: the
//! amplifier ran in speed control (analog VC input), so `1 / b_n` is its speed per command volt
//! and `j_n / b_n` (17 ms) the time constant of its speed response. The mock amplifier
//! (`sim::mrj4::servo`) realises the model with a model-following speed loop around these
//! mechanics; the mechanics are SI physics:
//!
//! `J_total w' = T_motor - T_gravity - T_friction(w) - B_v w + F_ext r`, with
//! `r = lead / 2 pi` (m of travel per rad), `J_total = J_motor + J_screw + (m_carrier + m_load) r^2`,
//! `T_gravity = (m_carrier + m_load) g r`, and dry friction (Coulomb, breakaway and Stribeck
//! curve) `T_c0 + (1/eta - 1) T_gravity` (the screw's efficiency loss grows with the axial load;
//! docs/control.md §A, eta about 0.9). The carrier stops hard at both ends of its stroke.
//!
//! Backlash between the nut and the carrier is lost motion: the carrier rests on the nut's lower
//! flank while its weight exceeds the upward force on it, on the upper flank otherwise, and its
//! height is the nut's minus (or plus) half the backlash. In this vertical lift gravity keeps it
//! on one flank in every experiment, so the backlash shows as a constant offset.

use std::f64::consts::TAU;

use super::{DryFriction, Encoder, GRAVITY_M_S2, Rotor};

/// The paper's identified lift model, J_n in V s^2/rad (docs/control.md §4, Table 5).
pub const PAPER_LIFT_J_N: f64 = 0.0073969;
/// The paper's identified lift model, B_n in V s/rad (docs/control.md §4, Table 5).
pub const PAPER_LIFT_B_N: f64 = 0.43571;

/// The simulation's effects on one lift carrier: what makes the true machine differ from the
/// identified model. [`LiftEffects::none`] is the exact model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftEffects {
    /// No-load Coulomb friction of the screw, nut, guides and seals at the motor, N m.
    pub friction_nm: f64,
    /// Whether the screw's efficiency loss `(1/eta - 1) T_gravity` adds to the Coulomb friction.
    pub load_friction: bool,
    /// Breakaway over Coulomb friction (1 = no stiction beyond Coulomb; Stribeck curve above 1).
    pub static_friction_ratio: f64,
    /// Stribeck speed of the carrier, mm/s (how fast friction falls from breakaway to Coulomb).
    pub stribeck_speed_mm_s: f64,
    /// Viscous friction at the motor, N m s/rad.
    pub viscous_nm_s_rad: f64,
    /// Backlash between nut and carrier, mm.
    pub backlash_mm: f64,
    /// Offset on the analog command at the amplifier's input, V.
    pub command_offset_v: f64,
    /// Gaussian noise on the analog command at the amplifier's input (standard deviation), V.
    pub command_noise_v: f64,
    /// Resolution of the command voltage (the controller's DAC step), V; 0 = continuous.
    pub command_resolution_v: f64,
    /// The load the amplifier's speed loop was tuned for (its load-inertia estimate), kg; `None`:
    /// tuned for the load it carries (its inertia estimate is exact).
    pub speed_loop_tuned_for_kg: Option<f64>,
    /// Seed of the command noise.
    pub seed: u64,
}

impl LiftEffects {
    /// No effects: the plant is exactly the identified model.
    pub const fn none() -> Self {
        Self {
            friction_nm: 0.0,
            load_friction: false,
            static_friction_ratio: 1.0,
            stribeck_speed_mm_s: 1.0,
            viscous_nm_s_rad: 0.0,
            backlash_mm: 0.0,
            command_offset_v: 0.0,
            command_noise_v: 0.0,
            command_resolution_v: 0.0,
            speed_loop_tuned_for_kg: None,
            seed: 0,
        }
    }
}

impl Default for LiftEffects {
    fn default() -> Self {
        Self::none()
    }
}

/// One carrier as the simulation builds it: the identified command-to-angle model the amplifier
/// realises, the physical parts around it, the load, and the effects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftPlant {
    /// Identified inertia term, V s^2/rad (the paper: 0.0073969).
    pub j_n: f64,
    /// Identified damping term, V s/rad (the paper: 0.43571): 1 / b_n is the speed per volt.
    pub b_n: f64,
    /// Inertia of the ball screw and coupling at the motor, kg m^2.
    pub screw_inertia_kgm2: f64,
    /// Mass of the carrier itself (forks and nut block), kg.
    pub carrier_mass_kg: f64,
    /// Load on the carrier, kg.
    pub load_kg: f64,
    /// Ball-screw lead, mm of travel per motor revolution (docs/control.md §A: 5 mm).
    pub lead_mm: f64,
    /// Ball-screw efficiency (docs/control.md §A: about 0.9).
    pub efficiency: f64,
    /// Stroke, mm (HR200: 100 mm).
    pub stroke_mm: f64,
    /// The amplifier's speed loop gain Pr. PB09 VG2, rad/s ([`LiftPlant::DEFAULT_SPEED_LOOP_GAIN_RAD_S`]):
    /// its speed loop responds at `VG2 / (1 + load to motor inertia ratio)` (docs/mrj4.md §5
    /// "Speed loop gain"), so the carrier, its load and the screw slow it; the command still
    /// follows the identified model. `None`: the speed loop is the identified speed response
    /// itself, `1 / tau = b_n / j_n` at the amplifier's inertia estimate (command and feedback
    /// alike, a soft loop that lets the carriers stick and hunt at a hold).
    pub speed_loop_gain_rad_s: Option<f64>,
    /// The effects on this carrier.
    pub effects: LiftEffects,
}

impl LiftPlant {
    /// Default inertia of an HR200-size ball screw (16 mm x 300 mm steel) and coupling, kg m^2
    /// \[A\]: `pi rho L d^4 / 32` = 3.0e-5 for the screw, the coupling included in the round figure.
    pub const DEFAULT_SCREW_INERTIA_KGM2: f64 = 3.5e-5;
    /// Default mass of a carrier (cast-iron fork arm and nut block), kg \[A\]: the paper gives none.
    pub const DEFAULT_CARRIER_MASS_KG: f64 = 12.0;
    /// Default speed loop gain of the amplifier, Pr. PB09 VG2, rad/s \[A\]: the parameter's
    /// initial value, 823 rad/s (general knowledge of the MR-J4-A manual, not on a page read;
    /// docs/mrj4.md §5 "Speed loop gain"). With the HG-KR73 and an empty carrier (inertia ratio
    /// 0.34) the speed loop responds at 615 rad/s, with 140 kg (1.04) at 403 rad/s.
    pub const DEFAULT_SPEED_LOOP_GAIN_RAD_S: f64 = 823.0;

    /// The paper's model (`PAPER_LIFT_J_N`, `PAPER_LIFT_B_N`) with `load_kg`, no effects.
    pub fn paper(load_kg: f64) -> Self {
        Self::identified(PAPER_LIFT_J_N, PAPER_LIFT_B_N, load_kg)
    }

    /// The model `1 / (j_n s^2 + b_n s)` with `load_kg`, the default parts, no effects.
    pub fn identified(j_n: f64, b_n: f64, load_kg: f64) -> Self {
        Self {
            j_n,
            b_n,
            screw_inertia_kgm2: Self::DEFAULT_SCREW_INERTIA_KGM2,
            carrier_mass_kg: Self::DEFAULT_CARRIER_MASS_KG,
            load_kg,
            lead_mm: 5.0,
            efficiency: 0.9,
            stroke_mm: 100.0,
            speed_loop_gain_rad_s: Some(Self::DEFAULT_SPEED_LOOP_GAIN_RAD_S),
            effects: LiftEffects::none(),
        }
    }

    /// The speed the amplifier commands per volt, rad/s/V (`1 / b_n`).
    pub fn speed_per_volt_rad_s(&self) -> f64 {
        1.0 / self.b_n
    }

    /// The time constant of the amplifier's speed response, s (`j_n / b_n`).
    pub fn response_time_constant_s(&self) -> f64 {
        self.j_n / self.b_n
    }

    /// The mechanics for a motor of rotor inertia `rotor_inertia_kgm2` and an encoder `encoder`.
    pub fn mechanics(&self, rotor_inertia_kgm2: f64, encoder: Encoder) -> LiftMechanicsParams {
        let e = &self.effects;
        let r_m = self.lead_mm * 1e-3 / TAU;
        LiftMechanicsParams {
            motor_side_inertia_kgm2: rotor_inertia_kgm2 + self.screw_inertia_kgm2,
            carrier_mass_kg: self.carrier_mass_kg,
            load_kg: self.load_kg,
            lead_mm: self.lead_mm,
            efficiency: self.efficiency,
            stroke_mm: self.stroke_mm,
            friction_nm: e.friction_nm,
            load_friction: e.load_friction,
            static_friction_ratio: e.static_friction_ratio,
            stribeck_speed_rad_s: e.stribeck_speed_mm_s * 1e-3 / r_m,
            viscous_nm_s_rad: e.viscous_nm_s_rad,
            backlash_mm: e.backlash_mm,
            encoder,
        }
    }
}

/// The physical parameters of one lift carrier drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftMechanicsParams {
    /// Motor rotor, brake, coupling and screw inertia at the motor, kg m^2.
    pub motor_side_inertia_kgm2: f64,
    /// Mass of the carrier itself, kg.
    pub carrier_mass_kg: f64,
    /// Load mass on this carrier, kg.
    pub load_kg: f64,
    /// Ball-screw lead, mm per motor revolution.
    pub lead_mm: f64,
    /// Ball-screw efficiency.
    pub efficiency: f64,
    /// Stroke, mm.
    pub stroke_mm: f64,
    /// No-load Coulomb friction at the motor, N m.
    pub friction_nm: f64,
    /// Whether the screw's efficiency loss adds to the Coulomb friction.
    pub load_friction: bool,
    /// Breakaway over Coulomb friction.
    pub static_friction_ratio: f64,
    /// Stribeck speed at the motor, rad/s.
    pub stribeck_speed_rad_s: f64,
    /// Viscous friction at the motor, N m s/rad.
    pub viscous_nm_s_rad: f64,
    /// Backlash between nut and carrier, mm.
    pub backlash_mm: f64,
    /// The motor encoder.
    pub encoder: Encoder,
}

impl LiftMechanicsParams {
    /// Travel per motor angle, m/rad (`lead / 2 pi`).
    pub fn screw_radius_m(&self) -> f64 {
        self.lead_mm * 1e-3 / TAU
    }

    /// The mass hanging on the screw (carrier and load), kg.
    pub fn moving_mass_kg(&self) -> f64 {
        self.carrier_mass_kg + self.load_kg
    }

    /// Gravity torque of carrier and load at the motor, N m (`m g lead / 2 pi`, before losses).
    pub fn gravity_torque_nm(&self) -> f64 {
        self.moving_mass_kg() * GRAVITY_M_S2 * self.screw_radius_m()
    }

    /// Total Coulomb friction at the motor with the load on, N m.
    pub fn coulomb_friction_nm(&self) -> f64 {
        let loss = if self.load_friction {
            (1.0 / self.efficiency - 1.0) * self.gravity_torque_nm()
        } else {
            0.0
        };
        self.friction_nm + loss
    }

    /// Inertia seen by the motor with the carrier and its load, kg m^2.
    pub fn total_inertia_kgm2(&self) -> f64 {
        let r = self.screw_radius_m();
        self.motor_side_inertia_kgm2 + self.moving_mass_kg() * r * r
    }

    /// Motor angle (rad) for a carrier height (mm).
    pub fn angle_rad_for_mm(&self, height_mm: f64) -> f64 {
        height_mm / self.lead_mm * TAU
    }

    /// The dry friction of the shaft.
    pub fn dry_friction(&self) -> DryFriction {
        DryFriction::stribeck(
            self.coulomb_friction_nm(),
            self.static_friction_ratio,
            self.stribeck_speed_rad_s,
        )
    }
}

/// One carrier with its state; the motor torque is the input of each step.
#[derive(Debug, Clone, PartialEq)]
pub struct LiftMechanics {
    params: LiftMechanicsParams,
    rotor: Rotor,
    external_force_n: f64,
    torque_nm: f64,
}

impl LiftMechanics {
    /// A carrier resting at `height_mm` (clamped into the stroke).
    pub fn new(params: LiftMechanicsParams, height_mm: f64) -> Self {
        let mut rotor = Rotor::new(
            params.total_inertia_kgm2(),
            params.viscous_nm_s_rad,
            params.dry_friction(),
        );
        rotor.angle_rad = params.angle_rad_for_mm(height_mm.clamp(0.0, params.stroke_mm));
        Self {
            params,
            rotor,
            external_force_n: 0.0,
            torque_nm: 0.0,
        }
    }

    /// The parameters this carrier was built with.
    pub fn params(&self) -> &LiftMechanicsParams {
        &self.params
    }

    /// Hold an upward force on the carrier from outside (the pallet spanning both carriers), N.
    pub fn set_external_force_n(&mut self, force_n: f64) {
        self.external_force_n = if force_n.is_finite() { force_n } else { 0.0 };
    }

    /// The upward force from outside, N.
    pub fn external_force_n(&self) -> f64 {
        self.external_force_n
    }

    /// Advance by `dt_s` with the motor torque `torque_nm` held.
    #[inline]
    pub fn step(&mut self, dt_s: f64, torque_nm: f64) {
        self.torque_nm = torque_nm;
        let p = &self.params;
        let load = -p.gravity_torque_nm() + self.external_force_n * p.screw_radius_m();
        self.rotor.step(dt_s, torque_nm, load);
        let top = p.angle_rad_for_mm(p.stroke_mm);
        if self.rotor.angle_rad < 0.0 || self.rotor.angle_rad > top {
            // Hard end stop: inelastic.
            self.rotor.angle_rad = self.rotor.angle_rad.clamp(0.0, top);
            self.rotor.speed_rad_s = 0.0;
        }
    }

    /// Hold the shaft still for this step (an engaged brake): no motion, no torque.
    #[inline]
    pub fn hold(&mut self) {
        self.torque_nm = 0.0;
        self.rotor.speed_rad_s = 0.0;
    }

    /// The torque that holds the carrier still: gravity less the upward force, N m.
    pub fn holding_torque_nm(&self) -> f64 {
        self.params.gravity_torque_nm() - self.external_force_n * self.params.screw_radius_m()
    }

    /// The motor torque of the last step, N m.
    pub fn torque_nm(&self) -> f64 {
        self.torque_nm
    }

    /// Motor angle, rad (0 = bottom of the stroke).
    pub fn angle_rad(&self) -> f64 {
        self.rotor.angle_rad
    }

    /// Motor speed, rad/s.
    pub fn speed_rad_s(&self) -> f64 {
        self.rotor.speed_rad_s
    }

    /// The nut's height (the motor angle as travel), mm.
    pub fn nut_height_mm(&self) -> f64 {
        self.rotor.angle_rad / TAU * self.params.lead_mm
    }

    /// Carrier height, mm: the nut's, less half the backlash while the carrier rests on the nut.
    pub fn height_mm(&self) -> f64 {
        let weight_n = self.params.moving_mass_kg() * GRAVITY_M_S2;
        let flank = if self.external_force_n > weight_n {
            -1.0
        } else {
            1.0
        };
        self.nut_height_mm() - 0.5 * self.params.backlash_mm * flank
    }

    /// Carrier speed, mm/s.
    pub fn speed_mm_s(&self) -> f64 {
        self.rotor.speed_rad_s / TAU * self.params.lead_mm
    }

    /// Encoder reading, counts.
    pub fn encoder_counts(&self) -> i64 {
        self.params.encoder.counts(self.rotor.angle_rad)
    }
}

/// The pallet spanning both carriers: a spring (and damper) between their heights, acting while one
/// load sits across both. The stiffness may be negative: a pallet resting on two forks tilts, and
/// its load's weight moves toward the lower carrier.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PalletCoupling {
    /// Stiffness of the pallet against a height difference of its two supports, N/mm.
    pub stiffness_n_per_mm: f64,
    /// Damping of the pallet, N s/mm.
    pub damping_n_s_per_mm: f64,
}

impl PalletCoupling {
    /// The upward forces on the master and the slave carrier (N) for their heights and speeds:
    /// the higher carrier is pulled down, the lower one up.
    #[inline]
    pub fn forces_n(&self, height_mm: [f64; 2], speed_mm_s: [f64; 2]) -> [f64; 2] {
        let f = self.stiffness_n_per_mm * (height_mm[0] - height_mm[1])
            + self.damping_n_s_per_mm * (speed_mm_s[0] - speed_mm_s[1]);
        [-f, f]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mech(load_kg: f64, effects: LiftEffects) -> LiftMechanicsParams {
        let mut p = LiftPlant::paper(load_kg);
        p.effects = effects;
        p.mechanics(1.26e-4, Encoder::HG_KR_22BIT)
    }

    #[test]
    fn gravity_of_140_kg_is_about_1_2_nm_with_losses() {
        // docs/control.md §A: 140 kg on the 5 mm lead, eta 0.9: about 1.2 N m (the carrier
        // itself adds its own 12 kg).
        let e = LiftEffects {
            load_friction: true,
            ..LiftEffects::none()
        };
        let mut p = mech(140.0, e);
        p.carrier_mass_kg = 0.0;
        let lifting = p.gravity_torque_nm() + p.coulomb_friction_nm();
        assert!((lifting - 1.2).abs() < 0.05, "{lifting}");
    }

    #[test]
    fn the_load_adds_inertia_through_the_screw() {
        let p0 = mech(0.0, LiftEffects::none());
        let p1 = mech(140.0, LiftEffects::none());
        let r = 5e-3 / TAU;
        assert!((p1.total_inertia_kgm2() - p0.total_inertia_kgm2() - 140.0 * r * r).abs() < 1e-15);
        // 1.26e-4 (rotor) + 3.5e-5 (screw) + 12 kg carrier: 1.7e-4 kg m^2.
        assert!((p0.total_inertia_kgm2() - 1.7e-4).abs() < 2e-6);
    }

    #[test]
    fn an_unheld_load_sinks_to_the_bottom_and_stops_there() {
        let mut c = LiftMechanics::new(mech(100.0, LiftEffects::none()), 1.0);
        for _ in 0..100_000 {
            c.step(1e-4, 0.0);
        }
        assert_eq!(c.height_mm(), 0.0);
        assert_eq!(c.speed_rad_s(), 0.0);
    }

    #[test]
    fn the_holding_torque_holds() {
        let mut c = LiftMechanics::new(mech(60.0, LiftEffects::none()), 50.0);
        let t = c.holding_torque_nm();
        for _ in 0..10_000 {
            c.step(1e-4, t);
        }
        assert!((c.height_mm() - 50.0).abs() < 1e-9, "{}", c.height_mm());
    }

    #[test]
    fn backlash_is_an_offset_while_the_weight_rests_on_the_nut() {
        let e = LiftEffects {
            backlash_mm: 0.02,
            ..LiftEffects::none()
        };
        let mut c = LiftMechanics::new(mech(0.0, e), 50.0);
        assert!((c.nut_height_mm() - c.height_mm() - 0.01).abs() < 1e-12);
        // Pulled up harder than its weight (12 kg), it moves to the upper flank.
        c.set_external_force_n(200.0);
        assert!((c.height_mm() - c.nut_height_mm() - 0.01).abs() < 1e-12);
    }

    #[test]
    fn the_pallet_pulls_the_carriers_together() {
        let p = PalletCoupling {
            stiffness_n_per_mm: 100.0,
            damping_n_s_per_mm: 0.0,
        };
        let f = p.forces_n([50.1, 50.0], [0.0, 0.0]);
        assert!(
            (f[0] + 10.0).abs() < 1e-9 && (f[1] - 10.0).abs() < 1e-9,
            "{f:?}"
        );
    }
}
