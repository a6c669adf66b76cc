//! Number formats of the tables, plots and terminal text.

use super::stats::Interval;

/// σ without trailing zeros: 0, 0.02, 0.1.
pub fn fmt_sigma(s: f64) -> String {
    let t = format!("{s:.4}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t.is_empty() || t == "-0" {
        "0".into()
    } else {
        t.into()
    }
}

/// `498.7 ± 3.2`, or `498.7 ± –` for one seed.
pub fn fmt_pm(mean: f64, std: Option<f64>, prec: usize) -> String {
    match std {
        Some(s) => format!("{mean:.prec$} ± {s:.prec$}"),
        None => format!("{mean:.prec$} ± –"),
    }
}

/// `499.0 [497.2, 499.8]`.
pub fn fmt_iqm(iqm: f64, ci: Option<Interval>, prec: usize) -> String {
    match ci {
        Some(ci) => format!("{iqm:.prec$} [{:.prec$}, {:.prec$}]", ci.lo, ci.hi),
        None => format!("{iqm:.prec$}"),
    }
}

/// `4,610`.
pub fn fmt_thousands(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let s = format!("{:.0}", v.abs());
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(ch);
    }
    if v < 0.0 { format!("-{out}") } else { out }
}

/// Decimals that show `v` to 3 significant digits (at most 4 decimals):
/// 38.7, 2.50, 0.0349. Wall-clock times span orders of magnitude.
pub fn sig_decimals(v: f64) -> usize {
    if !v.is_finite() || v == 0.0 {
        return 2;
    }
    (2 - v.abs().log10().floor() as i64).clamp(0, 4) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigma_formatting() {
        assert_eq!(fmt_sigma(0.0), "0");
        assert_eq!(fmt_sigma(0.02), "0.02");
        assert_eq!(fmt_sigma(0.1), "0.1");
        assert_eq!(fmt_sigma(1.0), "1");
    }

    #[test]
    fn number_formats() {
        assert_eq!(fmt_pm(498.66, Some(3.21), 1), "498.7 ± 3.2");
        assert_eq!(fmt_pm(14.6, None, 1), "14.6 ± –");
        assert_eq!(
            fmt_iqm(
                499.0,
                Some(Interval {
                    lo: 497.25,
                    hi: 499.8
                }),
                1
            ),
            "499.0 [497.2, 499.8]"
        );
        assert_eq!(sig_decimals(38.7), 1);
        assert_eq!(sig_decimals(2.5), 2);
        assert_eq!(sig_decimals(0.0349), 4);
        assert_eq!(sig_decimals(123.4), 0);
        assert_eq!(fmt_thousands(4610.0), "4,610");
        assert_eq!(fmt_thousands(36.0), "36");
        assert_eq!(fmt_thousands(1234567.0), "1,234,567");
        assert_eq!(fmt_thousands(-1000.0), "-1,000");
    }
}
