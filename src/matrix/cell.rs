//! Computing one cell: train (unless it is an ONNX agent's), evaluate at every
//! σ, optionally record, and
//! write the cell directory atomically (see [`super::store`]).

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use super::conditions::Condition;
use super::store;
use super::{Cell, Matrix, RecordMode};
use crate::eval;
use crate::noise::NoiseConfig;
use crate::plant::{PlantSpec, spec};
use crate::policy::Inference;
use crate::policy::onnx::OnnxPolicy;
use crate::results::Timing;
use crate::train;

/// Outcome of one cell.
#[derive(Debug, Clone)]
pub struct CellResult {
    /// The cell.
    pub key: String,
    /// Evaluation at each σ.
    pub evals: Vec<eval::EvalSummary>,
}

/// Trains and evaluates one cell into `cells/<key>/` atomically (an ONNX
/// agent's cell is only evaluated). Returns its results and the (train, eval)
/// wall seconds.
pub fn run_cell(m: &Matrix, cell: &Cell, out: &Path) -> anyhow::Result<(CellResult, f64, f64)> {
    let spec = Arc::new(spec::resolve(&cell.config.plant)?);
    if let Some(model) = &cell.onnx {
        return run_onnx_cell(m, cell, &spec, model, out);
    }
    if let Some(c) = &cell.controller {
        let policy = crate::control::build(c, &spec, cell.config.backend)?;
        // A controller's gains are computed, not trained: no parameters to count.
        return run_evaluated_cell(m, cell, &spec, (policy, 0), None, out);
    }
    let partial = store::fresh_partial(out, &cell.key)?;
    let noise = NoiseConfig::default();
    let mut outcome = train::train(&cell.config, spec.clone(), &noise, &mut train::Quiet)?;
    let (evals, eval_seconds, eval_steps) =
        evaluate_cell(m, cell, &spec, outcome.policy.as_mut(), &partial)?;
    let rc = train::RunConfig {
        cpsbench_version: env!("CARGO_PKG_VERSION").into(),
        exp: cell.key.clone(),
        train: cell.config.clone(),
        noise: noise.clone(),
        plant_source: spec.source.clone(),
        num_params: 0,
        baseline_params: 0,
        total_params: 0,
        circuit_params: None,
        sources: cell.sources.clone(),
    }
    .with_params(train::ParamCounts::of(
        outcome.policy.as_ref(),
        outcome.baseline_params,
    ));
    train::save_run(&partial, &rc, &outcome)?;
    // save_run wrote the training timing; the cell's adds its evaluation.
    let timing =
        Timing::train(outcome.seconds, outcome.env_steps).with_eval(eval_seconds, eval_steps);
    store::write_cell_results(&partial, cell, &evals, &timing, &spec.text)?;
    store::finish_cell(out, &cell.key, &partial)?;
    outcome.log.clear();
    Ok((
        CellResult {
            key: cell.key.clone(),
            evals,
        },
        outcome.seconds,
        eval_seconds,
    ))
}

/// Evaluates an ONNX agent's cell: the same files as a trained cell, with an
/// empty `reward_log.csv`, no training time, and a copy of the model as
/// `policy_onnx.onnx`, so the cell holds the policy it was scored with.
fn run_onnx_cell(
    m: &Matrix,
    cell: &Cell,
    spec: &Arc<PlantSpec>,
    model: &Path,
    out: &Path,
) -> anyhow::Result<(CellResult, f64, f64)> {
    let bytes = crate::policy::onnx::read_model(model)?;
    // The plant's action width and output contract: a continuous plant's
    // model outputs commands (`num_actions()` is 0 there).
    let policy = OnnxPolicy::from_bytes_for(&bytes, model, spec)?;
    let weights = policy.num_weights();
    run_evaluated_cell(
        m,
        cell,
        spec,
        (Box::new(policy), weights),
        Some(("policy_onnx.onnx", &bytes)),
        out,
    )
}

/// Evaluates a cell whose policy (with its `n` parameters) is not trained
/// here (an ONNX model, a classical controller): the same files as a trained
/// cell, with an empty `reward_log.csv` and no training time, plus `file`
/// (name, bytes) if given (an ONNX cell keeps a copy of the model it was
/// scored with).
fn run_evaluated_cell(
    m: &Matrix,
    cell: &Cell,
    spec: &Arc<PlantSpec>,
    (mut policy, n): (Box<dyn Inference>, usize),
    file: Option<(&str, &[u8])>,
    out: &Path,
) -> anyhow::Result<(CellResult, f64, f64)> {
    let partial = store::fresh_partial(out, &cell.key)?;
    let (evals, eval_seconds, eval_steps) =
        evaluate_cell(m, cell, spec, policy.as_mut(), &partial)?;
    let rc = train::RunConfig {
        cpsbench_version: env!("CARGO_PKG_VERSION").into(),
        exp: cell.key.clone(),
        train: cell.config.clone(),
        noise: NoiseConfig::default(),
        plant_source: spec.source.clone(),
        num_params: n,
        baseline_params: 0,
        total_params: n,
        circuit_params: None,
        sources: cell.sources.clone(),
    };
    crate::results::write_config(&partial, &rc)?;
    crate::results::write_reward_log(&partial, &[])?;
    if let Some((name, bytes)) = file {
        crate::io::write_atomic(&partial.join(name), bytes)?;
    }
    let timing = Timing::train(0.0, 0).with_eval(eval_seconds, eval_steps);
    store::write_cell_results(&partial, cell, &evals, &timing, &spec.text)?;
    store::finish_cell(out, &cell.key, &partial)?;
    Ok((
        CellResult {
            key: cell.key.clone(),
            evals,
        },
        0.0,
        eval_seconds,
    ))
}

/// Evaluates `policy` under every condition of the cell (and records, if the
/// matrix says so, into `dir`). Returns the evaluations, their wall seconds
/// and steps. Every condition uses the same episode seeds (common random
/// numbers), so greedy-vs-sampled or level-vs-level differences are the
/// condition's alone.
fn evaluate_cell(
    m: &Matrix,
    cell: &Cell,
    spec: &Arc<PlantSpec>,
    policy: &mut dyn Inference,
    dir: &Path,
) -> anyhow::Result<(Vec<eval::EvalSummary>, f64, usize)> {
    let t_eval = Instant::now();
    let mut evals = Vec::new();
    let mut eval_steps = 0usize;
    let conditions = super::conditions::of_cell(m, cell);
    for c in &conditions {
        let setup = eval_setup(cell, spec, c);
        let r = eval::evaluate(policy, &setup, m.episodes_for(&cell.agent, c.greedy))?;
        eval_steps += r.lengths.iter().sum::<usize>();
        evals.push(r);
    }
    if m.record == RecordMode::BestWorst {
        record_cell(m, cell, spec, policy, &conditions, &evals, dir)?;
    }
    Ok((evals, t_eval.elapsed().as_secs_f64(), eval_steps))
}

/// The evaluation setup of a cell under condition `c`. Episode seeds do not
/// depend on the level or the action mode, so every condition sees the same
/// episodes (common random numbers).
fn eval_setup(cell: &Cell, spec: &Arc<PlantSpec>, c: &Condition) -> eval::EvalSetup {
    eval::EvalSetup {
        spec: spec.clone(),
        backend: cell.config.backend,
        base_noise: c
            .challenge
            .as_ref()
            .map_or_else(NoiseConfig::default, |ch| ch.noise.clone()),
        sigma: c.sigma,
        sigma_index: c.sigma_index,
        seed: cell.eval_seed,
        greedy: c.greedy,
        hardware: c.hardware.clone(),
        challenge: c
            .challenge
            .as_ref()
            .map_or_else(String::new, |ch| ch.label.clone()),
    }
}

/// Records, per condition, the best, worst and median evaluation episode of a
/// cell into `eval_sigma<σ>.rrd` (`eval_<level>_sigma<σ>.rrd` under a hardware
/// level), re-running those episodes from their seeds, so a big matrix stays
/// at a few hundred kB of recordings per cell and condition. Only the matrix's
/// agent's primary action mode is recorded.
fn record_cell(
    m: &Matrix,
    cell: &Cell,
    spec: &Arc<PlantSpec>,
    policy: &mut dyn Inference,
    conditions: &[Condition],
    evals: &[eval::EvalSummary],
    dir: &Path,
) -> anyhow::Result<()> {
    for (c, r) in conditions.iter().zip(evals) {
        if c.greedy != m.greedy_of(&cell.agent) {
            continue;
        }
        let h = &c.hardware;
        let picks = crate::record::best_worst_median_labeled(&r.returns);
        let mut under = h
            .as_ref()
            .map_or_else(String::new, |h| format!(" under {}", h.label));
        if let Some(ch) = &c.challenge {
            under.push_str(&format!(" ({})", ch.label));
        }
        let meta = crate::record::RecordMeta {
            agent: cell.agent.clone(),
            seed: cell.seed,
            title: format!(
                "{} at σ = {}{under} (best, worst, median of {})",
                cell.key, r.sigma, r.episodes
            ),
            episode_labels: picks.iter().map(|(_, l)| l.clone()).collect(),
            extra: vec![
                ("cell".into(), cell.key.clone()),
                ("matrix".into(), m.name.clone()),
            ],
        };
        let episodes: Vec<usize> = picks.iter().map(|(i, _)| *i).collect();
        let mut stem = match h {
            Some(h) => format!("eval_{}_sigma{}", file_safe(&h.label), r.sigma),
            None => format!("eval_sigma{}", r.sigma),
        };
        if let Some(ch) = &c.challenge {
            stem = format!("eval_{}_{}", file_safe(&ch.label), &stem["eval_".len()..]);
        }
        let path = dir.join(format!("{stem}.rrd"));
        let setup = eval_setup(cell, spec, c);
        crate::record::record_eval_episodes(&path, policy, &setup, &episodes, &meta)?;
    }
    Ok(())
}

/// A label as a file-name part: letters, digits, `.` and `-` kept, the rest `_`.
fn file_safe(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
