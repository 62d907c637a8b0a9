//! Identification on synthetic data (issue 12, item 6 and "Measure"): random plants in 0.5x-2x of
//! the paper's, each discretised exactly at the loop rate and run through the plan's excitation
//! cycle by cycle with light measurement noise, must come back within 5 %; pure noise must be
//! "not identifiable"; excitations beyond the configured limits are refused before anything runs.

use std::path::Path;

use drivebus_runtime::forklift::config::{ForkliftConfig, Gains};
use drivebus_runtime::ident::{
    AnalysisError, AnalysisSettings, ChannelFit, ChannelSample, ExcitationError, ExcitationSpec,
    IdentJson, IdentPlan, Identification, LimitKind, NotIdentifiable, Outcome, Phase, PlantKind,
    PlantParams, Recorder, analyse_with_latency, config_snippet, report_files, run_on_models, text,
};
use drivebus_runtime::twin::noise::GaussianNoise;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EXAMPLE: &str = include_str!("../../tools/examples/forklift.toml");

fn config() -> ForkliftConfig {
    ForkliftConfig::from_toml(EXAMPLE, Path::new("forklift.toml")).expect("example config")
}

/// J_n and B_n each scaled by a factor drawn log-uniformly from 0.5 ..= 2.
fn random_plant(rng: &mut ChaCha8Rng, kind: PlantKind) -> PlantParams {
    let p = PlantParams::paper(kind);
    let mut factor = || 2f64.powf(rng.random_range(-1.0..=1.0));
    PlantParams {
        j_n: p.j_n * factor(),
        b_n: p.b_n * factor(),
    }
}

fn identified(id: &Identification) -> Vec<PlantParams> {
    id.channels
        .iter()
        .map(|c| match &c.outcome {
            Outcome::Identified(f) => f.params,
            Outcome::NotIdentifiable(why) => panic!("{}: {why}", c.name),
        })
        .collect()
}

/// Runs `runs` plans of `kind` on random plants and returns (truth, identified, fit %) per plant.
fn recover(
    kind: PlantKind,
    runs: usize,
    noise_sigma: f64,
    disturbance: f64,
    seed: u64,
) -> Vec<(PlantParams, ChannelFit)> {
    let config = config();
    let plan = match kind {
        PlantKind::Wheel => IdentPlan::wheel_from_config(&config, ExcitationSpec::paper_wheel()),
        PlantKind::Lift => IdentPlan::lift_from_config(&config, ExcitationSpec::paper_lift(), None),
    }
    .expect("the paper's excitation fits the example config's limits");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for run in 0..runs {
        let truth: Vec<PlantParams> = (0..plan.channels())
            .map(|_| random_plant(&mut rng, kind))
            .collect();
        let record = run_on_models(&plan, &truth, noise_sigma, disturbance, seed + run as u64)
            .expect("record");
        // The command's analysis: the latency estimated with the fit (none in exact data: the
        // refined search stays within 5 % of a period of 0).
        let id =
            analyse_with_latency(&plan, &record, &AnalysisSettings::default()).expect("analysis");
        assert!(
            id.delay_s < 0.05 * plan.period_s(),
            "{kind:?}: {} s latency in data that have none",
            id.delay_s
        );
        for (t, c) in truth.iter().zip(&id.channels) {
            match &c.outcome {
                Outcome::Identified(f) => out.push((*t, *f)),
                Outcome::NotIdentifiable(why) => panic!("{}: {why}", c.name),
            }
        }
    }
    out
}

fn check_within(kind: PlantKind, results: &[(PlantParams, ChannelFit)], pct: f64) {
    let mut worst: (f64, f64) = (0.0, 0.0);
    println!("{kind:?}: truth J_n, B_n -> identified J_n, B_n (error %; spread %), fit %");
    for (t, f) in results {
        let g = f.params;
        let ej = 100.0 * (g.j_n / t.j_n - 1.0);
        let eb = 100.0 * (g.b_n / t.b_n - 1.0);
        let (sj, sb) = (100.0 * f.j_n_spread / g.j_n, 100.0 * f.b_n_spread / g.b_n);
        println!(
            "  {:.6} {:.5} -> {:.6} {:.5} ({ej:+.3} %, {eb:+.3} %; {sj:.3} %, {sb:.3} %), fit {:.2} %",
            t.j_n, t.b_n, g.j_n, g.b_n, f.fit_pct
        );
        worst = (worst.0.max(ej.abs()), worst.1.max(eb.abs()));
        assert!(
            ej.abs() < pct && eb.abs() < pct,
            "{kind:?}: {t:?} identified as {g:?}"
        );
        assert!(f.fit_pct > 90.0, "{kind:?}: fit {} %", f.fit_pct);
        assert!(
            sj > 0.0 && sj < pct && sb > 0.0 && sb < pct,
            "{kind:?}: spread {f:?}"
        );
    }
    println!(
        "{kind:?}: {} plants, worst error J_n {:.3} %, B_n {:.3} %",
        results.len(),
        worst.0,
        worst.1
    );
}

#[test]
fn twenty_random_wheel_plants_are_recovered_within_5_percent() {
    // 5 runs of 4 wheels; speed noise 0.005 rad/s (0.1 % of the low-frequency peak).
    let results = recover(PlantKind::Wheel, 5, 0.005, 0.0, 11);
    assert_eq!(results.len(), 20);
    check_within(PlantKind::Wheel, &results, 5.0);
}

#[test]
fn twenty_random_lift_plants_are_recovered_within_5_percent() {
    // 10 runs of 2 carriers; angle noise 4e-4 rad (about one count of the 16 000-count A/B
    // feedback).
    let results = recover(PlantKind::Lift, 10, 4e-4, 0.0, 23);
    assert_eq!(results.len(), 20);
    check_within(PlantKind::Lift, &results, 5.0);
}

#[test]
fn the_holding_loop_keeps_the_lift_estimate_under_a_command_offset() {
    // A constant 0.3 V disturbance (an uncompensated holding torque) would drive an open-loop
    // carrier 0.7 rad/s away; the holding loop keeps it and the estimate stays within 5 %.
    let results = recover(PlantKind::Lift, 2, 4e-4, 0.3, 31);
    check_within(PlantKind::Lift, &results, 5.0);
}

#[test]
fn pure_noise_is_not_identifiable() {
    for kind in [PlantKind::Wheel, PlantKind::Lift] {
        let config = config();
        let plan = match kind {
            PlantKind::Wheel => {
                IdentPlan::wheel_from_config(&config, ExcitationSpec::paper_wheel())
            }
            PlantKind::Lift => {
                IdentPlan::lift_from_config(&config, ExcitationSpec::paper_lift(), None)
            }
        }
        .unwrap();
        // The excitation runs, but the "measured" outputs are noise unrelated to it.
        let n = plan.channels();
        let mut noise = GaussianNoise::new(5);
        let mut measured = vec![0.0; n];
        let run = plan.excitation().start(&measured, &vec![0.0; n]).unwrap();
        let mut record = plan.recorder();
        let mut out = vec![ChannelSample::default(); n];
        for k in 0..plan.cycles() {
            let t = k as f64 * plan.period_s();
            for m in &mut measured {
                *m = noise.sample(1.0);
            }
            assert_ne!(run.step(t, &measured, &mut out), Ok(Phase::Done));
            // The holding loop reacts to the noise; the record is what was sent.
            record.push(t, &out).unwrap();
        }
        let id =
            drivebus_runtime::ident::analyse(&plan, &record, &AnalysisSettings::default()).unwrap();
        for c in &id.channels {
            match &c.outcome {
                Outcome::NotIdentifiable(
                    why @ NotIdentifiable::LowCoherence {
                        coherence_median,
                        threshold,
                        ..
                    },
                ) => {
                    assert!(*coherence_median < 0.5 && *threshold == 0.8, "{why}");
                    let message = why.to_string();
                    assert!(
                        message.starts_with("not identifiable: coherence reached")
                            && message.contains("threshold 0.8"),
                        "{message}"
                    );
                }
                other => panic!("{kind:?} {}: {other:?}", c.name),
            }
            assert!(c.bode.iter().all(|p| p.fitted_db.is_none()));
        }
        assert_eq!(config_snippet(&id), None);
        let json = serde_json::to_value(IdentJson::from(&id)).unwrap();
        let key = match kind {
            PlantKind::Wheel => "wheels",
            PlantKind::Lift => "carriers",
        };
        assert!(json[key][0]["j_n"].is_null(), "{json}");
        let why = json[key][0]["not_identifiable"].as_str().unwrap();
        assert!(why.starts_with("not identifiable"), "{why}");
    }
}

#[test]
fn excitations_beyond_the_configured_limits_are_refused_naming_the_limit() {
    let config = config();
    let limit_of = |e: ExcitationError| match e {
        ExcitationError::Limit(l) => (l.limit, l.key, l.to_string()),
        other => panic!("{other}"),
    };
    let mut wheel = ExcitationSpec::paper_wheel();
    wheel.chirp.amplitude = 3.0;
    let (limit, key, text) = limit_of(IdentPlan::wheel_from_config(&config, wheel).unwrap_err());
    assert_eq!(
        (limit, key),
        (LimitKind::WheelTorque, "gains.wheel.command_limit_nm")
    );
    assert!(
        text.contains("needs 3.0000 N m") && text.contains("limit is 2.0000 N m"),
        "{text}"
    );
    wheel.chirp.amplitude = 1.2;
    let (limit, _, text) = limit_of(IdentPlan::wheel_from_config(&config, wheel).unwrap_err());
    assert_eq!(limit, LimitKind::WheelSpeed);
    assert!(text.contains("geometry.wheel_radius_m = 0.0762"), "{text}");

    // The example machine's lift: 10 V command limit (speed control: VC full scale).
    let mut lift = ExcitationSpec::paper_lift();
    lift.chirp.amplitude = 10.5;
    let (limit, key, _) = limit_of(IdentPlan::lift_from_config(&config, lift, None).unwrap_err());
    assert_eq!(
        (limit, key),
        (LimitKind::LiftVoltage, "gains.lift.command_limit_v")
    );
    lift.chirp.amplitude = 3.0;
    let (limit, key, text) =
        limit_of(IdentPlan::lift_from_config(&config, lift, Some(99.5)).unwrap_err());
    assert_eq!((limit, key), (LimitKind::StrokeHigh, "limits.lift_max_mm"));
    assert!(text.contains("highest lift position"), "{text}");
    // A slow sweep has a long first half-wave: 0-0.5 Hz in 60 s at 7 V, open loop, drifts more
    // than the half stroke from mid-stroke.
    lift.chirp = drivebus_runtime::ident::ChirpSpec {
        f1_hz: 0.5,
        duration_s: 60.0,
        amplitude: 7.0,
        ..lift.chirp
    };
    lift.hold_hz = None;
    let (limit, _, _) = limit_of(IdentPlan::lift_from_config(&config, lift, None).unwrap_err());
    assert_eq!(limit, LimitKind::StrokeHigh);
}

#[test]
fn outputs_follow_the_schema_and_the_snippet_sets_the_nominal_models() {
    let config = config();
    let plan = IdentPlan::wheel_from_config(&config, ExcitationSpec::paper_wheel()).unwrap();
    let truth = [PlantParams {
        j_n: 0.025,
        b_n: 0.08,
    }];
    let record = run_on_models(&plan, &truth, 0.005, 0.0, 3).unwrap();
    let id =
        drivebus_runtime::ident::analyse(&plan, &record, &AnalysisSettings::default()).unwrap();
    let json = serde_json::to_value(IdentJson::from(&id)).unwrap();
    assert_eq!(json["schema"], 1);
    assert_eq!(json["kind"], "wheel");
    let wheels = json["wheels"].as_array().unwrap();
    assert_eq!(wheels.len(), 4);
    for w in wheels {
        let j = w["j_n"].as_f64().unwrap();
        let b = w["b_n"].as_f64().unwrap();
        assert!(
            (j / 0.025 - 1.0).abs() < 0.05 && (b / 0.08 - 1.0).abs() < 0.05,
            "{w}"
        );
        assert!(w["fit_pct"].as_f64().unwrap() > 90.0);
        // Exactly the three numbers.
        assert_eq!(w.as_object().unwrap().len(), 3, "{w}");
    }
    let back: IdentJson = serde_json::from_value(json).unwrap();
    assert_eq!(back, IdentJson::from(&id));

    // The snippet is config the loader takes: [gains.wheel] nominal_inertia / nominal_damping.
    let snippet = config_snippet(&id).unwrap();
    #[derive(serde::Deserialize)]
    struct Top {
        gains: Gains,
    }
    let top: Top = toml::from_str(&snippet).expect(&snippet);
    assert!(
        (top.gains.wheel.nominal_inertia / 0.025 - 1.0).abs() < 0.05,
        "{snippet}"
    );
    assert!(
        (top.gains.wheel.nominal_damping / 0.08 - 1.0).abs() < 0.05,
        "{snippet}"
    );

    // The Bode data: the fitted (sampled) model lies on the measured response where it was used.
    for c in &id.channels {
        for p in c.bode.iter().filter(|p| p.used) {
            let (db, deg) = (p.fitted_db.unwrap(), p.fitted_deg.unwrap());
            assert!((p.measured_db - db).abs() < 1.0, "{} {p:?}", c.name);
            assert!((p.measured_deg - deg).abs() < 5.0, "{} {p:?}", c.name);
            assert!(p.model_deg.unwrap() < 0.0 && p.model_deg.unwrap() > -90.0);
        }
    }
    let files = report_files(&plan, &id).expect("report files");
    let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
    assert!(names.contains(&"bode_wheel_FL.svg"), "{names:?}");
    assert!(names.contains(&"bode_wheel_RR.svg"), "{names:?}");
    assert!(names.contains(&"nominal.toml") && names.contains(&"ident.txt"));
    let summary = text(&plan, &id);
    println!(
        "{summary}{snippet}{}",
        serde_json::to_string(&IdentJson::from(&id)).unwrap()
    );
    assert!(
        summary.starts_with("wheel identification: 4 wheels, linear chirp 0-30 Hz"),
        "{summary}"
    );
    assert_eq!(summary.lines().count(), 5, "{summary}");

    // The lift's snippet goes to [gains.lift].
    let plan = IdentPlan::lift_from_config(&config, ExcitationSpec::paper_lift(), None).unwrap();
    let record =
        run_on_models(&plan, &[PlantParams::paper(PlantKind::Lift)], 4e-4, 0.0, 4).unwrap();
    let id =
        drivebus_runtime::ident::analyse(&plan, &record, &AnalysisSettings::default()).unwrap();
    let top: Top = toml::from_str(&config_snippet(&id).unwrap()).unwrap();
    assert!((top.gains.lift.nominal_inertia / 0.0073969 - 1.0).abs() < 0.05);
    let json = serde_json::to_value(IdentJson::from(&id)).unwrap();
    assert_eq!(json["kind"], "lift");
    assert_eq!(json["carriers"].as_array().unwrap().len(), 2);
}

#[test]
fn missed_cycles_are_filled_until_there_are_too_many() {
    let config = config();
    let plan = IdentPlan::wheel_from_config(&config, ExcitationSpec::paper_wheel()).unwrap();
    let truth = [PlantParams::paper(PlantKind::Wheel)];
    let full = run_on_models(&plan, &truth, 0.005, 0.0, 9).unwrap();
    // Drop every 200th cycle (0.5 %) as overruns would.
    let thinned = |every: usize| {
        let mut r = Recorder::new(full.channels(), full.capacity());
        for k in 0..full.len() {
            if k % every != every / 2 {
                r.push(full.times_s()[k], full.cycle(k).unwrap()).unwrap();
            }
        }
        r
    };
    let id = drivebus_runtime::ident::analyse(&plan, &thinned(200), &AnalysisSettings::default())
        .unwrap();
    assert_eq!(id.missing_cycles, full.len() / 200);
    for got in identified(&id) {
        assert!((got.j_n / truth[0].j_n - 1.0).abs() < 0.05, "{got:?}");
        assert!((got.b_n / truth[0].b_n - 1.0).abs() < 0.05, "{got:?}");
    }
    // One in 50 missing (2 %) is more than the default 1 %.
    assert!(matches!(
        drivebus_runtime::ident::analyse(&plan, &thinned(50), &AnalysisSettings::default()),
        Err(AnalysisError::Gaps { .. })
    ));
    // A record of the lift's channel count does not fit the wheels' plan.
    assert!(matches!(
        drivebus_runtime::ident::analyse(
            &plan,
            &Recorder::new(2, 10),
            &AnalysisSettings::default()
        ),
        Err(AnalysisError::Channels {
            expected: 4,
            got: 2
        })
    ));
    assert!(matches!(
        drivebus_runtime::ident::analyse(
            &plan,
            &Recorder::new(4, 10),
            &AnalysisSettings::default()
        ),
        Err(AnalysisError::TooShort { .. })
    ));
}
