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
                println!(
                    "{n:width$}  {} obs, {} actions  {}",
                    s.obs_dim(),
                    s.num_actions(),
                    s.file.plant.summary
                );
            }
            println!(
                "\n`cpsbench plants NAME` prints a plant's card; `--plant PATH.toml` runs your own plant file."
            );
        }
        Some(p) => {
            let s = spec::resolve(&p)?;
            println!("{}\n", s.card());
            println!("Source: {}", s.source);
            println!(
                "dt {} s, {} substeps, horizon {} steps, backends: rapier{}",
                s.dt(),
                s.file.plant.substeps.get_ref(),
                s.horizon(),
                if s.file.plant.reference.is_some() {
                    ", reference"
                } else {
                    ""
                }
            );
            println!("Actions:");
            for (i, a) in s.file.actions.get_ref().iter().enumerate() {
                let lv: Vec<String> = a
                    .levels
                    .get_ref()
                    .iter()
                    .map(|(k, v)| format!("{k} = {v}"))
                    .collect();
                println!("  {i}  {:<14} {}", a.name, lv.join(", "));
            }
            println!("Observation:");
            for (i, o) in s.file.observation.get_ref().iter().enumerate() {
                println!("  {i}  {}", o.name);
            }
        }
    }
    Ok(())
}
