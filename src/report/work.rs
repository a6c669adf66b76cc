//! Efficiency at equal work: what a training run cost per unit of work
//! (1,000 environment steps, one policy update), how long it took to reach a
//! return threshold, how many circuit executions a VQC's training needs under
//! adjoint and under the paper's parameter-shift rule, and a labelled
//! *estimate* of that training's cost on quantum hardware.
//!
//! Every input is in the result files: `timing.json` (wall clock),
//! `reward_log.csv` (returns and cumulative env steps), `config.json`
//! (circuit parameters, episodes per update).

use std::fmt::Write as _;

use super::format::{fmt_pm, fmt_thousands, sig_decimals};
use super::study::Cell;
use super::{PaperReference, PlantResults, Series, paper_agents, stats};

/// Return thresholds of the "time to reach" columns: CartPole-v0's and
/// CartPole-v1's "solved" returns (Gymnasium's `reward_threshold`).
pub const THRESHOLDS: [f64; 2] = [195.0, 475.0];

/// Training episodes averaged before a threshold counts as reached: the
/// trailing MA(10) of the learning-curve figures, so one lucky episode of a
/// sampled policy does not count.
pub const REACH_WINDOW: usize = 10;

/// The hardware-cost model's assumptions (stated in the report beside the
/// estimate; none is a measurement).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HardwareAssumptions {
    /// Shots per circuit execution (to estimate each ⟨Z⟩ to ~±0.03).
    pub shots: f64,
    /// Seconds per shot: dominated by the repetition delay between shots on
    /// superconducting devices (IBM's defaults are "250 µs or lower", P. Nation,
    /// nonhermitian.org, 2021; `rep_delay` in the Qiskit Runtime docs).
    pub shot_seconds: f64,
    /// Seconds of latency per sequential round trip to the device (an
    /// assumption: cloud queueing is usually far longer).
    pub latency_seconds: f64,
}

/// The assumptions the report uses.
pub const HARDWARE: HardwareAssumptions = HardwareAssumptions {
    shots: 1000.0,
    shot_seconds: 250e-6,
    latency_seconds: 0.1,
};

/// The first training episode (0-based) at which the mean of the last
/// `window` returns reaches `tau`; only full windows count.
pub fn first_reach(returns: &[f64], window: usize, tau: f64) -> Option<usize> {
    let w = window.max(1);
    if returns.len() < w {
        return None;
    }
    let mut acc: f64 = returns[..w].iter().sum();
    if acc / w as f64 >= tau {
        return Some(w - 1);
    }
    for e in w..returns.len() {
        acc += returns[e] - returns[e - w];
        if acc / w as f64 >= tau {
            return Some(e);
        }
    }
    None
}

/// Environment steps and (estimated) wall-clock seconds a cell took to reach
/// `tau`: the steps from `reward_log.csv`, the seconds as the training time ×
/// the fraction of the run's steps taken by then (cost per step assumed
/// uniform; `reward_log.csv` holds no clock, to stay deterministic).
pub fn reach(cell: &Cell, tau: f64) -> Option<(usize, Option<f64>)> {
    let e = first_reach(&cell.train_returns, REACH_WINDOW, tau)?;
    let steps = *cell.train_steps.get(e)?;
    let total = *cell.train_steps.last()?;
    let secs = cell
        .timing
        .as_ref()
        .map(|t| t.train_seconds * steps as f64 / total.max(1) as f64);
    Some((steps, secs))
}

/// Circuit executions of a VQC's training, for `env_steps` training steps
/// with `circuit_params` parameters in the gates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircuitWork {
    /// Adjoint (what we run): one forward execution per step; the gradient is
    /// a reverse sweep over the simulator's state, which hardware cannot do.
    pub adjoint: f64,
    /// The paper's parameter-shift rule (eq. 15): per step, the forward pass
    /// plus two shifted executions per circuit parameter.
    pub shift: f64,
}

/// [`CircuitWork`] of `env_steps` steps with `circuit_params` gate parameters.
pub fn circuit_work(env_steps: usize, circuit_params: usize) -> CircuitWork {
    let s = env_steps as f64;
    CircuitWork {
        adjoint: s,
        shift: s * (1.0 + 2.0 * circuit_params as f64),
    }
}

/// Estimated seconds of a parameter-shift training on hardware:
/// executions × shots × time per shot, plus one latency per action (each
/// step waits for its forward pass) and one per update (the shifted circuits
/// of an update go as one batch).
pub fn hardware_seconds(work: &CircuitWork, env_steps: usize, updates: usize) -> f64 {
    let h = HARDWARE;
    work.shift * h.shots * h.shot_seconds + (env_steps + updates) as f64 * h.latency_seconds
}

/// Policy updates of a cell: episodes / episodes per update, rounded up.
pub fn updates(cell: &Cell) -> usize {
    cell.train_episodes.div_ceil(cell.batch_episodes.max(1))
}

fn per_cell(se: &Series, f: impl Fn(&Cell) -> Option<f64>) -> Vec<f64> {
    se.cells.iter().filter_map(f).collect()
}

/// mean ± std with 3 significant digits, `n/a` when there are no values.
fn fmt_values(v: &[f64]) -> String {
    if v.is_empty() {
        return "n/a".into();
    }
    let m = stats::mean(v);
    fmt_pm(m, stats::sample_std(v), sig_decimals(m))
}

/// A count like 1.23e6 for big numbers, with thousands separators below 10⁶.
pub fn fmt_count(x: f64) -> String {
    if x.abs() >= 1e6 {
        format!("{x:.2e}")
    } else {
        fmt_thousands(x)
    }
}

/// Seconds as s, min, h or days, 3 significant digits.
pub fn fmt_duration(s: f64) -> String {
    let (v, unit) = if s < 120.0 {
        (s, "s")
    } else if s < 7200.0 {
        (s / 60.0, "min")
    } else if s < 172_800.0 {
        (s / 3600.0, "h")
    } else {
        (s / 86_400.0, "days")
    };
    format!("{v:.*} {unit}", sig_decimals(v))
}

/// "steps; seconds (k/n seeds)" to reach `tau`, or "never".
fn reach_text(se: &Series, tau: f64) -> String {
    let hits: Vec<(usize, Option<f64>)> = se.cells.iter().filter_map(|c| reach(c, tau)).collect();
    if hits.is_empty() {
        return "never".into();
    }
    let steps: Vec<f64> = hits.iter().map(|h| h.0 as f64).collect();
    let secs: Vec<f64> = hits.iter().filter_map(|h| h.1).collect();
    let t = if secs.is_empty() {
        String::new()
    } else {
        format!(", {} s", fmt_values(&secs))
    };
    format!(
        "{} steps{t} ({}/{} seeds)",
        fmt_thousands(stats::mean(&steps)),
        hits.len(),
        se.cells.len()
    )
}

/// The "efficiency at equal work" table and the hardware estimate's assumptions.
pub(super) fn table(plant: &PlantResults, paper: Option<&PaperReference>) -> String {
    let mut s = String::new();
    s.push_str("### Efficiency at equal work\n\n");
    let _ = writeln!(
        s,
        "*Per unit of work, from each cell's timing.json (wall clock of this machine) and \
         reward_log.csv. \"Reach τ\": the first training episode whose trailing mean of the \
         last {REACH_WINDOW} returns is ≥ τ — mean env steps and estimated seconds (training \
         time × the fraction of its steps taken by then) over the seeds that reached it, or \
         \"never\". Circuit executions count VQC training only: adjoint (what we run) executes \
         the circuit once per step and gets the gradient from a reverse sweep of the simulated \
         state, which hardware cannot do; the paper's parameter-shift rule (eq. 15) executes it \
         1 + 2·P times per step (P = parameters inside the gates; a per-action readout's \
         output weights are classical).*\n"
    );
    let h = HARDWARE;
    let _ = writeln!(
        s,
        "*Hardware cost is an **estimate, not a measurement**: parameter-shift executions × \
         {} shots × {} µs per shot (the repetition delay between shots dominates; IBM's \
         default `rep_delay` is \"250 µs or lower\" on many devices — P. Nation, \
         \"Improving state prep errors on IBM Quantum systems\", nonhermitian.org, 2021; \
         `rep_delay` in the Qiskit Runtime execution options), plus an assumed {} ms latency \
         per sequential round trip (one per environment step, whose action waits for its \
         forward pass, and one per update, whose shifted circuits go as one batch); queueing, \
         transpilation and error mitigation are left out, so a real run would take longer.*\n",
        fmt_thousands(h.shots),
        h.shot_seconds * 1e6,
        h.latency_seconds * 1e3,
    );
    let refs = paper_agents(paper, plant);
    let mut cols: Vec<String> = [
        "Agent",
        "ms per 1,000 env steps",
        "ms per update",
        "Reach 195",
        "Reach 475",
        "Circuit params P",
        "Circuit executions, adjoint",
        "Circuit executions, parameter shift",
        "Hardware estimate (parameter shift)",
    ]
    .map(String::from)
    .to_vec();
    let with_paper = refs.iter().any(|r| r.is_some());
    if with_paper {
        cols.push("Paper training time, s".into());
    }
    s.push('\n');
    s.push_str(&super::tables::header(&cols, 1));
    for (se, r) in plant.series.iter().zip(&refs) {
        let ms_1k = per_cell(se, |c| c.timing.as_ref().map(|t| t.us_per_step));
        let ms_update = per_cell(se, |c| {
            c.timing
                .as_ref()
                .map(|t| t.train_seconds * 1e3 / updates(c).max(1) as f64)
        });
        let quantum = se.cells.iter().all(|c| c.circuit_params.is_some()) && !se.cells.is_empty();
        let (p, adj, shift, hw) = if quantum {
            let p: Vec<f64> = se
                .cells
                .iter()
                .filter_map(|c| c.circuit_params)
                .map(|p| p as f64)
                .collect();
            let works: Vec<(CircuitWork, &Cell)> = se
                .cells
                .iter()
                .map(|c| {
                    (
                        circuit_work(c.train_env_steps, c.circuit_params.unwrap_or(0)),
                        c,
                    )
                })
                .collect();
            let adj: Vec<f64> = works.iter().map(|w| w.0.adjoint).collect();
            let shift: Vec<f64> = works.iter().map(|w| w.0.shift).collect();
            let hw: Vec<f64> = works
                .iter()
                .map(|(w, c)| hardware_seconds(w, c.train_env_steps, updates(c)))
                .collect();
            (
                fmt_thousands(stats::mean(&p)),
                fmt_count(stats::mean(&adj)),
                fmt_count(stats::mean(&shift)),
                format!("≈ {}", fmt_duration(stats::mean(&hw))),
            )
        } else {
            ("–".into(), "–".into(), "–".into(), "–".into())
        };
        let mut cells = vec![
            format!("`{}`", se.label),
            fmt_values(&ms_1k),
            fmt_values(&ms_update),
            reach_text(se, THRESHOLDS[0]),
            reach_text(se, THRESHOLDS[1]),
            p,
            adj,
            shift,
            hw,
        ];
        if with_paper {
            cells.push(r.map_or("–".into(), |a| format!("{:.1}", a.train_seconds)));
        }
        s.push_str(&super::tables::row(&cells));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_reach_needs_a_full_window() {
        let r = [500.0, 500.0, 0.0, 300.0, 300.0, 300.0];
        // Windows of 3: [500,500,0]=333 at e=2 ≥ 300.
        assert_eq!(first_reach(&r, 3, 300.0), Some(2));
        assert_eq!(first_reach(&r, 3, 400.0), None);
        // A single 500 before the window is full does not count.
        assert_eq!(first_reach(&[500.0, 0.0], 3, 100.0), None);
        assert_eq!(first_reach(&[10.0, 20.0, 30.0, 40.0], 2, 35.0), Some(3));
    }

    #[test]
    fn circuit_work_and_hardware_estimate_by_hand() {
        // The paper's VQC: 36 gate parameters, 10,000 steps.
        let w = circuit_work(10_000, 36);
        assert_eq!(w.adjoint, 10_000.0);
        assert_eq!(w.shift, 10_000.0 * 73.0);
        // 730,000 executions × 1,000 shots × 250 µs = 182,500 s; + (10,000 + 400) × 0.1 s.
        let s = hardware_seconds(&w, 10_000, 400);
        assert!((s - (182_500.0 + 1_040.0)).abs() < 1e-6, "{s}");
    }

    #[test]
    fn durations_and_counts_read_well() {
        assert_eq!(fmt_duration(42.0), "42.0 s");
        assert_eq!(fmt_duration(3600.0), "60.0 min");
        assert_eq!(fmt_duration(183_540.0), "2.12 days");
        assert_eq!(fmt_count(9_690.0), "9,690");
        assert_eq!(fmt_count(707_370.0), "707,370");
        assert_eq!(fmt_count(1.2e7), "1.20e7");
    }
}
