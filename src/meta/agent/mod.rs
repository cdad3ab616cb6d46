//! The meta-trained SiMPL agent: task encoder q(e | c), the residual skill policy
//! π(z | s, e) over the frozen skill prior p(z | s), twin critics Q(s, e, z), and SiMPL's four
//! auto-tuned, only-increasing KL coefficients (SiMPL's `Simpl.step`; docs/reference.md §B.2).
//!
//! One update samples `n_prior_batch` tasks with small "prior" contexts c (so the agent learns
//! to act on little evidence) and `n_post_batch` tasks with large "posterior" contexts, and
//! `batch` RL rows (s, z, r, d, s′) of each task:
//!
//! - contexts: q(e | c) per context; KL_c = KL(q(e | c) ‖ N(0, I)); one e ~ q(e | c) per row,
//!   reparameterised, so the TD error trains the encoder;
//! - critics and encoder, one step on
//!   L = ½ Σ_j mean (Q_j([s, e], z) − y)² + mean_c λ_c·KL_c,
//!   y = r + (1 − d)·γ·(min_j Q̄_j([s′, e], z′) − β·min(KL(π(·|s′, e) ‖ p(·|s′)), kl_clip)),
//!   z′ ~ π(·|s′, e), with λ_c the encoder coefficient of the context's size (per task for
//!   posterior contexts) and β the policy coefficient of the row's context size;
//! - encoder coefficients: λ ← λ − η·∂/∂λ [λ·(target − KL)], only ever increasing;
//! - policy, on detached [s, e] against the updated critics:
//!   L_π = −mean min_j Q_j([s, e], z) + mean β·KL(π(·|s, e) ‖ p(·|s)), z ~ π (reparameterised);
//!   then the two policy coefficients toward their target KLs;
//! - Polyak: Q̄ ← τ·Q + (1 − τ)·Q̄.

#![warn(missing_docs)]

mod state;

use std::collections::BTreeMap;
use std::rc::Rc;

use rand::Rng as _;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use super::config::{CoefSpec, SimplConfig};
use super::context::{TaskBuffers, element_dim, reward_free_share};
use super::metrics::MetaUpdateStats;
use crate::nn::seeding::standard_normal;
use crate::nn::{Adam, DiagGaussian, SetTransformer};
use crate::rl::{AutoCoef, PriorResidualPolicy, TwinCritic};
use crate::rng::Rng;
use crate::skill::FrozenSkills;

/// The encoded contexts of one update: prior-sized ones first, then posterior-sized.
struct Contexts {
    /// q(e | c) per context, [contexts, E].
    posteriors: DiagGaussian,
    /// KL(q(e | c) ‖ p(e)) per context, with gradients, and its values.
    kl: Tensor,
    kl_values: Vec<f32>,
    /// Share of the contexts of each size that hold no reward.
    prior_reward_free: f64,
    post_reward_free: f64,
    /// Spread of E[q(e | c)] across the posterior contexts.
    spread: f64,
    tasks: Vec<usize>,
}

impl Contexts {
    /// The training task of context `i`.
    fn task(&self, i: usize) -> usize {
        self.tasks[i]
    }
}

/// RL rows of every sampled task, each with its e: [s, e], a, r, done, [s′, e] and β.
struct EmbeddedBatch {
    se: Tensor,
    a: Tensor,
    r: Tensor,
    done: Tensor,
    s2e: Tensor,
    beta: Tensor,
    /// Rows from prior-context tasks (they come first).
    prior_rows: i64,
}

impl EmbeddedBatch {
    fn rows(&self) -> i64 {
        self.se.size()[0]
    }
}

struct CriticStep {
    loss: f64,
    q_abs: f64,
}

struct PolicyStep {
    loss: f64,
    q: f64,
    prior_kl: f64,
    post_kl: f64,
}

/// The agent phase 2 trains and phase 3 starts from.
pub struct SimplAgent {
    /// π(z | s, e), a residual over the frozen skill prior.
    pub policy: PriorResidualPolicy,
    /// Q(s, e, z), twice, with Polyak targets.
    pub critic: TwinCritic,
    /// The task encoder's weights.
    pub encoder_vs: VarStore,
    /// q(e | c): a Set Transformer over high-level transitions.
    pub encoder: SetTransformer,
    policy_opt: Adam,
    critic_opt: Adam,
    encoder_opt: Adam,
    /// KL(q(e | c) ‖ p(e)) coefficient for prior-sized contexts.
    pub enc_prior_reg: AutoCoef,
    /// The same for posterior-sized contexts, one per training task.
    pub enc_post_reg: Vec<AutoCoef>,
    /// KL(π ‖ p) coefficient β for rows whose e came from a prior-sized context.
    pub policy_prior_reg: AutoCoef,
    /// β for rows from posterior-sized contexts (phase 3's initial α).
    pub policy_post_reg: AutoCoef,
    /// The settings it was built with.
    pub config: SimplConfig,
    state_dim: usize,
    device: Device,
}

fn mean(t: &Tensor) -> f64 {
    t.mean(Kind::Float).double_value(&[])
}

impl SimplAgent {
    /// A fresh agent for `tasks` training tasks. Build it under `nn::seeding::seeded`.
    pub fn new(
        skills: Rc<FrozenSkills>,
        tasks: usize,
        config: SimplConfig,
        device: Device,
    ) -> Self {
        let (s, z) = (skills.sizes.state_dim, skills.sizes.z_dim);
        let e = config.e_dim;
        let policy = PriorResidualPolicy::new(skills, e, &config.hidden, device);
        let critic = TwinCritic::new((s + e + z) as i64, &config.hidden, device);
        let encoder_vs = VarStore::new(device);
        let encoder = SetTransformer::with_sizes(
            &(encoder_vs.root() / "encoder"),
            element_dim(s, z) as i64,
            e as i64,
            config.encoder_hidden,
            4,
            32,
        )
        .with_head_slope(config.encoder_head_slope);
        let coef = |c: CoefSpec| AutoCoef::new(c.init, c.target, config.coef_lr, true);
        SimplAgent {
            policy_opt: Adam::plain(&policy.vs, config.lr),
            critic_opt: Adam::plain(&critic.vs, config.lr),
            encoder_opt: Adam::plain(&encoder_vs, config.encoder_lr),
            policy,
            critic,
            encoder_vs,
            encoder,
            enc_prior_reg: coef(config.enc_prior_reg),
            enc_post_reg: (0..tasks).map(|_| coef(config.enc_post_reg)).collect(),
            policy_prior_reg: coef(config.policy_prior_reg),
            policy_post_reg: coef(config.policy_post_reg),
            state_dim: s,
            config,
            device,
        }
    }

    /// Width of a skill z.
    pub fn z_dim(&self) -> i64 {
        self.policy.z_dim
    }

    /// Width of an environment state s.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    /// Width of a task embedding e.
    pub fn e_dim(&self) -> i64 {
        self.config.e_dim as i64
    }

    /// Where the networks live.
    pub fn device(&self) -> Device {
        self.device
    }

    /// q(e | c) for sets [B, N, D], without gradients.
    pub fn posterior(&self, sets: &Tensor) -> DiagGaussian {
        tch::no_grad(|| self.encoder.encode(&sets.to_device(self.device)))
    }

    /// z ~ π(· | s, e) for states [M, S] and embeddings [M, E], without gradients.
    pub fn act(&self, s: &Tensor, e: &Tensor, eps: &Tensor) -> Tensor {
        self.policy.act(&Tensor::cat(&[s, e], -1), eps)
    }

    /// One SiMPL update over the training tasks' buffers (the module doc's equations, in
    /// the reference's order: contexts, critics and encoder, encoder coefficients, policy,
    /// policy coefficients, Polyak).
    pub fn update(&mut self, buffers: &[TaskBuffers], rng: &mut Rng) -> MetaUpdateStats {
        let c = &self.config;
        let tasks: Vec<usize> = (0..c.n_prior_batch + c.n_post_batch)
            .map(|_| rng.random_range(0..buffers.len()))
            .collect();
        let contexts = self.encode_contexts(buffers, &tasks, rng);
        let batch = self.embedded_batch(buffers, &tasks, &contexts.posteriors, rng);
        let critic = self.critic_and_encoder_step(&contexts, &batch, rng);
        let (enc_prior_kl, enc_post_kl) = self.update_encoder_coefficients(&tasks, &contexts);
        let policy = self.policy_step(&batch, rng);
        self.critic.polyak(self.config.tau);
        MetaUpdateStats {
            critic_loss: critic.loss,
            policy_loss: policy.loss,
            enc_prior_kl,
            enc_post_kl,
            policy_prior_kl: policy.prior_kl,
            policy_post_kl: policy.post_kl,
            q: policy.q,
            q_abs: critic.q_abs,
            prior_empty: contexts.prior_reward_free,
            post_empty: contexts.post_reward_free,
            enc_spread: contexts.spread,
        }
    }

    /// q(e | c) for a prior-sized context of each of the first `n_prior_batch` tasks and a
    /// posterior-sized one of each of the others, with KL(q(e | c) ‖ p(e)) per context.
    fn encode_contexts(&self, buffers: &[TaskBuffers], tasks: &[usize], rng: &mut Rng) -> Contexts {
        let c = &self.config;
        let (n_prior, n_post) = (c.n_prior_batch, c.n_post_batch);
        let device = self.device;
        let sets = |ids: &[usize], size: usize, rng: &mut Rng| {
            let contexts: Vec<Tensor> = ids
                .iter()
                .map(|&t| buffers[t].context(size, rng, device))
                .collect();
            Tensor::stack(&contexts, 0)
        };
        let prior_sets = (n_prior > 0).then(|| sets(&tasks[..n_prior], c.prior_context, rng));
        let post_sets = sets(&tasks[n_prior..], c.post_context, rng);
        let z_dim = self.z_dim() as usize;
        let prior_reward_free = prior_sets
            .as_ref()
            .map_or(f64::NAN, |p| reward_free_share(p, self.state_dim, z_dim));
        let post_reward_free = reward_free_share(&post_sets, self.state_dim, z_dim);
        let mut encoded = Vec::new();
        if let Some(p) = &prior_sets {
            encoded.push(self.encoder.encode(p));
        }
        encoded.push(self.encoder.encode(&post_sets));
        let joined = |part: &dyn Fn(&DiagGaussian) -> Tensor| {
            Tensor::cat(&encoded.iter().map(part).collect::<Vec<_>>(), 0)
        };
        let posteriors = DiagGaussian {
            mean: joined(&|q| q.mean.shallow_clone()),
            log_std: joined(&|q| q.log_std.shallow_clone()),
        };
        let kl = posteriors.kl(&DiagGaussian::standard(&posteriors.mean));
        // 0 when the encoder ignores its context (a dead encoder).
        let spread = if n_post > 1 {
            let post_means = posteriors
                .mean
                .narrow(0, n_prior as i64, n_post as i64)
                .detach();
            mean(&post_means.std_dim(&[0i64][..], true, false))
        } else {
            f64::NAN
        };
        Contexts {
            tasks: tasks.to_vec(),
            kl_values: Vec::<f32>::try_from(kl.detach().to_device(Device::Cpu)).expect("f32 KL"),
            kl,
            posteriors,
            prior_reward_free,
            post_reward_free,
            spread,
        }
    }

    /// `batch` RL rows of each task, each with its own e ~ q(e | c) (reparameterised, so the
    /// TD error reaches the encoder), and the policy coefficient β of each row.
    fn embedded_batch(
        &self,
        buffers: &[TaskBuffers],
        tasks: &[usize],
        posteriors: &DiagGaussian,
        rng: &mut Rng,
    ) -> EmbeddedBatch {
        let (batch, device) = (self.config.batch, self.device);
        let rows: Vec<_> = tasks
            .iter()
            .map(|&t| buffers[t].rl.sample(batch, rng, device))
            .collect();
        let cat = |f: &dyn Fn(&crate::rl::Batch) -> &Tensor| {
            Tensor::cat(&rows.iter().map(f).collect::<Vec<_>>(), 0)
        };
        let n = (tasks.len() * batch) as i64;
        let eps_e = standard_normal(&[n, self.e_dim()], rng, device);
        let per_row = |t: &Tensor| t.repeat_interleave_self_int(batch as i64, 0, None);
        let e = per_row(&posteriors.mean) + per_row(&posteriors.std()) * eps_e;
        let prior_rows = (self.config.n_prior_batch * batch) as i64;
        let beta: Vec<f32> = (0..n)
            .map(|i| {
                let coef = if i < prior_rows {
                    &self.policy_prior_reg
                } else {
                    &self.policy_post_reg
                };
                coef.value() as f32
            })
            .collect();
        EmbeddedBatch {
            se: Tensor::cat(&[&cat(&|b| &b.s), &e], -1),
            a: cat(&|b| &b.a),
            r: cat(&|b| &b.r),
            done: cat(&|b| &b.done),
            s2e: Tensor::cat(&[&cat(&|b| &b.s2), &e], -1),
            beta: Tensor::from_slice(&beta).to_device(device),
            prior_rows,
        }
    }

    /// One step of the critics and the encoder on the TD error plus the encoder's KL terms
    /// (each context's KL weighted by its coefficient, detached).
    fn critic_and_encoder_step(
        &mut self,
        contexts: &Contexts,
        batch: &EmbeddedBatch,
        rng: &mut Rng,
    ) -> CriticStep {
        let c = &self.config;
        let n_prior = c.n_prior_batch;
        let device = self.device;
        let tasks_coefs: Vec<f32> = (0..contexts.kl_values.len())
            .map(|i| {
                if i < n_prior {
                    self.enc_prior_reg.value() as f32
                } else {
                    self.enc_post_reg[contexts.task(i)].value() as f32
                }
            })
            .collect();
        let enc_loss =
            (Tensor::from_slice(&tasks_coefs).to_device(device) * &contexts.kl).mean(Kind::Float);
        let eps_next = standard_normal(&[batch.rows(), self.z_dim()], rng, device);
        let y = tch::no_grad(|| {
            let s2e = batch.s2e.detach();
            let (next, next_prior) = self.policy.dist_and_prior(&s2e);
            let z2 = next.sample_with(&eps_next);
            let clipped_kl = next.kl(&next_prior).clamp_max(c.kl_clip);
            let q_next = self.critic.target_min(&Tensor::cat(&[&s2e, &z2], -1));
            &batch.r
                + (1.0 - &batch.done)
                    * c.gamma
                    * (q_next - (clipped_kl * &batch.beta).unsqueeze(-1))
        });
        let (q1, q2) = self.critic.both(&Tensor::cat(&[&batch.se, &batch.a], -1));
        let critic_loss =
            ((&q1 - &y).square().mean(Kind::Float) + (&q2 - &y).square().mean(Kind::Float)) * 0.5;
        self.critic_opt.zero_grad();
        self.encoder_opt.zero_grad();
        (&critic_loss + &enc_loss).backward();
        self.critic_opt.step();
        self.encoder_opt.step();
        CriticStep {
            loss: mean(&critic_loss.detach()),
            q_abs: (mean(&q1.detach().abs()) + mean(&q2.detach().abs())) / 2.0,
        }
    }

    /// The encoder coefficients toward their target KLs: the prior one from every
    /// prior-sized context, each task's posterior one from its own contexts. Returns the mean
    /// KL of the prior and of the posterior contexts.
    fn update_encoder_coefficients(&mut self, tasks: &[usize], contexts: &Contexts) -> (f64, f64) {
        let n_prior = self.config.n_prior_batch;
        let n_post = tasks.len() - n_prior;
        let kl = |i: usize| f64::from(contexts.kl_values[i]);
        let mut prior_kl = f64::NAN;
        if n_prior > 0 {
            prior_kl = (0..n_prior).map(kl).sum::<f64>() / n_prior as f64;
            self.enc_prior_reg.update(prior_kl);
        }
        let mut post_kl = 0.0;
        let mut per_task: BTreeMap<usize, (f64, usize)> = BTreeMap::new();
        for (i, &t) in tasks.iter().enumerate().skip(n_prior) {
            let entry = per_task.entry(t).or_default();
            entry.0 += kl(i);
            entry.1 += 1;
            post_kl += kl(i) / n_post as f64;
        }
        for (t, (sum, count)) in per_task {
            self.enc_post_reg[t].update(sum / count as f64);
        }
        (prior_kl, post_kl)
    }

    /// One policy step on detached [s, e] against the updated critics, then the policy
    /// coefficients toward their target KLs (prior rows and posterior rows apart).
    fn policy_step(&mut self, batch: &EmbeddedBatch, rng: &mut Rng) -> PolicyStep {
        let (n, prior_rows) = (batch.rows(), batch.prior_rows);
        let se = batch.se.detach();
        let eps = standard_normal(&[n, self.z_dim()], rng, self.device);
        let (dist, prior) = self.policy.dist_and_prior(&se);
        let z = dist.sample_with(&eps);
        let kl = dist.kl(&prior);
        let q = self.critic.min_for_policy(&Tensor::cat(&[&se, &z], -1));
        let loss = -q.mean(Kind::Float) + (&kl * &batch.beta).mean(Kind::Float);
        self.policy_opt.backward_step(&loss, None);
        let kl = kl.detach();
        let prior_kl = if prior_rows > 0 {
            mean(&kl.narrow(0, 0, prior_rows))
        } else {
            f64::NAN
        };
        let post_kl = mean(&kl.narrow(0, prior_rows, n - prior_rows));
        if prior_rows > 0 {
            self.policy_prior_reg.update(prior_kl);
        }
        self.policy_post_reg.update(post_kl);
        PolicyStep {
            loss: mean(&loss.detach()),
            q: mean(&q.detach()),
            prior_kl,
            post_kl,
        }
    }

    /// The current coefficient values: encoder prior, mean encoder posterior over tasks,
    /// policy prior, policy posterior.
    pub fn coefficients(&self) -> [f64; 4] {
        let post = self.enc_post_reg.iter().map(AutoCoef::value).sum::<f64>()
            / self.enc_post_reg.len().max(1) as f64;
        [
            self.enc_prior_reg.value(),
            post,
            self.policy_prior_reg.value(),
            self.policy_post_reg.value(),
        ]
    }
}
