//! The plant file format: `envs/<name>.toml`, deserialised with serde
//! ([`schema`]), validated into a [`PlantModel`] (`validate`), described by
//! its card ([`PlantSpec::card`]) and found by name ([`resolve`], [`available`]).
//!
//! A plant file is data, not code: bodies (a parry2d shape, mass, inertia,
//! pose), joints between them (prismatic / revolute, built as rapier
//! multibody joints), actuators, the discrete action set, the state vector
//! (which joint or body coordinates, with what sign), the observation (functions
//! of the state), termination bounds, reward and noise defaults. The leading
//! comment block of the file is the plant's *card*, printed by
//! `cpsbench plants NAME`.
//!
//! Every validation error names the file, the line and the field, because the
//! person reading it is editing that file. The raw schema (with its
//! `toml::Spanned` locations) stays inside this module; everything else reads
//! [`PlantSpec::model`].

mod card;
mod registry;
pub mod schema;
mod validate;

use std::path::Path;

pub use crate::plant::model::{
    BodyKind, JointKind, ObsFn, PlantModel, Quantity, RewardSpec, ShapeSpec, SuccessRule,
};
pub use registry::{available, builtin, resolve};
pub use schema::{
    ActionSpec, ActuatorSpec, ActuatorType, BodySpec, JointSpec, ObservationSpec, PlantFile,
    PlantSection, StateSpec, TerminationSpec,
};
pub use validate::{MAX_HORIZON, MAX_SUBSTEPS};

/// A validation failure with its location in the plant file.
#[derive(Debug, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct SpecError {
    /// The plant file (or `<builtin:NAME>`).
    pub file: String,
    /// 1-based line of the offending field.
    pub line: usize,
    /// What is wrong and with which field.
    pub message: String,
}

/// A validated plant: where it came from, its text, the parsed file (for the
/// card) and the resolved [`PlantModel`] every backend builds from.
#[derive(Debug, Clone)]
pub struct PlantSpec {
    /// Where it came from (path or `envs/NAME.toml`).
    pub source: String,
    /// Full file text, for cards and config.json.
    pub text: String,
    /// The parsed file; only this module reads it.
    file: PlantFile,
    /// The resolved, index-based model.
    model: PlantModel,
}

impl PlantSpec {
    /// Parses and validates plant text; `source` names it in error messages.
    pub fn parse(text: &str, source: &str) -> Result<Self, SpecError> {
        let file: PlantFile = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
            SpecError {
                file: source.to_string(),
                line,
                message: e.message().to_string(),
            }
        })?;
        let model = validate::validate(&file, source, text)?;
        Ok(PlantSpec {
            file,
            source: source.to_string(),
            text: text.to_string(),
            model,
        })
    }

    /// Reads and validates a plant file from disk.
    pub fn from_path(path: &Path) -> anyhow::Result<Self> {
        let text = read_text_capped(path, "plant file")?;
        Ok(Self::parse(&text, &path.display().to_string())?)
    }

    /// The resolved model: bodies, joints, actuators, actions, states,
    /// observations, terminations, reward, timing, success rule and train defaults.
    pub fn model(&self) -> &PlantModel {
        &self.model
    }
    /// The same plant with a changed model (model mismatch, see
    /// [`crate::plant::perturb`]); `text` and the card stay the file's.
    pub fn with_model(&self, model: PlantModel) -> PlantSpec {
        PlantSpec {
            model,
            ..self.clone()
        }
    }
    /// Plant name.
    pub fn name(&self) -> &str {
        &self.model.name
    }
    /// The file's `[defaults.train]` table, if any (lowest layer above the
    /// built-in training defaults).
    pub fn train_defaults(&self) -> Option<&toml::Table> {
        self.model.train_defaults.as_ref()
    }
    /// Number of discrete actions (0 for a continuous plant, see [`PlantSpec::action_box`]).
    pub fn num_actions(&self) -> usize {
        self.model.actions.len()
    }
    /// The continuous action space, if the plant has one (`[action_space]`).
    pub fn action_box(&self) -> Option<&super::model::ActionBox> {
        self.model.action_box.as_ref()
    }
    /// True when actions are continuous actuator commands, not indices.
    pub fn is_continuous(&self) -> bool {
        self.model.action_box.is_some()
    }
    /// The width of a policy's output on this plant: the number of discrete
    /// actions, or the number of continuous command dimensions.
    pub fn action_width(&self) -> usize {
        match &self.model.action_box {
            Some(b) => b.low.len(),
            None => self.model.actions.len(),
        }
    }
    /// "Discrete(n)" or "Box(low, high)", as Gymnasium prints action spaces.
    pub fn action_space_label(&self) -> String {
        match &self.model.action_box {
            Some(b) => format!("Box({:?}, {:?})", b.low, b.high),
            None => format!("Discrete({})", self.model.actions.len()),
        }
    }
    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.model.observations.len()
    }
    /// State dimension.
    pub fn state_dim(&self) -> usize {
        self.model.states.len()
    }
    /// Control period.
    pub fn dt(&self) -> f64 {
        self.model.dt
    }
    /// Truncation horizon.
    pub fn horizon(&self) -> usize {
        self.model.horizon
    }
    /// State variable names.
    pub fn state_names(&self) -> Vec<String> {
        self.model.states.iter().map(|s| s.name.clone()).collect()
    }
    /// Observation names.
    pub fn obs_names(&self) -> Vec<String> {
        self.model
            .observations
            .iter()
            .map(|o| o.name.clone())
            .collect()
    }
    /// Index of a state by name.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.model.state_index(name)
    }
    /// Natural magnitude of each observation dimension (VQC input normalisation s_max).
    pub fn obs_scales(&self) -> Vec<f64> {
        self.model.observations.iter().map(|o| o.scale).collect()
    }
    /// Default measurement-noise std per observation dimension.
    pub fn default_obs_noise(&self) -> Vec<f64> {
        self.model.observations.iter().map(|o| o.noise).collect()
    }
    /// Default process-noise std per state dimension.
    pub fn default_process_noise(&self) -> Vec<f64> {
        self.model.states.iter().map(|s| s.process_noise).collect()
    }
}

/// Largest plant or matrix file read (see [`crate::io::MAX_TEXT_BYTES`]).
pub const MAX_FILE_BYTES: u64 = crate::io::MAX_TEXT_BYTES;

pub use crate::io::read_text_capped;

/// 1-based line number of a byte offset.
pub fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}
