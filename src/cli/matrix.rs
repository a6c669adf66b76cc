//! `cpsbench matrix`, `merge`, `report` and `reproduce`.

use std::path::PathBuf;

use clap::Args;

use cpsbench::matrix::{self, Matrix, RunOptions, Shard};

/// Flags of `cpsbench matrix`.
#[derive(Debug, Args)]
pub struct MatrixArgs {
    /// The matrix file (TOML): plants, agents, seeds, training/evaluation noise, M.
    /// An `[[agents]]` table with `onnx = "model.onnx"` (relative to the file) is an ONNX
    /// policy, evaluated only. `greedy = true` evaluates with argmax actions;
    /// `also_greedy = true` evaluates every σ with sampled and with greedy actions
    /// (`greedy_episodes = N`: N greedy rollouts instead of M). The agent `lqr` (or
    /// `[[agents]] controller = "lqr"`) is the plant's LQR, evaluated only. Challenge axes,
    /// each an extra evaluation at the first σ: `levels = ["none", "easy", …]` (the plants'
    /// difficulty levels), `[[sweeps]]` (name, plants, param, values: one condition per value)
    /// and `[[challenges]]` (name, plants, and faults/disturbances/perturbations tables).
    pub file: PathBuf,
    /// Worker threads (cells run in parallel; each cell is single-threaded). Default: all cores.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Keep finished cells already in --out and run only the rest (a killed run continues here).
    #[arg(long)]
    pub resume: bool,
    /// Run only shard i of n (0-based): every n-th cell starting at i. Combine shards with `cpsbench merge`.
    #[arg(long, value_name = "i/n")]
    pub shard: Option<Shard>,
    /// Output directory. Default: results/<matrix name>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Skip writing the report at the end.
    #[arg(long)]
    pub no_report: bool,
}

fn default_jobs() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Words the library's output-directory errors (which name `RunOptions` fields) in this
/// command's flags.
fn flag_words(e: anyhow::Error) -> anyhow::Error {
    use matrix::StoreError as E;
    match e.downcast_ref::<E>() {
        Some(E::DifferentMatrix { dir }) => anyhow::anyhow!(
            "{} holds results of a different matrix; choose another --out (nothing was changed)",
            dir.display()
        ),
        Some(E::FinishedCells { dir }) => anyhow::anyhow!(
            "{} already holds finished cells of this matrix; pass --resume to keep them and run the rest",
            dir.display()
        ),
        Some(E::CellsFailed { errors }) => anyhow::anyhow!(
            "{} cell(s) failed (finished cells are kept; fix and rerun with --resume):\n  {}",
            errors.len(),
            errors.join("\n  ")
        ),
        Some(E::Locked { dir, holder }) => anyhow::anyhow!(
            "{} is in use by {holder}; wait for it to finish or choose another --out (nothing was changed)",
            dir.display()
        ),
        Some(E::ForeignFiles { dir, file }) => anyhow::anyhow!(
            "{} holds {file} but no matrix.json: it is not a matrix result, and a matrix run would overwrite it; choose another --out (nothing was changed)",
            dir.display()
        ),
        Some(E::NotADirectory { dir }) => anyhow::anyhow!(
            "--out {} is not a directory (nothing was changed)",
            dir.display()
        ),
        None => e,
    }
}

/// Runs a matrix file.
pub fn run(a: MatrixArgs) -> anyhow::Result<()> {
    let text = cpsbench::plant::spec::read_text_capped(&a.file, "matrix file")?;
    let m = Matrix::parse(&text, &a.file.display().to_string())?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(&m.name));
    execute(
        &m,
        text,
        out,
        a.jobs,
        a.resume,
        a.shard,
        a.quiet,
        a.no_report,
    )
}

#[allow(clippy::too_many_arguments)]
fn execute(
    m: &Matrix,
    text: String,
    out: PathBuf,
    jobs: Option<usize>,
    resume: bool,
    shard: Option<Shard>,
    quiet: bool,
    no_report: bool,
) -> anyhow::Result<()> {
    if jobs == Some(0) {
        anyhow::bail!("--jobs must be at least 1");
    }
    let jobs = jobs.unwrap_or_else(default_jobs);
    let n_cells = m.cells()?.len();
    eprintln!(
        "matrix `{}`: {} plant(s) × {} agent(s) × {} seed(s) × {} training σ = {n_cells} cells{}, evaluated at σ ∈ {:?} with M = {}, {jobs} job(s) → {}",
        m.name,
        m.plants.len(),
        m.agent_order.len(),
        m.seeds.len(),
        m.train_noise.len(),
        shard
            .map(|s| format!(" (shard {}/{})", s.index, s.count))
            .unwrap_or_default(),
        m.eval_noise,
        m.eval_episodes,
        out.display()
    );
    let opts = RunOptions {
        out: out.clone(),
        jobs,
        resume,
        shard,
        progress: !quiet,
        source_text: text,
    };
    let s = matrix::run(m, &opts).map_err(flag_words)?;
    for (key, why) in &s.recomputed {
        eprintln!("recomputed damaged cell {key}: {why}");
    }
    println!(
        "{} cell(s) computed, {} kept from before, {} failed, in {:.1} s wall ({:.1} s training + {:.1} s evaluation, summed over cells)",
        s.computed,
        s.skipped,
        s.failed.len(),
        s.seconds,
        s.train_seconds,
        s.eval_seconds
    );
    if s.complete || !s.failed.is_empty() {
        // With failed cells, still show (and report) what finished.
        println!("{}", matrix::text_summary(m, &out)?);
        if !no_report {
            match cpsbench::report::write_report(&out) {
                Ok(r) => println!("{}", r.text),
                Err(e) if !s.complete => eprintln!("no report for the finished cells: {e:#}"),
                Err(e) => return Err(e),
            }
        }
        println!(
            "results: {}/summary.csv, {}/cells/, {}/report/",
            out.display(),
            out.display(),
            out.display()
        );
    }
    if !s.failed.is_empty() {
        let errors = s
            .failed
            .iter()
            .map(|f| format!("{}: {}", f.cell, f.error))
            .collect();
        return Err(flag_words(
            matrix::StoreError::CellsFailed { errors }.into(),
        ));
    }
    if !s.complete {
        println!(
            "this shard is done; when all shards are, combine them: cpsbench merge DIR... --out MERGED"
        );
    }
    Ok(())
}

/// Flags of `cpsbench merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard output directories of one matrix.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where to write the merged result.
    #[arg(long)]
    pub out: PathBuf,
    /// Skip writing the report.
    #[arg(long)]
    pub no_report: bool,
}

/// Merges shard directories.
pub fn run_merge(a: MergeArgs) -> anyhow::Result<()> {
    let (m, copied, complete) = matrix::merge(&a.dirs, &a.out).map_err(flag_words)?;
    println!(
        "merged {} director(ies) into {}: {copied} cell(s) copied",
        a.dirs.len(),
        a.out.display()
    );
    if complete {
        println!("{}", matrix::text_summary(&m, &a.out)?);
        if !a.no_report {
            println!("{}", cpsbench::report::write_report(&a.out)?.text);
        }
    } else {
        let missing = m
            .cells()?
            .iter()
            .filter(|c| !matrix::cell_complete(&a.out, &c.key))
            .count();
        println!(
            "{missing} cell(s) are still missing: merge again when the remaining shards finish"
        );
    }
    Ok(())
}

/// Flags of `cpsbench report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// A matrix result directory (with matrix.json, summary.csv and cells/).
    pub dir: PathBuf,
}

/// Writes DIR/report/.
pub fn run_report(a: ReportArgs) -> anyhow::Result<()> {
    let r = cpsbench::report::write_report(&a.dir)?;
    println!("{}", r.text);
    Ok(())
}

/// Flags of `cpsbench reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Output directory.
    #[arg(long, default_value = "results/paper")]
    pub out: PathBuf,
    /// Worker threads. Default: all cores.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// The matrix file to run (the paper's study by default).
    #[arg(long, default_value = "assets/matrices/paper.toml")]
    pub matrix: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The paper's study, embedded so `reproduce` works from any directory.
const PAPER_MATRIX: &str = include_str!("../../assets/matrices/paper.toml");

/// Runs the paper's study and its report. Finished cells of the same matrix in --out are reused
/// (results are a pure function of the matrix and the build: a cell from another build of
/// cpsbench, see `cpsbench::BUILD_ID`, is computed again).
pub fn run_reproduce(a: ReproduceArgs) -> anyhow::Result<()> {
    let default = PathBuf::from("assets/matrices/paper.toml");
    let text = if a.matrix == default && !default.exists() {
        PAPER_MATRIX.to_string()
    } else {
        cpsbench::plant::spec::read_text_capped(&a.matrix, "matrix file")?
    };
    let m = Matrix::parse(&text, &a.matrix.display().to_string())?;
    execute(&m, text, a.out, a.jobs, true, None, a.quiet, false)
}
