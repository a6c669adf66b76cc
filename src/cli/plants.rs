//! `cpsbench plants [NAME]`.

use clap::Args;

use cpsbench::plant::spec;

/// Flags of `cpsbench plants`.
#[derive(Debug, Args)]
pub struct PlantsArgs {
    /// A plant name (or path to a .toml file) whose card to print; omit to list all plants.
    pub plant: Option<String>,
}

/// Lists plants with their one-line summaries, or prints one card.
pub fn run(a: PlantsArgs) -> anyhow::Result<()> {
    match a.plant {
        None => {
            let names = spec::available();
            let width = names.iter().map(|n| n.len()).max().unwrap_or(0);
            for n in names {
                let s = spec::resolve(&n)?;
                let actions = match s.action_box() {
                    Some(b) => format!("Box({})", b.low.len()),
                    None => format!("{} actions", s.num_actions()),
                };
                println!(
                    "{n:width$}  {} obs, {actions:<9}  {}",
                    s.obs_dim(),
                    s.model().summary
                );
            }
            println!(
                "\n`cpsbench plants NAME` prints a plant's card; `--plant PATH.toml` runs your own plant file."
            );
        }
        Some(p) => {
            let s = spec::resolve(&p)?;
            println!("{}\n", s.card());
            print!("{}", s.facts());
            // The fixed anchors every normalised score of this plant file reads.
            let mut refs = Vec::new();
            for level in cpsbench::protocol::LEVELS {
                if let Some(r) = cpsbench::protocol::reference(&p, level)? {
                    let cls = match (&r.classical, r.classical_return) {
                        (Some(c), Some(v)) => format!("{v:.2} ({c})"),
                        _ => "—".into(),
                    };
                    refs.push(format!(
                        "  {level:<6} random {:.2}, best classical {cls}",
                        r.random
                    ));
                }
            }
            if refs.is_empty() {
                println!(
                    "Reference scores: none for this file (its anchors are computed by the protocol when scored)"
                );
            } else {
                println!(
                    "Reference scores (protocol v{}, `cpsbench protocol`):",
                    cpsbench::protocol::VERSION
                );
                for r in refs {
                    println!("{r}");
                }
            }
        }
    }
    Ok(())
}
