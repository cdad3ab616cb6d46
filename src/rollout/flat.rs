//! Flat rollouts: one raw action per step (the SAC and PEARL baselines), one environment at a
//! time or many in lockstep.

use rayon::prelude::*;
use tch::{Kind, Tensor};

use crate::env::{Env, EnvError, Step};
use crate::rl::Transition;

use super::HlEpisode;

fn f32s(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

/// Adds a step's outcome to the episode record; returns whether the episode ended.
fn record(ep: &mut HlEpisode, obs: &[f64], a: &[f64], step: &Step) -> bool {
    ep.ret += step.reward;
    ep.steps += 1;
    ep.success |= step.info.success;
    ep.completed = step.info.completed.iter().map(|c| c.0).collect();
    ep.transitions.push(Transition {
        s: f32s(obs),
        a: f32s(a),
        r: step.reward as f32,
        done: step.terminated,
        s2: f32s(&step.obs),
    });
    if step.done() {
        ep.truncated = step.truncated;
    }
    step.done()
}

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
        if record(&mut ep, &obs, &a, &step) {
            return Ok(ep);
        }
        obs = step.obs;
    }
}

/// Runs one episode in each of `envs` (reset with `seeds[i]`) to its end, all in lockstep:
/// at every step `act` gets the observations [M, S] of the M environments still running and
/// their indices, and returns their actions [M, A]. It is called on the calling thread in a
/// fixed order, so the rollout is deterministic whatever the thread count; the environments
/// step in parallel on `pool`.
pub fn flat_episodes<E: Env>(
    envs: &mut [&mut E],
    seeds: &[u64],
    act: &mut dyn FnMut(&Tensor, &[usize]) -> Tensor,
    pool: &rayon::ThreadPool,
) -> Result<Vec<HlEpisode>, EnvError> {
    assert_eq!(envs.len(), seeds.len(), "one seed per environment");
    let resets: Vec<Result<Vec<f64>, EnvError>> = pool.install(|| {
        envs.par_iter_mut()
            .zip(seeds)
            .map(|(e, &s)| e.reset(Some(s)).map(|(o, _)| o))
            .collect()
    });
    let mut obs = Vec::with_capacity(envs.len());
    for r in resets {
        obs.push(r?);
    }
    let mut episodes = vec![HlEpisode::default(); envs.len()];
    let mut active: Vec<usize> = (0..envs.len()).collect();
    while !active.is_empty() {
        let s_dim = obs[active[0]].len() as i64;
        let states: Vec<f32> = active.iter().flat_map(|&i| f32s(&obs[i])).collect();
        let states = Tensor::from_slice(&states).reshape([active.len() as i64, s_dim]);
        let actions = act(&states, &active)
            .to_kind(Kind::Float)
            .to_device(tch::Device::Cpu);
        let actions = Vec::<f32>::try_from(actions.flatten(0, -1)).expect("f32 actions");
        let a_dim = actions.len() / active.len();
        let mut env_refs: Vec<Option<&mut &mut E>> = envs.iter_mut().map(Some).collect();
        let work: Vec<(&mut &mut E, Vec<f64>)> = active
            .iter()
            .enumerate()
            .map(|(row, &i)| {
                let a = actions[row * a_dim..(row + 1) * a_dim]
                    .iter()
                    .map(|&v| f64::from(v))
                    .collect();
                (env_refs[i].take().expect("each env once"), a)
            })
            .collect();
        let steps: Vec<(Vec<f64>, Result<Step, EnvError>)> = pool.install(|| {
            work.into_par_iter()
                .map(|(e, a)| {
                    let step = e.step(&a);
                    (a, step)
                })
                .collect()
        });
        let mut still = Vec::with_capacity(active.len());
        for (&i, (a, step)) in active.iter().zip(steps) {
            let step = step?;
            if !record(&mut episodes[i], &obs[i], &a, &step) {
                still.push(i);
            }
            obs[i] = step.obs;
        }
        active = still;
    }
    Ok(episodes)
}
