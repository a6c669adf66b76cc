//! Statistics for few-seed RL results: mean and sample std across seeds, the
//! interquartile mean (IQM) and its stratified-bootstrap confidence interval,
//! following Agarwal et al., "Deep RL at the Edge of the Statistical Precipice"
//! (NeurIPS 2021) and its `rliable` library.
//!
//! Conventions, chosen to match the Python reference implementations so a
//! reader can check our numbers with numpy/scipy:
//! - [`sample_std`] divides by n − 1 (`numpy.std(x, ddof=1)`);
//! - [`iqm`] is `scipy.stats.trim_mean(x, 0.25)`: cut ⌊n/4⌋ scores from each
//!   end of the sorted scores and average the rest (so with 5 seeds it is the
//!   mean of the middle 3, with 3 or fewer seeds it is the plain mean);
//! - [`percentile`] interpolates linearly between order statistics
//!   (`numpy.percentile`'s default), which is how `rliable` turns bootstrap
//!   replicates into a percentile interval.

use crate::rng::{self, Rng};

/// Arithmetic mean; NaN for an empty slice.
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    x.iter().sum::<f64>() / x.len() as f64
}

/// Sample standard deviation (divides by n − 1); `None` with fewer than two values.
pub fn sample_std(x: &[f64]) -> Option<f64> {
    if x.len() < 2 {
        return None;
    }
    let m = mean(x);
    let ss: f64 = x.iter().map(|v| (v - m) * (v - m)).sum();
    Some((ss / (x.len() - 1) as f64).sqrt())
}

/// Sorts a copy of `x` (NaN last, so a NaN score is visible rather than lost).
fn sorted(x: &[f64]) -> Vec<f64> {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    v
}

/// Interquartile mean: `scipy.stats.trim_mean(x, 0.25)`. NaN for an empty slice.
pub fn iqm(x: &[f64]) -> f64 {
    let v = sorted(x);
    let cut = v.len() / 4;
    mean(&v[cut..v.len() - cut])
}

/// The `q`-quantile (0 ≤ q ≤ 1) of already **sorted** values, linear
/// interpolation between order statistics (numpy's default method).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// A confidence interval `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// Options of [`stratified_bootstrap_ci`].
#[derive(Debug, Clone)]
pub struct Bootstrap {
    /// Number of bootstrap resamples (rliable's default is 2,000 for IQM intervals).
    pub resamples: usize,
    /// Coverage of the interval, e.g. 0.95.
    pub confidence: f64,
    /// Seed of the resampling stream (with `stream`, see [`rng::stream`]).
    pub seed: u64,
}

impl Default for Bootstrap {
    fn default() -> Self {
        Bootstrap {
            resamples: 2000,
            confidence: 0.95,
            seed: 0,
        }
    }
}

/// Percentile confidence interval of `statistic` by stratified bootstrap.
///
/// Each resample draws, independently within every stratum (a plant/task),
/// as many scores as that stratum holds, uniformly with replacement; the
/// statistic is computed on the concatenation of the resampled strata. The
/// interval is the (1 − c)/2 and (1 + c)/2 percentiles of the replicates.
/// Stratifying keeps every task represented with its own number of runs in
/// every replicate, which is what makes the interval honest when tasks differ
/// in scale (rliable's `StratifiedBootstrap`).
///
/// Deterministic: the draws come from the named stream `stream` of
/// `opts.seed`. Returns `None` when there are no scores at all.
pub fn stratified_bootstrap_ci(
    strata: &[&[f64]],
    statistic: impl Fn(&[f64]) -> f64,
    opts: &Bootstrap,
    stream: &str,
) -> Option<Interval> {
    let total: usize = strata.iter().map(|s| s.len()).sum();
    if total == 0 || opts.resamples == 0 {
        return None;
    }
    let mut rng: Rng = rng::stream(opts.seed, stream);
    let mut sample = Vec::with_capacity(total);
    let mut replicates = Vec::with_capacity(opts.resamples);
    for _ in 0..opts.resamples {
        sample.clear();
        for s in strata.iter().filter(|s| !s.is_empty()) {
            resample_into(&mut rng, s, &mut sample);
        }
        replicates.push(statistic(&sample));
    }
    replicates.sort_by(f64::total_cmp);
    let alpha = (1.0 - opts.confidence) / 2.0;
    Some(Interval {
        lo: percentile(&replicates, alpha),
        hi: percentile(&replicates, 1.0 - alpha),
    })
}

/// Draws `s.len()` scores of `s` uniformly with replacement into `out`
/// (appending): one stratum of one bootstrap resample.
fn resample_into(rng: &mut Rng, s: &[f64], out: &mut Vec<f64>) {
    for _ in 0..s.len() {
        // Portable index draw: 53 random bits scaled to [0, n).
        let i = (rng::uniform(rng, 0.0, s.len() as f64) as usize).min(s.len() - 1);
        out.push(s[i]);
    }
}

/// P(X > Y) for one task: the probability that a run of X scores higher than
/// a run of Y, ties counting one half — the Mann-Whitney U statistic over
/// n·m, `(1/nm) Σᵢ Σⱼ S(xᵢ, yⱼ)` with S = 1, ½, 0 for >, =, < (rliable's
/// `probability_of_improvement`). NaN when either side has no runs.
pub fn prob_improvement(x: &[f64], y: &[f64]) -> f64 {
    if x.is_empty() || y.is_empty() {
        return f64::NAN;
    }
    let mut s = 0.0;
    for a in x {
        for b in y {
            s += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    s / (x.len() * y.len()) as f64
}

/// The average over tasks of [`prob_improvement`] (rliable's aggregate
/// P(X > Y)); `x[t]` and `y[t]` are the runs of task t. Tasks where either
/// side has no runs are skipped; NaN when none is left.
pub fn prob_improvement_tasks(x: &[&[f64]], y: &[&[f64]]) -> f64 {
    let v: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(a, b)| prob_improvement(a, b))
        .filter(|p| !p.is_nan())
        .collect();
    mean(&v)
}

/// P(X > Y) over tasks with its percentile confidence interval from a
/// stratified bootstrap: every resample draws X's runs and Y's runs anew,
/// independently, within each task (rliable resamples the two score matrices
/// independently, stratified by task). Deterministic in `opts.seed` and `stream`.
pub fn prob_improvement_ci(
    x: &[&[f64]],
    y: &[&[f64]],
    opts: &Bootstrap,
    stream: &str,
) -> (f64, Option<Interval>) {
    let est = prob_improvement_tasks(x, y);
    if est.is_nan() || opts.resamples == 0 {
        return (est, None);
    }
    let mut rng: Rng = rng::stream(opts.seed, stream);
    let mut replicates = Vec::with_capacity(opts.resamples);
    let (mut xs, mut ys): (Vec<Vec<f64>>, Vec<Vec<f64>>) = (Vec::new(), Vec::new());
    for _ in 0..opts.resamples {
        xs.clear();
        ys.clear();
        for (a, b) in x.iter().zip(y) {
            let (mut ra, mut rb) = (Vec::with_capacity(a.len()), Vec::with_capacity(b.len()));
            resample_into(&mut rng, a, &mut ra);
            resample_into(&mut rng, b, &mut rb);
            xs.push(ra);
            ys.push(rb);
        }
        let xr: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
        let yr: Vec<&[f64]> = ys.iter().map(|v| v.as_slice()).collect();
        replicates.push(prob_improvement_tasks(&xr, &yr));
    }
    replicates.sort_by(f64::total_cmp);
    let alpha = (1.0 - opts.confidence) / 2.0;
    (
        est,
        Some(Interval {
            lo: percentile(&replicates, alpha),
            hi: percentile(&replicates, 1.0 - alpha),
        }),
    )
}

/// A performance profile: for each threshold τ, the fraction of `scores`
/// with score ≥ τ (rliable's score distribution, with ≥ so that τ = the
/// horizon's return counts the episodes that reached it). Empty scores give NaN.
pub fn performance_profile(scores: &[f64], taus: &[f64]) -> Vec<f64> {
    taus.iter()
        .map(|t| {
            if scores.is_empty() {
                f64::NAN
            } else {
                scores.iter().filter(|s| *s >= t).count() as f64 / scores.len() as f64
            }
        })
        .collect()
}

/// Mean and population std of the union of groups given only each group's
/// `(count, mean, population std)` — exact, as if all values were pooled.
///
/// Used to turn per-seed evaluation summaries (M episodes each) back into the
/// episode-level mean ± std over all n × M episodes, the quantity the paper's
/// "mean ± std over 500 episodes" reports. Returns NaNs when the counts sum to 0.
pub fn pooled_mean_std(groups: &[(usize, f64, f64)]) -> (f64, f64) {
    let n: usize = groups.iter().map(|g| g.0).sum();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let nf = n as f64;
    let m = groups.iter().map(|&(c, mu, _)| c as f64 * mu).sum::<f64>() / nf;
    let var = groups
        .iter()
        .map(|&(c, mu, sd)| c as f64 * (sd * sd + (mu - m) * (mu - m)))
        .sum::<f64>()
        / nf;
    (m, var.max(0.0).sqrt())
}

/// Trailing moving average with window `w`: element i is the mean of
/// `x[i+1-w ..= i]`, using the shorter prefix for the first w − 1 elements
/// (so the curve starts at episode 1, as the paper's MA(10) does).
pub fn moving_average(x: &[f64], w: usize) -> Vec<f64> {
    let w = w.max(1);
    let mut out = Vec::with_capacity(x.len());
    let mut acc = 0.0;
    for i in 0..x.len() {
        acc += x[i];
        if i >= w {
            acc -= x[i - w];
        }
        out.push(acc / (i + 1).min(w) as f64);
    }
    out
}

/// Per-seed scores summarised both ways: mean ± sample std, and IQM with a
/// stratified-bootstrap confidence interval.
#[derive(Debug, Clone, Copy)]
pub struct SeedSummary {
    /// Number of scores (seeds × strata).
    pub n: usize,
    /// Mean of the scores.
    pub mean: f64,
    /// Sample std of the scores (`None` for a single score).
    pub std: Option<f64>,
    /// Interquartile mean of the scores.
    pub iqm: f64,
    /// Bootstrap confidence interval of the IQM.
    pub iqm_ci: Option<Interval>,
}

/// Summarises scores grouped in strata (one stratum per plant/task; a single
/// stratum for a one-plant table). `stream` names the bootstrap's random
/// stream, so every table entry has its own reproducible draws.
pub fn summarize(strata: &[&[f64]], opts: &Bootstrap, stream: &str) -> SeedSummary {
    // Sorted first, so the mean sums in the same order as the IQM and the two
    // agree to the last bit when nothing is trimmed (n ≤ 3).
    let all = sorted(
        &strata
            .iter()
            .flat_map(|s| s.iter().copied())
            .collect::<Vec<_>>(),
    );
    SeedSummary {
        n: all.len(),
        mean: mean(&all),
        std: sample_std(&all),
        iqm: iqm(&all),
        iqm_ci: stratified_bootstrap_ci(strata, iqm, opts, stream),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn mean_and_sample_std_by_hand() {
        // Population std of this classic set is 2; the sample std is √(32/7).
        let x = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        assert!(close(mean(&x), 5.0));
        assert!(close(sample_std(&x).unwrap(), (32.0f64 / 7.0).sqrt()));
        assert_eq!(sample_std(&[3.0]), None);
        assert!(mean(&[]).is_nan());
    }

    #[test]
    fn iqm_matches_scipy_trim_mean() {
        // n = 5: cut 1 from each end → mean(2, 3, 4) = 3, whatever the outliers.
        assert!(close(iqm(&[5.0, 1.0, 4.0, 2.0, 3.0]), 3.0));
        assert!(close(iqm(&[-1000.0, 2.0, 3.0, 4.0, 1000.0]), 3.0));
        // n = 8: cut 2 → sorted [1,2,3,4,7,8,9,100] → mean(3,4,7,8) = 5.5.
        assert!(close(iqm(&[1.0, 2.0, 3.0, 4.0, 100.0, 7.0, 8.0, 9.0]), 5.5));
        // n = 4: cut 1 → mean of the middle two.
        assert!(close(iqm(&[10.0, 0.0, 0.0, 10.0]), 5.0));
        // n ≤ 3: int(0.25 n) = 0, nothing is cut.
        assert!(close(iqm(&[1.0, 2.0, 6.0]), 3.0));
        assert!(close(iqm(&[7.0]), 7.0));
        assert!(iqm(&[]).is_nan());
    }

    #[test]
    fn percentile_interpolates_linearly() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert!(close(percentile(&v, 0.0), 1.0));
        assert!(close(percentile(&v, 0.5), 2.5));
        assert!(close(percentile(&v, 0.25), 1.75));
        assert!(close(percentile(&v, 1.0), 4.0));
        assert!(close(percentile(&[9.0], 0.975), 9.0));
    }

    #[test]
    fn bootstrap_is_deterministic_and_brackets_the_estimate() {
        let x = [480.0, 490.0, 495.0, 499.0, 500.0];
        let opts = Bootstrap::default();
        let a = stratified_bootstrap_ci(&[&x], iqm, &opts, "t").unwrap();
        let b = stratified_bootstrap_ci(&[&x], iqm, &opts, "t").unwrap();
        assert_eq!(a, b);
        let est = iqm(&x);
        assert!(a.lo <= est && est <= a.hi, "{a:?} vs {est}");
        assert!(a.lo >= 480.0 && a.hi <= 500.0);
        assert!(a.hi > a.lo);
        // Another stream gives other draws.
        let c = stratified_bootstrap_ci(&[&x], iqm, &opts, "u").unwrap();
        assert_ne!(a, c);
    }

    #[test]
    fn bootstrap_of_constant_scores_is_a_point() {
        let x = [14.6; 5];
        let ci = stratified_bootstrap_ci(&[&x], iqm, &Bootstrap::default(), "c").unwrap();
        assert_eq!(ci, Interval { lo: 14.6, hi: 14.6 });
        assert!(stratified_bootstrap_ci(&[], iqm, &Bootstrap::default(), "c").is_none());
    }

    #[test]
    fn stratification_keeps_every_stratum_at_its_size() {
        // Two tasks, each with constant scores 0 and 10 (three runs each):
        // every stratified resample holds three 0s and three 10s, so the mean
        // is exactly 5 in every replicate. An unstratified bootstrap of the
        // pooled six scores would spread.
        let a = [0.0; 3];
        let b = [10.0; 3];
        let opts = Bootstrap::default();
        let ci = stratified_bootstrap_ci(&[&a, &b], mean, &opts, "s").unwrap();
        assert_eq!(ci, Interval { lo: 5.0, hi: 5.0 });
        let pooled = [0.0, 0.0, 0.0, 10.0, 10.0, 10.0];
        let ci = stratified_bootstrap_ci(&[&pooled], mean, &opts, "s").unwrap();
        assert!(ci.lo < 5.0 && ci.hi > 5.0);
    }

    #[test]
    fn pooled_moments_equal_the_union() {
        // {0, 2} (mean 1, std 1) ∪ {2, 4} (mean 3, std 1) = {0, 2, 2, 4}: mean 2, std √2.
        let (m, s) = pooled_mean_std(&[(2, 1.0, 1.0), (2, 3.0, 1.0)]);
        assert!(close(m, 2.0));
        assert!(close(s, 2.0f64.sqrt()));
        // Unequal counts: {1} ∪ {4, 4, 4} → mean 3.25, var (5.0625 + 3·0.5625)/4.
        let (m, s) = pooled_mean_std(&[(1, 1.0, 0.0), (3, 4.0, 0.0)]);
        assert!(close(m, 3.25));
        assert!(close(s, ((5.0625 + 3.0 * 0.5625) / 4.0f64).sqrt()));
        assert!(pooled_mean_std(&[]).0.is_nan());
    }

    #[test]
    fn summary_mean_equals_untrimmed_iqm() {
        let x = [24.35, 19.1, 29.6];
        let s = summarize(&[&x], &Bootstrap::default(), "m");
        assert_eq!(s.n, 3);
        assert_eq!(s.mean.to_bits(), s.iqm.to_bits());
        assert!(s.std.is_some() && s.iqm_ci.is_some());
    }

    #[test]
    fn probability_of_improvement_by_hand() {
        // x = {1, 3}, y = {2, 2}: pairs (1,2) (1,2) (3,2) (3,2) → 0, 0, 1, 1 → ½.
        assert!(close(prob_improvement(&[1.0, 3.0], &[2.0, 2.0]), 0.5));
        // Ties count ½: x = {2}, y = {2, 1} → (½ + 1)/2 = ¾.
        assert!(close(prob_improvement(&[2.0], &[2.0, 1.0]), 0.75));
        // x = {5, 6, 7}, y = {1, 6}: 5>1, 5<6, 6>1, 6=6, 7>1, 7>6 → (1+0+1+½+1+1)/6 = 4.5/6.
        assert!(close(prob_improvement(&[5.0, 6.0, 7.0], &[1.0, 6.0]), 0.75));
        // Symmetry: P(X > Y) + P(Y > X) = 1.
        let (x, y) = ([3.0, 9.0, 4.0], [4.0, 1.0]);
        assert!(close(
            prob_improvement(&x, &y) + prob_improvement(&y, &x),
            1.0
        ));
        assert!(prob_improvement(&[], &[1.0]).is_nan());
        // Two tasks average: task A P = 1 (x all above), task B P = 0 → ½.
        let p = prob_improvement_tasks(&[&[9.0, 8.0], &[0.0]], &[&[1.0], &[5.0, 6.0]]);
        assert!(close(p, 0.5));
    }

    #[test]
    fn probability_of_improvement_interval() {
        // Complete separation: every resample still has P = 1, a point interval.
        let opts = Bootstrap::default();
        let (p, ci) = prob_improvement_ci(
            &[&[480.0, 490.0, 500.0]],
            &[&[20.0, 25.0, 30.0]],
            &opts,
            "p",
        );
        assert!(close(p, 1.0));
        assert_eq!(ci, Some(Interval { lo: 1.0, hi: 1.0 }));
        // Overlap: the interval brackets the estimate, stays in [0, 1], and is reproducible.
        let (x, y) = ([1.0, 4.0, 6.0, 8.0, 9.0], [2.0, 3.0, 5.0, 7.0, 10.0]);
        let (p, ci) = prob_improvement_ci(&[&x], &[&y], &opts, "q");
        assert!(close(p, 13.0 / 25.0), "{p}");
        let ci = ci.unwrap();
        assert!(
            0.0 <= ci.lo && ci.lo < p && p < ci.hi && ci.hi <= 1.0,
            "{ci:?}"
        );
        assert_eq!(prob_improvement_ci(&[&x], &[&y], &opts, "q").1, Some(ci));
    }

    #[test]
    fn performance_profile_by_hand() {
        let scores = [10.0, 200.0, 500.0, 500.0];
        let f = performance_profile(&scores, &[0.0, 195.0, 475.0, 500.0, 501.0]);
        assert_eq!(f, vec![1.0, 0.75, 0.5, 0.5, 0.0]);
        assert!(performance_profile(&[], &[1.0])[0].is_nan());
    }

    #[test]
    fn moving_average_uses_the_available_prefix() {
        let ma = moving_average(&[1.0, 2.0, 3.0, 4.0, 5.0], 3);
        let want = [1.0, 1.5, 2.0, 3.0, 4.0];
        assert!(ma.iter().zip(want).all(|(a, b)| close(*a, b)), "{ma:?}");
        assert_eq!(moving_average(&[], 10), Vec::<f64>::new());
    }
}
