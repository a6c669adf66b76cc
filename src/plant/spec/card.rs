//! The human-readable description of a plant: its card (the file's leading
//! comment block) and the facts `cpsbench plants NAME` prints under it.

use crate::plant::model::{ObsFn, RewardSpec};
use std::fmt::Write;

use super::PlantSpec;

impl PlantSpec {
    /// The leading comment block of the file: the plant's card.
    pub fn card(&self) -> String {
        let mut out = String::new();
        for line in self.text.lines() {
            let t = line.trim_start();
            if let Some(rest) = t.strip_prefix('#') {
                out.push_str(rest.strip_prefix(' ').unwrap_or(rest));
                out.push('\n');
            } else if t.is_empty() {
                out.push('\n');
            } else {
                break;
            }
        }
        out.trim_end().to_string()
    }

    /// Source, timing, backends, the action set (as the file lists each
    /// action's levels) and the observation names, one item per line.
    pub fn facts(&self) -> String {
        let m = &self.model;
        let mut out = String::new();
        // Writing to a String cannot fail.
        let _ = writeln!(out, "Source: {}", self.source);
        let _ = writeln!(
            out,
            "dt {} s, {} substeps, horizon {} steps, backends: rapier{}",
            m.dt,
            m.substeps,
            m.horizon,
            if m.reference.is_some() {
                ", reference"
            } else {
                ""
            }
        );
        if let Some(b) = &m.action_box {
            let _ = writeln!(out, "Actions: continuous, {}", self.action_space_label());
            for (i, a) in m.actuators.iter().enumerate() {
                let _ = writeln!(out, "  {i}  {:<14} [{}, {}]", a.name, b.low[i], b.high[i]);
            }
        } else {
            let _ = writeln!(out, "Actions: {}", self.action_space_label());
        }
        for (i, a) in self.file.actions.get_ref().iter().enumerate() {
            let lv: Vec<String> = a
                .levels
                .get_ref()
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect();
            let _ = writeln!(out, "  {i}  {:<14} {}", a.name, lv.join(", "));
        }
        let _ = writeln!(
            out,
            "States x (unit, initial range, process noise w_t std per step):"
        );
        for (i, st) in m.states.iter().enumerate() {
            let _ = writeln!(
                out,
                "  {i}  {:<14} {:<6} [{}, {}]  w {}{}",
                st.name,
                st.unit,
                st.init[0],
                st.init[1],
                st.process_noise,
                if st.wrap { "  (angle, wrapped)" } else { "" }
            );
        }
        let _ = writeln!(
            out,
            "Observation y = h(x) + v (function of a state, measurement noise v_t std, noise-free bounds):"
        );
        for (i, o) in m.observations.iter().enumerate() {
            let f = match o.func {
                ObsFn::Identity => String::new(),
                ObsFn::Cos => "cos ".into(),
                ObsFn::Sin => "sin ".into(),
            };
            let _ = writeln!(
                out,
                "  {i}  {:<14} {f}{:<10} v {}  [{}, {}]",
                o.name, m.states[o.state].name, o.noise, o.bounds[0], o.bounds[1]
            );
        }
        let reward = match &m.reward {
            RewardSpec::Survival => "+1 every step (survival)".to_string(),
            RewardSpec::Constant { value, terminal } => format!(
                "{value} every step{}",
                terminal.map_or_else(String::new, |t| format!(", {t} on the terminating step"))
            ),
            RewardSpec::Quadratic { q, r, .. } => {
                format!(
                    "quadratic, bonus − ((x − x*)ᵀQ(x − x*) + uᵀRu), Q = diag{q:?}, R = diag{r:?}"
                )
            }
        };
        let _ = writeln!(out, "Reward: {reward}");
        let _ = writeln!(
            out,
            "Episode end (termination; truncation at {} steps):",
            m.horizon
        );
        for t in &m.terminations {
            let _ = writeln!(out, "  {}", t.name);
        }
        let controllers: Vec<&str> = m
            .control
            .as_ref()
            .map(|c| c.keys().map(String::as_str).collect())
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "Controllers ([control.*], --policy): {}",
            if controllers.is_empty() {
                "none".to_string()
            } else {
                controllers.join(", ")
            }
        );
        let bodies: Vec<&str> = m.bodies.iter().map(|b| b.name.as_str()).collect();
        let _ = writeln!(out, "Bodies (--disturb, --perturb): {}", bodies.join(", "));
        if !m.constraints.is_empty() {
            let _ = writeln!(out, "Safety constraints (counted in evaluation):");
            for c in &m.constraints {
                let _ = writeln!(out, "  {}", c.name);
            }
        }
        if !m.levels.is_empty() {
            let _ = writeln!(out, "Difficulty levels (--level):");
            for (name, cfg) in &m.levels {
                let _ = writeln!(
                    out,
                    "  {name:<7} {} faults, {} disturbances, {} perturbations{}",
                    cfg.faults.len(),
                    cfg.disturbances.len(),
                    cfg.perturbations.len(),
                    cfg.obs_noise
                        .as_ref()
                        .map_or_else(String::new, |v| format!(", obs noise {v:?}"))
                );
            }
        }
        out
    }
}
