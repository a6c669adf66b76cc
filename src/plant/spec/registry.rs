//! Finding plants: the files built into the binary, `$CPSBENCH_ENVS`, and paths.

use std::path::{Path, PathBuf};

use super::PlantSpec;

/// The plant files compiled into the binary (every `envs/*.toml` at build time).
pub fn builtin() -> &'static [(&'static str, &'static str)] {
    include!(concat!(env!("OUT_DIR"), "/builtin_plants.rs"))
}

/// Resolves `--plant`: a path to a `.toml` file, or the name of a plant in
/// `$CPSBENCH_ENVS` (if set) or the built-in set.
pub fn resolve(name_or_path: &str) -> anyhow::Result<PlantSpec> {
    let as_path = PathBuf::from(name_or_path);
    if name_or_path.ends_with(".toml") || name_or_path.contains('/') {
        if !as_path.exists() {
            anyhow::bail!("plant file {} does not exist", as_path.display());
        }
        return PlantSpec::from_path(&as_path);
    }
    if let Ok(dir) = std::env::var("CPSBENCH_ENVS") {
        let p = Path::new(&dir).join(format!("{name_or_path}.toml"));
        if p.exists() {
            return PlantSpec::from_path(&p);
        }
    }
    if let Some((_, text)) = builtin().iter().find(|(n, _)| *n == name_or_path) {
        return Ok(PlantSpec::parse(
            text,
            &format!("envs/{name_or_path}.toml"),
        )?);
    }
    anyhow::bail!(
        "unknown plant `{name_or_path}`; available plants: {} (or pass a path to a .toml file)",
        available().join(", ")
    )
}

/// Names of every plant that `--plant NAME` accepts.
pub fn available() -> Vec<String> {
    let mut v: Vec<String> = builtin().iter().map(|(n, _)| n.to_string()).collect();
    if let Ok(dir) = std::env::var("CPSBENCH_ENVS")
        && let Ok(rd) = std::fs::read_dir(dir)
    {
        for e in rd.flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "toml")
                && let Some(s) = p.file_stem()
            {
                v.push(s.to_string_lossy().into_owned());
            }
        }
    }
    v.sort();
    v.dedup();
    v
}
