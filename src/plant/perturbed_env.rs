//! The [`Env`] side of model mismatch: rebuilding the dynamics from a freshly
//! drawn plant at every reset when a perturbation is random.

use std::sync::Arc;

use super::model::PlantModel;
use super::{Backend, Env, build_backend, perturb};

impl Env {
    /// The plant model the current episode runs on: the file's, or its
    /// perturbed copy (model mismatch); the perturbed masses, sizes, damping
    /// and gravity can be read here.
    pub fn episode_model(&self) -> &PlantModel {
        self.episode_spec
            .as_deref()
            .map_or_else(|| self.spec.model(), |s| s.model())
    }

    /// Per actuator: the force or torque per unit level this episode (1 unless perturbed).
    pub fn actuator_strength(&self) -> Vec<f64> {
        if self.strength.is_empty() {
            vec![1.0; self.levels.len()]
        } else {
            self.strength.clone()
        }
    }

    /// Draws this episode's plant (random or scheduled perturbations only)
    /// and rebuilds the backend from it; a fixed perturbation was built once
    /// in [`Env::new`]. Counts the episode (schedules follow the count).
    pub(super) fn perturb_for(&mut self, seed: u64) {
        let episode = self.episodes;
        self.episodes += 1;
        let Some(p) = self.perturber.as_mut().filter(|p| p.is_random()) else {
            return;
        };
        let q = p.plant(seed, episode);
        // The structure is the validated plant's; only numbers changed, so a
        // build that succeeded in `Env::new` succeeds here.
        if let Ok((dynamics, kinematics)) = build_backend(&q.spec, self.backend) {
            self.dynamics = dynamics;
            self.kinematics = kinematics;
            self.episode_spec = Some(Arc::new(q.spec));
        }
        self.strength = q.strength;
    }
}

impl perturb::Perturber {
    /// A closed-form reference has only the parameters its equations have:
    /// masses, sizes, gravity and actuator strength; joint damping and contact
    /// friction are errors there rather than silently ignored.
    pub fn check_backend(&self, backend: Backend) -> anyhow::Result<()> {
        if backend == Backend::Reference
            && let Some(param) = self.params().find(|(_, t)| {
                matches!(
                    t,
                    perturb::Target::Damping(_) | perturb::Target::Friction(_)
                )
            })
        {
            anyhow::bail!(
                "perturbation `{}`: the reference backend's closed-form equations have no joint damping or contact friction (use --backend rapier)",
                param.0
            );
        }
        Ok(())
    }
}
