//! `[levels.NAME]`: each table is a noise config (the `config.json` noise
//! schema), checked here against the plant it belongs to — observation,
//! actuator and body names, parameter paths, ranges — so a bad level is an
//! error when the file is loaded, not when it is first used. Only onsets past
//! the horizon wait until the level is used (a copy of a plant file with a
//! shorter horizon must still load).

use super::Ctx;
use crate::noise::NoiseConfig;
use crate::noise::level::NONE;
use crate::plant::model::PlantModel;
use crate::plant::perturb;
use crate::plant::spec::SpecError;

impl Ctx<'_> {
    /// The line of `[levels.NAME]` (or of the `levels` table), for errors.
    fn level_line(&self, name: &str) -> usize {
        let header = format!("[levels.{name}]");
        self.text
            .lines()
            .position(|l| l.trim_start().starts_with(&header))
            .or_else(|| self.text.lines().position(|l| l.contains("levels")))
            .map_or(1, |i| i + 1)
    }

    /// Parses and checks every level of `table` against `model`.
    pub(super) fn levels(
        &self,
        table: &toml::Table,
        model: &PlantModel,
    ) -> Result<Vec<(String, NoiseConfig)>, SpecError> {
        let mut out = Vec::new();
        for (name, value) in table {
            let line = self.level_line(name);
            let fail = |m: String| self.at_line(line, format!("`levels.{name}`: {m}"));
            if name == NONE {
                return Err(fail(format!("`{NONE}` is reserved for \"no level\"")));
            }
            let cfg: NoiseConfig = value
                .clone()
                .try_into()
                .map_err(|e: toml::de::Error| fail(e.message().to_string()))?;
            if cfg.level.is_some() {
                return Err(fail("a level cannot name another level".into()));
            }
            // Onsets are checked against the horizon when the level is used:
            // a copy of the file with a shorter horizon still loads.
            let ports = crate::noise::PlantPorts {
                horizon: 0,
                ..crate::plant::ports(model)
            };
            cfg.channels(&ports).map_err(|e| fail(e.to_string()))?;
            for (i, p) in cfg.perturbations.iter().enumerate() {
                perturb::resolve(model, &p.param, i).map_err(|e| fail(e.to_string()))?;
            }
            out.push((name.clone(), cfg));
        }
        // Easiest first, then any other names alphabetically (the table's order).
        let rank = |n: &str| {
            ["easy", "medium", "hard"]
                .iter()
                .position(|k| *k == n)
                .unwrap_or(3)
        };
        out.sort_by_key(|(n, _)| rank(n));
        Ok(out)
    }
}
