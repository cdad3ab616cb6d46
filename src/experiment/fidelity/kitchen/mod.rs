//! `simpl fidelity --env kitchen`: the primitive kitchen against the original mesh kitchen on
//! the trajectories of a generated dataset.
//!
//! Every trajectory is replayed in both scenes, open loop (the recorded servo targets) and
//! closed loop (the recorded actions through D4RL's law on each scene's own state, with the
//! recording's observation noise). Measured: which of the subtasks credited in one scene the
//! other credits too, the divergence of the arm and of every object over time, how far each
//! subtask's object moves (knob angle per twist, doors, kettle), how far the kettle moves when
//! only brushed, and the speed of each scene in the same run.

mod hull;
mod random;
mod replay;
mod report;
mod self_agreement;
mod shapes;

use std::path::PathBuf;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use random::{RandomRun, random_actions, run_random};
pub use replay::{Loop, Replay, replay};
pub use report::write_kitchen_report;
pub use self_agreement::{SelfAgreement, offset};
pub use shapes::{ShapeGap, TouchingPair, arm_bodies, shape_gaps, touching_pairs};

use crate::data::{DataError, Dataset, Episode};
use crate::env::EnvError;
use crate::env::kitchen::{
    D4RL_INIT_QPOS, KitchenScene, KitchenSceneKind, KitchenTask, QPOS_DIM, Subtask,
    kitchen_scene_model,
};

/// What to compare.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KitchenFidelityConfig {
    /// A kitchen dataset (`simpl data kitchen`), recorded in `recorded_in`.
    pub dataset: PathBuf,
    /// The scene the dataset was recorded in; the other is compared against it.
    pub recorded_in: KitchenSceneKind,
    /// Trajectories replayed (the first ones); 0 replays all.
    pub episodes: usize,
    /// Threads; 0 uses every core.
    pub threads: usize,
    /// Arm configurations sampled to find the link pairs that can touch.
    pub pair_samples: usize,
    /// Random action sequences run in both scenes.
    pub random_sequences: usize,
    /// Env steps of each random sequence.
    pub random_steps: usize,
    /// Seed of the random sequences and of the configuration sampling.
    pub seed: u64,
    /// Env steps each replay holds the last servo targets after the recording ends, in both
    /// scenes, during which subtasks can still be credited (0: the recording's length).
    #[serde(default)]
    pub hold_steps: usize,
    /// First-step offsets ε with which every trajectory is replayed again in the recording
    /// scene ([`SelfAgreement`]): the share of subtasks a perturbation that small keeps.
    #[serde(default)]
    pub self_perturbations: Vec<f64>,
}

impl KitchenFidelityConfig {
    /// The scene compared against the recording scene.
    pub fn other_scene(&self) -> KitchenSceneKind {
        match self.recorded_in {
            KitchenSceneKind::Primitive => KitchenSceneKind::Mesh,
            KitchenSceneKind::Mesh => KitchenSceneKind::Primitive,
        }
    }
}

impl Default for KitchenFidelityConfig {
    fn default() -> Self {
        KitchenFidelityConfig {
            dataset: PathBuf::from("datasets/generated/kitchen-600-s0"),
            recorded_in: KitchenSceneKind::Primitive,
            episodes: 0,
            threads: 0,
            pair_samples: 20_000,
            random_sequences: 20,
            random_steps: 200,
            seed: 0,
            hold_steps: 0,
            self_perturbations: Vec::new(),
        }
    }
}

/// Why the comparison could not run.
#[derive(Debug, thiserror::Error)]
pub enum KitchenFidelityError {
    /// The dataset does not load.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A scene could not be built or its physics failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The dataset is not a kitchen dataset, or an episode's task label is not one.
    #[error("{dataset}: {problem}")]
    NotKitchen {
        /// The dataset folder.
        dataset: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// A self-perturbation is negative or not finite.
    #[error("self_perturbations: {0} is not an offset (a finite ε ≥ 0, in rad)")]
    Perturbation(f64),
    /// The thread pool could not start.
    #[error("cannot start the fidelity thread pool: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// Writing an output failed.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O or plotting error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// The channels whose divergence is tracked over time: the arm (largest joint error, rad),
/// then each subtask's object (its main joint, rad or m; the kettle's position, m).
pub fn channels() -> [&'static str; 8] {
    std::array::from_fn(|c| {
        if c == 0 {
            "arm"
        } else {
            Subtask::ALL[c - 1].name()
        }
    })
}

/// The value a subtask's object is judged by: its main joint (of the subtask's qpos entries,
/// the one its goal moves furthest from D4RL's init state), or for the kettle its position.
fn object_state(subtask: Subtask, qpos: &[f64]) -> [f64; 3] {
    let indices = subtask.qpos_indices();
    if subtask == Subtask::Kettle {
        return [qpos[indices[0]], qpos[indices[1]], qpos[indices[2]]];
    }
    let travel = |k: usize| (subtask.goal()[k] - D4RL_INIT_QPOS[indices[k]]).abs();
    let main = (0..indices.len())
        .max_by(|&a, &b| travel(a).total_cmp(&travel(b)))
        .expect("every subtask has a qpos entry");
    [qpos[indices[main]], 0.0, 0.0]
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Per step, each channel's divergence between two replays of one trajectory.
fn divergence(a: &Replay, b: &Replay) -> Vec<[f64; 8]> {
    a.qpos
        .iter()
        .zip(&b.qpos)
        .map(|(p, q)| {
            let mut d = [0.0; 8];
            d[0] = (0..7).map(|j| (p[j] - q[j]).abs()).fold(0.0, f64::max);
            for (i, s) in Subtask::ALL.into_iter().enumerate() {
                d[i + 1] = distance(object_state(s, p), object_state(s, q));
            }
            d
        })
        .collect()
}

/// One trajectory replayed in one loop mode in both scenes.
#[derive(Debug, Clone, Serialize)]
pub struct Pair {
    /// The trajectory's generator index.
    pub index: u64,
    /// Its task label.
    pub task: String,
    /// Open or closed loop.
    #[serde(rename = "loop")]
    pub mode: Loop,
    /// Subtasks credited in the recording scene.
    pub recorded_scene: Vec<&'static str>,
    /// Subtasks credited in the other scene.
    pub other_scene: Vec<&'static str>,
    /// Per subtask of the task: its object's extreme excursion from the init state in the
    /// recording scene and in the other (signed for joints, the distance for the kettle).
    pub excursion: Vec<(&'static str, f64, f64)>,
    /// If the task leaves the kettle alone: its largest displacement in each scene, in metres.
    pub brushed_kettle: Option<(f64, f64)>,
    /// Largest |qpos| difference between the recording scene's replay and the recording.
    pub replay_error: f64,
    /// Physics seconds in each scene.
    pub seconds: (f64, f64),
    /// Env steps.
    pub steps: usize,
    /// Per step, the channels' divergence (not serialised: the report aggregates it).
    #[serde(skip)]
    pub divergence: Vec<[f64; 8]>,
}

/// The extreme excursion of a subtask's object from the init state over a replay: the
/// most negative or positive joint value reached relative to the start (whichever is larger),
/// or the kettle's largest distance from its start.
fn excursion(subtask: Subtask, init: &[f64], r: &Replay) -> f64 {
    let start = object_state(subtask, init);
    let values = r.qpos.iter().map(|q| object_state(subtask, q));
    if subtask == Subtask::Kettle {
        values.map(|v| distance(v, start)).fold(0.0, f64::max)
    } else {
        values
            .map(|v| v[0] - start[0])
            .fold(0.0, |m: f64, d| if d.abs() > m.abs() { d } else { m })
    }
}

fn compare(
    episode: &Episode,
    task: &KitchenTask,
    scenes: &mut [KitchenScene; 2],
    mode: Loop,
    hold: usize,
) -> Result<Pair, EnvError> {
    let recorded = replay(&mut scenes[0], episode, task, mode, hold)?;
    let other = replay(&mut scenes[1], episode, task, mode, hold)?;
    let init = &episode.qpos[..QPOS_DIM];
    // The replay's qpos[t] follows step t, the recording's qpos[t + 1].
    let replay_error = recorded
        .qpos
        .iter()
        .zip(episode.qpos.chunks(QPOS_DIM).skip(1))
        .flat_map(|(r, q)| r.iter().zip(q).map(|(a, b)| (a - b).abs()))
        .fold(0.0, f64::max);
    let names = |r: &Replay| r.completed.iter().map(|(n, _)| *n).collect::<Vec<_>>();
    let brushed_kettle = (!task.0.contains(&Subtask::Kettle)).then(|| {
        (
            excursion(Subtask::Kettle, init, &recorded),
            excursion(Subtask::Kettle, init, &other),
        )
    });
    Ok(Pair {
        index: episode.meta.index,
        task: task.label(),
        mode,
        recorded_scene: names(&recorded),
        other_scene: names(&other),
        excursion: task
            .0
            .iter()
            .map(|&s| {
                (
                    s.name(),
                    excursion(s, init, &recorded),
                    excursion(s, init, &other),
                )
            })
            .collect(),
        brushed_kettle,
        replay_error,
        seconds: (recorded.seconds, other.seconds),
        steps: episode.len(),
        divergence: divergence(&recorded, &other),
    })
}

/// Link pairs penetrating less deeply than this (metres) do not count as touching: shallower
/// overlaps are within the primitive shapes' approximation of the hulls.
pub const TOUCH_DEPTH: f64 = 0.001;

/// The arm's collision geometry in both scenes.
#[derive(Debug, Clone, Serialize)]
pub struct Geometry {
    /// Per link, how far the primitive shapes stand from the mesh hulls.
    pub gaps: Vec<ShapeGap>,
    /// The link pairs that can touch in the primitive scene.
    pub primitive_pairs: Vec<TouchingPair>,
    /// The link pairs that can touch in the mesh scene.
    pub mesh_pairs: Vec<TouchingPair>,
}

/// The comparison's results.
#[derive(Debug, Clone, Serialize)]
pub struct KitchenFidelityReport {
    /// What was compared.
    pub config: KitchenFidelityConfig,
    /// The arm's collision geometry in both scenes.
    pub geometry: Geometry,
    /// Every trajectory in both loop modes (open loop first).
    pub pairs: Vec<Pair>,
    /// The random action sequences.
    pub random: Vec<RandomRun>,
    /// Per first-step offset ε and loop, the recording scene against itself.
    pub self_agreement: Vec<SelfAgreement>,
    /// The physics digest the dataset's manifest records (none in datasets written before
    /// digests were), and the recording scene's today (`env::physics_digest`).
    pub physics: (Option<String>, String),
    /// Wall time of the whole comparison, in seconds.
    pub seconds: f64,
}

/// Replays the dataset's trajectories in both scenes, in both loop modes.
pub fn run_kitchen_fidelity(
    config: &KitchenFidelityConfig,
) -> Result<KitchenFidelityReport, KitchenFidelityError> {
    let start = std::time::Instant::now();
    if let Some(&e) = config
        .self_perturbations
        .iter()
        .find(|e| !(e.is_finite() && **e >= 0.0))
    {
        return Err(KitchenFidelityError::Perturbation(e));
    }
    let dataset = Dataset::load(&config.dataset)?;
    let not_kitchen = |problem: String| KitchenFidelityError::NotKitchen {
        dataset: config.dataset.clone(),
        problem,
    };
    let mut episodes: Vec<(&Episode, KitchenTask)> = Vec::new();
    for ep in &dataset.episodes {
        if ep.meta.env != "kitchen" {
            return Err(not_kitchen(format!(
                "episode {} is of env {:?}, not the kitchen",
                ep.meta.index, ep.meta.env
            )));
        }
        let task = KitchenTask::from_label(&ep.meta.task).ok_or_else(|| {
            not_kitchen(format!(
                "episode {}'s task {:?} is not a list of kitchen subtasks",
                ep.meta.index, ep.meta.task
            ))
        })?;
        episodes.push((ep, task));
    }
    if config.episodes > 0 {
        episodes.truncate(config.episodes);
    }
    let other = config.other_scene();
    let models = [
        kitchen_scene_model(config.recorded_in).map_err(EnvError::from)?,
        kitchen_scene_model(other).map_err(EnvError::from)?,
    ];
    let kinds = [config.recorded_in, other];
    let mut pool = rayon::ThreadPoolBuilder::new();
    if config.threads > 0 {
        pool = pool.num_threads(config.threads);
    }
    let jobs: Vec<(usize, Loop)> = Loop::ALL
        .into_iter()
        .flat_map(|mode| (0..episodes.len()).map(move |i| (i, mode)))
        .collect();
    let pool = pool.build()?;
    let bar = indicatif::ProgressBar::new(jobs.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "kitchen fidelity {bar:30} {pos}/{len} replays {elapsed} (eta {eta})",
        )
        .expect("static template"),
    );
    let pairs = pool.install(|| {
        jobs.par_iter()
            .map(|&(i, mode)| {
                let mut scenes = [
                    KitchenScene::new(models[0].clone(), kinds[0])?,
                    KitchenScene::new(models[1].clone(), kinds[1])?,
                ];
                let (ep, task) = &episodes[i];
                let pair = compare(ep, task, &mut scenes, mode, config.hold_steps);
                bar.inc(1);
                pair
            })
            .collect::<Result<Vec<_>, EnvError>>()
    })?;
    bar.finish_and_clear();
    let self_agreement =
        pool.install(|| self_agreement_runs(config, &episodes, &pairs, &models[0], kinds[0]))?;
    let geometry = pool.install(|| -> Result<Geometry, EnvError> {
        let by_kind = |k: KitchenSceneKind| {
            if k == kinds[0] {
                &models[0]
            } else {
                &models[1]
            }
        };
        let pairs_in = |k: KitchenSceneKind| {
            touching_pairs(by_kind(k), k, config.pair_samples, config.seed, TOUCH_DEPTH)
        };
        Ok(Geometry {
            gaps: shape_gaps(
                by_kind(KitchenSceneKind::Primitive),
                by_kind(KitchenSceneKind::Mesh),
            ),
            primitive_pairs: pairs_in(KitchenSceneKind::Primitive).map_err(EnvError::from)?,
            mesh_pairs: pairs_in(KitchenSceneKind::Mesh).map_err(EnvError::from)?,
        })
    })?;
    let random = pool.install(|| {
        (0..config.random_sequences as u64)
            .into_par_iter()
            .map(|sequence| {
                let mut scenes = [
                    KitchenScene::new(models[0].clone(), kinds[0])?,
                    KitchenScene::new(models[1].clone(), kinds[1])?,
                ];
                run_random(&mut scenes, config.seed, sequence, config.random_steps)
            })
            .collect::<Result<Vec<_>, EnvError>>()
    })?;
    Ok(KitchenFidelityReport {
        config: config.clone(),
        physics: (
            dataset.manifest.physics.clone(),
            crate::env::physics_digest(&models[0]),
        ),
        geometry,
        random,
        self_agreement,
        pairs,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Every trajectory replayed again in the recording scene with each first-step offset ε of the
/// config, in both loop modes; `pairs` holds the unperturbed replays (open loop first).
fn self_agreement_runs(
    config: &KitchenFidelityConfig,
    episodes: &[(&Episode, KitchenTask)],
    pairs: &[Pair],
    model: &std::sync::Arc<crate::mujoco::Model>,
    kind: KitchenSceneKind,
) -> Result<Vec<SelfAgreement>, EnvError> {
    let jobs: Vec<(f64, usize, usize)> = config
        .self_perturbations
        .iter()
        .flat_map(|&e| {
            (0..Loop::ALL.len()).flat_map(move |m| (0..episodes.len()).map(move |i| (e, m, i)))
        })
        .collect();
    let runs = jobs
        .par_iter()
        .map(|&(epsilon, m, i)| {
            let mut scene = KitchenScene::new(model.clone(), kind)?;
            let (ep, task) = &episodes[i];
            let (credited, divergence) = self_agreement::perturbed(
                &mut scene,
                ep,
                task,
                Loop::ALL[m],
                config.hold_steps,
                (config.seed, epsilon),
            )?;
            Ok((
                pairs[m * episodes.len() + i].recorded_scene.clone(),
                credited,
                divergence,
            ))
        })
        .collect::<Result<Vec<_>, EnvError>>()?;
    let n = episodes.len().max(1);
    Ok(runs
        .chunks(n)
        .zip(jobs.chunks(n))
        .map(|(chunk, job)| self_agreement::pool(job[0].0, Loop::ALL[job[0].1], chunk))
        .collect())
}
