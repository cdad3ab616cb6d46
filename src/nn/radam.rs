//! RAdam (Liu et al. 2020), SPiRL's optimiser for the skill model. libtorch's C++ API has no
//! RAdam, so it is written here over the store's tensors; its state is checkpointable.

use std::collections::BTreeMap;

use tch::nn::VarStore;
use tch::{Kind, Tensor};

pub struct RAdam {
    params: Vec<(String, Tensor)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    step: i64,
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl RAdam {
    /// Optimises every trainable variable of `vs` (in name order, so runs are reproducible).
    pub fn new(vs: &VarStore, lr: f64) -> Self {
        let mut params: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(_, t)| t.requires_grad())
            .collect();
        params.sort_by(|a, b| a.0.cmp(&b.0));
        let m = params.iter().map(|(_, p)| p.zeros_like()).collect();
        let v = params.iter().map(|(_, p)| p.zeros_like()).collect();
        RAdam {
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

    pub fn steps(&self) -> i64 {
        self.step
    }

    pub fn zero_grad(&mut self) {
        for (_, p) in &mut self.params {
            p.zero_grad();
        }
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
                let update = if rho_t > 5.0 {
                    // Variance is tractable: rectified adaptive step.
                    let r = ((rho_t - 4.0) * (rho_t - 2.0) * rho_inf
                        / ((rho_inf - 4.0) * (rho_inf - 2.0) * rho_t))
                        .sqrt();
                    let v_hat = (&self.v[i] / (1.0 - b2t)).sqrt() + self.eps;
                    m_hat / v_hat * r
                } else {
                    m_hat
                };
                let _ = p.g_sub_(&(update * self.lr));
            }
        });
    }

    /// Optimiser state as named tensors, for checkpoints.
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut out = vec![(
            "optim/step".to_string(),
            Tensor::from_slice(&[self.step as f64]),
        )];
        for (i, (name, _)) in self.params.iter().enumerate() {
            out.push((format!("optim/m/{name}"), self.m[i].shallow_clone()));
            out.push((format!("optim/v/{name}"), self.v[i].shallow_clone()));
        }
        out
    }

    /// Restores the state written by `state`.
    pub fn load_state(&mut self, tensors: &BTreeMap<String, Tensor>) -> Result<(), String> {
        let step = tensors
            .get("optim/step")
            .ok_or("checkpoint has no optim/step")?;
        self.step = step.double_value(&[0]) as i64;
        tch::no_grad(|| {
            for (i, (name, p)) in self.params.iter().enumerate() {
                for (slot, key) in [
                    (&mut self.m[i], format!("optim/m/{name}")),
                    (&mut self.v[i], format!("optim/v/{name}")),
                ] {
                    let t = tensors
                        .get(&key)
                        .ok_or_else(|| format!("checkpoint has no {key}"))?;
                    if t.size() != p.size() {
                        return Err(format!(
                            "{key} has shape {:?}, the parameter {:?}",
                            t.size(),
                            p.size()
                        ));
                    }
                    slot.copy_(&t.to_kind(p.kind()).to_device(p.device()));
                }
            }
            Ok(())
        })
    }
}
