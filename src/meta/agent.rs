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
use serde::{Deserialize, Serialize};
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

use super::context::{TaskBuffers, element_dim, reward_free_share};
use crate::config::InvalidField;
use crate::nn::checkpoint::{StateError, nan_as_null};
use crate::nn::seeding::{seeded, standard_normal};
use crate::nn::{Adam, DiagGaussian, SetTransformer};
use crate::rl::state::load_prefixed;
use crate::rl::{AutoCoef, PriorResidualPolicy, TwinCritic};
use crate::rng::Rng;
use crate::skill::FrozenSkills;

/// An auto-tuned coefficient's start and target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoefSpec {
    pub init: f64,
    pub target: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimplConfig {
    /// Task-embedding width E.
    pub e_dim: usize,
    /// Hidden widths of the policy's residual MLP and of each critic.
    pub hidden: Vec<i64>,
    /// Width of the Set Transformer encoder (SiMPL: 128); its cost per context element
    /// grows with the square of it.
    pub encoder_hidden: i64,
    /// Negative slope of the encoder head's activation (SiMPL: 0, a ReLU, which can die:
    /// docs/maze-reproduction.md).
    pub encoder_head_slope: f64,
    pub gamma: f64,
    pub tau: f64,
    /// Adam learning rate of the policy and the critics.
    pub lr: f64,
    /// Adam learning rate of the task encoder (SiMPL: the same 3e-4). Adam moves a weight by
    /// at most about this much a step, and the encoder must grow its weight on the reward
    /// feature against raw positions up to 20 before it can find the rewarding transition.
    pub encoder_lr: f64,
    pub coef_lr: f64,
    /// Clip of the policy-prior KL inside the TD target.
    pub kl_clip: f64,
    /// RL transitions per sampled task in one update.
    pub batch: usize,
    /// Tasks per update with a prior-sized context, and with a posterior-sized one.
    pub n_prior_batch: usize,
    pub n_post_batch: usize,
    pub prior_context: usize,
    pub post_context: usize,
    pub enc_prior_reg: CoefSpec,
    pub enc_post_reg: CoefSpec,
    pub policy_prior_reg: CoefSpec,
    pub policy_post_reg: CoefSpec,
}

impl Default for SimplConfig {
    fn default() -> Self {
        SimplConfig::maze()
    }
}

impl SimplConfig {
    /// SiMPL's maze values (algorithms.md §B.2).
    pub fn maze() -> Self {
        SimplConfig {
            e_dim: 5,
            hidden: vec![256; 3],
            encoder_hidden: 128,
            encoder_head_slope: 0.0,
            gamma: 0.99,
            tau: 0.005,
            lr: 3e-4,
            encoder_lr: 3e-4,
            coef_lr: 3e-4,
            kl_clip: 5.0,
            batch: 1024,
            n_prior_batch: 4,
            n_post_batch: 26,
            prior_context: 4,
            post_context: 8192,
            enc_prior_reg: CoefSpec {
                init: 1e-5,
                target: 1.0,
            },
            enc_post_reg: CoefSpec {
                init: 3e-6,
                target: 10.0,
            },
            policy_prior_reg: CoefSpec {
                init: 3e-3,
                target: 0.5,
            },
            policy_post_reg: CoefSpec {
                init: 1e-3,
                target: 1.0,
            },
        }
    }

    /// SiMPL's kitchen values (algorithms.md §B.2).
    pub fn kitchen() -> Self {
        SimplConfig {
            e_dim: 6,
            hidden: vec![128; 5],
            kl_clip: 6.0,
            batch: 256,
            n_prior_batch: 3,
            n_post_batch: 27,
            prior_context: 2,
            post_context: 1024,
            enc_prior_reg: CoefSpec {
                init: 1e-3,
                target: 2.0,
            },
            enc_post_reg: CoefSpec {
                init: 1e-4,
                target: 10.0,
            },
            policy_prior_reg: CoefSpec {
                init: 0.05,
                target: 0.1,
            },
            policy_post_reg: CoefSpec {
                init: 0.03,
                target: 4.0,
            },
            ..SimplConfig::maze()
        }
    }

    /// Rejects values the update cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        let positive = [
            ("e_dim", self.e_dim),
            ("batch", self.batch),
            ("n_post_batch", self.n_post_batch),
            ("prior_context", self.prior_context),
            ("post_context", self.post_context),
        ];
        for (field, v) in positive {
            if v == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        for (field, c) in [
            ("enc_prior_reg", self.enc_prior_reg),
            ("enc_post_reg", self.enc_post_reg),
            ("policy_prior_reg", self.policy_prior_reg),
            ("policy_post_reg", self.policy_post_reg),
        ] {
            if !(c.init > 0.0 && c.init.is_finite() && c.target.is_finite()) {
                return Err(InvalidField::new(
                    field,
                    format!("needs a positive finite init, got {}", c.init),
                ));
            }
        }
        if !(0.0..1.0).contains(&self.encoder_head_slope) {
            return Err(InvalidField::new(
                "encoder_head_slope",
                format!("must be in [0, 1), got {}", self.encoder_head_slope),
            ));
        }
        if self.encoder_hidden < 4 || self.encoder_hidden % 4 != 0 {
            return Err(InvalidField::new(
                "encoder_hidden",
                format!(
                    "must split into the encoder's 4 attention heads, got {}",
                    self.encoder_hidden
                ),
            ));
        }
        if self.hidden.is_empty() || self.hidden.iter().any(|&h| h < 1) {
            return Err(InvalidField::new(
                "hidden",
                format!("must list positive widths, got {:?}", self.hidden),
            ));
        }
        Ok(())
    }
}

/// The coefficients as a checkpoint's `coefficients` entry holds them.
#[derive(Deserialize)]
struct StoredCoefficients {
    enc_prior_reg: AutoCoef,
    enc_post_reg: Vec<AutoCoef>,
    policy_prior_reg: AutoCoef,
    policy_post_reg: AutoCoef,
}

/// Statistics of one update.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MetaUpdateStats {
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub critic_loss: f64,
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub policy_loss: f64,
    /// KL(q(e | c) ‖ p(e)) averaged over the prior-sized and over the posterior-sized contexts.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub enc_prior_kl: f64,
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub enc_post_kl: f64,
    /// KL(π ‖ p) over the rows of prior-context tasks and of posterior-context tasks.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub policy_prior_kl: f64,
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub policy_post_kl: f64,
    /// Mean min(Q₁, Q₂) of the policy's skills, and the mean of |Q₁| and |Q₂| on the batch.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub q: f64,
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub q_abs: f64,
    /// Share of the prior-sized and of the posterior-sized contexts that hold no reward at all
    /// (the reference's `n_empty_batch` over the batch's contexts).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub prior_empty: f64,
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub post_empty: f64,
    /// Spread of the posterior means across the update's posterior-sized contexts (standard
    /// deviation over contexts, averaged over e's dimensions): 0 once the encoder answers
    /// every context alike, as it does when its head's ReLUs have all died.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub enc_spread: f64,
}

impl MetaUpdateStats {
    /// The field-wise mean of several updates' statistics (an epoch's row); NaN fields (no
    /// prior-sized contexts) stay NaN.
    pub fn mean(all: &[MetaUpdateStats]) -> MetaUpdateStats {
        let n = all.len().max(1) as f64;
        let m = |f: fn(&MetaUpdateStats) -> f64| all.iter().map(f).sum::<f64>() / n;
        MetaUpdateStats {
            critic_loss: m(|s| s.critic_loss),
            policy_loss: m(|s| s.policy_loss),
            enc_prior_kl: m(|s| s.enc_prior_kl),
            enc_post_kl: m(|s| s.enc_post_kl),
            policy_prior_kl: m(|s| s.policy_prior_kl),
            policy_post_kl: m(|s| s.policy_post_kl),
            q: m(|s| s.q),
            q_abs: m(|s| s.q_abs),
            prior_empty: m(|s| s.prior_empty),
            post_empty: m(|s| s.post_empty),
            enc_spread: m(|s| s.enc_spread),
        }
    }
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
