//! Policies: a parameterised map from an observation to action logits.
//!
//! Both the classical MLP ([`mlp`]) and the variational quantum circuit
//! ([`vqc`]) implement one trait, [`Policy`]. A policy only has to give
//! *logits* for an observation and the vector–Jacobian product of those logits
//! with respect to its parameters; the categorical distribution
//! π(a|s) = softmax(logits)ₐ, ∇ log π(a|s), the entropy and its gradient are
//! derived once here, so every policy gets them identically.
//!
//! Parameters live in one flat `Vec<f64>`; [`Policy::layout`] names the
//! tensors inside it (for `.safetensors` export, L2 and inspection).

pub mod gaussian;
pub mod mlp;
mod names;
pub mod onnx;
pub mod quantum;
pub mod store;
pub mod vqc;

use std::collections::BTreeMap;

use crate::rng::Rng;

/// One named tensor inside a policy's flat parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorInfo {
    /// Name in the exported `.safetensors` file (e.g. `0.weight`, `theta`).
    pub name: String,
    /// Row-major shape.
    pub shape: Vec<usize>,
    /// Offset of the first element in [`Policy::params`].
    pub offset: usize,
}

impl TensorInfo {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
    /// True for a zero-sized tensor.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The inference half of a policy: observation in, action logits out.
///
/// Everything that *acts* (evaluation, `act`, rollouts, recordings) needs only
/// this; [`Policy`] adds what training needs. A policy brought from elsewhere
/// (an ONNX file, [`onnx`]) implements only this trait.
///
/// `&mut self` on [`Inference::logits`] lets implementations keep scratch
/// buffers (activations, statevectors) so the hot loop never allocates.
pub trait Inference: Send {
    /// `"classical"`, `"quantum"` or `"onnx"`; names the exported file `policy_<kind>.safetensors`.
    fn kind(&self) -> &'static str;
    /// Observation dimension the policy expects.
    fn obs_dim(&self) -> usize;
    /// Number of discrete actions (length of the logits).
    fn num_actions(&self) -> usize;
    /// Free-form configuration stored as `.safetensors` metadata (enough to rebuild the policy).
    fn metadata(&self) -> BTreeMap<String, String>;

    /// Writes the logits for `obs` into `logits` (length [`Inference::num_actions`]).
    ///
    /// `noise` is the stream for stochastic readout (a VQC's shot noise); `None`
    /// asks for the exact, noiseless value. Deterministic policies ignore it.
    fn logits(&mut self, obs: &[f64], noise: Option<&mut Rng>, logits: &mut [f64]);

    /// True when the output is a continuous command, not logits:
    /// [`Inference::logits`] then writes the mean command per actuator and
    /// [`Inference::num_actions`] is the number of command dimensions.
    fn continuous(&self) -> bool {
        false
    }

    /// A continuous policy's Gaussian exploration: log σ per command
    /// dimension (`None`: a deterministic controller, always the mean).
    fn log_std(&self) -> Option<&[f64]> {
        None
    }

    /// Forgets whatever a stateful controller carries between steps (a PID's
    /// integrator): called at the start of every episode. Policies are
    /// stateless and ignore it.
    fn reset_state(&mut self) {}

    /// [`Inference::logits`] for n observations at once, for a policy whose
    /// logits draw no randomness: `obs` is n × obs_dim, `logits` n ×
    /// num_actions, and row r must be bit-for-bit what `logits` gives for
    /// observation r alone. Returns `false`, writing nothing, for a policy
    /// that does not batch (the default); the caller then asks row by row.
    fn logits_rows(&mut self, _obs: &[f64], _logits: &mut [f64]) -> bool {
        false
    }

    /// Whether the policy carries state from step to step within an episode
    /// (a PID's integrator). Lock-step evaluation lends one policy to many
    /// episodes at once, so it runs such a policy one episode at a time.
    fn keeps_episode_state(&self) -> bool {
        false
    }

    /// The raw circuit readout ⟨O⟩ of the last [`Inference::logits`] call, for policies that have one.
    fn last_readout(&self) -> Option<&[f64]> {
        None
    }

    /// Runs a quantum policy's circuit under the hardware noise `noise` from
    /// now on (the noiseless model returns it to the exact statevector
    /// simulator). Other policies have no circuit and refuse.
    fn set_gate_noise(&mut self, noise: quantum::GateNoise) -> anyhow::Result<()> {
        let _ = noise;
        anyhow::bail!(
            "a gate-noise model applies to quantum (VQC) policies only; this is a {} policy",
            self.kind()
        )
    }

    /// Sets how many shots a quantum policy's noisy readout estimates each
    /// expectation from (`None`: exact expectations). Other policies refuse.
    fn set_shots(&mut self, shots: Option<u32>) -> anyhow::Result<()> {
        let _ = shots;
        anyhow::bail!(
            "shots apply to quantum (VQC) policies only; this is a {} policy",
            self.kind()
        )
    }
}

/// A differentiable stochastic policy over a discrete action set: an
/// [`Inference`] with trainable parameters and their gradient.
pub trait Policy: Inference {
    /// All trainable parameters, flat.
    fn params(&self) -> &[f64];
    /// Mutable access for the optimiser.
    fn params_mut(&mut self) -> &mut [f64];
    /// Names and shapes of the tensors inside [`Policy::params`], in order, covering it exactly.
    fn layout(&self) -> Vec<TensorInfo>;
    /// Adds `Σⱼ dlogits[j] · ∂logitsⱼ/∂θ` (evaluated at `obs`, noiselessly) to `grad`.
    ///
    /// This is the only derivative a policy provides; it recomputes the forward
    /// pass itself so callers need not keep activations alive across an episode.
    fn backward(&mut self, obs: &[f64], dlogits: &[f64], grad: &mut [f64]);

    /// Length of the per-step activation cache of [`Policy::logits_cached`] (0 = no cache).
    ///
    /// A trainer calls `logits_cached` while acting and `backward_cached` at
    /// update time with the same parameters, so a policy whose forward pass is
    /// the expensive part (the MLP) need not recompute it.
    fn cache_len(&self) -> usize {
        0
    }

    /// [`Inference::logits`] that also stores whatever [`Policy::backward_cached`] needs into `cache`.
    fn logits_cached(
        &mut self,
        obs: &[f64],
        noise: Option<&mut Rng>,
        logits: &mut [f64],
        _cache: &mut [f64],
    ) {
        self.logits(obs, noise, logits);
    }

    /// [`Policy::backward`] using a cache filled by [`Policy::logits_cached`] at the same parameters.
    fn backward_cached(&mut self, obs: &[f64], _cache: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        self.backward(obs, dlogits, grad);
    }

    /// [`Policy::backward_cached`] over T steps at once: `obs` is T × obs_dim,
    /// `cache` T × [`Policy::cache_len`], `dlogits` T × num_actions, and the
    /// per-step gradients are added to `grad` in step order. A policy may
    /// override it with matrix–matrix products (the MLP does, bit-identically);
    /// the default is the per-step loop.
    fn backward_cached_steps(
        &mut self,
        obs: &[f64],
        cache: &[f64],
        dlogits: &[f64],
        grad: &mut [f64],
    ) {
        let (d, k, c) = (self.obs_dim(), self.num_actions(), self.cache_len());
        for t in 0..dlogits.len() / k.max(1) {
            self.backward_cached(
                &obs[t * d..(t + 1) * d],
                &cache[t * c..(t + 1) * c],
                &dlogits[t * k..(t + 1) * k],
                grad,
            );
        }
    }

    /// Offset of the `log_std` tensor in [`Policy::params`] for a policy
    /// with a Gaussian head ([`gaussian`]); the trainer adds its gradient there.
    fn log_std_offset(&self) -> Option<usize> {
        None
    }

    /// Number of trainable parameters.
    fn num_params(&self) -> usize {
        self.params().len()
    }
}

/// Checks that policy `p` (named `what` in errors) acts on plant `spec`: the
/// observation width, the action width, and discrete logits vs continuous
/// commands.
pub fn check_fits(
    p: &dyn Inference,
    spec: &crate::plant::PlantSpec,
    what: &str,
) -> anyhow::Result<()> {
    let unit = |continuous: bool| {
        if continuous {
            "command dimensions"
        } else {
            "actions"
        }
    };
    if p.continuous() != spec.is_continuous() {
        anyhow::bail!(
            "{what} outputs {} but plant `{}` has {} actions ({})",
            if p.continuous() {
                "continuous commands"
            } else {
                "logits over discrete actions"
            },
            spec.name(),
            if spec.is_continuous() {
                "continuous"
            } else {
                "discrete"
            },
            spec.action_space_label()
        );
    }
    if p.obs_dim() != spec.obs_dim() || p.num_actions() != spec.action_width() {
        anyhow::bail!(
            "{what} expects {} observations and {} {}; plant `{}` has {} and {}",
            p.obs_dim(),
            p.num_actions(),
            unit(p.continuous()),
            spec.name(),
            spec.obs_dim(),
            spec.action_width()
        );
    }
    Ok(())
}

/// In-place numerically stable softmax.
pub fn softmax(logits: &[f64], probs: &mut [f64]) {
    let max = logits.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut sum = 0.0;
    for (p, l) in probs.iter_mut().zip(logits) {
        *p = (l - max).exp();
        sum += *p;
    }
    for p in probs.iter_mut() {
        *p /= sum;
    }
}

/// Categorical entropy H(π) = −Σ πₐ log πₐ.
pub fn entropy(probs: &[f64]) -> f64 {
    -probs
        .iter()
        .filter(|p| **p > 0.0)
        .map(|p| p * p.ln())
        .sum::<f64>()
}

/// ∂ log πₐ / ∂logits = onehot(a) − π, written into `out`.
pub fn dlogprob_dlogits(probs: &[f64], action: usize, out: &mut [f64]) {
    for (j, (o, p)) in out.iter_mut().zip(probs).enumerate() {
        *o = if j == action { 1.0 - p } else { -p };
    }
}

/// ∂H/∂logitsⱼ = −πⱼ (log πⱼ + H), added to `out` scaled by `scale`.
pub fn add_dentropy_dlogits(probs: &[f64], scale: f64, out: &mut [f64]) {
    let h = entropy(probs);
    for (o, p) in out.iter_mut().zip(probs) {
        let lp = if *p > 0.0 { p.ln() } else { 0.0 };
        *o += scale * (-p * (lp + h));
    }
}

/// Action probabilities of `policy` at `obs` (convenience for inspection and tests).
pub fn probabilities(policy: &mut dyn Inference, obs: &[f64], noise: Option<&mut Rng>) -> Vec<f64> {
    let mut logits = vec![0.0; policy.num_actions()];
    policy.logits(obs, noise, &mut logits);
    let mut probs = vec![0.0; logits.len()];
    softmax(&logits, &mut probs);
    probs
}

/// ∇θ log π(a|s): the gradient the REINFORCE estimator is built from.
pub fn grad_log_prob(policy: &mut dyn Policy, obs: &[f64], action: usize) -> Vec<f64> {
    let probs = probabilities(policy, obs, None);
    let mut d = vec![0.0; probs.len()];
    dlogprob_dlogits(&probs, action, &mut d);
    let mut grad = vec![0.0; policy.num_params()];
    policy.backward(obs, &d, &mut grad);
    grad
}

/// Index of the largest probability (first on ties).
pub fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, x) in v.iter().enumerate() {
        if *x > v[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entropy_gradient_matches_finite_differences() {
        let logits = [0.3, -1.2, 0.7];
        let mut g = [0.0; 3];
        let mut p = [0.0; 3];
        softmax(&logits, &mut p);
        add_dentropy_dlogits(&p, 1.0, &mut g);
        for j in 0..3 {
            let h = 1e-6;
            let (mut lp, mut lm) = (logits, logits);
            lp[j] += h;
            lm[j] -= h;
            let (mut pp, mut pm) = ([0.0; 3], [0.0; 3]);
            softmax(&lp, &mut pp);
            softmax(&lm, &mut pm);
            let fd = (entropy(&pp) - entropy(&pm)) / (2.0 * h);
            assert!((fd - g[j]).abs() < 1e-8, "{j}: {fd} vs {}", g[j]);
        }
    }
}
