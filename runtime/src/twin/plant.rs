//! The simulated machine's plants: the models the mock devices and the twin realise, and the
//! effects that make the simulated machine differ from them. The `[sim]` table of a config
//! (`[sim.plant.wheel]`, `[sim.plant.lift]`, `[sim.effects]`; optional in a hardware config, used
//! by `drivebus run --sim-config` and the twin) deserialises into [`SimSettings`]; every value is
//! checked at load (`forklift::config`).
//!
//! The plant tables hold the identified models of the simulated machine, each carrier and wheel
//! its own: by default the paper's models with the unit-to-unit spreads the twin has always used
//! between a true machine and the controllers' nominal model (master carrier J x1.05, B x0.95,
//! amplifier gain x1.03; slave J x0.93, B x1.08, gain x0.96, folded into volts-to-angle terms;
//! wheels J x1.10/0.95/1.05/0.92, B x0.90/1.10/1.05/0.95). The controllers keep their own nominal
//! model (`[gains]`). With `[sim.effects] enabled = false` the plants are exactly these models
//! (ident recovers them): besides the keys below, the ground's no-slip constraint between unequal
//! wheels and the drives' encoder counts and estimate filter are then off too (docs/control.md
//! §3.2). With effects on, the machine adds what a real one has. Each effect and its default:
//!
//! | key | default | what |
//! | --- | --- | --- |
//! | `lift_friction_nm` | 0.05, 0.08 | no-load Coulomb friction of each carrier's screw, nut, guides and seals at the motor, N m \[A\] |
//! | `lift_load_friction` | true | the screw's efficiency loss `(1/eta - 1) m g lead / 2 pi` (eta 0.9) adds to it |
//! | `lift_static_friction_ratio` | 1.5 | stick-slip: breakaway over Coulomb friction, falling along a Stribeck curve \[A\] |
//! | `lift_stribeck_speed_mm_s` | 0.5 | carrier speed over which friction falls from breakaway to Coulomb \[A\] |
//! | `lift_viscous_nm_s_rad` | 0.001 | viscous friction at the motor \[A\] |
//! | `lift_backlash_mm` | 0, 0 | nut-to-carrier backlash; a preloaded ball nut has none, and gravity keeps a carrier on one flank (an offset only) |
//! | `analog_offset_mv` | 5, -8 | uncompensated offset of each carrier's analog command path (DAC, cable, VC input) \[A\] |
//! | `analog_noise_mv` | 2 | Gaussian noise on the analog command at the amplifier (standard deviation) \[A\] |
//! | `analog_resolution_mv` | 4.883 | the controller's DAC step: a 12-bit output over +-10 V (the paper's myRIO) \[A\] |
//! | `speed_loop_tuned_empty` | true | the amplifiers were tuned with the carriers empty: their inertia ratio estimate (Pr. PB06) misses the load, so the command model's torque feed-forward and the speed integral corner are the empty carrier's \[A\] |
//! | `pallet_cm_height_m` | 0.25 | a load spanning both carriers (both loaded) on a pallet: its centre of mass above the forks \[A\] |
//! | `pallet_fork_spacing_m` | 0.6 | the distance between the two carriers' forks (the 850 mm chassis) \[A\] |
//! | `pallet_stiffness_n_per_mm` | 0 | an extra spring between the carriers (a pallet clamped to both); 0: resting on two forks |
//! | `pallet_damping_n_s_per_mm` | 0 | and a damper |
//! | `cycle_lateness_us` | 0.2, 0.8, 819, 2900 | the controller cycle starts late by a draw from this histogram (p50, p99, p99.9, max; the schedule's own measurement under SCHED_FIFO on this project's VM, README "The main job") |
//! | `wheel_rolling_resistance_nm` | 0.08, 0.08, 0.04, 0.04 | rolling resistance of each wheel (front wheels carry the forks' load), N m of command \[A\] |
//! | `wheel_speed_noise_rad_s` | 0.02 | noise of the drives' speed estimates \[A\] |
//! | `wheel_slip` | false | the traction model: wheels can slip against the body (off: no slip, as the paper) |
//! | `wheel_body_share` | 0.6 | with slip: the share of each wheel's identified inertia that is the body's \[A\] |
//! | `wheel_traction_nm` | 1.5 | with slip: the wheel torque at which a wheel slips, N m of command \[A\] |
//! | `wheel_slip_speed_m_s` | 0.01 | with slip: the slip speed at 76 % of the traction limit \[A\] |
//!
//! The amplifier behind each carrier (`[sim.plant.lift]`, besides `j_n`, `b_n`): its speed loop
//! gain `speed_loop_gain_rad_s` is Pr. PB09 VG2, 823 rad/s by default (the parameter's initial
//! value \[A\]); the loop responds at `VG2 / (1 + load to motor inertia ratio)`, 615 rad/s with an
//! empty carrier and 403 rad/s with 140 kg on the HG-KR73 (docs/mrj4.md §5 "Speed loop gain":
//! the manual's relation, and what the paper's identified 17 ms implies under each reading of
//! how the rig's amplifiers were set); 0 makes the loop the identified response itself
//! (59 rad/s). `carrier_mass_kg` 12 and `screw_inertia_kgm2` 3.5e-5 \[A\] complete the inertia.
//!
//! Not modelled, and why: the screw's, nut's and support bearings' axial compliance and the
//! screw's lead error act between the motor and the carrier, after the motor encoder the
//! controller reads (the paper's feedback too, docs/control.md §2), so the errors it measures see
//! them only through the forces they cause: the carrier's acceleration force (under 8 N at
//! 50 mm/s^2 and 152 kg) and an axial resonance far above the loops (the shaft alone, 16 mm
//! with a 12.7 mm root over 0.3 m, is `A E / L` ≈ 87 N/um: 120 Hz with 152 kg \[A\]). Guide and
//! seal friction are in `lift_friction_nm`.
//!
//! The pallet: resting on two forks it is statically determinate, so a height difference does not
//! strain it; it tilts, and the load's weight moves toward the lower carrier by
//! `m g h / d^2` per metre of height difference (h the load's centre of mass above the forks,
//! d the fork spacing): a negative stiffness, -1.4 N/mm for 200 kg. A clamped pallet adds
//! `pallet_stiffness_n_per_mm`.
//!
//! The run itself (`[sim]`, for `drivebus run` on the simulated machine; the twin takes its own
//! `--load` and `--seed`):
//!
//! | key | default | what |
//! | --- | --- | --- |
//! | `load_kg` | 0, 0 | the load on each carrier, master then slave, kg (`drivebus run --load` sets it) |
//! | `seed` | 7 | the seed of the effects' noise |

use drivebus_drivers::sim::physics::lift::{PAPER_LIFT_B_N, PAPER_LIFT_J_N};
use drivebus_drivers::sim::physics::wheel::{PAPER_WHEEL_B_N, PAPER_WHEEL_J_N};
use drivebus_drivers::sim::physics::{
    ChassisParams, LiftEffects, LiftPlant, PalletCoupling, SlipModel, WheelPlant,
};
use serde::Deserialize;

use super::jitter::CycleJitter;

/// The `[sim]` table: the simulated machine's plants and effects.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSettings {
    /// The load on each carrier (master, slave) of a run of the simulated machine, kg.
    pub load_kg: [f64; 2],
    /// The seed of the effects' noise in a run of the simulated machine.
    pub seed: u64,
    /// The identified models (`[sim.plant.wheel]`, `[sim.plant.lift]`).
    pub plant: PlantSettings,
    /// The effects (`[sim.effects]`).
    pub effects: EffectSettings,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            load_kg: [0.0; 2],
            seed: 7,
            plant: PlantSettings::default(),
            effects: EffectSettings::default(),
        }
    }
}

/// `[sim.plant]`: the wheel and lift models.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantSettings {
    /// Each wheel, FL FR RL RR: command -> wheel speed, `1 / (j_n s + b_n)`.
    pub wheel: WheelPlantSettings,
    /// Each carrier, master then slave: command volts -> motor angle, `1 / (j_n s^2 + b_n s)`.
    pub lift: LiftPlantSettings,
}

/// `[sim.plant.wheel]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WheelPlantSettings {
    /// j_n per wheel (FL, FR, RL, RR), N m s^2/rad of command.
    pub j_n: [f64; 4],
    /// b_n per wheel, N m s/rad of command.
    pub b_n: [f64; 4],
}

impl Default for WheelPlantSettings {
    fn default() -> Self {
        let j = [1.10, 0.95, 1.05, 0.92];
        let b = [0.90, 1.10, 1.05, 0.95];
        Self {
            j_n: j.map(|k| PAPER_WHEEL_J_N * k),
            b_n: b.map(|k| PAPER_WHEEL_B_N * k),
        }
    }
}

/// `[sim.plant.lift]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiftPlantSettings {
    /// j_n per carrier (master, slave), V s^2/rad.
    pub j_n: [f64; 2],
    /// b_n per carrier, V s/rad.
    pub b_n: [f64; 2],
    /// Mass of each carrier itself (fork arm and nut block), kg \[A\].
    pub carrier_mass_kg: f64,
    /// Inertia of each ball screw and coupling at the motor, kg m^2 \[A\].
    pub screw_inertia_kgm2: f64,
    /// The amplifiers' speed loop gain Pr. PB09 VG2, rad/s: by default its initial 823 rad/s
    /// \[A\]; the loop responds at `VG2 / (1 + load to motor inertia ratio)` (the command follows
    /// the identified model, the feedback rejects friction and load); 0: the speed loop is the
    /// identified speed response `b_n / j_n` (about 59 rad/s, model and feedback alike: a soft
    /// loop that lets the carriers stick and hunt at a hold). docs/mrj4.md §5 "Speed loop gain".
    pub speed_loop_gain_rad_s: f64,
}

impl Default for LiftPlantSettings {
    fn default() -> Self {
        // The twin's truth: J x1.05 / x0.93, B x0.95 / x1.08, amplifier gain x1.03 / x0.96; in
        // volts-to-angle terms each divided by the gain.
        Self {
            j_n: [PAPER_LIFT_J_N * 1.05 / 1.03, PAPER_LIFT_J_N * 0.93 / 0.96],
            b_n: [PAPER_LIFT_B_N * 0.95 / 1.03, PAPER_LIFT_B_N * 1.08 / 0.96],
            carrier_mass_kg: LiftPlant::DEFAULT_CARRIER_MASS_KG,
            screw_inertia_kgm2: LiftPlant::DEFAULT_SCREW_INERTIA_KGM2,
            speed_loop_gain_rad_s: LiftPlant::DEFAULT_SPEED_LOOP_GAIN_RAD_S,
        }
    }
}

/// `[sim.effects]` (the table in the module doc).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EffectSettings {
    /// `false`: the plants are exactly the models of `[sim.plant]`.
    pub enabled: bool,
    /// No-load Coulomb friction per carrier, N m.
    pub lift_friction_nm: [f64; 2],
    /// Whether the screw's efficiency loss adds load-dependent friction.
    pub lift_load_friction: bool,
    /// Breakaway over Coulomb friction.
    pub lift_static_friction_ratio: f64,
    /// Stribeck speed of the carriers, mm/s.
    pub lift_stribeck_speed_mm_s: f64,
    /// Viscous friction at the motor, N m s/rad.
    pub lift_viscous_nm_s_rad: f64,
    /// Nut-to-carrier backlash per carrier, mm.
    pub lift_backlash_mm: [f64; 2],
    /// Analog command offset per carrier, mV.
    pub analog_offset_mv: [f64; 2],
    /// Analog command noise (standard deviation), mV.
    pub analog_noise_mv: f64,
    /// The controller's DAC step, mV (0 = continuous).
    pub analog_resolution_mv: f64,
    /// Whether the amplifiers' speed loops were tuned with the carriers empty.
    pub speed_loop_tuned_empty: bool,
    /// Height of the shared load's centre of mass above the forks, m.
    pub pallet_cm_height_m: f64,
    /// Distance between the two carriers' forks, m.
    pub pallet_fork_spacing_m: f64,
    /// Extra spring between the carriers (a clamped pallet), N/mm.
    pub pallet_stiffness_n_per_mm: f64,
    /// Pallet damping between the carriers, N s/mm.
    pub pallet_damping_n_s_per_mm: f64,
    /// Controller cycle start lateness: p50, p99, p99.9 and max, us.
    pub cycle_lateness_us: [f64; 4],
    /// Rolling resistance per wheel, N m of command.
    pub wheel_rolling_resistance_nm: [f64; 4],
    /// Noise of the drives' wheel speed estimates, rad/s.
    pub wheel_speed_noise_rad_s: f64,
    /// Whether the wheels can slip.
    pub wheel_slip: bool,
    /// With slip: the body's share of each wheel's identified inertia.
    pub wheel_body_share: f64,
    /// With slip: the traction limit, N m of command.
    pub wheel_traction_nm: f64,
    /// With slip: the slip speed at 76 % of the traction limit, m/s.
    pub wheel_slip_speed_m_s: f64,
}

impl Default for EffectSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            lift_friction_nm: [0.05, 0.08],
            lift_load_friction: true,
            lift_static_friction_ratio: 1.5,
            lift_stribeck_speed_mm_s: 0.5,
            lift_viscous_nm_s_rad: 1e-3,
            lift_backlash_mm: [0.0, 0.0],
            analog_offset_mv: [5.0, -8.0],
            analog_noise_mv: 2.0,
            analog_resolution_mv: 20_000.0 / 4096.0,
            speed_loop_tuned_empty: true,
            pallet_cm_height_m: 0.25,
            pallet_fork_spacing_m: 0.6,
            pallet_stiffness_n_per_mm: 0.0,
            pallet_damping_n_s_per_mm: 0.0,
            cycle_lateness_us: [0.2, 0.8, 819.0, 2900.0],
            wheel_rolling_resistance_nm: [0.08, 0.08, 0.04, 0.04],
            wheel_speed_noise_rad_s: 0.02,
            wheel_slip: false,
            wheel_body_share: 0.6,
            wheel_traction_nm: 1.5,
            wheel_slip_speed_m_s: 0.01,
        }
    }
}

impl EffectSettings {
    /// No effects at all (`enabled = false`, the other keys at their defaults).
    pub fn off() -> Self {
        Self {
            enabled: false,
            ..Self::default()
        }
    }
}

/// Everything the simulated machine's devices need, built from [`SimSettings`] for a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimPlants {
    /// The carriers (master, slave) with their loads and effects: `MockStationConfig::plant`.
    pub lift: [LiftPlant; 2],
    /// The pallet between the carriers, when one load spans both and effects are on.
    pub pallet: Option<PalletCoupling>,
    /// The wheels (FL, FR, RL, RR) with their effects.
    pub wheels: [WheelPlant; 4],
    /// The chassis the wheels share (`Chassis::new(chassis, &wheels)`, wheels built with
    /// `chassis.wheel_params(&wheels)`).
    pub chassis: ChassisParams,
    /// Noise of the drives' speed estimates, rad/s (0 without effects).
    pub wheel_speed_noise_rad_s: f64,
    /// Controller cycle lateness to draw from (`None` without effects).
    pub jitter: Option<CycleJitter>,
}

impl SimSettings {
    /// The paper's models with the twin's spreads, effects on (the defaults).
    pub fn paper_machine() -> Self {
        Self::default()
    }

    /// The carriers (master, slave) of a run with `loads_kg`, noise seeded by `seed`.
    pub fn lift_plants(&self, loads_kg: [f64; 2], seed: u64) -> [LiftPlant; 2] {
        let e = &self.effects;
        let l = &self.plant.lift;
        [0, 1].map(|i| {
            let mut p = LiftPlant::identified(l.j_n[i], l.b_n[i], loads_kg[i]);
            p.carrier_mass_kg = l.carrier_mass_kg;
            p.screw_inertia_kgm2 = l.screw_inertia_kgm2;
            p.speed_loop_gain_rad_s =
                (l.speed_loop_gain_rad_s > 0.0).then_some(l.speed_loop_gain_rad_s);
            if e.enabled {
                p.effects = LiftEffects {
                    friction_nm: e.lift_friction_nm[i],
                    load_friction: e.lift_load_friction,
                    static_friction_ratio: e.lift_static_friction_ratio,
                    stribeck_speed_mm_s: e.lift_stribeck_speed_mm_s,
                    viscous_nm_s_rad: e.lift_viscous_nm_s_rad,
                    backlash_mm: e.lift_backlash_mm[i],
                    command_offset_v: e.analog_offset_mv[i] * 1e-3,
                    command_noise_v: e.analog_noise_mv * 1e-3,
                    command_resolution_v: e.analog_resolution_mv * 1e-3,
                    speed_loop_tuned_for_kg: e.speed_loop_tuned_empty.then_some(0.0),
                    seed: seed ^ (0x11f7_0000 + i as u64),
                };
            }
            p
        })
    }

    /// The pallet between the carriers: when effects are on and a load sits on both (the load
    /// transfer of its tilt plus the extra spring; see the module doc).
    pub fn pallet(&self, loads_kg: [f64; 2]) -> Option<PalletCoupling> {
        let e = &self.effects;
        let both_loaded = loads_kg.iter().all(|m| *m > 0.0);
        if !(e.enabled && both_loaded) {
            return None;
        }
        let weight_n = (loads_kg[0] + loads_kg[1]) * drivebus_drivers::sim::physics::GRAVITY_M_S2;
        let d = e.pallet_fork_spacing_m;
        let transfer_n_per_mm = if d > 0.0 {
            -weight_n * e.pallet_cm_height_m / (d * d) * 1e-3
        } else {
            0.0
        };
        Some(PalletCoupling {
            stiffness_n_per_mm: transfer_n_per_mm + e.pallet_stiffness_n_per_mm,
            damping_n_s_per_mm: e.pallet_damping_n_s_per_mm,
        })
    }

    /// The controller cycle lateness to draw from, when effects are on.
    pub fn jitter(&self) -> Option<CycleJitter> {
        let e = &self.effects;
        e.enabled
            .then(|| CycleJitter::from_percentiles_us(e.cycle_lateness_us))
            .flatten()
    }

    /// The wheels (FL, FR, RL, RR) with their effects.
    pub fn wheel_plants(&self) -> [WheelPlant; 4] {
        let e = &self.effects;
        let w = &self.plant.wheel;
        [0, 1, 2, 3].map(|i| {
            let mut p = WheelPlant::identified(w.j_n[i], w.b_n[i]);
            if e.enabled {
                p.rolling_resistance_nm = e.wheel_rolling_resistance_nm[i];
            }
            // Without effects the mock drives report the wheels' true speeds: the encoder's
            // counts and the firmware's estimate filter (a 1 ms + 1 ms lag at its 1000 rad/s)
            // are effects of the measurement the exact model has none of.
            p.exact_estimates = !e.enabled;
            p
        })
    }

    /// The chassis of wheel radius `wheel_radius_m` and `half_sum_m` (a = L + l), with the slip
    /// model when effects and slip are on. The ground's no-slip constraint couples the wheels
    /// only with effects on: without them each wheel is exactly its `[sim.plant.wheel]` model
    /// (unequal wheels under one command would otherwise drag each other) and the body follows
    /// their forward kinematics.
    pub fn chassis(&self, wheel_radius_m: f64, half_sum_m: f64) -> ChassisParams {
        let e = &self.effects;
        ChassisParams {
            wheel_radius_m,
            half_sum_m,
            slip: (e.enabled && e.wheel_slip).then_some(SlipModel {
                body_share: e.wheel_body_share,
                traction_nm: e.wheel_traction_nm,
                slip_speed_m_s: e.wheel_slip_speed_m_s,
            }),
            ground_constraint: e.enabled,
        }
    }

    /// Noise of the drives' speed estimates, rad/s (0 without effects).
    pub fn wheel_speed_noise_rad_s(&self) -> f64 {
        if self.effects.enabled {
            self.effects.wheel_speed_noise_rad_s
        } else {
            0.0
        }
    }

    /// Every plant of a run with `loads_kg` (master, slave) on a chassis of `wheel_radius_m` and
    /// `half_sum_m`, noise seeded by `seed`.
    pub fn plants(
        &self,
        loads_kg: [f64; 2],
        wheel_radius_m: f64,
        half_sum_m: f64,
        seed: u64,
    ) -> SimPlants {
        SimPlants {
            lift: self.lift_plants(loads_kg, seed),
            pallet: self.pallet(loads_kg),
            wheels: self.wheel_plants(),
            chassis: self.chassis(wheel_radius_m, half_sum_m),
            wheel_speed_noise_rad_s: self.wheel_speed_noise_rad_s(),
            jitter: self.jitter(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_effects_the_plants_are_the_configured_models() {
        let mut s = SimSettings::default();
        s.effects.enabled = false;
        let p = s.plants([60.0, 140.0], 0.076, 0.75, 1);
        assert_eq!(p.lift[0].effects, LiftEffects::none());
        assert_eq!(p.lift[1].load_kg, 140.0);
        assert_eq!(p.lift[0].j_n, s.plant.lift.j_n[0]);
        assert!(p.pallet.is_none() && p.jitter.is_none() && p.chassis.slip.is_none());
        assert!(p.wheels.iter().all(|w| w.rolling_resistance_nm == 0.0));
        assert_eq!(p.wheel_speed_noise_rad_s, 0.0);
    }

    #[test]
    fn the_default_spreads_are_the_twins_truth_in_volts() {
        let s = LiftPlantSettings::default();
        assert!((s.j_n[0] - 0.0075405).abs() < 1e-7 && (s.b_n[1] - 0.49017).abs() < 1e-5);
        let e = SimSettings::default().plants([100.0, 100.0], 0.076, 0.75, 1);
        assert!(e.jitter.is_some());
        // A tilting pallet moves 200 kg x 9.81 x 0.25 m / 0.36 m^2 = 1.36 N per mm toward the
        // lower carrier: a negative stiffness.
        let k = e.pallet.unwrap().stiffness_n_per_mm;
        assert!((k + 1.362).abs() < 1e-3, "{k}");
        assert_eq!(e.lift[1].effects.friction_nm, 0.08);
        // No pallet when one carrier is empty.
        let none = SimSettings::default().plants([0.0, 100.0], 0.076, 0.75, 1);
        assert!(none.pallet.is_none());
    }

    #[test]
    fn the_table_reads_from_toml_and_refuses_unknown_keys() {
        let s: SimSettings = toml::from_str(
            "[plant.lift]\nj_n = [0.01, 0.02]\nb_n = [0.5, 0.6]\n[effects]\nenabled = false\n",
        )
        .unwrap();
        assert_eq!(s.plant.lift.j_n, [0.01, 0.02]);
        assert!(!s.effects.enabled);
        assert_eq!(s.plant.wheel, WheelPlantSettings::default());
        assert!(toml::from_str::<SimSettings>("[effects]\nfriction = 1\n").is_err());
    }
}
