//! Tick labels: as many decimals as the tick step needs, never `-0`.

/// Decimals that show the step between neighbouring `ticks` (sorted or not): 0 for a step of
/// 1 or more, 1 for 0.5 or 0.1, 2 for 0.05.
pub(super) fn decimals(ticks: &[f64]) -> usize {
    let mut sorted: Vec<f64> = ticks.iter().copied().filter(|t| t.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let step = sorted
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min);
    if !step.is_finite() {
        return 0;
    }
    // The step is 1, 2 or 5 times a power of ten: its exponent gives the decimals (with a
    // little slack for the step's own rounding).
    let exponent = (step * (1.0 + 1e-9)).log10().floor();
    if exponent >= 0.0 {
        0
    } else {
        (-exponent) as usize
    }
}

/// `v` with `decimals` decimals; `-0` becomes `0`.
pub(super) fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_owned()
    } else {
        s
    }
}

/// A tick of a logarithmic axis (1, 2 or 5 times a power of ten): its shortest exact form
/// (`0.02`, `5`, `100`).
pub(super) fn log_tick(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    let exponent = v.log10().floor();
    let decimals = if exponent >= 0.0 {
        0
    } else {
        (-exponent) as usize
    };
    fixed(v, decimals)
}

/// The name of the level at `v` on a named axis: `names[i]` at `v == i`, nothing between.
pub(super) fn named(v: f64, names: &[String]) -> String {
    let i = v.round();
    if (v - i).abs() > 1e-6 || i < 0.0 {
        return String::new();
    }
    names.get(i as usize).cloned().unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimals_follow_the_step() {
        assert_eq!(decimals(&[0.0, 5.0, 10.0]), 0);
        assert_eq!(decimals(&[0.0, 0.5, 1.0]), 1);
        assert_eq!(decimals(&[0.1, 0.2, 0.3]), 1);
        assert_eq!(decimals(&[-0.05, 0.0, 0.05]), 2);
        assert_eq!(decimals(&[2.0]), 0);
        assert_eq!(fixed(-0.0001, 2), "0.00");
        assert_eq!(fixed(-1.5, 1), "-1.5");
        assert_eq!(log_tick(0.02), "0.02");
        assert_eq!(log_tick(200.0), "200");
        let names = vec!["a".to_owned(), "b".to_owned()];
        assert_eq!(named(1.0, &names), "b");
        assert_eq!(named(0.5, &names), "");
        assert_eq!(named(7.0, &names), "");
    }
}
