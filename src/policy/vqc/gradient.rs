//! The backward pass: the vector–Jacobian product of the logits with respect
//! to `theta`, `input_scale` and `output_weight`. The circuit part comes from
//! [`Circuit::gradient`](crate::policy::quantum::Circuit::gradient) (adjoint or
//! parameter shift, per [`VqcConfig::grad`](super::VqcConfig::grad)); the chain
//! rule through the encoding scale and the readout weights is applied here.

use super::{Readout, Vqc};

impl Vqc {
    /// [`Policy::backward`](crate::policy::Policy::backward): adds
    /// `Σⱼ dlogits[j] · ∂logitsⱼ/∂params` at `obs` to `grad`: exact
    /// expectations, without shot noise, but under the gate noise if any.
    pub(super) fn vjp(&mut self, obs: &[f64], dlogits: &[f64], grad: &mut [f64]) {
        self.vjp_from(obs, None, dlogits, grad)
    }

    /// [`Vqc::vjp`] resuming the statevector circuit from `states` its
    /// forward pass at `obs` saved (`Circuit::save_states`, same parameters),
    /// bit-for-bit the same gradient without the second forward pass. The
    /// density-matrix simulator (gate noise) ignores them and recomputes.
    pub(super) fn vjp_from(
        &mut self,
        obs: &[f64],
        states: Option<&[f64]>,
        dlogits: &[f64],
        grad: &mut [f64],
    ) {
        assert_eq!(dlogits.len(), self.num_actions, "dlogits length");
        assert_eq!(grad.len(), self.params.len(), "gradient length");
        self.encode(obs);
        match self.cfg.readout {
            Readout::Z0 | Readout::ZAll => self.obs_weights[0] = dlogits[1] - dlogits[0],
            Readout::PerAction => {
                let w = &self.params[self.weight_offset..];
                for ((o, d), w) in self.obs_weights.iter_mut().zip(dlogits).zip(w) {
                    *o = d * w;
                }
            }
        }
        let theta = &self.params[..self.scale_offset];
        match &mut self.mixed {
            Some(m) => m.gradient(
                &self.angles,
                theta,
                &self.obs_weights,
                self.cfg.grad,
                &mut self.exact,
                &mut self.grad_theta,
                &mut self.grad_angles,
            ),
            None => self.circuit.gradient_from(
                states,
                &self.angles,
                theta,
                &self.obs_weights,
                self.cfg.grad,
                &mut self.exact,
                &mut self.grad_theta,
                &mut self.grad_angles,
            ),
        }
        let (g_theta, rest) = grad.split_at_mut(self.scale_offset);
        let (g_scale, g_weight) = rest.split_at_mut(self.weight_offset - self.scale_offset);
        for (g, d) in g_theta.iter_mut().zip(&self.grad_theta) {
            *g += d;
        }
        if self.cfg.input_scaling {
            // angle[k, i] = input_scale[k, i] · s̃_i
            for (g, (d, t)) in g_scale
                .iter_mut()
                .zip(self.grad_angles.iter().zip(self.s_tilde.iter().cycle()))
            {
                *g += d * t;
            }
        }
        if self.cfg.readout == Readout::PerAction {
            for ((g, d), z) in g_weight.iter_mut().zip(dlogits).zip(&self.exact) {
                *g += d * z;
            }
        }
    }
}
