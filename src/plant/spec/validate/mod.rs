//! Validation: the parsed [`PlantFile`] checked section by section and
//! resolved into a [`PlantModel`] (names become indices, spans are dropped).
//!
//! Sections are checked in file-dependency order — `[plant]`, bodies (and
//! `rest_on`), joints, actuators, actions, state, observation, termination,
//! reward — and the first error wins, so a file with several mistakes is
//! always reported the same way.

mod finite;
mod lengths;
mod levels;
mod mechanics;
mod signals;

use std::ops::Range;

use toml::Spanned;

use super::schema::{PlantFile, PlantSection};
use super::{SpecError, line_of};
use crate::plant::model::{PlantModel, RewardSpec};

/// Where errors point: the file's name and text.
struct Ctx<'a> {
    source: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    /// `plant.reward_threshold`: a finite return, if given.
    fn reward_threshold(&self, p: &PlantSection) -> Result<Option<f64>, SpecError> {
        match &p.reward_threshold {
            Some(t) if !t.get_ref().is_finite() => Err(self.err(
                t.span(),
                format!(
                    "field `plant.reward_threshold` must be a finite return, got {}",
                    t.get_ref()
                ),
            )),
            t => Ok(t.as_ref().map(|t| *t.get_ref())),
        }
    }

    /// An error at the line of a span.
    fn err(&self, span: Range<usize>, message: impl Into<String>) -> SpecError {
        self.at_line(line_of(self.text, span.start), message)
    }

    /// The line of the first `[NAME]` or `[NAME.…]` header (1 if there is none),
    /// for tables read without spans.
    fn line_of_table(&self, name: &str) -> usize {
        self.text
            .lines()
            .position(|l| {
                let l = l.trim_start();
                l.starts_with(&format!("[{name}]")) || l.starts_with(&format!("[{name}."))
            })
            .map_or(1, |i| i + 1)
    }

    /// An error at a given line.
    fn at_line(&self, line: usize, message: impl Into<String>) -> SpecError {
        SpecError {
            file: self.source.to_string(),
            line,
            message: message.into(),
        }
    }

    /// Index of body `name` in `names`, or an error at the reference listing
    /// the declared bodies (sorted): the reference is more often misspelt than missing.
    fn body_index(&self, names: &[String], name: &Spanned<String>) -> Result<usize, SpecError> {
        names
            .iter()
            .position(|n| n == name.get_ref())
            .ok_or_else(|| {
                let mut known = names.to_vec();
                known.sort();
                self.err(
                    name.span(),
                    format!(
                        "refers to body `{}`, which is not declared in `[[bodies]]` (bodies: {})",
                        name.get_ref(),
                        known.join(", ")
                    ),
                )
            })
    }
}

/// Most physics substeps per control step. The shipped plants use ≤ 20; ten
/// thousand is already ~500× slower than any of them, and beyond it one step
/// would take seconds (a `substeps = 1e9` file hung the binary).
pub const MAX_SUBSTEPS: usize = 10_000;

/// Longest episode in steps. The shipped plants use ≤ 1,000; per-step buffers
/// (trajectories, the sensor delay line) grow with it, so it is capped where a
/// single episode would already take hours.
pub const MAX_HORIZON: usize = 10_000_000;

/// Checks `f` and resolves it; `source` and `text` locate errors.
pub(super) fn validate(f: &PlantFile, source: &str, text: &str) -> Result<PlantModel, SpecError> {
    let cx = Ctx { source, text };
    cx.finite_numbers()?;
    cx.array_lengths(f)?;
    let (dt, substeps, horizon) = cx.plant_section(&f.plant)?;
    let bodies = cx.bodies(f)?;
    let joints = cx.joints(f, &bodies)?;
    let actuators = cx.actuators(f, &bodies, &joints)?;
    let (actions, action_box) = cx.action_space(f, &actuators)?;
    let states = cx.states(f, &bodies, &joints)?;
    let observations = cx.observations(f, &states)?;
    let terminations = cx.terminations(&f.termination, false, &bodies, &states, &actuators)?;
    let constraints = cx.terminations(&f.constraint, true, &bodies, &states, &actuators)?;
    cx.reward(&f.reward, states.len(), actuators.len())?;
    if let Some(c) = &f.control {
        let names: Vec<&str> = actuators.iter().map(|a| a.name.as_str()).collect();
        crate::control::check_tables(c, &names)
            .map_err(|m| cx.at_line(cx.line_of_table("control"), m))?;
    }
    let noop_action = actions
        .iter()
        .position(|a| a.levels.iter().all(|x| *x == 0.0))
        .unwrap_or(0);
    let p = &f.plant;
    let mut model = PlantModel {
        name: p.name.get_ref().clone(),
        summary: p.summary.clone(),
        id: cx.plant_id(p)?,
        gravity: p.gravity,
        dt,
        substeps,
        horizon,
        reward_threshold: cx.reward_threshold(p)?,
        reference: p.reference.clone(),
        success: p.success,
        bodies,
        joints,
        actuators,
        actions,
        action_box,
        noop_action,
        states,
        observations,
        terminations,
        constraints,
        reward: f.reward.clone(),
        train_defaults: f.defaults.as_ref().and_then(|d| d.train.clone()),
        levels: Vec::new(),
        control: f.control.clone(),
    };
    model.levels = cx.levels(&f.levels, &model)?;
    Ok(model)
}

impl Ctx<'_> {
    /// `plant.id`: `Name-vN` (letters, digits, `_`, then a version), as
    /// Gymnasium ids are; default: the name in CamelCase with `-v0`.
    fn plant_id(&self, p: &PlantSection) -> Result<String, SpecError> {
        let Some(id) = &p.id else {
            let camel: String = p
                .name
                .get_ref()
                .split(|c: char| !c.is_ascii_alphanumeric())
                .filter(|w| !w.is_empty())
                .map(|w| {
                    let mut c = w.chars();
                    c.next()
                        .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                        .unwrap_or_default()
                })
                .collect();
            return Ok(format!("{camel}-v0"));
        };
        let s = id.get_ref();
        let ok = s.rsplit_once("-v").is_some_and(|(name, v)| {
            !name.is_empty()
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !v.is_empty()
                && v.chars().all(|c| c.is_ascii_digit())
        });
        if !ok {
            return Err(self.err(
                id.span(),
                format!("field `plant.id` must look like `CartPole-v1` (letters, digits or `_`, then `-v` and a version number), got `{s}`"),
            ));
        }
        Ok(s.clone())
    }

    /// `[plant]`: positive finite dt, at least one substep and one step.
    fn plant_section(&self, p: &PlantSection) -> Result<(f64, usize, usize), SpecError> {
        // The name becomes part of every result folder of the plant's cells.
        if let Err(why) = crate::names::check(p.name.get_ref()) {
            return Err(self.err(
                p.name.span(),
                format!(
                    "field `plant.name` {:?} {why}, and it becomes a folder name; use {}",
                    p.name.get_ref(),
                    crate::names::RULE
                ),
            ));
        }
        let dt = *p.dt.get_ref();
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(self.err(
                p.dt.span(),
                format!("field `plant.dt` must be a positive number of seconds, got {dt}"),
            ));
        }
        let substeps = *p.substeps.get_ref();
        if !(1..=MAX_SUBSTEPS).contains(&substeps) {
            return Err(self.err(
                p.substeps.span(),
                format!(
                    "field `plant.substeps` must be between 1 and {MAX_SUBSTEPS}, got {substeps}"
                ),
            ));
        }
        let horizon = *p.horizon.get_ref();
        if !(1..=MAX_HORIZON).contains(&horizon) {
            return Err(self.err(
                p.horizon.span(),
                format!(
                    "field `plant.horizon` must be between 1 and {MAX_HORIZON} steps, got {horizon}"
                ),
            ));
        }
        Ok((dt, *p.substeps.get_ref(), *p.horizon.get_ref()))
    }

    /// `[reward]`: a quadratic reward's vectors match the state and actuator counts.
    fn reward(&self, reward: &RewardSpec, n: usize, actuators: usize) -> Result<(), SpecError> {
        let RewardSpec::Quadratic {
            q,
            r,
            target,
            bonus,
            goal,
            ..
        } = reward
        else {
            return Ok(());
        };
        let line = line_of(self.text, self.text.find("[reward]").unwrap_or(0));
        for (field, v) in [("bonus", bonus), ("goal", goal)] {
            if !v.is_finite() {
                return Err(self.at_line(
                    line,
                    format!("quadratic reward: `{field}` must be finite, got {v}"),
                ));
            }
        }
        if q.len() != n || r.len() != actuators || target.as_ref().is_some_and(|t| t.len() != n) {
            return Err(self.at_line(
                line,
                format!(
                    "quadratic reward: `q` needs {n} entries (one per state), `r` {actuators} (one per actuator), `target` {n}"
                ),
            ));
        }
        Ok(())
    }
}
