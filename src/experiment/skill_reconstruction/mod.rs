//! Closed-loop skill reconstruction in the kitchen: can the skill space do what the data did?
//!
//! Each probed dataset trajectory is followed from D4RL's init state for as many steps as it
//! was recorded, credited in its own subtask order. Every K steps the skill encoder reads the
//! trajectory's next K recorded (state, action) pairs and gives z = E[q(z | s, a)] (or a sample
//! of q); the decoder then acts for K steps:
//!
//! - **closed loop** (mean or sampled z): the decoder reads the scene's own, drifting state:
//!   what a high-level policy that picked the data's own skills would get;
//! - **recorded states**: the decoder reads the recorded states, and its actions are applied
//!   to the scene: its reconstruction error without closed-loop correction;
//! - **recorded actions** (the control of the one above): the recorded actions themselves,
//!   applied through the scene's own observation noise;
//! - **prior** (sample or mean): z from p(z | s) on the scene's state, the recording unread.
//!
//! Skills follow the recording's clock: once the scene lags the recording, later skills belong
//! to another phase of the task, so the closed-loop counts of late subtasks are lower bounds.
//!
//! A subtask the closed-loop arm completes is within the skill space's reach, so when the
//! prior never completes it the prior's choice is the limit; one the data completes and no arm
//! does is lost in phase 1.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rand::Rng as _;
use serde::Serialize;
use tch::{Kind, Tensor};

use crate::data::{Dataset, Episode};
use crate::env::kitchen::{
    Crediting, KitchenConfig, KitchenEnv, KitchenSceneKind, KitchenTask, OBS_DIM, ROBOT_DOFS,
    kitchen_scene_model,
};
use crate::env::{Env, EnvError};
use crate::nn::seeding::standard_normal;
use crate::skill::{SkillModel, TrainedModel};

mod error;
pub use error::ReconstructionError;

/// How the probe turns recorded windows into actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReconstructionArm {
    /// z = E[q(z | s, a)], decoded from the scene's state.
    ClosedLoopMean,
    /// z ~ q(z | s, a), decoded from the scene's state.
    ClosedLoopSample,
    /// z = E[q(z | s, a)], decoded from the recorded states.
    RecordedStates,
    /// z ~ p(z | s) on the scene's state, the recording unread: SPiRL's episode 0 on the same
    /// tasks, for comparison.
    Prior,
    /// z = E[p(z | s)] on the scene's state.
    PriorMean,
    /// The recorded actions, through the scene's own observation noise.
    RecordedActions,
}

impl ReconstructionArm {
    /// The arms, in report order.
    pub const ALL: [ReconstructionArm; 6] = [
        ReconstructionArm::ClosedLoopMean,
        ReconstructionArm::ClosedLoopSample,
        ReconstructionArm::RecordedStates,
        ReconstructionArm::RecordedActions,
        ReconstructionArm::Prior,
        ReconstructionArm::PriorMean,
    ];
}

/// One subtask's count: episodes in which it came due (every earlier subtask of the episode's
/// order completed) and in which it was then completed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct DueDone {
    /// Episodes in which the subtask came due.
    pub due: usize,
    /// Of those, episodes in which it was completed.
    pub done: usize,
}

/// What one arm did over the probed trajectories.
#[derive(Debug, Clone, Serialize)]
pub struct ReconstructionResult {
    /// The arm.
    pub arm: ReconstructionArm,
    /// Trajectories probed.
    pub episodes: usize,
    /// Mean subtasks completed per trajectory, in its order (0–4).
    pub mean_completed: f64,
    /// Per subtask, how often it came due and was completed.
    pub per_subtask: BTreeMap<String, DueDone>,
    /// Mean squared difference between the arm's and the recorded actions, over the steps
    /// the arm took.
    pub action_mse: f64,
}

/// `n` trajectories taken round-robin over the dataset's subtask orders (sorted by label, each
/// order's episodes in dataset order), so every order is probed equally often when `n` is a
/// multiple of their number.
pub fn probe_episodes(dataset: &Dataset, n: usize) -> Vec<&Episode> {
    let mut by_order: BTreeMap<&str, std::collections::VecDeque<&Episode>> = BTreeMap::new();
    for e in &dataset.episodes {
        by_order
            .entry(e.meta.task.as_str())
            .or_default()
            .push_back(e);
    }
    let mut out = Vec::with_capacity(n.min(dataset.episodes.len()));
    while out.len() < n && by_order.values().any(|q| !q.is_empty()) {
        for q in by_order.values_mut() {
            if out.len() < n
                && let Some(e) = q.pop_front()
            {
                out.push(e);
            }
        }
    }
    out
}

/// Runs one arm on `episodes` in lockstep (one encoder and one decoder batch per step).
pub fn reconstruct(
    model: &SkillModel,
    episodes: &[&Episode],
    scene: KitchenSceneKind,
    arm: ReconstructionArm,
    seed: u64,
) -> Result<ReconstructionResult, ReconstructionError> {
    let (s_dim, a_dim) = check_model(model)?;
    let k = model.config.horizon;
    let device = model.vs.device();
    let config = KitchenConfig {
        crediting: Crediting::Ordered,
        scene,
        ..KitchenConfig::default()
    };
    let scene = kitchen_scene_model(config.scene).map_err(EnvError::from)?;
    let mut envs = Vec::with_capacity(episodes.len());
    let mut obs = Vec::with_capacity(episodes.len());
    for (i, e) in episodes.iter().enumerate() {
        check_episode(e, s_dim, a_dim, k)?;
        let task = KitchenTask::from_label(&e.meta.task).ok_or_else(|| {
            ReconstructionError::UnknownTask {
                episode: e.meta.index,
                task: e.meta.task.clone(),
            }
        })?;
        // As long as the recording: the arms get the time the data took.
        let config = KitchenConfig {
            horizon: e.len(),
            ..config.clone()
        };
        let mut env = KitchenEnv::with_model(scene.clone(), task, config)?;
        let seed = crate::rng::stream(seed, "skill-reconstruction", i as u64).random();
        obs.push(env.reset(Some(seed))?.0);
        envs.push(env);
    }
    let mut noise = crate::rng::stream(seed, "skill-reconstruction-z", arm as u64);
    let mut active = vec![true; envs.len()];
    let mut z = Tensor::zeros(
        [envs.len() as i64, model.config.z_dim as i64],
        tch::kind::FLOAT_CPU,
    );
    let (mut sq_err, mut steps) = (0.0, 0usize);
    let mut t = 0;
    while active.iter().any(|&a| a) {
        if t % k == 0 {
            let (wo, wa): (Vec<f32>, Vec<f32>) = episodes.iter().map(|e| window(e, t, k)).fold(
                (Vec::new(), Vec::new()),
                |(mut o, mut a), (wo, wa)| {
                    o.extend(wo);
                    a.extend(wa);
                    (o, a)
                },
            );
            let b = episodes.len() as i64;
            let q = tch::no_grad(|| {
                model.posterior(
                    &Tensor::from_slice(&wo)
                        .reshape([b, k as i64, s_dim as i64])
                        .to_device(device),
                    &Tensor::from_slice(&wa)
                        .reshape([b, k as i64, a_dim as i64])
                        .to_device(device),
                    false,
                )
            });
            let eps = |noise: &mut crate::rng::Rng| {
                standard_normal(&[b, q.mean.size()[1]], noise, q.mean.device())
            };
            let prior = || {
                let s: Vec<f32> = obs.iter().flatten().map(|&v| v as f32).collect();
                tch::no_grad(|| {
                    model.prior_dist(
                        &Tensor::from_slice(&s)
                            .reshape([b, s_dim as i64])
                            .to_device(device),
                        false,
                    )
                })
            };
            z = match arm {
                ReconstructionArm::ClosedLoopSample => q.sample_with(&eps(&mut noise)),
                ReconstructionArm::Prior => prior().sample_with(&eps(&mut noise)),
                ReconstructionArm::PriorMean => prior().mean,
                _ => q.mean.shallow_clone(),
            };
        }
        let states: Vec<f32> = episodes
            .iter()
            .zip(&obs)
            .flat_map(|(e, o)| {
                let s: &[f64] = match arm {
                    ReconstructionArm::RecordedStates => {
                        recorded(&e.obs, t.min(e.len() - 1), s_dim)
                    }
                    _ => o,
                };
                s.iter().map(|&v| v as f32).collect::<Vec<_>>()
            })
            .collect();
        let n = episodes.len() as i64;
        let actions = tch::no_grad(|| {
            model.decode(
                &Tensor::from_slice(&states)
                    .reshape([n, 1, s_dim as i64])
                    .to_device(device),
                &z,
                false,
            )
        })
        .to_kind(Kind::Float)
        .to_device(tch::Device::Cpu)
        .flatten(0, -1);
        let actions = Vec::<f32>::try_from(actions).expect("f32 actions");
        for (i, env) in envs.iter_mut().enumerate() {
            if !active[i] {
                continue;
            }
            let a: Vec<f64> = match arm {
                ReconstructionArm::RecordedActions => {
                    recorded(&episodes[i].actions, t, a_dim).to_vec()
                }
                _ => actions[i * a_dim..(i + 1) * a_dim]
                    .iter()
                    .map(|&v| f64::from(v))
                    .collect(),
            };
            if t < episodes[i].len() {
                let r = recorded(&episodes[i].actions, t, a_dim);
                sq_err += a.iter().zip(r).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a_dim as f64;
                steps += 1;
            }
            let step = env.step(&a)?;
            active[i] = !step.done();
            obs[i] = step.obs;
        }
        t += 1;
    }
    Ok(summarise(arm, &envs, sq_err / steps.max(1) as f64))
}

/// The kitchen scene whose physics the dataset was recorded in (its manifest's digest); a
/// dataset from before digests were recorded is taken to be the primitive scene's.
pub fn recording_scene(dataset: &Dataset) -> Result<KitchenSceneKind, ReconstructionError> {
    let Some(digest) = &dataset.manifest.physics else {
        return Ok(KitchenSceneKind::Primitive);
    };
    let digest_of = |kind| -> Result<String, ReconstructionError> {
        let model = kitchen_scene_model(kind).map_err(EnvError::from)?;
        Ok(crate::env::physics_digest(&model))
    };
    let primitive = digest_of(KitchenSceneKind::Primitive)?;
    if *digest == primitive {
        return Ok(KitchenSceneKind::Primitive);
    }
    // The mesh scene needs the gymnasium-robotics package; without it the error says why.
    let mesh = match digest_of(KitchenSceneKind::Mesh) {
        Ok(mesh) if mesh == *digest => return Ok(KitchenSceneKind::Mesh),
        Ok(mesh) => mesh,
        Err(e) => format!("not built: {e}"),
    };
    Err(ReconstructionError::UnknownPhysics {
        dataset: dataset.dir.clone(),
        digest: digest.clone(),
        primitive,
        mesh,
    })
}

fn summarise(arm: ReconstructionArm, envs: &[KitchenEnv], action_mse: f64) -> ReconstructionResult {
    let mut per_subtask: BTreeMap<String, DueDone> = BTreeMap::new();
    let mut completed = 0;
    for env in envs {
        let done = env.completed().len();
        completed += done;
        for (j, s) in env.task().0.iter().enumerate().take(done + 1) {
            let c = per_subtask.entry(s.name().to_string()).or_default();
            c.due += 1;
            c.done += usize::from(j < done);
        }
    }
    ReconstructionResult {
        arm,
        episodes: envs.len(),
        mean_completed: completed as f64 / envs.len().max(1) as f64,
        per_subtask,
        action_mse,
    }
}

/// The model's state and action widths, which must be the kitchen's.
fn check_model(model: &SkillModel) -> Result<(usize, usize), ReconstructionError> {
    let (s_dim, a_dim) = (model.state_dim as usize, model.action_dim as usize);
    if s_dim != OBS_DIM || a_dim != ROBOT_DOFS {
        return Err(ReconstructionError::NotKitchenModel {
            state: s_dim,
            action: a_dim,
        });
    }
    Ok((s_dim, a_dim))
}

fn check_episode(
    e: &Episode,
    s_dim: usize,
    a_dim: usize,
    k: usize,
) -> Result<(), ReconstructionError> {
    if e.layout.obs_dim != s_dim || e.layout.action_dim != a_dim {
        return Err(ReconstructionError::EpisodeWidths {
            episode: e.meta.index,
            obs: e.layout.obs_dim,
            action: e.layout.action_dim,
        });
    }
    if e.len() < k {
        return Err(ReconstructionError::TooShort {
            episode: e.meta.index,
            steps: e.len(),
            horizon: k,
        });
    }
    Ok(())
}

fn recorded(values: &[f64], t: usize, width: usize) -> &[f64] {
    &values[t * width..(t + 1) * width]
}

/// The recorded window of K steps starting at `t`, moved back to end at the episode's last step
/// once fewer than K remain (past the recording, the last window stands in).
fn window(e: &Episode, t: usize, k: usize) -> (Vec<f32>, Vec<f32>) {
    let start = t.min(e.len() - k);
    let (s, a) = (e.layout.obs_dim, e.layout.action_dim);
    let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    (
        f(&e.obs[start * s..(start + k) * s]),
        f(&e.actions[start * a..(start + k) * a]),
    )
}

/// What a probe's files record of its inputs, so a table can be traced to the phase 1 it read.
#[derive(Debug, Clone, Serialize)]
struct Provenance<'a> {
    skills_run: String,
    checkpoint_step: usize,
    dataset: String,
    scene: KitchenSceneKind,
    seed: u64,
    trajectories: Vec<u64>,
    git_revision: String,
    numerics: String,
    arms: &'a [ReconstructionResult],
}

/// Every arm on `episodes` trajectories of `dataset`; writes `reconstruction.json` and
/// `reconstruction.md` into `out` and returns the markdown.
pub fn reconstruction_report(
    (trained, skills_run): (&TrainedModel, &Path),
    dataset: &Dataset,
    episodes: usize,
    seed: u64,
    out: &Path,
) -> Result<(Vec<ReconstructionResult>, String), ReconstructionError> {
    let io = |path: PathBuf| move |source| ReconstructionError::Io { path, source };
    crate::files::create_dir_all(out).map_err(io(out.to_path_buf()))?;
    check_model(&trained.model)?;
    let probed = probe_episodes(dataset, episodes);
    let scene = recording_scene(dataset)?;
    let bar = indicatif::ProgressBar::new(ReconstructionArm::ALL.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "skill reconstruction {bar:30} {pos}/{len} arms {elapsed} (eta {eta})",
        )
        .expect("static template"),
    );
    let results = ReconstructionArm::ALL
        .into_iter()
        .map(|arm| {
            let r = reconstruct(&trained.model, &probed, scene, arm, seed);
            bar.inc(1);
            r
        })
        .collect::<Result<Vec<_>, _>>()?;
    bar.finish();
    let mut md = markdown(&results, dataset);
    md.push_str(&format!(
        "\nSkill model: the checkpoint of `{}` at step {}; the {scene:?} kitchen scene (the dataset's physics); seed {seed}; simpl {}.\n",
        skills_run.display(),
        trained.step,
        crate::resumable::git_revision()
    ));
    let json = serde_json::to_string_pretty(&Provenance {
        skills_run: skills_run.display().to_string(),
        checkpoint_step: trained.step,
        dataset: dataset.dir.display().to_string(),
        scene,
        seed,
        trajectories: probed.iter().map(|e| e.meta.index).collect(),
        git_revision: crate::resumable::git_revision(),
        numerics: crate::numerics::label(),
        arms: &results,
    })
    .expect("results serialise");
    std::fs::write(out.join("reconstruction.json"), json)
        .map_err(io(out.join("reconstruction.json")))?;
    std::fs::write(out.join("reconstruction.md"), &md)
        .map_err(io(out.join("reconstruction.md")))?;
    Ok((results, md))
}

fn markdown(results: &[ReconstructionResult], dataset: &Dataset) -> String {
    let episodes = results.first().map_or(0, |r| r.episodes);
    let mut md = format!(
        "## Skill reconstruction ({episodes} trajectories of `{}`, each in its own subtask order)\n\nEvery K steps z is read from the trajectory's next K recorded steps by the skill encoder; the decoder acts from the scene's state (closed loop) or from the recorded states; the recorded-actions arm replays the recorded actions through the scene's own observation noise; the prior arms draw z from p(z | s). Every arm runs as many steps as the recording, in which the planner completed all 4 subtasks. Skills follow the recording's clock, so late subtasks' closed-loop counts are lower bounds.\n\n| arm | completed subtasks (of 4) | action MSE |",
        dataset.dir.display()
    );
    let names: std::collections::BTreeSet<&String> =
        results.iter().flat_map(|r| r.per_subtask.keys()).collect();
    for n in &names {
        write!(md, " {n}: done / due |").expect("String write");
    }
    md.push_str("\n|---|---|---|");
    md.push_str(&"---|".repeat(names.len()));
    md.push('\n');
    for r in results {
        let arm = serde_json::to_value(r.arm).expect("arm serialises");
        write!(
            md,
            "| {} | {:.2} | {:.4} |",
            arm.as_str().unwrap_or("?"),
            r.mean_completed,
            r.action_mse
        )
        .expect("String write");
        for n in &names {
            let c = r.per_subtask.get(*n).copied().unwrap_or_default();
            write!(md, " {} / {} |", c.done, c.due).expect("String write");
        }
        md.push('\n');
    }
    md
}
