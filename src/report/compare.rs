//! Statistics that compare agents (rliable; Agarwal et al., NeurIPS 2021):
//! the probability of improvement P(X > Y) of every agent pair with its
//! stratified-bootstrap 95% CI, and performance profiles — the fraction of
//! runs (per-seed mean returns) and of evaluation episodes whose return is
//! ≥ τ, over a grid of τ.

use std::fmt::Write as _;

use super::format::fmt_sigma;
use super::stats::{self, Bootstrap};
use super::tables::{header, per_seed, row, table1_sigma};
use super::{PlantResults, Series, Study};

/// Bootstrap of the comparison tables: rliable's 2,000 resamples, 95%, the matrix seed.
fn bootstrap(study: &Study) -> Bootstrap {
    Bootstrap {
        resamples: 2000,
        confidence: 0.95,
        seed: study.meta.seed,
    }
}

/// The τ grid of a plant's performance-profile table: CartPole's landmarks
/// (a random policy's ~22, the v0/v1 "solved" returns 195 and 475, the
/// horizon 500) when the returns lie in [0, 500]; otherwise six evenly
/// spaced points from the lowest to the highest evaluation return.
pub fn profile_taus(plant: &PlantResults, sigma: f64) -> Vec<f64> {
    let (lo, hi) = plant
        .series
        .iter()
        .flat_map(|se| &se.cells)
        .flat_map(|c| {
            let eps = c.episode_returns(sigma, c.at_sigma(sigma).is_some_and(|r| r.greedy));
            let means = c.at_sigma(sigma).map(|r| r.mean_return);
            eps.iter().copied().chain(means)
        })
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return Vec::new();
    }
    if plant.name == "cartpole" && lo >= 0.0 && hi <= 500.0 {
        return vec![25.0, 100.0, 195.0, 300.0, 400.0, 475.0, 500.0];
    }
    (0..6).map(|i| lo + (hi - lo) * i as f64 / 5.0).collect()
}

/// The per-episode returns of every seed of `se` at σ in its primary mode.
pub fn pooled_episodes(se: &Series, sigma: f64) -> Vec<f64> {
    se.cells
        .iter()
        .flat_map(|c| {
            let greedy = c.at_sigma(sigma).is_some_and(|r| r.greedy);
            c.episode_returns(sigma, greedy).iter().copied()
        })
        .collect()
}

fn fmt_tau(t: f64) -> String {
    if t.fract() == 0.0 {
        format!("{t:.0}")
    } else {
        format!("{t:.3}")
    }
}

/// Probability of improvement for every ordered pair (X listed before Y), on
/// the per-seed mean evaluation return at the Table I σ.
pub(super) fn probability_of_improvement(study: &Study, plant: &PlantResults) -> String {
    let sigma = table1_sigma(study);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Probability of improvement — P(X > Y) at σ = {}\n",
        fmt_sigma(sigma)
    );
    let _ = writeln!(
        s,
        "*P(X > Y): the probability that a training run (seed) of X has a higher mean \
         evaluation return than one of Y, ties counting ½ (the Mann-Whitney U statistic / nm; \
         rliable's probability of improvement), on {}. 95% CI: percentile interval of 2,000 \
         bootstrap resamples of X's and Y's seeds, drawn independently and stratified by \
         plant, seeded by the matrix seed. P(Y > X) = 1 − P(X > Y). A CI that excludes 0.5 \
         is a difference the seeds support.*\n",
        study.protocol_short()
    );
    s.push_str(&header(
        &["X", "Y", "P(X > Y)", "95% CI"].map(String::from),
        2,
    ));
    let opts = bootstrap(study);
    for (i, x) in plant.series.iter().enumerate() {
        for y in &plant.series[i + 1..] {
            let xs = per_seed(x, sigma, |r| r.mean_return);
            let ys = per_seed(y, sigma, |r| r.mean_return);
            let key = format!("poi/{}/{}/{}", plant.name, x.label, y.label);
            let (p, ci) = stats::prob_improvement_ci(&[&xs], &[&ys], &opts, &key);
            let ci = ci.map_or("–".into(), |c| format!("[{:.2}, {:.2}]", c.lo, c.hi));
            let p = if p.is_nan() {
                "–".into()
            } else {
                format!("{p:.2}")
            };
            s.push_str(&row(&[
                format!("`{}`", x.label),
                format!("`{}`", y.label),
                p,
                ci,
            ]));
        }
    }
    s
}

/// The performance-profile table: per agent and τ, the fraction of runs and
/// of evaluation episodes with return ≥ τ.
pub(super) fn performance_profiles(study: &Study, plant: &PlantResults) -> String {
    let sigma = table1_sigma(study);
    let taus = profile_taus(plant, sigma);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Performance profiles — fraction with return ≥ τ at σ = {}\n",
        fmt_sigma(sigma)
    );
    let _ = writeln!(
        s,
        "*Each cell: fraction of **runs** (per-seed mean evaluation return) / fraction of all \
         n·M evaluation **episodes** with return ≥ τ ({}; rliable's performance profile). For \
         CartPole, τ = 500 is the success rate and 195 / 475 are the v0 / v1 \"solved\" \
         returns. The episode fractions need each cell's eval_episodes.csv (\"–\" without it).*\n",
        study.protocol_short()
    );
    let mut cols = vec!["Agent".to_string()];
    cols.extend(taus.iter().map(|t| format!("τ = {}", fmt_tau(*t))));
    s.push_str(&header(&cols, 1));
    for se in &plant.series {
        let runs = stats::performance_profile(&per_seed(se, sigma, |r| r.mean_return), &taus);
        let eps = stats::performance_profile(&pooled_episodes(se, sigma), &taus);
        let mut cells = vec![format!("`{}`", se.label)];
        for (r, e) in runs.iter().zip(&eps) {
            let e = if e.is_nan() {
                "–".into()
            } else {
                format!("{e:.2}")
            };
            cells.push(format!("{r:.2} / {e}"));
        }
        s.push_str(&row(&cells));
    }
    s
}
