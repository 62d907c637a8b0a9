//! The paper's lift comparison on the twin (Figures 18-19), the gain-matched comparison, and the
//! reproducible k1/k2 tuning.
//!
//! Tuning procedure (`drivebus sim lift --tune`): a grid search over k1, k2 in {0, 0.25, ..., 2}
//! on a tuning noise seed ([`TUNING_SEED`]) different from the default evaluation seed. Each
//! candidate runs all three load cases; its score is the mean over the cases of
//! `rms_sync(proposed) / rms_sync(independent)`, and a candidate is admissible only if each
//! carrier's RMS tracking error stays within 1.5x the independent method's in every case (the
//! paper: "tracking error of the proposed method stays close to the independent one"). The
//! lowest admissible score wins; ties go to the smaller gains. The plant is never changed.
//!
//! Gain matching: the proposed coupling feeds each carrier's own tracking error into its loop
//! with an extra gain (the master's reference `u - k1 (y1 - y2)` gives its loop `(1 + k1)` times
//! its own error, the slave's `y1 + k2 (u - y2)` gives `(1 + k2)` times), so it beats the
//! baselines partly with stiffer loops. The gain-matched comparison runs the independent and
//! master-slave strategies with their feedback gains scaled by the same factors
//! ([`proposed_gain_scale`]): the same effective loop gain on each carrier's own error, so what
//! remains of the difference is the coupling itself.

use crate::control::lift_loop::{LiftLoop, LiftLoopParams};
use crate::control::sync::{CouplingGains, SyncStrategy};

use super::error::TwinError;
use super::feedback::Measurement;
use super::lift::{LiftMetrics, LiftTwinConfig};
use super::plant::SimSettings;

/// Ball-screw lead of the experiments, mm (docs/control.md §A: 5 mm), for the um-per-count figures.
const LEAD_MM: f64 = 5.0;

/// The noise seed the tuning runs on.
pub const TUNING_SEED: u64 = 1;
/// The default noise seed of the evaluation.
pub const EVALUATION_SEED: u64 = 7;
/// k1 chosen by [`tune`] over [`default_grid`] on [`TUNING_SEED`] (rerun: `drivebus sim lift --tune`).
pub const TUNED_K1: f64 = 0.75;
/// k2 chosen by [`tune`] over [`default_grid`] on [`TUNING_SEED`].
pub const TUNED_K2: f64 = 1.25;

/// A load condition of the paper's experiments.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LoadCase {
    /// Name for tables.
    pub name: &'static str,
    /// Master, slave load, kg.
    pub loads_kg: [f64; 2],
    /// The paper's RMS sync errors (independent, master-slave, proposed), um (docs/control.md §7;
    /// master-slave under even load read off Figure 18 as about 144).
    pub paper_sync_um: Option<[f64; 3]>,
}

/// The paper's three conditions: no load, 100 + 100 kg, 60 + 140 kg.
pub const PAPER_CASES: [LoadCase; 3] = [
    LoadCase {
        name: "no load",
        loads_kg: [0.0, 0.0],
        paper_sync_um: Some([100.0, 122.0, 41.0]),
    },
    LoadCase {
        name: "even 100+100 kg",
        loads_kg: [100.0, 100.0],
        paper_sync_um: Some([73.0, 144.0, 48.0]),
    },
    LoadCase {
        name: "uneven 60+140 kg",
        loads_kg: [60.0, 140.0],
        paper_sync_um: Some([52.0, 155.0, 48.0]),
    },
];

/// The tuned coupling gains ([`TUNED_K1`], [`TUNED_K2`]).
pub fn tuned_gains() -> Result<CouplingGains, TwinError> {
    Ok(CouplingGains::new(TUNED_K1, TUNED_K2)?)
}

/// The three strategies in the paper's order, the proposed one with `gains`.
pub fn strategies(gains: CouplingGains) -> [SyncStrategy; 3] {
    [
        SyncStrategy::Independent,
        SyncStrategy::MasterSlave,
        SyncStrategy::CrossCoupled(gains),
    ]
}

/// The factors the proposed coupling with `gains` puts on each carrier's own tracking error
/// (master `1 + k1`, slave `1 + k2`): the gain-matched baselines' feedback scale.
pub fn proposed_gain_scale(gains: CouplingGains) -> [f64; 2] {
    [1.0 + gains.k1(), 1.0 + gains.k2()]
}

/// What the twin runs the comparison on: the controllers' feedback path and the simulated
/// machine.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// The feedback path and encoder-reading noise.
    pub measurement: Measurement,
    /// The plants and effects (`[sim]`).
    pub sim: SimSettings,
    /// The lift loop design (its period is set from the twin's 1 kHz lift rate).
    pub loop_params: LiftLoopParams,
}

impl Setup {
    /// The paper machine's feedback path on the simulated paper machine, effects on.
    pub fn paper_machine() -> Self {
        Self::with_measurement(Measurement::PAPER_MACHINE)
    }

    /// `measurement` on the simulated paper machine, effects on.
    pub fn with_measurement(measurement: Measurement) -> Self {
        Self {
            measurement,
            sim: SimSettings::paper_machine(),
            loop_params: LiftLoopParams::paper(1e-3),
        }
    }

    /// The same with the effects switched on or off.
    pub fn effects(mut self, enabled: bool) -> Self {
        self.sim.effects.enabled = enabled;
        self
    }
}

/// The twin config of one experiment.
pub fn case_config(
    strategy: SyncStrategy,
    case: &LoadCase,
    seed: u64,
    setup: &Setup,
    feedback_gain_scale: [f64; 2],
) -> Result<LiftTwinConfig, TwinError> {
    let mut cfg =
        LiftTwinConfig::experiment_with(strategy, case.loads_kg, seed, &setup.measurement)?;
    cfg.sim = setup.sim.clone();
    cfg.loop_params = setup.loop_params;
    cfg.feedback_gain_scale = feedback_gain_scale;
    Ok(cfg)
}

/// Run one lift experiment with the feedback path and noise of `measurement` on the simulated
/// paper machine (effects on).
pub fn run_case(
    strategy: SyncStrategy,
    case: &LoadCase,
    seed: u64,
    measurement: &Measurement,
) -> Result<LiftMetrics, TwinError> {
    run_case_with(
        strategy,
        case,
        seed,
        &Setup::with_measurement(*measurement),
        [1.0; 2],
    )
}

/// Run one lift experiment on `setup` with the loops' feedback scaled by `feedback_gain_scale`.
pub fn run_case_with(
    strategy: SyncStrategy,
    case: &LoadCase,
    seed: u64,
    setup: &Setup,
    feedback_gain_scale: [f64; 2],
) -> Result<LiftMetrics, TwinError> {
    let cfg = case_config(strategy, case, seed, setup, feedback_gain_scale)?;
    let r = super::run(Some(&cfg), None, cfg.reference.duration_s(), false)?;
    r.state
        .lift
        .as_ref()
        .map(|l| l.metrics())
        .ok_or(TwinError::Param {
            name: "lift",
            value: 0.0,
            why: "lift part missing",
        })
}

/// One strategy's result in one load case.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StrategyResult {
    /// Strategy name.
    pub strategy: &'static str,
    /// Whether it ran gain-matched (its feedback scaled like the proposed coupling's).
    pub gain_matched: bool,
    /// Its metrics.
    pub metrics: LiftMetrics,
}

impl StrategyResult {
    /// The name with the gain matching shown.
    pub fn label(&self) -> String {
        if self.gain_matched {
            format!("{} (gm)", self.strategy)
        } else {
            self.strategy.to_string()
        }
    }
}

/// One load case's row of the table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CaseRow {
    /// The load case.
    pub case: LoadCase,
    /// Each strategy's result (the gain-matched baselines after the others, when run).
    pub results: Vec<StrategyResult>,
    /// By how many percent the proposed sync error is below each other strategy's (Figure 19).
    pub proposed_lower_percent: Vec<(String, f64)>,
}

/// The gain matching of a table: the factors and what they do to the loops.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GainMatching {
    /// Feedback scale of the matched baselines (master, slave).
    pub scale: [f64; 2],
    /// Crossover of the loop at scale 1, rad/s.
    pub crossover_rad_s: f64,
    /// Crossover of the master's and the slave's matched loop, rad/s.
    pub matched_crossover_rad_s: [f64; 2],
}

/// The whole comparison.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LiftTable {
    /// The noise seed.
    pub seed: u64,
    /// The feedback path and noise the controllers measured with.
    pub measurement: Measurement,
    /// Whether the simulated machine's effects were on.
    pub effects: bool,
    /// The coupling gains used.
    pub k1: f64,
    /// The coupling gains used.
    pub k2: f64,
    /// The gain matching, when the matched baselines ran.
    pub gain_matching: Option<GainMatching>,
    /// One row per load case.
    pub rows: Vec<CaseRow>,
    /// Whether the twin reproduces the paper's ordering (plain comparison), said plainly.
    pub verdict: Verdict,
    /// The same for the gain-matched comparison, when run.
    pub gain_matched_verdict: Option<Verdict>,
}

/// The paper's claims checked on the twin.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Verdict {
    /// The proposed method has the lowest sync error in every case run (None if not run).
    pub proposed_lowest_in_all_cases: Option<bool>,
    /// Master-slave has the highest sync error in every loaded case run (None if not run).
    pub master_slave_worst_under_load: Option<bool>,
    /// Every RMS sync error within 3x of the paper's (either way), in the cases that have one.
    pub within_3x_of_paper: Option<bool>,
    /// The ordering of the three strategies by RMS sync error per case, lowest first.
    pub ordering: Vec<(&'static str, Vec<&'static str>)>,
    /// A plain sentence.
    pub statement: String,
}

/// Run `strategies` in each of `cases` with noise seed `seed` and `measurement` on the simulated
/// paper machine (effects on), without the gain-matched baselines.
pub fn lift_table(
    strategies: &[SyncStrategy],
    cases: &[LoadCase],
    seed: u64,
    measurement: &Measurement,
) -> Result<LiftTable, TwinError> {
    lift_table_with(
        strategies,
        cases,
        seed,
        &Setup::with_measurement(*measurement),
        false,
    )
}

/// Run `strategies` in each of `cases` with noise seed `seed` on `setup`; with `gain_matched`,
/// also the baselines among them at the proposed strategy's gain scale.
pub fn lift_table_with(
    strategies: &[SyncStrategy],
    cases: &[LoadCase],
    seed: u64,
    setup: &Setup,
    gain_matched: bool,
) -> Result<LiftTable, TwinError> {
    let mut rows = Vec::new();
    let gains = strategies.iter().find_map(|s| match s {
        SyncStrategy::CrossCoupled(g) => Some(*g),
        _ => None,
    });
    let (k1, k2) = gains.map_or((f64::NAN, f64::NAN), |g| (g.k1(), g.k2()));
    let matching = match (gains, gain_matched) {
        (Some(g), true) => Some(gain_matching(g, &setup.loop_params)?),
        _ => None,
    };
    for case in cases {
        let mut results = Vec::new();
        for s in strategies {
            results.push(StrategyResult {
                strategy: s.name(),
                gain_matched: false,
                metrics: run_case_with(*s, case, seed, setup, [1.0; 2])?,
            });
        }
        if let Some(m) = matching {
            for s in strategies
                .iter()
                .filter(|s| !matches!(s, SyncStrategy::CrossCoupled(_)))
            {
                results.push(StrategyResult {
                    strategy: s.name(),
                    gain_matched: true,
                    metrics: run_case_with(*s, case, seed, setup, m.scale)?,
                });
            }
        }
        let proposed = results
            .iter()
            .find(|r| r.strategy == "proposed")
            .map(|r| r.metrics.rms_sync_mm);
        let proposed_lower_percent = match proposed {
            Some(p) => results
                .iter()
                .filter(|r| r.strategy != "proposed")
                .map(|r| {
                    (
                        r.label(),
                        100.0 * (r.metrics.rms_sync_mm - p) / r.metrics.rms_sync_mm,
                    )
                })
                .collect(),
            None => Vec::new(),
        };
        rows.push(CaseRow {
            case: *case,
            results,
            proposed_lower_percent,
        });
    }
    let verdict = verdict_of(&rows, false);
    let gain_matched_verdict = matching.map(|_| verdict_of(&rows, true));
    Ok(LiftTable {
        seed,
        measurement: setup.measurement,
        effects: setup.sim.effects.enabled,
        k1,
        k2,
        gain_matching: matching,
        rows,
        verdict,
        gain_matched_verdict,
    })
}

/// The gain matching for the proposed coupling with `gains`: its scale and the crossovers of the
/// loop `loop_params` (at the twin's 1 kHz lift rate).
pub fn gain_matching(
    gains: CouplingGains,
    loop_params: &LiftLoopParams,
) -> Result<GainMatching, TwinError> {
    let scale = proposed_gain_scale(gains);
    let at = |k: f64| -> Result<f64, TwinError> {
        let mut p = *loop_params;
        p.period_s = 1e-3;
        p.feedback_gain_scale = k;
        Ok(LiftLoop::crossover_rad_s(&p)?)
    };
    Ok(GainMatching {
        scale,
        crossover_rad_s: at(1.0)?,
        matched_crossover_rad_s: [at(scale[0])?, at(scale[1])?],
    })
}

/// The results of one comparison set: the plain one, or the proposed method against the
/// gain-matched baselines.
fn set_of(row: &CaseRow, matched: bool) -> Vec<&StrategyResult> {
    row.results
        .iter()
        .filter(|r| r.strategy == "proposed" || r.gain_matched == matched)
        .collect()
}

fn sync_in(set: &[&StrategyResult], name: &str) -> Option<f64> {
    set.iter()
        .find(|r| r.strategy == name)
        .map(|r| r.metrics.rms_sync_mm)
}

fn verdict_of(rows: &[CaseRow], matched: bool) -> Verdict {
    let sets: Vec<Vec<&StrategyResult>> = rows.iter().map(|r| set_of(r, matched)).collect();
    let all_three = sets.iter().all(|s| s.len() == 3);
    let lowest = all_three.then(|| {
        sets.iter().all(|set| {
            let p = sync_in(set, "proposed").unwrap_or(f64::INFINITY);
            set.iter()
                .all(|x| x.strategy == "proposed" || x.metrics.rms_sync_mm > p)
        })
    });
    let loaded: Vec<&Vec<&StrategyResult>> = rows
        .iter()
        .zip(&sets)
        .filter(|(r, _)| r.case.loads_kg.iter().any(|m| *m > 0.0))
        .map(|(_, s)| s)
        .collect();
    let ms_worst = (all_three && !loaded.is_empty()).then(|| {
        loaded.iter().all(|set| {
            let m = sync_in(set, "master-slave").unwrap_or(0.0);
            set.iter()
                .all(|x| x.strategy == "master-slave" || x.metrics.rms_sync_mm < m)
        })
    });
    let names = ["independent", "master-slave", "proposed"];
    let with_paper: Vec<(f64, f64)> = rows
        .iter()
        .zip(&sets)
        .filter_map(|(r, set)| Some((r.case.paper_sync_um?, set)))
        .flat_map(|(paper, set)| {
            names
                .iter()
                .enumerate()
                .filter_map(|(i, n)| Some((sync_in(set, n)? * 1e3, paper[i])))
                .collect::<Vec<_>>()
        })
        .collect();
    let within = (!with_paper.is_empty()).then(|| {
        with_paper
            .iter()
            .all(|(twin, paper)| *twin >= paper / 3.0 && *twin <= paper * 3.0)
    });
    let ordering: Vec<(&'static str, Vec<&'static str>)> = rows
        .iter()
        .zip(&sets)
        .map(|(r, set)| {
            let mut v: Vec<&&StrategyResult> = set.iter().collect();
            v.sort_by(|a, b| a.metrics.rms_sync_mm.total_cmp(&b.metrics.rms_sync_mm));
            (r.case.name, v.iter().map(|x| x.strategy).collect())
        })
        .collect();
    let which = if matched {
        "against the gain-matched baselines, "
    } else {
        ""
    };
    let mut parts = Vec::new();
    match lowest {
        Some(true) => parts.push(format!(
            "{which}the twin REPRODUCES claim 1: proposed has the lowest RMS sync error in every load case"
        )),
        Some(false) => parts.push(format!(
            "{which}the twin does NOT reproduce claim 1 (proposed lowest sync error in every case)"
        )),
        None => parts.push("run all three strategies to check the ordering".to_string()),
    }
    match ms_worst {
        Some(true) => {
            parts.push("and claim 2: master-slave is worst in every loaded case".to_string())
        }
        Some(false) => parts
            .push("but NOT claim 2: master-slave is not worst in every loaded case".to_string()),
        None => {}
    }
    if let Some(w) = within {
        parts.push(if w {
            "every RMS sync error within 3x of the paper's".to_string()
        } else {
            "NOT every RMS sync error within 3x of the paper's".to_string()
        });
    }
    if all_three {
        let order: Vec<String> = ordering
            .iter()
            .map(|(case, o)| format!("{case}: {}", o.join(" < ")))
            .collect();
        parts.push(format!(
            "ordering (lowest sync first): {}",
            order.join("; ")
        ));
    }
    Verdict {
        proposed_lowest_in_all_cases: lowest,
        master_slave_worst_under_load: ms_worst,
        within_3x_of_paper: within,
        ordering,
        statement: parts.join("; "),
    }
}

impl LiftTable {
    /// The table as text (Figure 18 values in micrometres, Figure 19 percentages).
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "lift comparison (twin, seed {}, k1 = {}, k2 = {}, effects {}); errors RMS in um\n",
            self.seed,
            self.k1,
            self.k2,
            if self.effects { "on" } else { "off" }
        ));
        s.push_str(&format!(
            "feedback: {}; encoder-reading noise {} rad\n",
            self.measurement.feedback.describe(LEAD_MM),
            self.measurement.noise_rad
        ));
        if let Some(g) = &self.gain_matching {
            s.push_str(&format!(
                "gain-matched (gm): baselines' feedback x{:.2} (master) / x{:.2} (slave), the \
                 factors the proposed coupling puts on each carrier's own error; loop crossover \
                 {:.1} rad/s at x1, {:.1} / {:.1} rad/s matched\n",
                g.scale[0],
                g.scale[1],
                g.crossover_rad_s,
                g.matched_crossover_rad_s[0],
                g.matched_crossover_rad_s[1]
            ));
        }
        s.push_str(&format!(
            "{:<18} {:<18} {:>10} {:>10} {:>9} {:>9} {:>7} {:>13} {:>10}\n",
            "condition",
            "strategy",
            "track M",
            "track S",
            "sync",
            "max sync",
            "max V",
            "peak T N m",
            "paper sync"
        ));
        for row in &self.rows {
            for r in &row.results {
                let m = &r.metrics;
                let idx = ["independent", "master-slave", "proposed"]
                    .iter()
                    .position(|n| *n == r.strategy);
                let paper = match (row.case.paper_sync_um, idx, r.gain_matched) {
                    (Some(p), Some(i), false) => format!("{:.0}", p[i]),
                    _ => "-".to_string(),
                };
                s.push_str(&format!(
                    "{:<18} {:<18} {:>10.3} {:>10.3} {:>9.3} {:>9.3} {:>7.2} {:>6.2} {:>6.2} {:>10}\n",
                    row.case.name,
                    r.label(),
                    m.rms_tracking_mm[0] * 1e3,
                    m.rms_tracking_mm[1] * 1e3,
                    m.rms_sync_mm * 1e3,
                    m.max_sync_mm * 1e3,
                    m.max_command_v[0].max(m.max_command_v[1]),
                    m.peak_torque_nm[0],
                    m.peak_torque_nm[1],
                    paper,
                ));
            }
            for (n, p) in &row.proposed_lower_percent {
                s.push_str(&format!(
                    "{:<18} proposed sync error {:.1} % lower than {}\n",
                    row.case.name, p, n
                ));
            }
        }
        s.push_str(&format!("verdict: {}\n", self.verdict.statement));
        if let Some(v) = &self.gain_matched_verdict {
            s.push_str(&format!("gain-matched verdict: {}\n", v.statement));
        }
        s
    }
}

/// One grid point of the tuning.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TunePoint {
    /// k1.
    pub k1: f64,
    /// k2.
    pub k2: f64,
    /// Mean over the cases of sync(proposed) / sync(independent).
    pub score: f64,
    /// Whether tracking stayed within 1.5x independent in all cases.
    pub admissible: bool,
}

/// The tuning's grid and choice.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TuneResult {
    /// The seed used.
    pub seed: u64,
    /// The feedback path and noise tuned for.
    pub measurement: Measurement,
    /// Whether the simulated machine's effects were on.
    pub effects: bool,
    /// Every grid point.
    pub grid: Vec<TunePoint>,
    /// The chosen point.
    pub best: Option<TunePoint>,
}

/// The default grid: 0, 0.25, ..., 2 for both gains.
pub fn default_grid() -> Vec<f64> {
    (0..=8).map(|i| f64::from(i) * 0.25).collect()
}

/// The tuning procedure of the module doc over `k1s` x `k2s`, on `setup`.
pub fn tune(k1s: &[f64], k2s: &[f64], seed: u64, setup: &Setup) -> Result<TuneResult, TwinError> {
    let mut baseline = Vec::new();
    for case in &PAPER_CASES {
        baseline.push(run_case_with(
            SyncStrategy::Independent,
            case,
            seed,
            setup,
            [1.0; 2],
        )?);
    }
    let mut grid = Vec::new();
    for &k1 in k1s {
        for &k2 in k2s {
            let s = SyncStrategy::CrossCoupled(CouplingGains::new(k1, k2)?);
            let (mut score, mut admissible) = (0.0, true);
            for (case, base) in PAPER_CASES.iter().zip(&baseline) {
                let m = match run_case_with(s, case, seed, setup, [1.0; 2]) {
                    Ok(m) => m,
                    Err(TwinError::Supervision { .. }) => {
                        admissible = false;
                        continue;
                    }
                    Err(e) => return Err(e),
                };
                score += m.rms_sync_mm / base.rms_sync_mm / PAPER_CASES.len() as f64;
                admissible &= (0..2).all(|i| m.rms_tracking_mm[i] <= 1.5 * base.rms_tracking_mm[i]);
            }
            grid.push(TunePoint {
                k1,
                k2,
                score,
                admissible,
            });
        }
    }
    let best = grid
        .iter()
        .filter(|p| p.admissible)
        .copied()
        .min_by(|a, b| {
            a.score
                .total_cmp(&b.score)
                .then((a.k1 + a.k2).total_cmp(&(b.k1 + b.k2)))
        });
    Ok(TuneResult {
        seed,
        measurement: setup.measurement,
        effects: setup.sim.effects.enabled,
        grid,
        best,
    })
}

impl TuneResult {
    /// The grid and choice as text.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "k1/k2 grid search on seed {}, feedback {} (score = mean over the 3 load cases of sync(proposed)/sync(independent); * = tracking over 1.5x independent)\n",
            self.seed,
            self.measurement.feedback.describe(LEAD_MM)
        );
        for p in &self.grid {
            s.push_str(&format!(
                "k1 = {:<5} k2 = {:<5} score = {:.4}{}\n",
                p.k1,
                p.k2,
                p.score,
                if p.admissible { "" } else { " *" }
            ));
        }
        match self.best {
            Some(b) => s.push_str(&format!(
                "chosen: k1 = {}, k2 = {} (score {:.4})\n",
                b.k1, b.k2, b.score
            )),
            None => s.push_str("no admissible grid point\n"),
        }
        s
    }
}

/// The comparison repeated over several noise seeds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SeedSweep {
    /// The seeds run.
    pub seeds: Vec<u64>,
    /// The feedback path and noise.
    pub measurement: Measurement,
    /// Whether the simulated machine's effects were on.
    pub effects: bool,
    /// Per load case and strategy: (case, strategy, mean, min, max RMS sync error in mm).
    pub sync_mm: Vec<(&'static str, &'static str, f64, f64, f64)>,
    /// Seeds for which the proposed method had the lowest sync error in every case.
    pub proposed_lowest_count: usize,
    /// Seeds for which master-slave had the highest sync error in every loaded case.
    pub master_slave_worst_count: usize,
}

/// Run [`lift_table_with`] (no gain matching) for each seed on `setup` and summarise how often
/// the paper's two claims hold.
pub fn seed_sweep(
    strategies: &[SyncStrategy],
    cases: &[LoadCase],
    seeds: &[u64],
    setup: &Setup,
) -> Result<SeedSweep, TwinError> {
    let mut tables = Vec::new();
    for seed in seeds {
        tables.push(lift_table_with(strategies, cases, *seed, setup, false)?);
    }
    let mut sync_mm = Vec::new();
    for (ci, case) in cases.iter().enumerate() {
        for (si, s) in strategies.iter().enumerate() {
            let v: Vec<f64> = tables
                .iter()
                .filter_map(|t| t.rows.get(ci)?.results.get(si))
                .map(|r| r.metrics.rms_sync_mm)
                .collect();
            let n = v.len().max(1) as f64;
            let mean = v.iter().sum::<f64>() / n;
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            let max = v.iter().copied().fold(0.0, f64::max);
            sync_mm.push((case.name, s.name(), mean, min, max));
        }
    }
    Ok(SeedSweep {
        seeds: seeds.to_vec(),
        measurement: setup.measurement,
        effects: setup.sim.effects.enabled,
        sync_mm,
        proposed_lowest_count: tables
            .iter()
            .filter(|t| t.verdict.proposed_lowest_in_all_cases == Some(true))
            .count(),
        master_slave_worst_count: tables
            .iter()
            .filter(|t| t.verdict.master_slave_worst_under_load == Some(true))
            .count(),
    })
}

impl SeedSweep {
    /// The sweep as text.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "seed sweep over {} seeds ({:?}), feedback {}; RMS sync error in um\n",
            self.seeds.len(),
            self.seeds,
            self.measurement.feedback.describe(LEAD_MM)
        );
        s.push_str(&format!(
            "{:<18} {:<13} {:>9} {:>9} {:>9}\n",
            "condition", "strategy", "mean", "min", "max"
        ));
        for (case, strategy, mean, min, max) in &self.sync_mm {
            s.push_str(&format!(
                "{case:<18} {strategy:<13} {:>9.3} {:>9.3} {:>9.3}\n",
                mean * 1e3,
                min * 1e3,
                max * 1e3
            ));
        }
        s.push_str(&format!(
            "proposed lowest in every case: {} of {} seeds; master-slave worst in every loaded case: {} of {} seeds\n",
            self.proposed_lowest_count,
            self.seeds.len(),
            self.master_slave_worst_count,
            self.seeds.len()
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tuning_picks_the_lowest_admissible_score_of_its_grid() {
        let t = tune(&[0.0, 0.25], &[1.25], TUNING_SEED, &Setup::paper_machine()).unwrap();
        assert_eq!(t.grid.len(), 2);
        let best = t.best.unwrap();
        let min = t
            .grid
            .iter()
            .filter(|p| p.admissible)
            .map(|p| p.score)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(best.score, min);
        assert!(t.to_text().contains("chosen: k1 = "));
    }

    #[test]
    fn the_tuned_gains_are_the_procedures_choice_around_them() {
        // The full grid is `drivebus sim lift --tune`; here its neighbourhood of the stored
        // choice, which must pick the stored constants again (they are not hand-edited).
        // Within the grid's 0 ..= 2.
        let around = |k: f64| {
            let mut v: Vec<f64> = [k - 0.25, k, k + 0.25]
                .into_iter()
                .filter(|x| (0.0..=2.0).contains(x))
                .collect();
            v.dedup();
            v
        };
        let (k1s, k2s) = (around(TUNED_K1), around(TUNED_K2));
        let t = tune(&k1s, &k2s, TUNING_SEED, &Setup::paper_machine()).unwrap();
        let best = t.best.unwrap();
        assert_eq!((best.k1, best.k2), (TUNED_K1, TUNED_K2), "{}", t.to_text());
    }
}
