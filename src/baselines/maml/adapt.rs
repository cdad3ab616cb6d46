//! MAML's adaptation: a batch of a policy's own episodes on one task, scored with the BC
//! policy's constraint as reward shaping, and the REINFORCE step θ' = θ − α ∇_θ L(θ) on it.
//! The same step adapts each training task inside meta-training (differentiably, for the outer
//! step) and learns the target tasks ([`MamlLearner`]).

use std::collections::BTreeMap;
use std::rc::Rc;

use tch::{Device, Kind, Tensor};

use super::config::AdaptationConfig;
use crate::nn::checkpoint::StateError;
use crate::nn::gaussian::DiagGaussian;
use crate::nn::seeding::standard_normal;
use crate::rl::PriorResidualPolicy;
use crate::rl::reinforce::{Path, advantages, reinforce_loss};
use crate::rng::Rng;
use crate::rollout::HlEpisode;
use crate::skill::FrozenSkills;

/// One task's episodes as tensors: what the inner step and the outer surrogate read.
pub struct TaskBatch {
    /// States [N, S].
    pub states: Tensor,
    /// Actions [N, A].
    pub actions: Tensor,
    /// Centred advantages of the shaped returns [N].
    pub advantages: Tensor,
    /// The BC policy on the states (fixed: it does not depend on θ).
    pub prior: DiagGaussian,
    /// Mean KL(π(· | s) ‖ π_BC(· | s)) over the states, under the policy that acted.
    pub kl_to_bc: f64,
}

fn rows(eps: &[&HlEpisode], f: impl Fn(&crate::rl::Transition) -> &[f32]) -> Tensor {
    let n = eps.iter().map(|e| e.transitions.len()).sum::<usize>() as i64;
    let flat: Vec<f32> = eps
        .iter()
        .flat_map(|e| e.transitions.iter().flat_map(|t| f(t).iter().copied()))
        .collect();
    Tensor::from_slice(&flat).reshape([n, -1])
}

/// π_params(· | s) on the batch's states.
pub fn dist_on(policy: &PriorResidualPolicy, params: &[Tensor], b: &TaskBatch) -> DiagGaussian {
    policy.dist_on_prior(&b.states, &b.prior, params)
}

/// The episodes of the policy with weights `params` as a batch: rewards shaped to
/// r − β·KL(π_params(· | s) ‖ π_BC(· | s)), then advantages (`rl::reinforce`).
pub fn task_batch(
    policy: &PriorResidualPolicy,
    params: &[Tensor],
    eps: &[&HlEpisode],
    c: &AdaptationConfig,
) -> TaskBatch {
    let device = policy.vs.device();
    let states = rows(eps, |t| &t.s).to_device(device);
    let actions = rows(eps, |t| &t.a).to_device(device);
    let prior = policy.prior(&states);
    let kl = tch::no_grad(|| policy.dist_on_prior(&states, &prior, params).kl(&prior));
    let kl = Vec::<f32>::try_from(kl.to_device(Device::Cpu)).expect("f32 KL");
    let mut at = 0;
    let paths: Vec<Path> = eps
        .iter()
        .map(|e| {
            let p = Path {
                states: e.transitions.iter().map(|t| t.s.clone()).collect(),
                rewards: e
                    .transitions
                    .iter()
                    .zip(&kl[at..])
                    .map(|(t, k)| t.r - (c.kl_coef as f32) * k)
                    .collect(),
            };
            at += e.transitions.len();
            p
        })
        .collect();
    let adv = advantages(&paths, c.gamma);
    TaskBatch {
        states,
        actions,
        advantages: Tensor::from_slice(&adv).to_device(device),
        prior,
        kl_to_bc: kl.iter().map(|&k| f64::from(k)).sum::<f64>() / kl.len().max(1) as f64,
    }
}

/// θ' = θ − α ∇_θ L(θ) on `b`; with `differentiable` the result is a function of θ (the
/// outer step back-propagates through it), otherwise detached.
pub fn adapted(
    policy: &PriorResidualPolicy,
    params: &[Tensor],
    b: &TaskBatch,
    lr: f64,
    differentiable: bool,
) -> Vec<Tensor> {
    let loss = reinforce_loss(
        &dist_on(policy, params, b).log_prob(&b.actions),
        &b.advantages,
    );
    let grads = Tensor::run_backward(&[loss], params, differentiable, differentiable);
    params
        .iter()
        .zip(grads)
        .map(|(p, g)| {
            let next = p - g * lr;
            if differentiable { next } else { next.detach() }
        })
        .collect()
}

/// Actions for states [M, S] under weights `params`, from standard-normal noise.
pub fn act_with(
    policy: &PriorResidualPolicy,
    params: &[Tensor],
    s: &Tensor,
    noise: &mut Rng,
) -> Tensor {
    tch::no_grad(|| {
        let (pi, _) = policy.dist_and_prior_with(s, params);
        let eps = standard_normal(&pi.mean.size(), noise, s.device());
        pi.sample_with(&eps)
    })
}

/// What one REINFORCE step on a target task did.
#[derive(Debug, Clone, Copy, Default)]
pub struct AdaptStats {
    /// Mean KL(π ‖ π_BC) on the batch, before the step.
    pub kl_to_bc: f64,
    /// The surrogate L(θ) before the step.
    pub loss: f64,
}

/// BC+MAML on a target task: the meta-trained policy, a REINFORCE step with MAML's α after
/// every `fast_batch` episodes (MAML's test-time adaptation, continued for the whole budget).
pub struct MamlLearner {
    /// π_θ, a residual over the BC policy; θ is its residual MLP.
    pub policy: PriorResidualPolicy,
    /// The step's settings (the meta-training's).
    pub config: AdaptationConfig,
    /// Episodes since the last step.
    pending: Vec<HlEpisode>,
}

impl MamlLearner {
    /// A learner with the meta-trained weights `theta` (as [`PriorResidualPolicy::parameters`]
    /// lists them).
    pub fn new(
        bc: Rc<FrozenSkills>,
        hidden: &[i64],
        theta: &[Tensor],
        config: AdaptationConfig,
        device: Device,
    ) -> Result<Self, StateError> {
        let policy = PriorResidualPolicy::new(bc, 0, hidden, device);
        set_parameters(&policy, theta)?;
        Ok(MamlLearner {
            policy,
            config,
            pending: Vec::new(),
        })
    }

    /// One action for one observation.
    pub fn act_one(&self, obs: &[f64], noise: &mut Rng) -> Vec<f64> {
        let s = Tensor::from_slice(&obs.iter().map(|&v| v as f32).collect::<Vec<_>>())
            .reshape([1, -1])
            .to_device(self.policy.vs.device());
        let a = act_with(&self.policy, &self.policy.parameters(), &s, noise);
        Vec::<f32>::try_from(a.to_device(Device::Cpu).flatten(0, -1))
            .expect("f32 actions")
            .into_iter()
            .map(f64::from)
            .collect()
    }

    /// Stores an episode; after every `fast_batch` of them, takes the REINFORCE step on them.
    pub fn push_episode(&mut self, ep: HlEpisode) -> Option<AdaptStats> {
        self.pending.push(ep);
        if self.pending.len() < self.config.fast_batch {
            return None;
        }
        let theta = self.policy.parameters();
        let eps: Vec<&HlEpisode> = self.pending.iter().collect();
        let b = task_batch(&self.policy, &theta, &eps, &self.config);
        let loss = tch::no_grad(|| {
            reinforce_loss(
                &dist_on(&self.policy, &theta, &b).log_prob(&b.actions),
                &b.advantages,
            )
            .double_value(&[])
        });
        let next = adapted(&self.policy, &theta, &b, self.config.fast_lr, false);
        set_parameters(&self.policy, &next).expect("same shapes");
        self.pending.clear();
        Some(AdaptStats {
            kl_to_bc: b.kl_to_bc,
            loss,
        })
    }

    /// θ and the pending episodes' transitions, for a checkpoint.
    pub fn state(&self) -> (Vec<(String, Tensor)>, BTreeMap<String, String>) {
        let mut t: Vec<(String, Tensor)> = self
            .policy
            .parameters()
            .into_iter()
            .enumerate()
            .map(|(i, p)| (format!("theta{i}"), p.detach().copy()))
            .collect();
        for (k, e) in self.pending.iter().enumerate() {
            let one = [e];
            t.push((format!("pending{k}.s"), rows(&one, |t| &t.s)));
            t.push((format!("pending{k}.a"), rows(&one, |t| &t.a)));
            t.push((
                format!("pending{k}.r"),
                rows(&one, |t| std::slice::from_ref(&t.r)),
            ));
        }
        let mut meta = BTreeMap::new();
        meta.insert("pending".into(), self.pending.len().to_string());
        (t, meta)
    }

    /// Restores what [`MamlLearner::state`] wrote.
    pub fn load_state(
        &mut self,
        t: &BTreeMap<String, Tensor>,
        meta: &BTreeMap<String, String>,
    ) -> Result<(), StateError> {
        let theta = stored_theta(t, self.policy.parameters().len())?;
        set_parameters(&self.policy, &theta)?;
        let pending: usize = StateError::json(meta, "pending")?;
        self.pending = (0..pending)
            .map(|k| {
                let f = |x: &str| -> Result<Vec<Vec<f32>>, StateError> {
                    let m = get(t, &format!("pending{k}.{x}"))?;
                    Vec::<Vec<f32>>::try_from(m).map_err(|source| StateError::Tensor {
                        key: format!("pending{k}.{x}"),
                        source,
                    })
                };
                let (s, a, r) = (f("s")?, f("a")?, f("r")?);
                let transitions = s
                    .into_iter()
                    .zip(a)
                    .zip(r)
                    // The adaptation reads s, a and r only (`task_batch`).
                    .map(|((s, a), r)| crate::rl::Transition {
                        s2: s.clone(),
                        s,
                        a,
                        r: r[0],
                        done: false,
                    })
                    .collect();
                Ok(HlEpisode {
                    transitions,
                    ..HlEpisode::default()
                })
            })
            .collect::<Result<_, StateError>>()?;
        Ok(())
    }
}

/// θ's `n` tensors as a checkpoint or artefact stores them (`theta0`, `theta1`, …).
pub(super) fn stored_theta(
    t: &BTreeMap<String, Tensor>,
    n: usize,
) -> Result<Vec<Tensor>, StateError> {
    (0..n).map(|i| get(t, &format!("theta{i}"))).collect()
}

fn get(t: &BTreeMap<String, Tensor>, key: &str) -> Result<Tensor, StateError> {
    t.get(key)
        .map(Tensor::shallow_clone)
        .ok_or_else(|| StateError::Missing(key.into()))
}

/// Copies `values` into the policy's residual weights, checking every shape.
pub fn set_parameters(policy: &PriorResidualPolicy, values: &[Tensor]) -> Result<(), StateError> {
    let params = policy.parameters();
    if params.len() != values.len() {
        return Err(StateError::Shape {
            key: "theta".into(),
            stored: vec![values.len() as i64],
            expected: vec![params.len() as i64],
        });
    }
    for (i, (p, v)) in params.iter().zip(values).enumerate() {
        if p.size() != v.size() {
            return Err(StateError::Shape {
                key: format!("theta{i}"),
                stored: v.size(),
                expected: p.size(),
            });
        }
        tch::no_grad(|| p.shallow_clone().copy_(&v.to_kind(Kind::Float)));
    }
    Ok(())
}
