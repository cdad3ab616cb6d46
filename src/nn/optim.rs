//! Adam and RAdam (Liu et al. 2020) over a variable store's tensors.
//!
//! libtorch's C++ API has no RAdam (SPiRL's optimiser for the skill model), and tch does not
//! expose Adam's moment estimates, which a resumable run must checkpoint. Both are written
//! here, with their state as named tensors.

use std::collections::BTreeMap;

use tch::nn::VarStore;
use tch::{Kind, Tensor};

use super::checkpoint::StateError;

/// Adam or RAdam with its moment estimates as checkpointable tensors.
pub struct Adam {
    /// RAdam's variance rectification (false: plain Adam).
    rectified: bool,
    params: Vec<(String, Tensor)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    step: i64,
    /// Learning rate.
    pub lr: f64,
    /// Decay rate of the first-moment estimate (default 0.9).
    pub beta1: f64,
    /// Decay rate of the second-moment estimate (default 0.999).
    pub beta2: f64,
    /// Added to the second-moment square root to keep the update finite (default 1e-8).
    pub eps: f64,
}

impl Adam {
    /// RAdam over every trainable variable of `vs` (in name order, so runs are reproducible).
    pub fn radam(vs: &VarStore, lr: f64) -> Self {
        Self::build(vs, lr, true)
    }

    /// Adam over every trainable variable of `vs`.
    pub fn plain(vs: &VarStore, lr: f64) -> Self {
        Self::build(vs, lr, false)
    }

    fn build(vs: &VarStore, lr: f64, rectified: bool) -> Self {
        let mut params: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(_, t)| t.requires_grad())
            .collect();
        params.sort_by(|a, b| a.0.cmp(&b.0));
        let m = params.iter().map(|(_, p)| p.zeros_like()).collect();
        let v = params.iter().map(|(_, p)| p.zeros_like()).collect();
        Adam {
            rectified,
            params,
            m,
            v,
            step: 0,
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }

    /// Updates taken so far.
    pub fn steps(&self) -> i64 {
        self.step
    }

    /// Clears the gradients of every parameter.
    pub fn zero_grad(&mut self) {
        for (_, p) in &mut self.params {
            p.zero_grad();
        }
    }

    /// Zeroes gradients, backpropagates `loss`, optionally clips, and steps.
    pub fn backward_step(&mut self, loss: &Tensor, clip: Option<f64>) {
        self.zero_grad();
        loss.backward();
        if let Some(max) = clip {
            self.clip_grad_norm(max);
        }
        self.step();
    }

    /// The global gradient norm, scaled down to `max` if larger (torch's clip_grad_norm_).
    pub fn clip_grad_norm(&self, max: f64) -> f64 {
        let grads: Vec<Tensor> = self
            .params
            .iter()
            .map(|(_, p)| p.grad())
            .filter(|g| g.defined())
            .collect();
        let norm = grads
            .iter()
            .map(|g| g.square().sum(Kind::Double).double_value(&[]))
            .sum::<f64>()
            .sqrt();
        if norm > max {
            let scale = max / (norm + 1e-6);
            tch::no_grad(|| {
                for g in &grads {
                    let mut g = g.shallow_clone();
                    let _ = g.g_mul_scalar_(scale);
                }
            });
        }
        norm
    }

    /// One update from the current gradients.
    pub fn step(&mut self) {
        self.step += 1;
        let t = self.step as f64;
        let (b1, b2) = (self.beta1, self.beta2);
        let rho_inf = 2.0 / (1.0 - b2) - 1.0;
        let b2t = b2.powf(t);
        let rho_t = rho_inf - 2.0 * t * b2t / (1.0 - b2t);
        let bias1 = 1.0 - b1.powf(t);
        tch::no_grad(|| {
            for (i, (_, p)) in self.params.iter_mut().enumerate() {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let _ = self.m[i].g_mul_scalar_(b1).g_add_(&(&g * (1.0 - b1)));
                let _ = self.v[i]
                    .g_mul_scalar_(b2)
                    .g_add_(&(g.square() * (1.0 - b2)));
                let m_hat = &self.m[i] / bias1;
                let adaptive = || (&self.v[i] / (1.0 - b2t)).sqrt() + self.eps;
                let update = if !self.rectified {
                    m_hat / adaptive()
                } else if rho_t > 5.0 {
                    // Variance is tractable: rectified adaptive step.
                    let r = ((rho_t - 4.0) * (rho_t - 2.0) * rho_inf
                        / ((rho_inf - 4.0) * (rho_inf - 2.0) * rho_t))
                        .sqrt();
                    m_hat / adaptive() * r
                } else {
                    m_hat
                };
                let _ = p.g_sub_(&(update * self.lr));
            }
        });
    }

    /// Optimiser state as named tensors under `prefix`, for checkpoints.
    pub fn state_with_prefix(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = vec![(
            format!("{prefix}/step"),
            Tensor::from_slice(&[self.step as f64]),
        )];
        for (i, (name, _)) in self.params.iter().enumerate() {
            out.push((format!("{prefix}/m/{name}"), self.m[i].shallow_clone()));
            out.push((format!("{prefix}/v/{name}"), self.v[i].shallow_clone()));
        }
        out
    }

    /// Optimiser state as named tensors under the prefix `optim`.
    pub fn state(&self) -> Vec<(String, Tensor)> {
        self.state_with_prefix("optim")
    }

    /// Restores the state written by `state`.
    pub fn load_state(&mut self, tensors: &BTreeMap<String, Tensor>) -> Result<(), StateError> {
        self.load_state_with_prefix(tensors, "optim")
    }

    /// Restores the state written by `state_with_prefix`.
    pub fn load_state_with_prefix(
        &mut self,
        tensors: &BTreeMap<String, Tensor>,
        prefix: &str,
    ) -> Result<(), StateError> {
        let step = StateError::get(tensors, &format!("{prefix}/step"))?;
        self.step = step.double_value(&[0]) as i64;
        tch::no_grad(|| {
            for (i, (name, p)) in self.params.iter().enumerate() {
                for (slot, key) in [
                    (&mut self.m[i], format!("{prefix}/m/{name}")),
                    (&mut self.v[i], format!("{prefix}/v/{name}")),
                ] {
                    let t = StateError::get(tensors, &key)?;
                    if t.size() != p.size() {
                        return Err(StateError::Shape {
                            key,
                            stored: t.size(),
                            expected: p.size(),
                        });
                    }
                    slot.copy_(&t.to_kind(p.kind()).to_device(p.device()));
                }
            }
            Ok(())
        })
    }
}
