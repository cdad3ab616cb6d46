//! PEARL (Rakelly et al. 2019), the paper's off-policy meta-RL baseline on flat actions: a
//! context encoder whose per-transition Gaussian factors multiply into the task posterior,
//! and SAC conditioned on a task variable z drawn from it
//! (`../shared/reference/algorithms.md` §C.3; the paper's appendix "Baselines").
//!
//! One update takes, for each of `meta_batch` sampled tasks t, a context c_t of `context`
//! transitions (s, a, r) from its encoder buffer (with s′ too if `next_obs_in_context`, which
//! oyster turns on only where tasks differ in their dynamics) and `batch` RL rows from its
//! replay buffer:
//!
//! - posterior: every transition n gives Φ(c_n) = (μ_n, σ²_n = max(softplus(ρ_n), 1e-7));
//!   q(z | c_t) = Π_n N(μ_n, σ²_n) ∝ N(μ, σ²) with σ² = 1 / Σ_n σ⁻²_n, μ = σ² Σ_n μ_n / σ²_n;
//!   z_t ~ q(z | c_t), reparameterised, one per task, shared by its rows;
//! - critics and encoder, one step on
//!   L = Σ_j mean (Q_j([s, z], a) − y)² + λ Σ_t KL(q(z | c_t) ‖ N(0, I)) (oyster's sum of
//!   the two critics' losses, no ½: the ratio to the KL is what the encoder sees),
//!   y = ρ·r + (1 − d)·γ·(min_j Q̄_j([s′, z̄], a′) − α log π(a′ | [s′, z̄])), a′ ~ π, z̄ = z
//!   detached: the encoder learns from the TD error and the KL only;
//! - policy, on [s, z̄]: L_π = mean(α log π(ã | ·) − min_j Q_j([s, z̄], ã)) + w_μ mean(μ²) +
//!   w_σ mean((log σ)²), ã ~ π (tanh-Gaussian, reparameterised; rlkit's pre-activation
//!   regularisers, 1e-3 each);
//! - α toward the entropy target −dim A (both directions, from α₀ = 0.1), then Polyak:
//!   Q̄ ← τ·Q + (1 − τ)·Q̄.
//!
//! Rewards enter the TD target scaled by ρ (`reward_scale`, oyster's 5); contexts carry them
//! unscaled. Every network starts as rlkit's do (`ReluMlp::rlkit_init`: hidden weights
//! U(±1/√fan_out), biases 0.1, output layers U(±3e-3), the policy's heads U(±1e-3)).

use serde::{Deserialize, Serialize};
use tch::nn::{Module, VarStore};
use tch::{Device, Kind, Tensor};

use std::collections::BTreeMap;

use crate::config::InvalidField;
use crate::nn::checkpoint::{StateError, load_prefixed};
use crate::nn::seeding::standard_normal;
use crate::nn::{Adam, DiagGaussian, ReluMlp};
use crate::rl::{AgentParts, AgentState, AutoCoef, Batch, TanhGaussianPolicy, TwinCritic};
use crate::rng::Rng;

/// PEARL's settings (oyster's `configs/default.py`, with SAC's twin critics and automatic α
/// as the paper's baseline runs it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PearlConfig {
    /// Width of the task variable z.
    pub latent: usize,
    /// Hidden widths of the policy and of each critic.
    pub hidden: Vec<i64>,
    /// Hidden widths of the context encoder.
    pub encoder_hidden: Vec<i64>,
    /// λ, the weight of the summed KL(q(z | c) ‖ N(0, I)).
    pub kl_lambda: f64,
    /// Tasks per update.
    pub meta_batch: usize,
    /// Transitions per context.
    pub context: usize,
    /// RL rows per task.
    pub batch: usize,
    /// Adam learning rate of every network.
    pub lr: f64,
    /// Discount γ.
    pub gamma: f64,
    /// Polyak rate τ.
    pub tau: f64,
    /// α at the start.
    pub alpha_init: f64,
    /// α's learning rate.
    pub alpha_lr: f64,
    /// ρ, the factor on rewards in the TD target (oyster's `reward_scale`).
    pub reward_scale: f64,
    /// Whether context transitions carry s′ (oyster's `use_next_obs_in_context`, off by
    /// default: our tasks differ in their rewards only).
    pub next_obs_in_context: bool,
    /// w_μ, the weight of mean(μ²) in the policy loss (rlkit's `policy_mean_reg_weight`).
    pub policy_mean_reg: f64,
    /// w_σ, the weight of mean((log σ)²) in the policy loss (`policy_std_reg_weight`).
    pub policy_std_reg: f64,
}

impl Default for PearlConfig {
    fn default() -> Self {
        PearlConfig {
            latent: 5,
            hidden: vec![300; 3],
            encoder_hidden: vec![200; 3],
            kl_lambda: 0.1,
            meta_batch: 16,
            context: 64,
            batch: 256,
            lr: 3e-4,
            gamma: 0.99,
            tau: 0.005,
            alpha_init: 0.1,
            alpha_lr: 3e-4,
            reward_scale: 5.0,
            next_obs_in_context: false,
            policy_mean_reg: 1e-3,
            policy_std_reg: 1e-3,
        }
    }
}

impl PearlConfig {
    /// Checks every setting's range; an error names the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        for (field, n) in [
            ("latent", self.latent),
            ("meta_batch", self.meta_batch),
            ("context", self.context),
            ("batch", self.batch),
        ] {
            if n == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        for (field, v) in [
            ("kl_lambda", self.kl_lambda),
            ("lr", self.lr),
            ("alpha_init", self.alpha_init),
            ("alpha_lr", self.alpha_lr),
            ("reward_scale", self.reward_scale),
            ("policy_mean_reg", self.policy_mean_reg),
            ("policy_std_reg", self.policy_std_reg),
        ] {
            let may_be_zero = matches!(field, "kl_lambda" | "policy_mean_reg" | "policy_std_reg");
            if !(v.is_finite() && v >= 0.0) || (!may_be_zero && v == 0.0) {
                return Err(InvalidField::new(
                    field,
                    format!("must be positive, got {v}"),
                ));
            }
        }
        if !((0.0..1.0).contains(&self.gamma) && self.tau > 0.0 && self.tau <= 1.0) {
            return Err(InvalidField::new(
                "gamma",
                format!(
                    "γ must be in [0, 1) and τ in (0, 1], got {} and {}",
                    self.gamma, self.tau
                ),
            ));
        }
        if self
            .hidden
            .iter()
            .chain(&self.encoder_hidden)
            .any(|&h| h < 1)
        {
            return Err(InvalidField::new("hidden", "widths must be positive"));
        }
        Ok(())
    }
}

/// The product of N Gaussian factors per task: means and variances [T, N, L] → the
/// normalised product's mean and variance [T, L].
pub fn product_of_gaussians(mean: &Tensor, var: &Tensor) -> (Tensor, Tensor) {
    let precision = var.reciprocal();
    let var_q = precision
        .sum_dim_intlist(1, false, Kind::Float)
        .reciprocal();
    let mean_q = &var_q * (mean * &precision).sum_dim_intlist(1, false, Kind::Float);
    (mean_q, var_q)
}

/// Width of a context element: (s, a, r), and s′ with `next_obs`.
pub fn context_width(state_dim: usize, action_dim: usize, next_obs: bool) -> usize {
    state_dim * (1 + usize::from(next_obs)) + action_dim + 1
}

/// A context [N, D] from a transition batch: (s, a, r), and s′ with `next_obs`.
pub fn context_of(b: &Batch, next_obs: bool) -> Tensor {
    if next_obs {
        Tensor::cat(&[&b.s, &b.a, &b.r, &b.s2], -1)
    } else {
        Tensor::cat(&[&b.s, &b.a, &b.r], -1)
    }
}

/// q(z | c): an MLP from each transition to (μ, ρ), multiplied over the context.
pub struct ContextEncoder {
    /// Its weights.
    pub vs: VarStore,
    mlp: ReluMlp,
    latent: i64,
}

impl ContextEncoder {
    /// An encoder of (s, a, r, s′) elements of width `input` into `latent`-wide posteriors.
    pub fn new(input: usize, latent: usize, hidden: &[i64], device: Device) -> Self {
        let vs = VarStore::new(device);
        let mut mlp = ReluMlp::new(
            &(vs.root() / "encoder"),
            input as i64,
            hidden,
            2 * latent as i64,
        );
        mlp.rlkit_init(3e-3);
        ContextEncoder {
            vs,
            mlp,
            latent: latent as i64,
        }
    }

    /// The network's layers, input first (for tests of the initialisation).
    pub fn layer_tensors(&self) -> Vec<(Tensor, Option<Tensor>)> {
        self.mlp.layer_tensors()
    }

    /// q(z | c_t) for contexts [T, N, D]: a Gaussian [T, L].
    pub fn posterior(&self, contexts: &Tensor) -> DiagGaussian {
        let out = self.mlp.forward(contexts);
        let mean = out.narrow(-1, 0, self.latent);
        let var = out
            .narrow(-1, self.latent, self.latent)
            .softplus()
            .clamp_min(1e-7);
        let (m, v) = product_of_gaussians(&mean, &var);
        DiagGaussian::new(m, &v.sqrt())
    }
}

/// What one update measured.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PearlStats {
    /// The critics' TD loss.
    pub critic_loss: f64,
    /// The policy loss.
    pub policy_loss: f64,
    /// Mean KL(q(z | c) ‖ N(0, I)) over the update's tasks.
    pub kl: f64,
    /// α during the update.
    pub alpha: f64,
    /// Mean min_j Q on the policy's actions.
    pub q: f64,
}

impl PearlStats {
    /// The mean of each statistic over `all` (zeros for none).
    pub fn mean(all: &[PearlStats]) -> PearlStats {
        if all.is_empty() {
            return PearlStats::default();
        }
        let n = all.len() as f64;
        let avg = |f: fn(&PearlStats) -> f64| all.iter().map(f).sum::<f64>() / n;
        PearlStats {
            critic_loss: avg(|s| s.critic_loss),
            policy_loss: avg(|s| s.policy_loss),
            kl: avg(|s| s.kl),
            alpha: avg(|s| s.alpha),
            q: avg(|s| s.q),
        }
    }
}

/// The PEARL agent: context encoder, tanh-Gaussian policy π(a | s, z), twin critics Q(s, z, a).
pub struct PearlAgent {
    /// q(z | c).
    pub encoder: ContextEncoder,
    /// π(a | s, z).
    pub policy: TanhGaussianPolicy,
    /// Q(s, z, a), twice, with Polyak targets.
    pub critic: TwinCritic,
    encoder_opt: Adam,
    policy_opt: Adam,
    critic_opt: Adam,
    /// Tuned toward the entropy target −dim A.
    pub alpha: AutoCoef,
    /// The settings it was built with.
    pub config: PearlConfig,
    device: Device,
}

impl PearlAgent {
    /// A fresh agent; build it under `nn::seeding::seeded`.
    pub fn new(state_dim: usize, action_dim: usize, config: PearlConfig, device: Device) -> Self {
        let (s, a, l) = (state_dim, action_dim, config.latent);
        let width = context_width(s, a, config.next_obs_in_context);
        let encoder = ContextEncoder::new(width, l, &config.encoder_hidden, device);
        let mut policy = TanhGaussianPolicy::new(s + l, a, &config.hidden, device);
        policy.rlkit_init();
        let mut critic = TwinCritic::new((s + l + a) as i64, &config.hidden, device);
        critic.rlkit_init();
        PearlAgent {
            encoder_opt: Adam::plain(&encoder.vs, config.lr),
            policy_opt: Adam::plain(&policy.vs, config.lr),
            critic_opt: Adam::plain(&critic.vs, config.lr),
            alpha: AutoCoef::new(config.alpha_init, a as f64, config.alpha_lr, false),
            encoder,
            policy,
            critic,
            config,
            device,
        }
    }

    /// One update (the module doc's equations) on `contexts` [T, N, D] and each task's RL
    /// rows (`rows[t]` of task t).
    pub fn update(&mut self, contexts: &Tensor, rows: &[Batch], rng: &mut Rng) -> PearlStats {
        let c = &self.config;
        let (tasks, latent) = (rows.len() as i64, c.latent as i64);
        assert_eq!(contexts.size()[0], tasks, "one context per task");
        let q = self.encoder.posterior(&contexts.to_device(self.device));
        let kl = q.kl(&DiagGaussian::standard(&q.mean));
        let z = q.sample_with(&standard_normal(&[tasks, latent], rng, self.device));
        let per_row: Vec<Tensor> = rows
            .iter()
            .enumerate()
            .map(|(t, b)| {
                z.get(t as i64)
                    .unsqueeze(0)
                    .expand([b.s.size()[0], latent], false)
            })
            .collect();
        let z_rows = Tensor::cat(&per_row, 0);
        let cat =
            |f: &dyn Fn(&Batch) -> &Tensor| Tensor::cat(&rows.iter().map(f).collect::<Vec<_>>(), 0);
        let (s, a, r, done, s2) = (
            cat(&|b| &b.s),
            cat(&|b| &b.a),
            cat(&|b| &b.r),
            cat(&|b| &b.done),
            cat(&|b| &b.s2),
        );
        let n = s.size()[0];
        let a_dim = self.policy.action_dim;
        let alpha = self.alpha.value();
        let z_fixed = z_rows.detach();
        let eps2 = standard_normal(&[n, a_dim], rng, self.device);
        let y = tch::no_grad(|| {
            let x2 = Tensor::cat(&[&s2, &z_fixed], -1);
            let d2 = self.policy.dist(&x2);
            let u2 = d2.base.sample_with(&eps2);
            let logp2 = d2.log_prob(&u2).unsqueeze(-1);
            let q2 = self.critic.target_min(&Tensor::cat(&[&x2, &u2.tanh()], -1));
            &r * c.reward_scale + (1.0 - &done) * c.gamma * (q2 - logp2 * alpha)
        });
        let (q1, q2) = self.critic.both(&Tensor::cat(&[&s, &z_rows, &a], -1));
        let critic_loss =
            (&q1 - &y).square().mean(Kind::Float) + (&q2 - &y).square().mean(Kind::Float);
        let kl_loss = kl.sum(Kind::Float) * c.kl_lambda;
        self.critic_opt.zero_grad();
        self.encoder_opt.zero_grad();
        (&critic_loss + &kl_loss).backward();
        self.critic_opt.step();
        self.encoder_opt.step();

        let x = Tensor::cat(&[&s, &z_fixed], -1);
        let eps = standard_normal(&[n, a_dim], rng, self.device);
        let d = self.policy.dist(&x);
        let u = d.base.sample_with(&eps);
        let logp = d.log_prob(&u);
        let q_pi = self
            .critic
            .min_for_policy(&Tensor::cat(&[&x, &u.tanh()], -1));
        let policy_loss = (&logp * alpha).mean(Kind::Float) - q_pi.mean(Kind::Float)
            + d.base.mean.square().mean(Kind::Float) * c.policy_mean_reg
            + d.base.log_std.square().mean(Kind::Float) * c.policy_std_reg;
        self.policy_opt.backward_step(&policy_loss, None);
        let log_pi = logp.detach().mean(Kind::Float).double_value(&[]);
        self.alpha.update(log_pi);
        self.critic.polyak(c.tau);
        PearlStats {
            critic_loss: critic_loss.double_value(&[]),
            policy_loss: policy_loss.double_value(&[]),
            kl: kl.mean(Kind::Float).double_value(&[]),
            alpha,
            q: q_pi.mean(Kind::Float).double_value(&[]),
        }
    }

    /// Weights, optimiser moments and α, for a resumable checkpoint: the SAC parts as
    /// `rl::AgentParts` writes them, the encoder under `encoder/` and `encoder_opt/`.
    pub fn state(&mut self) -> AgentState {
        let (mut t, meta) = self.parts().save();
        t.extend(
            self.encoder
                .vs
                .variables()
                .into_iter()
                .map(|(k, v)| (format!("encoder/{k}"), v)),
        );
        t.extend(self.encoder_opt.state_with_prefix("encoder_opt"));
        (t, meta)
    }

    /// Restores the state written by `state`; a missing or mis-shaped entry is an error
    /// naming it.
    pub fn load_state(
        &mut self,
        t: &BTreeMap<String, Tensor>,
        meta: &BTreeMap<String, String>,
    ) -> Result<(), StateError> {
        self.parts().load(t, meta)?;
        load_prefixed(&self.encoder.vs, t, "encoder")?;
        self.encoder_opt.load_state_with_prefix(t, "encoder_opt")
    }

    fn parts(&mut self) -> AgentParts<'_> {
        AgentParts {
            policy: &self.policy.vs,
            critic: &mut self.critic,
            policy_opt: &mut self.policy_opt,
            critic_opt: &mut self.critic_opt,
            alpha: &mut self.alpha,
        }
    }

    /// A context [N, D] of the agent's width from a transition batch.
    pub fn context(&self, b: &Batch) -> Tensor {
        context_of(b, self.config.next_obs_in_context)
    }

    /// z* = E[q(z | c)] for contexts [T, N, D]: [T, L], on the host.
    pub fn posterior_mean(&self, contexts: &Tensor) -> Tensor {
        tch::no_grad(|| {
            self.encoder
                .posterior(&contexts.to_device(self.device))
                .mean
        })
        .to_device(Device::Cpu)
    }

    /// z ~ N(0, I) for acting before there is a context: [1, L], on the host.
    pub fn prior_sample(&self, rng: &mut Rng) -> Tensor {
        standard_normal(&[1, self.config.latent as i64], rng, Device::Cpu)
    }
}

#[cfg(test)]
#[path = "pearl_tests.rs"]
mod tests;
