//! Hierarchical rollouts with SiMPL's bookkeeping: a high-level transition is
//! (s_t, z, Σ of the K rewards, done, s_{t+K}); the last partial segment is a transition too;
//! `done` comes from the last low-level step of the segment and is false at time-limit cuts.

use rayon::prelude::*;
use tch::{Kind, Tensor};

use crate::env::{Env, EnvError, Step};
use crate::rl::Transition;
use crate::skill::FrozenSkills;

/// One episode at the skill level.
#[derive(Debug, Clone, Default)]
pub struct HlEpisode {
    /// The high-level transitions, one per skill segment (the last may be partial).
    pub transitions: Vec<Transition>,
    /// Sum of the low-level rewards.
    pub ret: f64,
    /// Whether the task's success predicate held at any step.
    pub success: bool,
    /// Low-level steps the episode ran.
    pub steps: usize,
    /// The subtasks completed by the end, in the order they were completed (kitchen; empty in
    /// the maze).
    pub completed: Vec<&'static str>,
    /// Whether the episode ended by truncation (time limit or physics) rather than termination.
    pub truncated: bool,
}

struct Slot {
    obs: Vec<f64>,
    seg_start: Vec<f32>,
    z: Vec<f32>,
    reward: f64,
    k: usize,
    active: bool,
    episode: HlEpisode,
}

fn in_pool<R: Send>(pool: Option<&rayon::ThreadPool>, work: impl FnOnce() -> R + Send) -> R {
    match pool {
        Some(p) => p.install(work),
        None => work(),
    }
}

fn f32s(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

/// Runs one episode in each environment (reset with `seeds[i]`) to its end. `select` gets the
/// states [M, S] of the environments starting a skill and their indices, and returns their
/// skills [M, Z]; it is called on the calling thread, in a fixed order, so any randomness it
/// draws keeps the rollout deterministic whatever the thread count. Environments are stepped
/// in parallel on `pool` (rayon's global pool if `None`).
pub fn hierarchical_episodes<E: Env>(
    envs: &mut [E],
    skills: &FrozenSkills,
    seeds: &[u64],
    select: &mut dyn FnMut(&Tensor, &[usize]) -> Tensor,
    pool: Option<&rayon::ThreadPool>,
) -> Result<Vec<HlEpisode>, EnvError> {
    assert_eq!(envs.len(), seeds.len(), "one seed per environment");
    let (k_max, s_dim, z_dim) = (
        skills.sizes.horizon,
        skills.sizes.state_dim,
        skills.sizes.z_dim,
    );
    let device = skills.device();
    let resets: Vec<Result<Vec<f64>, EnvError>> = in_pool(pool, || {
        envs.par_iter_mut()
            .zip(seeds)
            .map(|(e, &s)| e.reset(Some(s)).map(|(o, _)| o))
            .collect()
    });
    let mut slots = Vec::with_capacity(envs.len());
    for r in resets {
        let obs = r?;
        if obs.len() != s_dim {
            return Err(EnvError::Config(format!(
                "observation has {} values, the skill model expects {s_dim}",
                obs.len()
            )));
        }
        slots.push(Slot {
            obs,
            seg_start: Vec::new(),
            z: Vec::new(),
            reward: 0.0,
            k: 0,
            active: true,
            episode: HlEpisode::default(),
        });
    }
    while slots.iter().any(|s| s.active) {
        // New skills for the environments at a segment boundary.
        let starting: Vec<usize> = (0..slots.len())
            .filter(|&i| slots[i].active && slots[i].k == 0)
            .collect();
        if !starting.is_empty() {
            let states: Vec<f32> = starting.iter().flat_map(|&i| f32s(&slots[i].obs)).collect();
            let states = Tensor::from_slice(&states)
                .reshape([starting.len() as i64, s_dim as i64])
                .to_device(device);
            let z = select(&states, &starting)
                .to_kind(Kind::Float)
                .to_device(tch::Device::Cpu);
            let z = Vec::<f32>::try_from(z.flatten(0, -1)).expect("f32 skills");
            for (row, &i) in starting.iter().enumerate() {
                slots[i].z = z[row * z_dim..(row + 1) * z_dim].to_vec();
                slots[i].seg_start = f32s(&slots[i].obs);
            }
        }
        // One decoded low-level step for every active environment, batched.
        let active: Vec<usize> = (0..slots.len()).filter(|&i| slots[i].active).collect();
        let states: Vec<f32> = active.iter().flat_map(|&i| f32s(&slots[i].obs)).collect();
        let zs: Vec<f32> = active.iter().flat_map(|&i| slots[i].z.clone()).collect();
        let n = active.len() as i64;
        let actions = skills.decode(
            &Tensor::from_slice(&states)
                .reshape([n, s_dim as i64])
                .to_device(device),
            &Tensor::from_slice(&zs)
                .reshape([n, z_dim as i64])
                .to_device(device),
        );
        let actions = Vec::<f32>::try_from(actions.to_device(tch::Device::Cpu).flatten(0, -1))
            .expect("f32 actions");
        let a_dim = actions.len() / active.len();
        let mut targets: Vec<(&mut E, Vec<f64>)> = Vec::with_capacity(active.len());
        let mut env_refs: Vec<Option<&mut E>> = envs.iter_mut().map(Some).collect();
        for (row, &i) in active.iter().enumerate() {
            let a = actions[row * a_dim..(row + 1) * a_dim]
                .iter()
                .map(|&v| f64::from(v))
                .collect();
            targets.push((env_refs[i].take().expect("each env once"), a));
        }
        let steps: Vec<Result<Step, EnvError>> = in_pool(pool, || {
            targets.into_par_iter().map(|(e, a)| e.step(&a)).collect()
        });
        for (&i, step) in active.iter().zip(steps) {
            let step = step?;
            let slot = &mut slots[i];
            slot.reward += step.reward;
            slot.k += 1;
            slot.episode.ret += step.reward;
            slot.episode.steps += 1;
            slot.episode.success |= step.info.success;
            slot.episode.completed = step.info.completed.iter().map(|c| c.0).collect();
            let end = step.done();
            if end || slot.k == k_max {
                slot.episode.transitions.push(Transition {
                    s: std::mem::take(&mut slot.seg_start),
                    a: slot.z.clone(),
                    r: slot.reward as f32,
                    done: step.terminated,
                    s2: f32s(&step.obs),
                });
                slot.reward = 0.0;
                slot.k = 0;
            }
            if end {
                slot.active = false;
                slot.episode.truncated = step.truncated;
            }
            slot.obs = step.obs;
        }
    }
    Ok(slots.into_iter().map(|s| s.episode).collect())
}

/// A rollout worker: its own copy of the skill networks and its own skill selector, so
/// workers run their environments' inference in parallel (libtorch modules are not shared
/// between threads).
pub struct RolloutWorker<S> {
    /// This worker's copy of the frozen skill networks.
    pub skills: FrozenSkills,
    /// This worker's skill selector (the policy that picks z).
    pub select: S,
}

/// Episodes of the chunks one worker ran, by chunk index.
type ChunkEpisodes = Vec<(usize, Vec<HlEpisode>)>;

/// Like `hierarchical_episodes`, with the environments cut into fixed chunks of `chunk`
/// (the last may be shorter); each chunk runs in lockstep as one inference batch, and chunk
/// `c` goes to worker `c mod workers`, the workers running in parallel on `pool`. The chunks,
/// and so every batch and every result, are the same whatever the number of workers (BLAS
/// results can depend on the batch composition, so this is what keeps runs identical). The
/// selectors receive global environment indices: give them per-environment random streams.
pub fn parallel_hierarchical_episodes<E, S>(
    envs: &mut [E],
    chunk: usize,
    workers: &mut [RolloutWorker<S>],
    seeds: &[u64],
    pool: &rayon::ThreadPool,
) -> Result<Vec<HlEpisode>, EnvError>
where
    E: Env,
    S: FnMut(&Tensor, &[usize]) -> Tensor + Send,
{
    assert_eq!(envs.len(), seeds.len(), "one seed per environment");
    assert!(
        chunk > 0 && !workers.is_empty(),
        "chunks and workers must be non-empty"
    );
    let w = workers.len();
    let mut per_worker: Vec<Vec<(usize, &mut [E])>> = (0..w).map(|_| Vec::new()).collect();
    for (c, part) in envs.chunks_mut(chunk).enumerate() {
        per_worker[c % w].push((c, part));
    }
    let results: Vec<Result<ChunkEpisodes, EnvError>> = pool.install(|| {
        per_worker
            .into_par_iter()
            .zip(workers.par_iter_mut())
            .map(|(parts, worker)| {
                let mut out = Vec::new();
                for (c, part) in parts {
                    let offset = c * chunk;
                    let select = &mut worker.select;
                    let mut global = |s: &Tensor, idx: &[usize]| {
                        let g: Vec<usize> = idx.iter().map(|i| i + offset).collect();
                        select(s, &g)
                    };
                    let n = part.len();
                    let eps = hierarchical_episodes(
                        part,
                        &worker.skills,
                        &seeds[offset..offset + n],
                        &mut global,
                        None,
                    )?;
                    out.push((c, eps));
                }
                Ok(out)
            })
            .collect()
    });
    let mut by_chunk = Vec::new();
    for r in results {
        by_chunk.extend(r?);
    }
    by_chunk.sort_by_key(|(c, _)| *c);
    Ok(by_chunk.into_iter().flat_map(|(_, eps)| eps).collect())
}
