//! The learner of a target-task run, and one episode of it.

use tch::Tensor;

use crate::baselines::{MamlLearner, PearlAgent};
use crate::env::{Env, EnvError};
use crate::meta::SimplAgent;
use crate::nn::seeding::standard_normal;
use crate::rl::{Checkpointed, PriorSac, Sac};
use crate::rng;
use crate::rollout::{HlEpisode, flat_episode, hierarchical_episodes};
use crate::skill::FrozenSkills;

pub(super) enum Agent {
    Spirl(Box<PriorSac>),
    Sac(Box<Sac>),
    /// SiMPL before e* is known: the meta-trained agent.
    Conditioning(Box<SimplAgent>),
    /// Prior-regularised SAC with a fixed task vector appended to every state: SiMPL's
    /// fine-tuning with e* (and BC+PEARL's), MTRL's with the mean task vector.
    Conditioned(Box<PriorSac>, Vec<f32>),
    /// PEARL's meta-trained agent: conditioning while z* is `None` (PEARL-ft too), then
    /// PEARL's meta-test with z* frozen, without updates.
    Pearl(Box<PearlAgent>, Option<Vec<f32>>),
    /// PEARL-ft: SAC on [s, z*] from PEARL's networks.
    PearlFt(Box<Sac>, Vec<f32>),
    /// BC+MAML: the meta-trained policy, adapting by REINFORCE steps.
    Maml(Box<MamlLearner>),
}

impl Agent {
    /// Whether the agent is still in its conditioning episodes (SiMPL, PEARL).
    pub(super) fn conditioning(&self) -> bool {
        matches!(self, Agent::Conditioning(_) | Agent::Pearl(_, None))
    }

    pub(super) fn sac_parts(&mut self) -> Option<&mut dyn Checkpointed> {
        match self {
            Agent::Spirl(a) | Agent::Conditioned(a, _) => Some(a.as_mut()),
            Agent::Sac(a) | Agent::PearlFt(a, _) => Some(a.as_mut()),
            Agent::Conditioning(_) | Agent::Pearl(..) | Agent::Maml(_) => None,
        }
    }
}

/// One episode of `agent`; `seed` is the run's (seed, task) seed.
pub(super) fn collect<E: Env>(
    agent: &Agent,
    env: &mut E,
    skills: Option<&FrozenSkills>,
    seed: u64,
    episode: usize,
) -> Result<HlEpisode, EnvError> {
    let mut noise = rng::stream(seed, "target-rollout", episode as u64);
    let env_seed = rand::RngCore::next_u64(&mut rng::stream(seed, "target-reset", episode as u64));
    let skill_policy: Option<SkillSelect> = match agent {
        Agent::Spirl(a) => {
            let z = a.z_dim();
            Some(Box::new(move |s: &Tensor, noise: &mut rng::Rng| {
                a.policy
                    .act(s, &standard_normal(&[s.size()[0], z], noise, s.device()))
            }))
        }
        Agent::Conditioned(a, e) => {
            let z = a.z_dim();
            let e = Tensor::from_slice(e).reshape([1, -1]);
            Some(Box::new(move |s: &Tensor, noise: &mut rng::Rng| {
                let m = s.size()[0];
                let x = Tensor::cat(&[s, &e.to_device(s.device()).expand([m, -1], false)], -1);
                a.policy
                    .act(&x, &standard_normal(&[m, z], noise, s.device()))
            }))
        }
        Agent::Conditioning(m) => {
            // A fresh e ~ p(e) for each conditioning episode.
            let mut er = rng::stream(seed, "simpl-condition-e", episode as u64);
            let e = standard_normal(&[1, m.e_dim()], &mut er, m.device());
            let z = m.z_dim();
            Some(Box::new(move |s: &Tensor, noise: &mut rng::Rng| {
                let n = s.size()[0];
                m.act(
                    s,
                    &e.expand([n, -1], false),
                    &standard_normal(&[n, z], noise, s.device()),
                )
            }))
        }
        Agent::Sac(_) | Agent::Pearl(..) | Agent::PearlFt(..) | Agent::Maml(_) => None,
    };
    match (agent, env) {
        (_, env) if skill_policy.is_some() => {
            let skills = skills.expect("skill methods have skills");
            let mut policy = skill_policy.expect("checked");
            let mut select = |s: &Tensor, _: &[usize]| policy(s, &mut noise);
            let mut eps = hierarchical_episodes(
                std::slice::from_mut(env),
                skills,
                &[env_seed],
                &mut select,
                None,
            )?;
            Ok(eps.remove(0))
        }
        (Agent::Sac(a), env) => {
            let mut act = |obs: &[f64]| a.policy.act_one(obs, &mut noise);
            flat_episode(env, env_seed, &mut act)
        }
        (Agent::Pearl(p, None), env) => {
            // A fresh z ~ N(0, I) for each conditioning episode.
            let mut zr = rng::stream(seed, "pearl-condition-z", episode as u64);
            let z = Vec::<f32>::try_from(p.prior_sample(&mut zr).flatten(0, -1)).expect("f32 z");
            let mut act = |obs: &[f64]| p.policy.act_one(&with_task(obs, &z), &mut noise);
            flat_episode(env, env_seed, &mut act)
        }
        (Agent::Pearl(p, Some(z)), env) => {
            let mut act = |obs: &[f64]| p.policy.act_one(&with_task(obs, z), &mut noise);
            flat_episode(env, env_seed, &mut act)
        }
        (Agent::Maml(m), env) => {
            let mut act = |obs: &[f64]| m.act_one(obs, &mut noise);
            flat_episode(env, env_seed, &mut act)
        }
        (Agent::PearlFt(a, z), env) => {
            let mut act = |obs: &[f64]| a.policy.act_one(&with_task(obs, z), &mut noise);
            flat_episode(env, env_seed, &mut act)
        }
        _ => unreachable!("every skill method has a skill policy"),
    }
}

/// An observation with a task variable appended.
fn with_task(obs: &[f64], z: &[f32]) -> Vec<f64> {
    obs.iter()
        .copied()
        .chain(z.iter().map(|&v| f64::from(v)))
        .collect()
}

/// A skill selector: states [M, S] and the rollout's noise stream → skills [M, Z].
type SkillSelect<'a> = Box<dyn FnMut(&Tensor, &mut rng::Rng) -> Tensor + 'a>;
