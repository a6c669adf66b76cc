//! `cpsbench leaderboard SOURCE...`: one table of normalised scores across
//! matrix result directories and score files (see
//! [`cpsbench::report::leaderboard`]).

use std::path::PathBuf;

use clap::Args;

use cpsbench::report::leaderboard;

/// Flags of `cpsbench leaderboard`.
#[derive(Debug, Args)]
#[command(after_help = "\
Each SOURCE is a matrix result directory (its matrix.json and summary.csv are read; cells/ need not be
there) or a score file written by `cpsbench score --csv`. Every run (agent, plant, training seed) is scored
against the fixed reference anchors of the evaluation protocol (`cpsbench protocol`), so runs of different
sources share one scale; the random policy is added as the anchor of score 0. Agents are ranked by the IQM
of their runs with a 95% stratified-bootstrap interval (plants as strata); the table says how many plants
each agent covers. Writes OUT/leaderboard.md, OUT/leaderboard.csv and OUT/profile.{png,svg}, and prints
the table. Example (the committed leaderboard):

  cpsbench leaderboard results/baselines results/sb3/scores_none.csv --out results/leaderboard")]
pub struct LeaderboardArgs {
    /// Matrix result directories and `cpsbench score --csv` files.
    #[arg(value_name = "SOURCE", required = true)]
    pub sources: Vec<PathBuf>,
    /// The folder to write the leaderboard into (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The difficulty level to rank at: `none`, or a level of the plant files (`hard`): a
    /// matrix's rows of that challenge, a score file's rows of that level.
    #[arg(long, value_name = "LEVEL", default_value = "none")]
    pub level: String,
}

/// Runs `cpsbench leaderboard`.
pub fn run(a: LeaderboardArgs) -> anyhow::Result<()> {
    cpsbench::names::check(&a.level)
        .map_err(|why| anyhow::anyhow!("--level `{}` {why}", a.level))?;
    let mut entries = Vec::new();
    let mut seen = Vec::new();
    for s in &a.sources {
        if !s.exists() {
            anyhow::bail!("source {} does not exist", s.display());
        }
        let canonical = s.canonicalize()?;
        if seen.contains(&canonical) {
            anyhow::bail!("source {} is given twice", s.display());
        }
        seen.push(canonical);
        entries.extend(leaderboard::entries(s, &a.level)?);
    }
    let random = leaderboard::random_entries(&entries, &a.level)?;
    entries.extend(random);
    let board = leaderboard::build(&entries, &a.level)?;
    if a.out.is_file() {
        anyhow::bail!("--out {} is a file, not a folder", a.out.display());
    }
    cpsbench::io::ensure_writable_dir(&a.out)?;
    let files = leaderboard::write(&board, &a.out)?;
    print!("{}", board.markdown);
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}
