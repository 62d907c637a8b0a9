//! What an identification reports: the JSON of `drivebus ident --json` (schema 1), the text,
//! the config snippet that makes the identified models the controllers' nominal models, and the
//! Bode plots (measured and fitted) of `--report DIR`.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::analysis::{BodePoint, ChannelResult, Identification, Outcome};
use super::chirp::Sweep;
use super::model::PlantKind;
use super::plan::IdentPlan;
use crate::plot::{Axis, Figure, Panel, PlotError, Trace};

/// The JSON schema version.
pub const SCHEMA: u32 = 1;

/// `{"schema": 1, "kind": "lift", "carriers": [..]}` or `{"schema": 1, "kind": "wheel",
/// "wheels": [..]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentJson {
    /// Always [`SCHEMA`].
    pub schema: u32,
    /// The kind and its channels.
    #[serde(flatten)]
    pub channels: JsonChannels,
}

/// The channels under their kind's key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum JsonChannels {
    /// The four wheels, FL FR RL RR.
    Wheel {
        /// One per wheel.
        wheels: Vec<JsonChannel>,
    },
    /// The two carriers, master then slave.
    Lift {
        /// One per carrier.
        carriers: Vec<JsonChannel>,
    },
}

/// One channel's result, exactly `{"j_n": .., "b_n": .., "fit_pct": ..}` (the spreads, the band
/// and the channel's name are in the text and `ident.txt`); when it is not identifiable the
/// numbers are null and `not_identifiable` says why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JsonChannel {
    /// Identified J_n.
    pub j_n: Option<f64>,
    /// Identified B_n.
    pub b_n: Option<f64>,
    /// Fit %, MATLAB `compare`'s NRMSE on the time-domain output.
    pub fit_pct: Option<f64>,
    /// Why it is not identifiable, in words (absent when it is).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub not_identifiable: Option<String>,
}

impl From<&ChannelResult> for JsonChannel {
    fn from(c: &ChannelResult) -> Self {
        match &c.outcome {
            Outcome::Identified(fit) => Self {
                j_n: Some(fit.params.j_n),
                b_n: Some(fit.params.b_n),
                fit_pct: Some(fit.fit_pct).filter(|x| x.is_finite()),
                not_identifiable: None,
            },
            Outcome::NotIdentifiable(why) => Self {
                j_n: None,
                b_n: None,
                fit_pct: None,
                not_identifiable: Some(why.to_string()),
            },
        }
    }
}

impl From<&Identification> for IdentJson {
    fn from(id: &Identification) -> Self {
        let list = id.channels.iter().map(JsonChannel::from).collect();
        Self {
            schema: SCHEMA,
            channels: match id.kind {
                PlantKind::Wheel => JsonChannels::Wheel { wheels: list },
                PlantKind::Lift => JsonChannels::Lift { carriers: list },
            },
        }
    }
}

/// `x` to `digits` significant digits, as a config file would have it.
fn significant(x: f64, digits: i32) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let decimals = (digits - 1 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

/// The run in words: the excitation, then per channel the identified model with its spread and
/// fit %, or why it is not identifiable.
pub fn text(plan: &IdentPlan, id: &Identification) -> String {
    let c = plan.spec().chirp;
    let sweep = match c.sweep {
        Sweep::Linear => "linear",
        Sweep::Logarithmic => "logarithmic",
    };
    let kind = id.kind;
    let mut s = String::new();
    let _ = write!(
        s,
        "{} identification: {} {}s, {sweep} chirp {}-{} Hz for {} s at {} {}",
        kind.name(),
        id.channels.len(),
        kind.channel_word(),
        c.f0_hz,
        c.f1_hz,
        c.duration_s,
        c.amplitude,
        kind.command_unit()
    );
    if let Some(hold) = plan.spec().hold_hz {
        let _ = write!(s, ", held by a {hold} Hz position loop");
    }
    if let Some(offset) = plan.offset_mm() {
        let _ = write!(s, " around {offset} mm");
    }
    let _ = writeln!(
        s,
        "; {} samples at {} Hz, {} missed cycles filled, measurement latency {} ms",
        id.samples,
        significant(1.0 / id.period_s, 4),
        id.missing_cycles,
        significant(id.delay_s * 1e3, 3)
    );
    for ch in &id.channels {
        match &ch.outcome {
            Outcome::Identified(f) => {
                let pct = |spread: f64, v: f64| 100.0 * spread / v;
                let _ = writeln!(
                    s,
                    "  {:>6}: J_n = {} +- {:.2} %, B_n = {} +- {:.2} %, fit {:.2} % ({} bins \
                     {:.2}-{:.2} Hz, coherence >= {:.3}, {} segments)",
                    ch.name,
                    significant(f.params.j_n, 5),
                    pct(f.j_n_spread, f.params.j_n),
                    significant(f.params.b_n, 5),
                    pct(f.b_n_spread, f.params.b_n),
                    f.fit_pct,
                    f.bins_used,
                    f.band_hz.0,
                    f.band_hz.1,
                    f.coherence_min,
                    f.segments
                );
            }
            Outcome::NotIdentifiable(why) => {
                let _ = writeln!(s, "  {:>6}: {why}", ch.name);
            }
        }
    }
    s
}

/// The config snippet that sets the identified model as the controllers' nominal model: the
/// config has one nominal model per kind, so the snippet takes the mean of the identified
/// channels and lists each in a comment. None when no channel was identified.
pub fn config_snippet(id: &Identification) -> Option<String> {
    let fits: Vec<_> = id
        .channels
        .iter()
        .filter_map(|c| match &c.outcome {
            Outcome::Identified(f) => Some((c.name.as_str(), f.params)),
            Outcome::NotIdentifiable(_) => None,
        })
        .collect();
    if fits.is_empty() {
        return None;
    }
    let n = fits.len() as f64;
    let j = fits.iter().map(|(_, p)| p.j_n).sum::<f64>() / n;
    let b = fits.iter().map(|(_, p)| p.b_n).sum::<f64>() / n;
    let (table, unit_j, unit_b) = match id.kind {
        PlantKind::Wheel => ("gains.wheel", "", ""),
        PlantKind::Lift => ("gains.lift", " V s^2/rad", " V s/rad"),
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# drivebus ident {}: the identified model as the {} loops' nominal model,",
        id.kind.name(),
        id.kind.name()
    );
    let _ = writeln!(
        s,
        "# the mean of {} of {} {}s:",
        fits.len(),
        id.channels.len(),
        id.kind.channel_word()
    );
    for (name, p) in &fits {
        let _ = writeln!(
            s,
            "#   {name}: J_n = {}, B_n = {}",
            significant(p.j_n, 5),
            significant(p.b_n, 5)
        );
    }
    for c in &id.channels {
        if let Outcome::NotIdentifiable(why) = &c.outcome {
            let _ = writeln!(s, "#   {}: {why}", c.name);
        }
    }
    let _ = writeln!(s, "[{table}]");
    let _ = writeln!(
        s,
        "nominal_inertia = {}{}",
        significant(j, 5),
        comment(unit_j)
    );
    let _ = writeln!(
        s,
        "nominal_damping = {}{}",
        significant(b, 5),
        comment(unit_b)
    );
    Some(s)
}

fn comment(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!("   #{unit}")
    }
}

/// The Bode plots, one figure per channel (magnitude over phase against the frequency on a
/// log axis): measured, the fitted model as the record sees it (ZOH at the loop rate) and the
/// fitted continuous model. `(file name, SVG)` pairs.
pub fn bode_plots(id: &Identification) -> Result<Vec<(String, String)>, PlotError> {
    let mut files = Vec::new();
    for ch in &id.channels {
        let pts = |get: &dyn Fn(&BodePoint) -> Option<f64>| -> Vec<(f64, f64)> {
            ch.bode
                .iter()
                .filter_map(|p| get(p).map(|v| (p.f_hz, v)))
                .collect()
        };
        let three = |measured: fn(&BodePoint) -> f64,
                     fitted: fn(&BodePoint) -> Option<f64>,
                     model: fn(&BodePoint) -> Option<f64>| {
            vec![
                Trace::measured("measured", pts(&|p| Some(measured(p)))),
                Trace::measured("fitted (sampled)", pts(&|p| fitted(p))),
                Trace::measured("fitted P(s)", pts(&|p| model(p))),
            ]
        };
        let figure = Figure {
            title: format!("{} {}: Bode plot", id.kind.name(), ch.name),
            x: Axis::log("frequency", "Hz"),
            panels: vec![
                Panel {
                    y: Axis::linear("magnitude", "dB"),
                    traces: three(|p| p.measured_db, |p| p.fitted_db, |p| p.model_db),
                },
                Panel {
                    y: Axis::linear("phase", "deg"),
                    traces: three(|p| p.measured_deg, |p| p.fitted_deg, |p| p.model_deg),
                },
            ],
        };
        files.push((
            format!("bode_{}_{}.svg", id.kind.name(), ch.name),
            figure.svg()?,
        ));
    }
    Ok(files)
}

/// Everything `--report DIR` writes but the JSON (which the command writes with its own
/// serializer): the Bode plots, `ident.txt` and, when any channel was identified, `nominal.toml`.
pub fn report_files(
    plan: &IdentPlan,
    id: &Identification,
) -> Result<Vec<(String, String)>, PlotError> {
    let mut files = bode_plots(id)?;
    files.push(("ident.txt".into(), text(plan, id)));
    if let Some(snippet) = config_snippet(id) {
        files.push(("nominal.toml".into(), snippet));
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(significant(0.0073969, 5), "0.0073969");
        assert_eq!(significant(0.435712, 5), "0.43571");
        assert_eq!(significant(123.456, 3), "123");
    }
}
