//! `cpsbench protocol`: the evaluation protocol, and its fixed reference scores.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use cpsbench::protocol;

/// Flags of `cpsbench protocol`.
#[derive(Debug, Args)]
#[command(after_help = "\
Without flags: prints the protocol and the committed reference scores every normalised score reads
(assets/protocol.toml, compiled into this binary). --check recomputes every row and compares bit for
bit; --write FILE recomputes them into FILE (the committed file is regenerated with
`cargo run --release -- protocol --write assets/protocol.toml`, then rebuild).")]
pub struct ProtocolArgs {
    /// Recompute every reference score and write them to FILE (atomically).
    #[arg(long, value_name = "FILE")]
    pub write: Option<PathBuf>,
    /// Recompute every reference score and fail (exit 1) if one differs from the committed file.
    #[arg(long, conflicts_with = "write")]
    pub check: bool,
}

/// Runs `cpsbench protocol`.
pub fn run(a: ProtocolArgs) -> anyhow::Result<()> {
    if a.write.is_none() && !a.check {
        println!("{}\n", protocol::TEXT);
        let r = protocol::committed()?;
        println!(
            "Reference scores ({}, protocol {}, {} episodes):",
            protocol::FILE,
            r.protocol,
            r.episodes
        );
        println!(
            "{:<26} {:<6} {:>12} {:>18}",
            "plant", "level", "random", "best classical"
        );
        for row in &r.rows {
            let cls = match (&row.classical, row.classical_return) {
                (Some(c), Some(v)) => format!("{v:.3} ({c})"),
                _ => "—".into(),
            };
            println!(
                "{:<26} {:<6} {:>12.3} {:>18}",
                row.plant, row.level, row.random, cls
            );
        }
        return Ok(());
    }
    let total = cpsbench::plant::spec::builtin().len() * protocol::LEVELS.len();
    let bar = ProgressBar::new(total as u64).with_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} [{elapsed}]")
            .expect("a valid template"),
    );
    let fresh = protocol::compute_all(|plant, level| {
        bar.set_message(format!("{plant} ({level})"));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    if let Some(path) = a.write {
        cpsbench::io::write_atomic(&path, protocol::to_text(&fresh)?.as_bytes())?;
        println!(
            "wrote {} ({} reference rows, protocol {})",
            path.display(),
            fresh.rows.len(),
            fresh.protocol
        );
        return Ok(());
    }
    let committed = protocol::committed()?;
    let mut differ = Vec::new();
    for row in &fresh.rows {
        match committed
            .rows
            .iter()
            .find(|c| c.plant == row.plant && c.level == row.level)
        {
            Some(c) if c == row => {}
            Some(c) => differ.push(format!(
                "{} ({}): committed {c:?}, recomputed {row:?}",
                row.plant, row.level
            )),
            None => differ.push(format!(
                "{} ({}): not in {}",
                row.plant,
                row.level,
                protocol::FILE
            )),
        }
    }
    if committed.rows.len() != fresh.rows.len() {
        differ.push(format!(
            "{} has {} rows, the plants have {}",
            protocol::FILE,
            committed.rows.len(),
            fresh.rows.len()
        ));
    }
    if differ.is_empty() {
        println!(
            "all {} reference scores recomputed identically",
            fresh.rows.len()
        );
        Ok(())
    } else {
        anyhow::bail!(
            "reference scores differ from {}:\n  {}\nregenerate with `cargo run --release -- protocol --write {}`",
            protocol::FILE,
            differ.join("\n  "),
            protocol::FILE
        )
    }
}
