//! SAC over raw actions (the flat baseline): tanh-Gaussian policy, entropy target −dim A,
//! α tuned in both directions from α₀ = 0.1.

#![warn(missing_docs)]

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use super::coef::AutoCoef;
use super::critic::TwinCritic;
use super::policy::TanhGaussianPolicy;
use super::prior_sac::{UpdateStats, validate_sac_settings};
use super::replay::Batch;
use super::state::{AgentParts, Checkpointed};
use crate::config::InvalidField;
use crate::nn::Adam;
use crate::nn::seeding::standard_normal;
use crate::rng::Rng;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
/// Flat SAC's settings.
pub struct SacConfig {
    /// Discount γ.
    pub gamma: f64,
    /// Polyak rate τ of the target critics.
    pub tau: f64,
    /// Adam learning rate of the policy and the critics.
    pub lr: f64,
    /// The entropy coefficient α at the start.
    pub alpha_init: f64,
    /// α's own learning rate.
    pub alpha_lr: f64,
    /// Rows per update.
    pub batch: usize,
    /// Hidden widths of the policy and of each critic.
    pub hidden: Vec<i64>,
}

impl SacConfig {
    /// Checks every setting's range; an error names the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        validate_sac_settings(
            self.gamma,
            self.tau,
            [
                ("lr", self.lr),
                ("alpha_init", self.alpha_init),
                ("alpha_lr", self.alpha_lr),
            ],
            self.batch,
            &self.hidden,
        )
    }
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            gamma: 0.99,
            tau: 0.005,
            lr: 3e-4,
            alpha_init: 0.1,
            alpha_lr: 3e-4,
            batch: 256,
            hidden: vec![256, 256, 256],
        }
    }
}

/// Soft actor-critic on raw actions, with automatic entropy tuning (the paper's SAC
/// baseline).
pub struct Sac {
    /// tanh(N(μ(s), σ(s))).
    pub policy: TanhGaussianPolicy,
    /// Q(s, a), twice, with Polyak targets.
    pub critic: TwinCritic,
    policy_opt: Adam,
    critic_opt: Adam,
    /// Tuned toward the entropy target: its "measured" quantity is −log π.
    pub alpha: AutoCoef,
    /// The settings it was built with.
    pub config: SacConfig,
    device: Device,
}

impl Sac {
    /// A fresh agent; build it under `nn::seeding::seeded`.
    pub fn new(state_dim: usize, action_dim: usize, config: SacConfig, device: Device) -> Self {
        let policy = TanhGaussianPolicy::new(state_dim, action_dim, &config.hidden, device);
        let critic = TwinCritic::new((state_dim + action_dim) as i64, &config.hidden, device);
        let policy_opt = Adam::plain(&policy.vs, config.lr);
        let critic_opt = Adam::plain(&critic.vs, config.lr);
        let alpha = AutoCoef::new(config.alpha_init, action_dim as f64, config.alpha_lr, false);
        Sac {
            policy,
            critic,
            policy_opt,
            critic_opt,
            alpha,
            config,
            device,
        }
    }

    /// One critic step and one policy step on `b`, then α and the Polyak targets.
    pub fn update(&mut self, b: &Batch, rng: &mut Rng) -> UpdateStats {
        let (n, a_dim) = (b.s.size()[0], self.policy.action_dim);
        let alpha = self.alpha.value();
        let eps2 = standard_normal(&[n, a_dim], rng, self.device);
        let y = tch::no_grad(|| {
            let d2 = self.policy.dist(&b.s2);
            let u2 = d2.base.sample_with(&eps2);
            let logp2 = d2.log_prob(&u2).unsqueeze(-1);
            let q2 = self
                .critic
                .target_min(&Tensor::cat(&[&b.s2, &u2.tanh()], -1));
            &b.r + (1.0 - &b.done) * self.config.gamma * (q2 - logp2 * alpha)
        });
        let (q1, q2) = self.critic.both(&Tensor::cat(&[&b.s, &b.a], -1));
        let critic_loss =
            ((&q1 - &y).square().mean(Kind::Float) + (&q2 - &y).square().mean(Kind::Float)) * 0.5;
        self.critic_opt.backward_step(&critic_loss, None);

        let eps = standard_normal(&[n, a_dim], rng, self.device);
        let d = self.policy.dist(&b.s);
        let u = d.base.sample_with(&eps);
        let logp = d.log_prob(&u);
        let q = self
            .critic
            .min_for_policy(&Tensor::cat(&[&b.s, &u.tanh()], -1));
        let policy_loss = (logp.shallow_clone() * alpha).mean(Kind::Float) - q.mean(Kind::Float);
        self.policy_opt.backward_step(&policy_loss, None);
        // SAC's α loss −α·(log π + H̄) with H̄ = −dim A is α·(target − measured) with
        // measured = E[log π] and target = dim A: α rises when the entropy falls below −dim A.
        let log_pi = logp.detach().mean(Kind::Float).double_value(&[]);
        self.alpha.update(log_pi);
        self.critic.polyak(self.config.tau);
        UpdateStats {
            critic_loss: critic_loss.double_value(&[]),
            policy_loss: policy_loss.double_value(&[]),
            kl: log_pi,
            alpha,
            q: q.mean(Kind::Float).double_value(&[]),
        }
    }
}

impl Checkpointed for Sac {
    fn parts(&mut self) -> AgentParts<'_> {
        AgentParts {
            policy: &self.policy.vs,
            critic: &mut self.critic,
            policy_opt: &mut self.policy_opt,
            critic_opt: &mut self.critic_opt,
            alpha: &mut self.alpha,
        }
    }
}
