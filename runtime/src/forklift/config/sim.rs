//! The checks of `[sim]` (`crate::twin::plant::SimSettings`): the simulated machine's identified
//! models (`[sim.plant.wheel]`, `[sim.plant.lift]`) and its effects (`[sim.effects]`). The table
//! is optional in a hardware config (nothing of the real machine reads it); `drivebus run
//! --sim-config` and the twin build their plants from it, so every value is checked here like
//! the rest of the config.

use super::ForkliftConfig;
use super::problem::{Bound, ConfigProblem, within, within_given};
use super::readable::readable;
use crate::twin::plant::{LiftPlantSettings, WheelPlantSettings};
use drivebus_drivers::sim::physics::lift::{PAPER_LIFT_B_N, PAPER_LIFT_J_N};
use drivebus_drivers::sim::physics::wheel::{PAPER_WHEEL_B_N, PAPER_WHEEL_J_N};

/// How far an identified parameter may be from the paper's before it is not this machine.
const MODEL_SPAN: f64 = 100.0;

/// The heaviest load a carrier of the simulated machine takes, kg.
const MAX_LOAD_KG: f64 = 500.0;

/// The fastest speed loop the simulation resolves (the mock amplifier's 0.25 ms step), rad/s.
const MAX_SPEED_LOOP_RAD_S: f64 = 2000.0;

/// Run the `[sim]` checks.
pub fn check(c: &ForkliftConfig) -> Result<(), ConfigProblem> {
    for i in 0..2 {
        within(
            format!("sim.load_kg[{i}]"),
            c.sim.load_kg[i],
            Bound::closed(0.0, MAX_LOAD_KG, "kg"),
            "the load on a carrier (master, slave): not negative, and at most 500 kg (the \
             paper's loads are up to 140 kg; 500 kg needs 3.9 N m of the motor's 8.4 N m on the \
             5 mm lead)",
        )?;
    }
    check_wheel(&c.sim.plant.wheel)?;
    check_lift(&c.sim.plant.lift)?;
    check_effects(c)
}

fn check_wheel(w: &WheelPlantSettings) -> Result<(), ConfigProblem> {
    let (j_ref, b_ref) = (PAPER_WHEEL_J_N, PAPER_WHEEL_B_N);
    for i in 0..4 {
        within(
            format!("sim.plant.wheel.j_n[{i}]"),
            w.j_n[i],
            Bound::above(0.0, j_ref * MODEL_SPAN, ""),
            format!(
                "the identified wheel model 1/(j_n s + b_n), FL FR RL RR: positive, and beyond \
                 {} times the paper's {} it is a unit mistake",
                readable(MODEL_SPAN),
                readable(j_ref)
            ),
        )?;
        within(
            format!("sim.plant.wheel.b_n[{i}]"),
            w.b_n[i],
            Bound::above(0.0, b_ref * MODEL_SPAN, ""),
            format!(
                "the identified wheel model's damping: positive (the wheel model needs it to \
                 settle), and beyond {} times the paper's {} it is a unit mistake",
                readable(MODEL_SPAN),
                readable(b_ref)
            ),
        )?;
    }
    Ok(())
}

fn check_lift(l: &LiftPlantSettings) -> Result<(), ConfigProblem> {
    for i in 0..2 {
        within(
            format!("sim.plant.lift.b_n[{i}]"),
            l.b_n[i],
            Bound::above(0.0, PAPER_LIFT_B_N * MODEL_SPAN, "V s/rad"),
            "the identified lift model 1/(j_n s^2 + b_n s), master then slave: 1/b_n is the \
             amplifier's speed per volt, so positive, and at most 100 times the paper's",
        )?;
        // The speed response j_n / b_n must be one the simulation resolves: at least 1 ms.
        within_given(
            format!("sim.plant.lift.j_n[{i}]"),
            l.j_n[i],
            Bound::closed(l.b_n[i] * 1e-3, PAPER_LIFT_J_N * MODEL_SPAN, "V s^2/rad"),
            format!(
                "j_n / b_n is the amplifier's speed response time constant: at least 1 ms \
                 (j_n >= b_n x 0.001 = {}) for the simulation to resolve it, and at most 100 \
                 times the paper's j_n",
                readable(l.b_n[i] * 1e-3)
            ),
            &[format!("sim.plant.lift.b_n[{i}]").as_str()],
        )?;
    }
    within(
        "sim.plant.lift.carrier_mass_kg",
        l.carrier_mass_kg,
        Bound::closed(0.0, 500.0, "kg"),
        "the mass of a carrier itself: not negative, and a 50 kgf-rated HR200 carrier weighs \
         far less than 500 kg",
    )?;
    within(
        "sim.plant.lift.screw_inertia_kgm2",
        l.screw_inertia_kgm2,
        Bound::closed(0.0, 0.01, "kg m^2"),
        "the ball screw's inertia at the motor: not negative, and a screw for a 750 W motor \
         stays well below 0.01 kg m^2",
    )?;
    within(
        "sim.plant.lift.speed_loop_gain_rad_s",
        l.speed_loop_gain_rad_s,
        Bound::closed(0.0, MAX_SPEED_LOOP_RAD_S, "rad/s"),
        "the amplifiers' speed loop gain (Pr. PB09 VG2), 0 = the identified response b_n / j_n: \
         the simulated amplifier steps at 0.25 ms, so at most 2000 rad/s",
    )
}

fn check_effects(c: &ForkliftConfig) -> Result<(), ConfigProblem> {
    let e = &c.sim.effects;
    let rated = c.mrj4.motor.rated_torque_nm;
    for i in 0..2 {
        within_given(
            format!("sim.effects.lift_friction_nm[{i}]"),
            e.lift_friction_nm[i],
            Bound::closed(0.0, rated, "N m"),
            "a carrier's no-load friction at the motor: not negative, and below the motor's \
             rated torque (mrj4.motor.rated_torque_nm), or the lift could not move",
            &["mrj4.motor.rated_torque_nm"],
        )?;
        within(
            format!("sim.effects.lift_backlash_mm[{i}]"),
            e.lift_backlash_mm[i],
            Bound::closed(0.0, 1.0, "mm"),
            "nut-to-carrier backlash: not negative, and a ball-screw robot with a millimetre of \
             it is broken",
        )?;
        within(
            format!("sim.effects.analog_offset_mv[{i}]"),
            e.analog_offset_mv[i],
            Bound::closed(-500.0, 500.0, "mV"),
            "an analog command path's offset: within +-500 mV (beyond that it is a wiring fault, \
             and Pr. PC37 compensates +-999 mV)",
        )?;
    }
    within(
        "sim.effects.lift_static_friction_ratio",
        e.lift_static_friction_ratio,
        Bound::closed(1.0, 5.0, ""),
        "breakaway over Coulomb friction: at least 1 (no breakaway below the Coulomb level), \
         and lubricated screws and guides stay far below 5",
    )?;
    within(
        "sim.effects.lift_stribeck_speed_mm_s",
        e.lift_stribeck_speed_mm_s,
        Bound::above(0.0, 100.0, "mm/s"),
        "the carrier speed over which friction falls from breakaway to Coulomb: positive, at \
         most 100 mm/s",
    )?;
    within(
        "sim.effects.lift_viscous_nm_s_rad",
        e.lift_viscous_nm_s_rad,
        Bound::closed(0.0, 0.1, "N m s/rad"),
        "viscous friction at the motor: not negative; 0.1 N m s/rad would take 31 N m at the \
         rated speed",
    )?;
    within(
        "sim.effects.analog_noise_mv",
        e.analog_noise_mv,
        Bound::closed(0.0, 500.0, "mV"),
        "the analog command noise's standard deviation: not negative, within 500 mV",
    )?;
    within(
        "sim.effects.analog_resolution_mv",
        e.analog_resolution_mv,
        Bound::closed(0.0, 1000.0, "mV"),
        "the DAC step: 0 (continuous) or positive; a converter with a volt per step is not a DAC",
    )?;
    within(
        "sim.effects.pallet_cm_height_m",
        e.pallet_cm_height_m,
        Bound::closed(0.0, 2.0, "m"),
        "the shared load's centre of mass above the forks: not negative, within 2 m",
    )?;
    within(
        "sim.effects.pallet_fork_spacing_m",
        e.pallet_fork_spacing_m,
        Bound::above(0.0, 2.0, "m"),
        "the distance between the carriers' forks: positive, within the 850 mm chassis or a \
         little wider",
    )?;
    within(
        "sim.effects.pallet_stiffness_n_per_mm",
        e.pallet_stiffness_n_per_mm,
        Bound::closed(0.0, 10_000.0, "N/mm"),
        "an extra spring between the carriers (a clamped pallet): not negative, at most \
         10 000 N/mm (stiffer than the screws themselves)",
    )?;
    within(
        "sim.effects.pallet_damping_n_s_per_mm",
        e.pallet_damping_n_s_per_mm,
        Bound::closed(0.0, 100.0, "N s/mm"),
        "the pallet's damping: not negative, at most 100 N s/mm",
    )?;
    let names = ["p50", "p99", "p99.9", "max"];
    for (i, name) in names.iter().enumerate() {
        let lo = if i == 0 {
            0.0
        } else {
            e.cycle_lateness_us[i - 1]
        };
        let related = if i == 0 {
            Vec::new()
        } else {
            vec![format!("sim.effects.cycle_lateness_us[{}]", i - 1)]
        };
        let related: Vec<&str> = related.iter().map(String::as_str).collect();
        within_given(
            format!("sim.effects.cycle_lateness_us[{i}]"),
            e.cycle_lateness_us[i],
            Bound::closed(lo, 1e6, "us"),
            format!(
                "the cycle lateness {} of p50, p99, p99.9, max: not below the one before it, \
                 and within a second",
                name
            ),
            &related,
        )?;
    }
    let limit = c.gains.wheel.command_limit_nm;
    for i in 0..4 {
        within_given(
            format!("sim.effects.wheel_rolling_resistance_nm[{i}]"),
            e.wheel_rolling_resistance_nm[i],
            Bound::closed(0.0, limit, "N m"),
            "a wheel's rolling resistance, FL FR RL RR: not negative, and below the wheel \
             loop's command limit (gains.wheel.command_limit_nm), or the wheel could not turn",
            &["gains.wheel.command_limit_nm"],
        )?;
    }
    within(
        "sim.effects.wheel_speed_noise_rad_s",
        e.wheel_speed_noise_rad_s,
        Bound::closed(0.0, 10.0, "rad/s"),
        "the noise of the drives' speed estimates: not negative, within 10 rad/s",
    )?;
    within(
        "sim.effects.wheel_body_share",
        e.wheel_body_share,
        Bound::open(0.0, 1.0, ""),
        "the body's share of each wheel's identified inertia: between 0 and 1 (the wheel \
         keeps some inertia of its own)",
    )?;
    within(
        "sim.effects.wheel_traction_nm",
        e.wheel_traction_nm,
        Bound::above(0.0, 100.0, "N m"),
        "the wheel torque at which a wheel slips: positive, at most 100 N m",
    )?;
    within(
        "sim.effects.wheel_slip_speed_m_s",
        e.wheel_slip_speed_m_s,
        Bound::above(1e-4, 1.0, "m/s"),
        "the slip speed of the traction curve: above 0.1 mm/s (the simulation's step resolves \
         it) and at most 1 m/s",
    )
}
