//! Prior-regularised SAC over skills: SPiRL's objective as SiMPL's ConstrainedSAC runs it.
//!
//! Q target: y = r + (1 − d)·γ·(min Q̄(s', z') − α·min(KL(π(·|s') ‖ p(·|s')), kl_clip)),
//! critic loss: mean squared TD error of each critic, policy loss: −min Q(s, z) + α·KL
//! (analytic, not clipped), α = softplus(·) tuned toward a target KL.

#![warn(missing_docs)]

use std::rc::Rc;

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use super::coef::AutoCoef;
use super::critic::TwinCritic;
use super::policy::PriorResidualPolicy;
use super::replay::Batch;
use super::state::{AgentParts, Checkpointed};
use crate::config::InvalidField;
use crate::nn::Adam;
use crate::nn::seeding::standard_normal;
use crate::rng::Rng;
use crate::skill::FrozenSkills;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
/// ConstrainedSAC's settings (docs/reference.md §B.3, §B.4).
pub struct PriorSacConfig {
    /// Discount γ per high-level step.
    pub gamma: f64,
    /// Polyak rate τ of the target critics.
    pub tau: f64,
    /// Adam learning rate of the policy and the critics.
    pub lr: f64,
    /// The KL coefficient α at the start.
    pub alpha_init: f64,
    /// α's own learning rate.
    pub alpha_lr: f64,
    /// The KL(π ‖ p) that α is tuned toward.
    pub target_kl: f64,
    /// The KL term's clip in the TD target.
    pub kl_clip: f64,
    /// α may only grow (SiMPL's fine-tuning); SPiRL's may also shrink.
    pub only_increase: bool,
    /// Rows per update.
    pub batch: usize,
    /// Hidden widths of the policy's residual MLP and of each critic.
    pub hidden: Vec<i64>,
}

impl PriorSacConfig {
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
        )?;
        for (field, v) in [("target_kl", self.target_kl), ("kl_clip", self.kl_clip)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(InvalidField::new(
                    field,
                    format!("must be positive, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// The checks both SAC variants share: discount and Polyak rate in (0, 1], positive learning
/// rates, initial α and batch, positive hidden widths.
pub(super) fn validate_sac_settings(
    gamma: f64,
    tau: f64,
    rates: [(&str, f64); 3],
    batch: usize,
    hidden: &[i64],
) -> Result<(), InvalidField> {
    for (field, v) in [("gamma", gamma), ("tau", tau)] {
        if !(v > 0.0 && v <= 1.0) {
            return Err(InvalidField::new(
                field,
                format!("must be in (0, 1], got {v}"),
            ));
        }
    }
    for (field, v) in rates {
        if !(v.is_finite() && v > 0.0) {
            return Err(InvalidField::new(
                field,
                format!("must be positive, got {v}"),
            ));
        }
    }
    if batch == 0 {
        return Err(InvalidField::new("batch", "must be at least 1"));
    }
    if hidden.is_empty() || hidden.iter().any(|&h| h < 1) {
        return Err(InvalidField::new(
            "hidden",
            format!("must list positive widths, got {hidden:?}"),
        ));
    }
    Ok(())
}

impl Default for PriorSacConfig {
    /// SPiRL as run inside SiMPL on the maze (docs/reference.md §B.4).
    fn default() -> Self {
        PriorSacConfig {
            gamma: 0.99,
            tau: 0.005,
            lr: 3e-4,
            alpha_init: 0.05,
            alpha_lr: 3e-4,
            target_kl: 1.0,
            kl_clip: 10.0,
            only_increase: false,
            batch: 256,
            hidden: vec![256, 256, 256],
        }
    }
}

/// Statistics of one update.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct UpdateStats {
    /// Mean squared TD error, averaged over the two critics.
    pub critic_loss: f64,
    /// −min Q + α·KL (or α·log π for SAC), batch mean.
    pub policy_loss: f64,
    /// KL(π ‖ p) for prior-regularised SAC; mean log π for SAC.
    pub kl: f64,
    /// The coefficient after this update.
    pub alpha: f64,
    /// Mean min_j Q_j at the policy's actions.
    pub q: f64,
}

/// SPiRL's downstream learner (and SiMPL's fine-tuning): SAC over skills, regularised toward
/// the skill prior.
pub struct PriorSac {
    /// π(z | s), a residual over the frozen skill prior.
    pub policy: PriorResidualPolicy,
    /// Q(s, z), twice, with Polyak targets.
    pub critic: TwinCritic,
    policy_opt: Adam,
    critic_opt: Adam,
    /// The KL coefficient α.
    pub alpha: AutoCoef,
    /// The settings it was built with.
    pub config: PriorSacConfig,
    device: Device,
}

fn mean(t: &Tensor) -> f64 {
    t.mean(Kind::Float).double_value(&[])
}

impl PriorSac {
    /// `extra` is the width of anything appended to the state (SiMPL's task embedding).
    pub fn new(
        skills: Rc<FrozenSkills>,
        extra: usize,
        config: PriorSacConfig,
        device: Device,
    ) -> Self {
        let (s, z) = (skills.sizes.state_dim, skills.sizes.z_dim);
        let policy = PriorResidualPolicy::new(skills, extra, &config.hidden, device);
        let critic = TwinCritic::new((s + extra + z) as i64, &config.hidden, device);
        let policy_opt = Adam::plain(&policy.vs, config.lr);
        let critic_opt = Adam::plain(&critic.vs, config.lr);
        let alpha = AutoCoef::new(
            config.alpha_init,
            config.target_kl,
            config.alpha_lr,
            config.only_increase,
        );
        PriorSac {
            policy,
            critic,
            policy_opt,
            critic_opt,
            alpha,
            config,
            device,
        }
    }

    /// Width of a skill z.
    pub fn z_dim(&self) -> i64 {
        self.policy.z_dim
    }

    /// One critic step then one policy step (the policy sees the updated critics), then the α
    /// step and the Polyak update.
    pub fn update(&mut self, b: &Batch, rng: &mut Rng) -> UpdateStats {
        let (n, z) = (b.s.size()[0], self.z_dim());
        let alpha = self.alpha.value();
        let eps_next = standard_normal(&[n, z], rng, self.device);
        let y = tch::no_grad(|| {
            let (d2, p2) = self.policy.dist_and_prior(&b.s2);
            let z2 = d2.sample_with(&eps_next);
            let kl2 = d2.kl(&p2).clamp_max(self.config.kl_clip).unsqueeze(-1);
            let q2 = self.critic.target_min(&Tensor::cat(&[&b.s2, &z2], -1));
            &b.r + (1.0 - &b.done) * self.config.gamma * (q2 - kl2 * alpha)
        });
        let (q1, q2) = self.critic.both(&Tensor::cat(&[&b.s, &b.a], -1));
        let critic_loss =
            ((&q1 - &y).square().mean(Kind::Float) + (&q2 - &y).square().mean(Kind::Float)) * 0.5;
        self.critic_opt.backward_step(&critic_loss, None);

        let eps = standard_normal(&[n, z], rng, self.device);
        let (dist, prior) = self.policy.dist_and_prior(&b.s);
        let zs = dist.sample_with(&eps);
        let kl = dist.kl(&prior);
        let q = self.critic.min_for_policy(&Tensor::cat(&[&b.s, &zs], -1));
        let policy_loss = -q.mean(Kind::Float) + kl.mean(Kind::Float) * alpha;
        self.policy_opt.backward_step(&policy_loss, None);

        let kl_mean = mean(&kl.detach());
        self.alpha.update(kl_mean);
        self.critic.polyak(self.config.tau);
        UpdateStats {
            critic_loss: mean(&critic_loss.detach()),
            policy_loss: mean(&policy_loss.detach()),
            kl: kl_mean,
            alpha,
            q: mean(&q.detach()),
        }
    }
}

impl Checkpointed for PriorSac {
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
