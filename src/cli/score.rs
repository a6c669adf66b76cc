//! `cpsbench score DIR`: an outside method's ONNX models, laid out as
//! `DIR/<plant>/<agent>_s<seed>.onnx`, scored by the evaluation protocol
//! without a matrix file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use cpsbench::eval::{EvalSetup, evaluate};
use cpsbench::noise::NoiseConfig;
use cpsbench::plant::{Backend, spec};
use cpsbench::policy::onnx::OnnxPolicy;
use cpsbench::report::normalized::{self, protocol_anchors_at};

/// Flags of `cpsbench score`.
#[derive(Debug, Args)]
#[command(after_help = "\
DIR holds one folder per plant (a built-in plant name), each with one ONNX model per agent and training
seed named AGENT_sSEED.onnx, e.g. results/sb3/cartpole/ppo_s0.onnx. Every model is evaluated by the
protocol (`cpsbench protocol`: 100 episodes, evaluation seed 0, σ = 0, deterministic unless --sampled),
scored against the fixed reference scores, and summarised per agent: the IQM across (plant, seed) with a
95% stratified-bootstrap interval, and each plant's mean. Writes nothing unless --csv is given.")]
pub struct ScoreArgs {
    /// The folder of models (DIR/<plant>/<agent>_s<seed>.onnx).
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Sample actions from the policy's distribution instead of taking the most probable one.
    #[arg(long)]
    pub sampled: bool,
    /// Evaluate at this difficulty level of each plant file (e.g. `hard`).
    #[arg(long, value_name = "LEVEL")]
    pub level: Option<String>,
    /// Also write one row per model (plant, agent, seed, mean return, score) to this CSV file.
    #[arg(long, value_name = "FILE.csv")]
    pub csv: Option<PathBuf>,
}

/// Agent → plant → per seed (seed, mean return, normalised score).
type Table = BTreeMap<String, BTreeMap<String, Vec<(u64, f64, Option<f64>)>>>;

/// One model found in DIR.
struct Model {
    plant: String,
    agent: String,
    seed: u64,
    path: PathBuf,
}

/// Every `DIR/<plant>/<agent>_s<seed>.onnx`, sorted; anything else is named and refused.
fn find(dir: &Path) -> anyhow::Result<Vec<Model>> {
    let mut out = Vec::new();
    let rd = std::fs::read_dir(dir)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", dir.display()))?;
    for entry in rd {
        let entry = entry?;
        if !entry.file_type()?.is_dir() {
            continue;
        }
        let plant = entry.file_name().to_string_lossy().into_owned();
        for f in std::fs::read_dir(entry.path())? {
            let p = f?.path();
            if p.extension().and_then(|e| e.to_str()) != Some("onnx") {
                continue;
            }
            let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
            let parsed = stem
                .rsplit_once("_s")
                .and_then(|(a, s)| Some((a.to_string(), s.parse::<u64>().ok()?)))
                .filter(|(a, _)| !a.is_empty());
            let Some((agent, seed)) = parsed else {
                anyhow::bail!(
                    "{}: a model's name must be AGENT_sSEED.onnx (like ppo_s0.onnx)",
                    p.display()
                );
            };
            cpsbench::names::check(&agent)
                .map_err(|why| anyhow::anyhow!("{}: agent name `{agent}` {why}", p.display()))?;
            out.push(Model {
                plant: plant.clone(),
                agent,
                seed,
                path: p,
            });
        }
    }
    if out.is_empty() {
        anyhow::bail!(
            "{} holds no models: expected DIR/<plant>/<agent>_s<seed>.onnx",
            dir.display()
        );
    }
    out.sort_by(|a, b| (&a.agent, &a.plant, a.seed).cmp(&(&b.agent, &b.plant, b.seed)));
    Ok(out)
}

/// Runs `cpsbench score`.
pub fn run(a: ScoreArgs) -> anyhow::Result<()> {
    let models = find(&a.dir)?;
    let level = a.level.clone().unwrap_or_else(|| "none".into());
    let bar = ProgressBar::new(models.len() as u64).with_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} [{elapsed}]")
            .expect("a valid template"),
    );
    let mut table: Table = BTreeMap::new();
    let mut csv = String::from("plant,agent,seed,level,mode,mean_return,score\n");
    let mut anchors = BTreeMap::new();
    for m in &models {
        bar.set_message(format!("{}/{} s{}", m.plant, m.agent, m.seed));
        let s =
            Arc::new(spec::resolve(&m.plant).map_err(|e| {
                anyhow::anyhow!("{}: folder `{}`: {e:#}", a.dir.display(), m.plant)
            })?);
        let mut policy = OnnxPolicy::load_for(&m.path, &s)?;
        let setup = EvalSetup {
            spec: s.clone(),
            backend: Backend::Rapier,
            base_noise: NoiseConfig {
                level: a.level.clone(),
                ..Default::default()
            },
            sigma: 0.0,
            sigma_index: 0,
            seed: 0,
            greedy: !a.sampled,
            hardware: None,
            challenge: String::new(),
        };
        let ev = evaluate(&mut policy, &setup, cpsbench::protocol::EPISODES)?;
        if !anchors.contains_key(&m.plant) {
            anchors.insert(
                m.plant.clone(),
                protocol_anchors_at(&m.plant, Backend::Rapier, &level)?,
            );
        }
        let score = anchors[&m.plant].normalise(ev.mean_return);
        let mode = if a.sampled {
            "sampled"
        } else {
            "deterministic"
        };
        csv.push_str(&format!(
            "{},{},{},{level},{mode},{:?},{}\n",
            m.plant,
            m.agent,
            m.seed,
            ev.mean_return,
            score.map_or(String::new(), |v| format!("{v:?}"))
        ));
        table
            .entry(m.agent.clone())
            .or_default()
            .entry(m.plant.clone())
            .or_default()
            .push((m.seed, ev.mean_return, score));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let plants: Vec<String> = models
        .iter()
        .map(|m| m.plant.clone())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mode = if a.sampled {
        "sampled actions"
    } else {
        "deterministic actions"
    };
    println!(
        "protocol v{} ({} episodes, σ = 0, level {level}, {mode}); normalised score, 0 = random, 1 = best classical",
        cpsbench::protocol::VERSION,
        cpsbench::protocol::EPISODES
    );
    print!("| agent | IQM [95% CI] |");
    for p in &plants {
        print!(" {p} |");
    }
    println!();
    print!("|---|---|");
    for _ in &plants {
        print!("---|");
    }
    println!();
    for (agent, per_plant) in &table {
        let scores: Vec<(String, Vec<f64>)> = per_plant
            .iter()
            .map(|(p, v)| (p.clone(), v.iter().filter_map(|(_, _, s)| *s).collect()))
            .filter(|(_, v): &(String, Vec<f64>)| !v.is_empty())
            .collect();
        let (iqm, ci) = normalized::aggregate(&scores, 0, &format!("score/{agent}"));
        let ci = ci.map_or_else(|| "n/a".into(), |c| format!("[{:.3}, {:.3}]", c.lo, c.hi));
        print!("| {agent} | {iqm:.3} {ci} |");
        for p in &plants {
            match per_plant.get(p) {
                Some(v) => {
                    let s: Vec<f64> = v.iter().filter_map(|(_, _, s)| *s).collect();
                    let r = v.iter().map(|(_, r, _)| r).sum::<f64>() / v.len() as f64;
                    let sc = if s.is_empty() {
                        "—".to_string()
                    } else {
                        format!("{:.3}", s.iter().sum::<f64>() / s.len() as f64)
                    };
                    print!(" {sc} (R {r:.1}, {} seeds) |", v.len());
                }
                None => print!(" — |"),
            }
        }
        println!();
    }
    if let Some(p) = &a.csv {
        cpsbench::io::write_atomic(p, csv.as_bytes())?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
