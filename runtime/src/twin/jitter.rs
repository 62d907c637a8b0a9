//! Controller cycle jitter: how late each cycle starts, drawn from a measured lateness
//! distribution (the schedule's own histogram, [`crate::schedule::LogHistogram`], or its
//! percentiles as a config gives them).
//!
//! The distribution is kept as its inverse CDF at a few quantiles (linear between them); a draw
//! maps a uniform number through it, so the tail of the measurement (the rare late cycle) is
//! reproduced as often as it was measured. Seeded: a twin run repeats exactly.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::error::TwinError;
use crate::schedule::LogHistogram;

/// Quantiles kept of a measured histogram.
const QUANTILES: [f64; 8] = [0.0, 0.5, 0.9, 0.99, 0.999, 0.9999, 0.99999, 1.0];

/// A cycle lateness distribution: its inverse CDF at increasing quantiles.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CycleJitter {
    /// `(quantile, lateness s)`, quantiles from 0 to 1, lateness non-decreasing.
    points: [(f64, f64); 8],
    /// How many of `points` are used.
    len: usize,
}

impl CycleJitter {
    /// From the percentiles p50, p99, p99.9 and max in microseconds (e.g. a schedule report);
    /// `None` if any is negative or not finite, or they decrease.
    pub fn from_percentiles_us(p: [f64; 4]) -> Option<Self> {
        let ok = p.iter().all(|x| x.is_finite() && *x >= 0.0) && p.windows(2).all(|w| w[0] <= w[1]);
        if !ok {
            return None;
        }
        let mut points = [(1.0, 0.0); 8];
        let qs = [
            (0.0, 0.0),
            (0.5, p[0]),
            (0.99, p[1]),
            (0.999, p[2]),
            (1.0, p[3]),
        ];
        for (slot, (q, us)) in points.iter_mut().zip(qs) {
            *slot = (q, us * 1e-6);
        }
        Some(Self { points, len: 5 })
    }

    /// From a schedule's lateness histogram (ns); `None` when it is empty.
    pub fn from_histogram(h: &LogHistogram) -> Option<Self> {
        if h.count() == 0 {
            return None;
        }
        let mut points = [(1.0, 0.0); 8];
        for (slot, q) in points.iter_mut().zip(QUANTILES) {
            let ns = if q == 0.0 {
                h.min_ns()
            } else {
                h.quantile_ns(q)
            };
            *slot = (q, ns as f64 * 1e-9);
        }
        Some(Self { points, len: 8 })
    }

    /// From a real-time run's report (`drivebus run --report DIR` writes it as
    /// `DIR/metrics.json`, docs/json/run.md): the cycle task's measured start lateness,
    /// `timing.lateness` `p50_ns`, `p99_ns`, `p999_ns` and `max_ns`. Refused, naming the key,
    /// when the text is not JSON, is not a run report of the same `schema`, was not run on real
    /// time (a simulated-time run and the twin run on the grid: their lateness is no
    /// measurement), or lacks a percentile or gives one that is negative or decreasing.
    pub fn from_run_report(json: &str) -> Result<Self, TwinError> {
        let bad = |key: &'static str, why: String| TwinError::RunReport { key, why };
        let doc: serde_json::Value = serde_json::from_str(json)
            .map_err(|e| bad("metrics.json", format!("not JSON: {e}")))?;
        let schema = crate::forklift::runner::REPORT_SCHEMA;
        if doc["schema"].as_u64() != Some(u64::from(schema)) {
            return Err(bad(
                "schema",
                format!(
                    "{} (this build reads run reports of schema {schema})",
                    doc["schema"]
                ),
            ));
        }
        if doc["clock"].as_str() != Some("real time") {
            return Err(bad(
                "clock",
                format!(
                    "{} (only a real-time run measures its cycles' lateness)",
                    doc["clock"]
                ),
            ));
        }
        let lateness = &doc["timing"]["lateness"];
        let mut p_us = [0.0; 4];
        for (slot, key) in p_us
            .iter_mut()
            .zip(["p50_ns", "p99_ns", "p999_ns", "max_ns"])
        {
            *slot = lateness[key].as_f64().ok_or_else(|| {
                bad(
                    "timing.lateness",
                    format!("{key} is {} (a number of ns expected)", lateness[key]),
                )
            })? * 1e-3;
        }
        Self::from_percentiles_us(p_us).ok_or_else(|| {
            bad(
                "timing.lateness",
                format!("{lateness} (non-negative and non-decreasing p50 <= p99 <= p999 <= max expected)"),
            )
        })
    }

    /// The lateness at quantile `u` in [0, 1], s.
    pub fn at_quantile_s(&self, u: f64) -> f64 {
        let pts = &self.points[..self.len];
        let u = u.clamp(0.0, 1.0);
        for w in pts.windows(2) {
            let ((q0, t0), (q1, t1)) = (w[0], w[1]);
            if u <= q1 {
                return if q1 > q0 {
                    t0 + (t1 - t0) * (u - q0) / (q1 - q0)
                } else {
                    t1
                };
            }
        }
        pts.last().map_or(0.0, |p| p.1)
    }

    /// The largest lateness, s.
    pub fn max_s(&self) -> f64 {
        self.points[..self.len].last().map_or(0.0, |p| p.1)
    }
}

/// Draws of a [`CycleJitter`] from a seeded generator (allocation-free).
#[derive(Debug, Clone)]
pub struct JitterSource {
    jitter: CycleJitter,
    rng: ChaCha8Rng,
}

impl JitterSource {
    /// A source of `jitter` seeded with `seed`.
    pub fn new(jitter: CycleJitter, seed: u64) -> Self {
        Self {
            jitter,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// One cycle's lateness, s.
    #[inline]
    pub fn draw_s(&mut self) -> f64 {
        let u: f64 = self.rng.random();
        self.jitter.at_quantile_s(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_follow_the_measured_percentiles() {
        let j = CycleJitter::from_percentiles_us([10.0, 100.0, 1000.0, 3000.0]).unwrap();
        let mut s = JitterSource::new(j, 3);
        let mut v: Vec<f64> = (0..200_000).map(|_| s.draw_s()).collect();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[((v.len() as f64) * p) as usize];
        assert!((q(0.5) - 10e-6).abs() < 1e-6, "{}", q(0.5));
        assert!((q(0.99) - 100e-6).abs() < 5e-6, "{}", q(0.99));
        assert!(v.last().copied().unwrap() <= 3000e-6);
        assert!(CycleJitter::from_percentiles_us([5.0, 1.0, 2.0, 3.0]).is_none());
    }

    fn report(clock: &str, lateness: &str) -> String {
        format!(
            r#"{{"schema": {}, "clock": "{clock}", "timing": {{"name": "machine cycle", "lateness": {lateness}}}}}"#,
            crate::forklift::runner::REPORT_SCHEMA
        )
    }

    #[test]
    fn a_real_time_run_report_gives_its_measured_lateness() {
        let ok = report(
            "real time",
            r#"{"p50_ns": 15359, "p99_ns": 1441791, "p999_ns": 9437183, "max_ns": 36425052}"#,
        );
        let j = CycleJitter::from_run_report(&ok).unwrap();
        assert!((j.max_s() - 36.425052e-3).abs() < 1e-12);
        assert!((j.at_quantile_s(0.5) - 15.359e-6).abs() < 1e-12);
        assert!((j.at_quantile_s(0.99) - 1441.791e-6).abs() < 1e-12);
    }

    #[test]
    fn a_report_without_a_measured_lateness_is_refused_naming_the_key() {
        let good = r#"{"p50_ns": 1, "p99_ns": 2, "p999_ns": 3, "max_ns": 4}"#;
        let why = |text: &str| match CycleJitter::from_run_report(text) {
            Err(TwinError::RunReport { key, why }) => format!("{key}: {why}"),
            other => panic!("{other:?}"),
        };
        assert!(why("{ not json").starts_with("metrics.json: not JSON"));
        assert!(why(&report("simulated time", good)).starts_with("clock: \"simulated time\""));
        assert!(why(&report("twin", good)).starts_with("clock: \"twin\""));
        let missing = why(&report(
            "real time",
            r#"{"p50_ns": 1, "p99_ns": 2, "max_ns": 4}"#,
        ));
        assert!(missing.contains("p999_ns is null"), "{missing}");
        let decreasing = why(&report(
            "real time",
            r#"{"p50_ns": 5, "p99_ns": 2, "p999_ns": 3, "max_ns": 4}"#,
        ));
        assert!(decreasing.starts_with("timing.lateness: "), "{decreasing}");
        let old = why(r#"{"schema": 999, "clock": "real time"}"#);
        assert!(old.starts_with("schema: 999"), "{old}");
    }

    #[test]
    fn a_schedule_histogram_gives_its_own_distribution() {
        let mut h = LogHistogram::new();
        for i in 0..1000u64 {
            h.record(1000 + i);
        }
        h.record(5_000_000);
        let j = CycleJitter::from_histogram(&h).unwrap();
        assert!((j.max_s() - 5e-3).abs() < 1e-9);
        assert!((j.at_quantile_s(0.5) - 1.5e-6).abs() < 0.1e-6);
        assert!(CycleJitter::from_histogram(&LogHistogram::new()).is_none());
    }
}
