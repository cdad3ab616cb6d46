//! Flat rollouts: one raw action per step (the SAC baseline).

use crate::env::{Env, EnvError};
use crate::rl::Transition;

use super::HlEpisode;

/// Runs one episode; `act` maps an observation to an action. Transitions are low-level;
/// the episode record reuses `HlEpisode` with one transition per step.
pub fn flat_episode<E: Env>(
    env: &mut E,
    seed: u64,
    act: &mut dyn FnMut(&[f64]) -> Vec<f64>,
) -> Result<HlEpisode, EnvError> {
    let (mut obs, _) = env.reset(Some(seed))?;
    let mut ep = HlEpisode::default();
    loop {
        let a = act(&obs);
        let step = env.step(&a)?;
        ep.ret += step.reward;
        ep.steps += 1;
        ep.success |= step.info.success;
        ep.completed = step.info.completed.iter().map(|c| c.0).collect();
        ep.transitions.push(Transition {
            s: obs.iter().map(|&v| v as f32).collect(),
            a: a.iter().map(|&v| v as f32).collect(),
            r: step.reward as f32,
            done: step.terminated,
            s2: step.obs.iter().map(|&v| v as f32).collect(),
        });
        if step.done() {
            ep.truncated = step.truncated;
            return Ok(ep);
        }
        obs = step.obs;
    }
}
