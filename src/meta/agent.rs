//! The meta-trained SiMPL agent: task encoder q(e | c), the residual skill policy
//! π(z | s, e) over the frozen skill prior, twin critics Q(s, e, z), and SiMPL's four
//! auto-tuned, only-increasing KL coefficients.
//!
//! One update (SiMPL's `Simpl.step`): contexts of two sizes (small "prior" contexts, so the
//! agent learns to act from little evidence, and large "posterior" ones) are encoded; e is
//! drawn per RL transition with the reparameterisation trick, so the critic's TD error
//! trains the encoder; the encoder is pulled toward N(0, I) by per-context-type (and, for
//! posterior contexts, per-task) coefficients; then the policy steps against the updated
//! critics on detached [s, e].

use std::collections::BTreeMap;
use std::rc::Rc;

use rand::Rng as _;
use serde::Deserialize;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use super::config::{CoefSpec, SimplConfig};
use super::context::{TaskBuffers, element_dim, reward_free_share};
use super::metrics::MetaUpdateStats;
use crate::nn::checkpoint::{StateError, load_prefixed};
use crate::nn::seeding::{seeded, standard_normal};
use crate::nn::{Adam, DiagGaussian, SetTransformer};
use crate::rl::{AutoCoef, PriorResidualPolicy, TwinCritic};
use crate::rng::Rng;
use crate::skill::FrozenSkills;

/// The coefficients as a checkpoint's `coefficients` entry holds them.
#[derive(Deserialize)]
struct StoredCoefficients {
    enc_prior_reg: AutoCoef,
    enc_post_reg: Vec<AutoCoef>,
    policy_prior_reg: AutoCoef,
    policy_post_reg: AutoCoef,
}

pub struct SimplAgent {
    pub policy: PriorResidualPolicy,
    pub critic: TwinCritic,
    pub encoder_vs: VarStore,
    pub encoder: SetTransformer,
    policy_opt: Adam,
    critic_opt: Adam,
    encoder_opt: Adam,
    pub enc_prior_reg: AutoCoef,
    /// One per training task.
    pub enc_post_reg: Vec<AutoCoef>,
    pub policy_prior_reg: AutoCoef,
    pub policy_post_reg: AutoCoef,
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

    pub fn z_dim(&self) -> i64 {
        self.policy.z_dim
    }

    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    pub fn e_dim(&self) -> i64 {
        self.config.e_dim as i64
    }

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

    /// One SiMPL update over the training tasks' buffers.
    pub fn update(&mut self, buffers: &[TaskBuffers], rng: &mut Rng) -> MetaUpdateStats {
        let c = &self.config;
        let (np, nq, batch) = (c.n_prior_batch, c.n_post_batch, c.batch);
        let tasks: Vec<usize> = (0..np + nq)
            .map(|_| rng.random_range(0..buffers.len()))
            .collect();
        let dev = self.device;
        let sets = |ids: &[usize], n: usize, rng: &mut Rng| {
            let cs: Vec<Tensor> = ids
                .iter()
                .map(|&t| buffers[t].context(n, rng, dev))
                .collect();
            Tensor::stack(&cs, 0)
        };
        let prior_sets = (np > 0).then(|| sets(&tasks[..np], c.prior_context, rng));
        let post_sets = sets(&tasks[np..], c.post_context, rng);
        let z_width = self.z_dim() as usize;
        let prior_empty = prior_sets
            .as_ref()
            .map_or(f64::NAN, |p| reward_free_share(p, self.state_dim, z_width));
        let post_empty = reward_free_share(&post_sets, self.state_dim, z_width);
        let mut qs = Vec::new();
        if let Some(p) = &prior_sets {
            qs.push(self.encoder.encode(p));
        }
        qs.push(self.encoder.encode(&post_sets));
        let loc = Tensor::cat(
            &qs.iter()
                .map(|q| q.mean.shallow_clone())
                .collect::<Vec<_>>(),
            0,
        );
        let log_std = Tensor::cat(
            &qs.iter()
                .map(|q| q.log_std.shallow_clone())
                .collect::<Vec<_>>(),
            0,
        );
        let q_all = DiagGaussian { mean: loc, log_std };
        let enc_kl = q_all.kl(&DiagGaussian::standard(&q_all.mean)); // [np + nq]
        let enc_spread = if nq > 1 {
            let post_means = q_all.mean.narrow(0, np as i64, nq as i64).detach();
            mean(&post_means.std_dim(&[0i64][..], true, false))
        } else {
            f64::NAN
        };
        let enc_kl_values =
            Vec::<f32>::try_from(enc_kl.detach().to_device(Device::Cpu)).expect("f32 KL");
        let regs: Vec<f32> = tasks
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                if i < np {
                    self.enc_prior_reg.value() as f32
                } else {
                    self.enc_post_reg[t].value() as f32
                }
            })
            .collect();
        let enc_loss = (Tensor::from_slice(&regs).to_device(dev) * &enc_kl).mean(Kind::Float);

        // RL rows, task by task; one e per row, reparameterised.
        let rows: Vec<_> = tasks
            .iter()
            .map(|&t| buffers[t].rl.sample(batch, rng, dev))
            .collect();
        let cat = |f: &dyn Fn(&crate::rl::Batch) -> &Tensor| {
            Tensor::cat(&rows.iter().map(f).collect::<Vec<_>>(), 0)
        };
        let (s, a, r, done, s2) = (
            cat(&|b| &b.s),
            cat(&|b| &b.a),
            cat(&|b| &b.r),
            cat(&|b| &b.done),
            cat(&|b| &b.s2),
        );
        let n = ((np + nq) * batch) as i64;
        let e_dim = self.e_dim();
        let eps_e = standard_normal(&[n, e_dim], rng, dev);
        let reps = batch as i64;
        let e = q_all.mean.repeat_interleave_self_int(reps, 0, None)
            + q_all.std().repeat_interleave_self_int(reps, 0, None) * eps_e;
        let se = Tensor::cat(&[&s, &e], -1);
        let s2e = Tensor::cat(&[&s2, &e], -1);
        let n_prior_rows = (np * batch) as i64;
        let beta: Vec<f32> = (0..n)
            .map(|i| {
                if i < n_prior_rows {
                    self.policy_prior_reg.value() as f32
                } else {
                    self.policy_post_reg.value() as f32
                }
            })
            .collect();
        let beta = Tensor::from_slice(&beta).to_device(dev);

        let z = self.z_dim();
        let eps_next = standard_normal(&[n, z], rng, dev);
        let y = tch::no_grad(|| {
            let s2e = s2e.detach();
            let (d2, p2) = self.policy.dist_and_prior(&s2e);
            let z2 = d2.sample_with(&eps_next);
            let kl2 = d2.kl(&p2).clamp_max(c.kl_clip);
            let q2 = self.critic.target_min(&Tensor::cat(&[&s2e, &z2], -1));
            &r + (1.0 - &done) * c.gamma * (q2 - (kl2 * &beta).unsqueeze(-1))
        });
        let (q1, q2) = self.critic.both(&Tensor::cat(&[&se, &a], -1));
        let critic_loss =
            ((&q1 - &y).square().mean(Kind::Float) + (&q2 - &y).square().mean(Kind::Float)) * 0.5;
        self.critic_opt.zero_grad();
        self.encoder_opt.zero_grad();
        (&critic_loss + &enc_loss).backward();
        self.critic_opt.step();
        self.encoder_opt.step();

        // Encoder coefficients: the prior one from every prior-sized context, each task's
        // posterior one from its own contexts.
        let (mut prior_kl, mut post_kl) = (0.0, 0.0);
        if np > 0 {
            prior_kl = enc_kl_values[..np]
                .iter()
                .map(|&v| f64::from(v))
                .sum::<f64>()
                / np as f64;
            self.enc_prior_reg.update(prior_kl);
        }
        let mut per_task: BTreeMap<usize, (f64, usize)> = BTreeMap::new();
        for (i, &t) in tasks.iter().enumerate().skip(np) {
            let e = per_task.entry(t).or_default();
            e.0 += f64::from(enc_kl_values[i]);
            e.1 += 1;
            post_kl += f64::from(enc_kl_values[i]) / nq as f64;
        }
        for (t, (sum, count)) in per_task {
            self.enc_post_reg[t].update(sum / count as f64);
        }

        let se = se.detach();
        let eps = standard_normal(&[n, z], rng, dev);
        let (dist, prior) = self.policy.dist_and_prior(&se);
        let zs = dist.sample_with(&eps);
        let kl = dist.kl(&prior);
        let qv = self.critic.min_for_policy(&Tensor::cat(&[&se, &zs], -1));
        let policy_loss = -qv.mean(Kind::Float) + (&kl * &beta).mean(Kind::Float);
        self.policy_opt.backward_step(&policy_loss, None);
        let kl = kl.detach();
        let pkl = if np > 0 {
            mean(&kl.narrow(0, 0, n_prior_rows))
        } else {
            f64::NAN
        };
        let qkl = mean(&kl.narrow(0, n_prior_rows, n - n_prior_rows));
        if np > 0 {
            self.policy_prior_reg.update(pkl);
        }
        self.policy_post_reg.update(qkl);
        self.critic.polyak(c.tau);
        MetaUpdateStats {
            critic_loss: mean(&critic_loss.detach()),
            policy_loss: mean(&policy_loss.detach()),
            enc_prior_kl: if np > 0 { prior_kl } else { f64::NAN },
            enc_post_kl: post_kl,
            policy_prior_kl: pkl,
            policy_post_kl: qkl,
            q: mean(&qv.detach()),
            q_abs: (mean(&q1.detach().abs()) + mean(&q2.detach().abs())) / 2.0,
            prior_empty,
            post_empty,
            enc_spread,
        }
    }

    /// Every learning state (weights, optimiser moments, coefficients) as named tensors and
    /// metadata, for checkpoints and the phase-2 artefact.
    pub fn state(&self) -> (Vec<(String, Tensor)>, BTreeMap<String, String>) {
        let vars = |vs: &VarStore, prefix: &str| -> Vec<(String, Tensor)> {
            vs.variables()
                .into_iter()
                .map(|(k, v)| (format!("{prefix}/{k}"), v))
                .collect()
        };
        let mut t = vars(&self.policy.vs, "policy");
        t.extend(vars(&self.encoder_vs, "encoder"));
        t.extend(self.critic.state("critic"));
        t.extend(self.policy_opt.state_with_prefix("policy_opt"));
        t.extend(self.critic_opt.state_with_prefix("critic_opt"));
        t.extend(self.encoder_opt.state_with_prefix("encoder_opt"));
        let coefs = serde_json::json!({
            "enc_prior_reg": self.enc_prior_reg,
            "enc_post_reg": self.enc_post_reg,
            "policy_prior_reg": self.policy_prior_reg,
            "policy_post_reg": self.policy_post_reg,
        });
        let meta = BTreeMap::from([
            ("coefficients".to_string(), coefs.to_string()),
            (
                "simpl_config".to_string(),
                serde_json::to_string(&self.config).expect("config serialises"),
            ),
            ("tasks".to_string(), self.enc_post_reg.len().to_string()),
            ("state_dim".to_string(), self.state_dim.to_string()),
        ]);
        (t, meta)
    }

    /// Restores `state`; every tensor and field must be present and of the right shape.
    pub fn load_state(
        &mut self,
        t: &BTreeMap<String, Tensor>,
        meta: &BTreeMap<String, String>,
    ) -> Result<(), StateError> {
        load_prefixed(&self.policy.vs, t, "policy")?;
        load_prefixed(&self.encoder_vs, t, "encoder")?;
        self.critic.load_state(t, "critic")?;
        self.policy_opt.load_state_with_prefix(t, "policy_opt")?;
        self.critic_opt.load_state_with_prefix(t, "critic_opt")?;
        self.encoder_opt.load_state_with_prefix(t, "encoder_opt")?;
        let coefs: StoredCoefficients = StateError::json(meta, "coefficients")?;
        if coefs.enc_post_reg.len() != self.enc_post_reg.len() {
            return Err(StateError::Inconsistent {
                key: "coefficients".into(),
                problem: format!(
                    "{} per-task coefficients stored, the agent has {} tasks",
                    coefs.enc_post_reg.len(),
                    self.enc_post_reg.len()
                ),
            });
        }
        self.enc_post_reg = coefs.enc_post_reg;
        self.enc_prior_reg = coefs.enc_prior_reg;
        self.policy_prior_reg = coefs.policy_prior_reg;
        self.policy_post_reg = coefs.policy_post_reg;
        Ok(())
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

    /// Rebuilds a meta-trained agent from its artefact (`state` written to safetensors).
    pub fn from_artefact(
        skills: Rc<FrozenSkills>,
        t: &BTreeMap<String, Tensor>,
        meta: &BTreeMap<String, String>,
        device: Device,
    ) -> Result<Self, StateError> {
        let config: SimplConfig = StateError::json(meta, "simpl_config")?;
        let tasks: usize = StateError::json(meta, "tasks")?;
        // The fresh weights are overwritten below, but their draws come from libtorch's
        // process-wide generator: made under `seeded`'s lock so they never land between the
        // draws of a network another thread is initialising (runs side by side).
        let mut agent = seeded(0, || SimplAgent::new(skills, tasks, config, device));
        agent.load_state(t, meta)?;
        Ok(agent)
    }
}
