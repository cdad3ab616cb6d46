//! One target-task run's state, in the four steps of its loop: build the learner from the
//! artefacts, restore it from a checkpoint, run an episode (collect it, store it, update), and
//! checkpoint it.

use std::collections::BTreeMap;
use std::rc::Rc;

use tch::Device;

use super::agent::{Agent, collect};
use super::config::{Method, TargetConfig};
use super::{Artefacts, EpisodeRow, TargetError};
use crate::baselines::{
    load_bc_maml_artefact, load_mtrl_artefact, load_pearl_artefact, mean_task_vector,
};
use crate::env::Env;
use crate::env::any::AnyEnv;
use crate::meta::adapt::CopyError;
use crate::meta::{fine_tune_agent, load_meta_artefact, task_embedding, with_embedding};
use crate::nn::checkpoint::StateError;
use crate::nn::seeding::seeded;
use crate::resumable::{Restored, Resumable};
use crate::rl::{PriorSac, PriorSacConfig, ReplayBuffer, Sac, SacConfig, Transition, UpdateStats};
use crate::rng;
use crate::rollout::HlEpisode;
use crate::skill::FrozenSkills;

/// The learner of one run, its buffers, and the rows so far.
pub(super) struct TargetRun<'c> {
    config: &'c TargetConfig,
    device: Device,
    /// The (seed, task) seed every stream and initialisation of the run derives from.
    run_seed: u64,
    skills: Option<Rc<FrozenSkills>>,
    agent: Agent,
    /// Rows of an update batch.
    batch: usize,
    /// The fine-tuning (or SAC) replay buffer.
    replay: ReplayBuffer,
    /// SiMPL's and PEARL's conditioning transitions: only the encoder sees them.
    context: ReplayBuffer,
    /// The environment's observation width.
    state_dim: usize,
    /// PEARL's reward scale ρ, by which PEARL-ft's rows scale their rewards (its critics
    /// were trained on ρ·r); 1 for every other method.
    reward_scale: f32,
    pub(super) rows: Vec<EpisodeRow>,
    /// The (x, y) states of the last episode collected (the maze's; `paths`).
    pub(super) last_path: Vec<(f64, f64)>,
}

impl<'c> TargetRun<'c> {
    /// The method's learner, fresh, from the trained artefacts.
    pub(super) fn new(
        config: &'c TargetConfig,
        env: &AnyEnv,
        artefacts: Artefacts<'_>,
        device: Device,
    ) -> Result<Self, TargetError> {
        let (state_dim, action_dim) = (env.observation_space().dim(), env.action_space().dim());
        let skills = match config.method {
            m if m.uses_skills() => {
                let p = artefacts.skills.ok_or_else(|| {
                    TargetError::Config(format!("{:?} needs a skills artefact", config.method))
                })?;
                let mut skills = FrozenSkills::load(p, device)?;
                skills.set_maze_of(env)?;
                Some(Rc::new(skills))
            }
            _ => None,
        };
        if let Some(s) = &skills
            && s.sizes.state_dim != state_dim
        {
            return Err(TargetError::Config(format!(
                "skills expect {}-d states, the env gives {state_dim}",
                s.sizes.state_dim
            )));
        }
        let meta_agent = match (config.method, &skills) {
            (m, Some(s)) if m.is_simpl_like() => {
                let p = artefacts.meta.ok_or_else(|| {
                    TargetError::Config(format!(
                        "{:?} needs a meta-trained artefact (meta.safetensors)",
                        config.method
                    ))
                })?;
                Some(load_meta_artefact(p, s.clone(), device)?)
            }
            _ => None,
        };
        let pearl = if config.method.is_pearl() {
            let p = artefacts.pearl.ok_or_else(|| {
                TargetError::Config(format!(
                    "{:?} needs PEARL's meta-trained artefact (pearl.safetensors)",
                    config.method
                ))
            })?;
            let agent = load_pearl_artefact(p, device).map_err(Box::new)?;
            if agent.policy.action_dim as usize != action_dim {
                return Err(TargetError::Config(format!(
                    "PEARL's artefact acts with {}-d actions, the env takes {action_dim}",
                    agent.policy.action_dim
                )));
            }
            Some(agent)
        } else {
            None
        };
        let mtrl = match (config.method, &skills) {
            (Method::Mtrl, Some(s)) => {
                let p = artefacts.mtrl.ok_or_else(|| {
                    TargetError::Config("MTRL needs its distilled policy (mtrl.safetensors)".into())
                })?;
                Some(load_mtrl_artefact(p, s.clone(), device).map_err(Box::new)?)
            }
            _ => None,
        };
        let maml = match (config.method, &skills) {
            (Method::BcMaml, Some(s)) => {
                let p = artefacts.maml.ok_or_else(|| {
                    TargetError::Config(
                        "BC+MAML needs its meta-trained policy (bc-maml.safetensors)".into(),
                    )
                })?;
                let bc = artefacts.skills.expect("loaded above");
                Some(load_bc_maml_artefact(p, s.clone(), bc, device).map_err(Box::new)?)
            }
            _ => None,
        };
        let latent = pearl.as_ref().map_or(0, |p| p.config.latent);
        let reward_scale = pearl.as_ref().map_or(1.0, |p| p.config.reward_scale as f32);
        let e_dim = meta_agent.as_ref().map_or(0, |m| m.config.e_dim);
        let run_seed = config.run_seed();
        let (agent, batch, replay) = seeded(run_seed, || match (config.method, &skills) {
            (Method::Spirl, Some(s)) => (
                Agent::Spirl(Box::new(PriorSac::new(
                    s.clone(),
                    0,
                    config.prior_sac.clone(),
                    device,
                ))),
                config.prior_sac.batch,
                ReplayBuffer::new(config.buffer, state_dim, s.sizes.z_dim),
            ),
            (m, Some(s)) if m.is_simpl_like() => (
                Agent::Conditioning(Box::new(meta_agent.expect("loaded above"))),
                config.prior_sac.batch,
                ReplayBuffer::new(config.buffer, state_dim + e_dim, s.sizes.z_dim),
            ),
            (Method::Mtrl, Some(s)) => {
                let shared = mtrl.as_ref().expect("loaded above");
                let tasks = shared.extra();
                let prior_sac = PriorSacConfig {
                    hidden: shared.hidden().to_vec(),
                    ..config.prior_sac.clone()
                };
                let mut agent = PriorSac::new(s.clone(), tasks, prior_sac, device);
                agent
                    .policy
                    .vs
                    .copy(&shared.vs)
                    .expect("the same residual architecture");
                (
                    Agent::Conditioned(Box::new(agent), mean_task_vector(tasks)),
                    config.prior_sac.batch,
                    ReplayBuffer::new(config.buffer, state_dim + tasks, s.sizes.z_dim),
                )
            }
            // On-policy: no replay, a step after every `fast_batch` episodes.
            (Method::BcMaml, _) => (
                Agent::Maml(Box::new(maml.expect("loaded above"))),
                1,
                ReplayBuffer::new(1, state_dim, action_dim),
            ),
            (Method::Pearl | Method::PearlFt, _) => (
                Agent::Pearl(Box::new(pearl.expect("loaded above")), None),
                config.sac.batch,
                ReplayBuffer::new(config.buffer, state_dim + latent, action_dim),
            ),
            _ => (
                Agent::Sac(Box::new(Sac::new(
                    state_dim,
                    action_dim,
                    config.sac.clone(),
                    device,
                ))),
                config.sac.batch,
                ReplayBuffer::new(config.buffer, state_dim, action_dim),
            ),
        });
        // Skill methods condition on high-level transitions, PEARL on flat ones.
        let context_actions = skills.as_ref().map_or(action_dim, |s| s.sizes.z_dim);
        let mut run = TargetRun {
            config,
            device,
            run_seed,
            skills,
            agent,
            batch,
            replay,
            context: ReplayBuffer::new(usize::MAX, state_dim, context_actions),
            reward_scale,
            state_dim,
            rows: Vec::new(),
            last_path: Vec::new(),
        };
        if config.conditioning_episodes == 0 {
            run.finish_conditioning()?;
        }
        Ok(run)
    }

    /// SiMPL after its conditioning episodes: e* = E[q(e | all their transitions)], then the
    /// policy and critics conditioned on it, to fine-tune.
    fn finish_conditioning(&mut self) -> Result<(), TargetError> {
        if let Agent::Pearl(..) = &self.agent {
            return self.finish_pearl_conditioning();
        }
        let Agent::Conditioning(m) = &self.agent else {
            return Ok(());
        };
        let ts: Vec<&Transition> = self.context.transitions().collect();
        let e = task_embedding(m, &ts);
        let skills = self.skills.clone().expect("SiMPL has skills");
        let tuned = seeded(self.run_seed, || {
            fine_tune_agent(m, skills, &self.config.prior_sac)
        })?;
        self.agent = Agent::Conditioned(Box::new(tuned), e);
        Ok(())
    }

    /// PEARL after its conditioning episodes: z* = E[q(z | all their transitions)] (the prior
    /// mean 0 if there were none); PEARL then acts with it, PEARL-ft fine-tunes SAC on
    /// [s, z*] from PEARL's policy, critics and α.
    fn finish_pearl_conditioning(&mut self) -> Result<(), TargetError> {
        let Agent::Pearl(p, None) = &self.agent else {
            return Ok(());
        };
        let latent = p.config.latent;
        let z = if self.context.is_empty() {
            vec![0.0; latent]
        } else {
            let c = p.context(&self.context.all(self.device)).unsqueeze(0);
            Vec::<f32>::try_from(p.posterior_mean(&c).flatten(0, -1)).expect("f32 z*")
        };
        if self.config.method == Method::PearlFt {
            let config = SacConfig {
                hidden: p.config.hidden.clone(),
                alpha_init: p.alpha.value(),
                ..self.config.sac.clone()
            };
            let (inputs, a_dim) = (self.state_dim + latent, p.policy.action_dim as usize);
            let mut sac = seeded(self.run_seed, || {
                Sac::new(inputs, a_dim, config, self.device)
            });
            let copy = |network: &'static str| move |source| CopyError { network, source };
            sac.policy.vs.copy(&p.policy.vs).map_err(copy("policy"))?;
            sac.critic
                .copy_with_targets_from(&p.critic)
                .map_err(copy("critics"))?;
            self.agent = Agent::PearlFt(Box::new(sac), z);
        } else if let Agent::Pearl(_, slot) = &mut self.agent {
            *slot = Some(z);
        }
        Ok(())
    }

    /// Restores the state a checkpoint holds.
    pub(super) fn restore(
        &mut self,
        run: &Resumable,
        restored: Restored<EpisodeRow>,
    ) -> Result<(), TargetError> {
        let (t, meta) = (&restored.tensors, &restored.meta);
        let bad = |source: StateError| run.corrupt(source);
        // Target checkpoints have held their rows since they had fingerprints; one without
        // would restore a state that its (empty) rows do not describe.
        self.rows = restored
            .rows
            .ok_or_else(|| bad(StateError::Missing("rows".into())))?;
        if self.agent.conditioning() {
            self.context.load_tensors(t, "context").map_err(bad)?;
            if self.rows.len() >= self.config.conditioning_episodes {
                self.finish_conditioning()?;
            }
        }
        if let Some(a) = self.agent.sac_parts() {
            a.load_state(t, meta).map_err(bad)?;
            self.replay.load_tensors(t, "replay").map_err(bad)?;
        }
        if let Agent::Maml(m) = &mut self.agent {
            m.load_state(t, meta).map_err(bad)?;
        }
        if let Agent::Conditioned(_, e) | Agent::Pearl(_, Some(e)) | Agent::PearlFt(_, e) =
            &mut self.agent
            && meta.contains_key("e_star")
        {
            *e = StateError::json(meta, "e_star").map_err(bad)?;
        }
        Ok(())
    }

    /// Episode `episode` of the learner as it stands, from the run's streams for that episode.
    fn collect<E: Env>(&self, env: &mut E, episode: usize) -> Result<HlEpisode, TargetError> {
        let skills = self.skills.as_deref();
        Ok(collect(&self.agent, env, skills, self.run_seed, episode)?)
    }

    /// Collects episode `episode` with the learner as it stands, storing and updating
    /// nothing: the same streams as [`TargetRun::episode`], so the first such episode after
    /// the conditioning ones is the fine-tuning run's first episode.
    pub(super) fn evaluate<E: Env>(
        &self,
        env: &mut E,
        episode: usize,
    ) -> Result<EpisodeRow, TargetError> {
        Ok(self.evaluate_visiting(env, episode)?.0)
    }

    /// [`TargetRun::evaluate`], with the high-level states the episode visited: each skill
    /// segment's first state, then the last segment's end state.
    pub(super) fn evaluate_visiting<E: Env>(
        &self,
        env: &mut E,
        episode: usize,
    ) -> Result<(EpisodeRow, Vec<Vec<f32>>), TargetError> {
        let conditioning = self.agent.conditioning();
        let ep = self.collect(env, episode)?;
        let mut states: Vec<Vec<f32>> = ep.transitions.iter().map(|t| t.s.clone()).collect();
        states.extend(ep.transitions.last().map(|t| t.s2.clone()));
        Ok((episode_row(&ep, episode, conditioning), states))
    }

    /// SiMPL's e*, once its conditioning episodes are done.
    pub(super) fn e_star(&self) -> Option<&[f32]> {
        match &self.agent {
            Agent::Conditioned(_, e) => Some(e),
            _ => None,
        }
    }

    /// Runs episode `episode`: collects it, stores it (the conditioning context, or the replay
    /// buffer with e* appended for SiMPL), updates, and records its row.
    pub(super) fn episode(&mut self, env: &mut AnyEnv, episode: usize) -> Result<(), TargetError> {
        let ep = self.collect(env, episode)?;
        self.last_path = super::paths::path_of(&ep);
        let n_transitions = ep.transitions.len();
        let conditioning = self.agent.conditioning();
        let row = episode_row(&ep, episode, conditioning);
        if let Agent::Maml(m) = &mut self.agent {
            let step = m.push_episode(ep);
            self.rows.push(EpisodeRow {
                updates: usize::from(step.is_some()),
                alpha: m.config.kl_coef,
                kl: step.map_or(f64::NAN, |s| s.kl_to_bc),
                policy_loss: step.map_or(f64::NAN, |s| s.loss),
                ..row
            });
            return Ok(());
        }
        match &self.agent {
            Agent::Conditioning(_) | Agent::Pearl(_, None) => {
                self.context.push_episode(ep.transitions)
            }
            // PEARL's meta-test learns nothing on the target task.
            Agent::Pearl(..) => {}
            Agent::PearlFt(_, z) => {
                let rho = self.reward_scale;
                self.replay.push_episode(
                    ep.transitions
                        .into_iter()
                        .map(|t| Transition {
                            r: t.r * rho,
                            ..with_embedding(t, z)
                        })
                        .collect(),
                )
            }
            Agent::Conditioned(_, e) => self.replay.push_episode(
                ep.transitions
                    .into_iter()
                    .map(|t| with_embedding(t, e))
                    .collect(),
            ),
            _ => self.replay.push_episode(ep.transitions),
        }
        let learns = !conditioning && !matches!(self.agent, Agent::Pearl(..));
        let (updates, last) = if learns && self.replay.len() >= self.batch {
            self.update(n_transitions, episode)
        } else {
            (0, UpdateStats::default())
        };
        let alpha = match &self.agent {
            Agent::Spirl(a) | Agent::Conditioned(a, _) => a.alpha.value(),
            Agent::Sac(a) | Agent::PearlFt(a, _) => a.alpha.value(),
            Agent::Conditioning(m) => m.policy_post_reg.value(),
            Agent::Pearl(p, _) => p.alpha.value(),
            Agent::Maml(_) => unreachable!("recorded above"),
        };
        self.rows.push(EpisodeRow {
            buffer: self.replay.len(),
            updates,
            alpha,
            kl: last.kl,
            critic_loss: last.critic_loss,
            policy_loss: last.policy_loss,
            ..row
        });
        if self.rows.len() == self.config.conditioning_episodes {
            self.finish_conditioning()?;
        }
        Ok(())
    }

    /// The episode's gradient steps (`updates_per_transition` per collected transition, at
    /// least one); returns their number and the last step's statistics.
    fn update(&mut self, n_transitions: usize, episode: usize) -> (usize, UpdateStats) {
        let updates = ((n_transitions as f64) * self.config.updates_per_transition)
            .round()
            .max(1.0) as usize;
        let mut urng = rng::stream(self.run_seed, "target-update", episode as u64);
        let mut last = UpdateStats::default();
        for _ in 0..updates {
            let b = self.replay.sample(self.batch, &mut urng, self.device);
            last = match &mut self.agent {
                Agent::Spirl(a) | Agent::Conditioned(a, _) => a.update(&b, &mut urng),
                Agent::Sac(a) | Agent::PearlFt(a, _) => a.update(&b, &mut urng),
                Agent::Conditioning(_) | Agent::Pearl(..) | Agent::Maml(_) => {
                    unreachable!("no updates while conditioning, in PEARL's meta-test or BC+MAML")
                }
            };
        }
        (updates, last)
    }

    /// Writes the checkpoint: the learner, its replay buffer, SiMPL's conditioning context
    /// (e* is recomputed from it on resumption, bit for bit) and e*, and the rows.
    pub(super) fn save(&mut self, run: &Resumable) -> Result<(), TargetError> {
        let (mut t, mut meta) = match &mut self.agent {
            Agent::Maml(m) => m.state(),
            other => other
                .sac_parts()
                .map_or_else(|| (Vec::new(), BTreeMap::new()), |a| a.state()),
        };
        if self.config.method.is_simpl_like() || self.config.method.is_pearl() {
            t.extend(self.context.to_tensors("context"));
        }
        if let Agent::Conditioned(_, e) | Agent::Pearl(_, Some(e)) | Agent::PearlFt(_, e) =
            &self.agent
        {
            meta.insert("e_star".into(), serde_json::to_string(e).expect("e*"));
        }
        if self.agent.sac_parts().is_some() {
            t.extend(self.replay.to_tensors("replay"));
        }
        run.save(&t, meta, &self.rows)?;
        Ok(())
    }
}

/// An episode's outcome as a row (the learner's columns left at their defaults).
fn episode_row(ep: &HlEpisode, episode: usize, conditioning: bool) -> EpisodeRow {
    EpisodeRow {
        episode,
        conditioning,
        ret: ep.ret,
        success: ep.success,
        subtasks: ep.completed.len(),
        completed: ep.completed.join("+"),
        steps: ep.steps,
        ..EpisodeRow::default()
    }
}
