//! Fidelity of learning outcomes: one trained SiMPL agent, zero-shot, in the high- and the
//! low-fidelity simulator of its environment (MuJoCo vs the lightweight point maze; the
//! original mesh kitchen vs our primitive one).
//!
//! Every (task, seed) runs in both simulators from the same streams (the conditioning
//! episodes under e ~ p(e), e* from their transitions, then evaluation episodes with e*
//! frozen), so a pair differs by the physics alone, and by what the agent made of it. Reported:
//! score and return in each, their paired difference (mean ± standard error over the pairs),
//! how often paired evaluation episodes agree on the score, and the distance between the
//! high-level states the paired episodes visit, step by step.

use std::ops::Range;

use rayon::prelude::*;
use serde::Serialize;
use tch::Device;

use crate::env::kitchen::KitchenSceneKind;
use crate::env::maze::MazePhysics;
use crate::experiment::artefacts::TrainedArtefacts;
use crate::experiment::curves::mean_std_se;
use crate::experiment::evaluate::EvalError;
use crate::experiment::target::{EnvKind, EpisodeRow, Method, TargetError, ZeroShot, zero_shot};
use crate::experiment::targets::{TargetStage, score};

/// One side of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fidelity {
    /// MuJoCo's point maze; the original mesh kitchen.
    High,
    /// The lightweight point maze; our primitive-collision kitchen.
    Low,
}

/// `stage` with its tasks in the `fidelity` simulator of its environment; the ant maze has
/// MuJoCo's only.
pub fn in_simulator(stage: &TargetStage, fidelity: Fidelity) -> Result<TargetStage, TargetError> {
    let mut out = stage.clone();
    match (stage.env, fidelity) {
        (EnvKind::Maze, Fidelity::High) => out.maze.physics = MazePhysics::Mujoco,
        (EnvKind::Maze, Fidelity::Low) => out.maze.physics = MazePhysics::Light,
        (EnvKind::Kitchen, Fidelity::High) => out.kitchen_scene = KitchenSceneKind::Mesh,
        (EnvKind::Kitchen, Fidelity::Low) => out.kitchen_scene = KitchenSceneKind::Primitive,
        (EnvKind::Ant, _) => {
            return Err(TargetError::Config(
                "the ant maze has no lightweight counterpart: outcome fidelity runs on the point maze or the kitchen".into(),
            ));
        }
    }
    Ok(out)
}

/// The simulators' names, high then low, as the report spells them.
pub fn simulator_names(env: EnvKind) -> (&'static str, &'static str) {
    match env {
        EnvKind::Kitchen => ("mesh kitchen", "primitive kitchen"),
        EnvKind::Maze | EnvKind::Ant => ("MuJoCo maze", "light maze"),
    }
}

/// The observation dimensions whose paired distance is reported, by name: the point's position
/// in the maze; the arm's 7 joints (rad) and the 21 object coordinates in the kitchen.
pub fn state_groups(env: EnvKind) -> &'static [(&'static str, Range<usize>)] {
    match env {
        EnvKind::Kitchen => &[("arm", 0..7), ("objects", 9..30)],
        EnvKind::Maze | EnvKind::Ant => &[("position", 0..2)],
    }
}

/// One (task, seed) in both simulators.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct OutcomePair {
    /// Index into the task list.
    pub task: usize,
    /// The run's seed.
    pub seed: u64,
    /// Mean score of the conditioning episodes (success, or subtasks in the kitchen).
    pub high_conditioning: f64,
    /// The same in the low-fidelity simulator.
    pub low_conditioning: f64,
    /// Mean score of the evaluation episodes (e* frozen).
    pub high_score: f64,
    /// The same in the low-fidelity simulator.
    pub low_score: f64,
    /// Mean return of the evaluation episodes.
    pub high_return: f64,
    /// The same in the low-fidelity simulator.
    pub low_return: f64,
    /// Share of paired evaluation episodes with the same score.
    pub agreement: f64,
    /// Distance between the paired episodes' visited states in the first state group, averaged
    /// over the high-level steps after the first (where both start alike) that both episodes
    /// reached, then over the episodes.
    pub divergence_mean: f64,
    /// The same at the last high-level step both reached (the shorter episode's end state
    /// there, against the other's state at that step).
    pub divergence_end: f64,
    /// Evaluation episodes per simulator.
    pub episodes: usize,
}

/// The mean distance of one state group at one high-level step, over the paired episodes
/// that reached it.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct DivergencePoint {
    /// The state group's name.
    pub group: String,
    /// The high-level step (skill segment) index.
    pub step: usize,
    /// Mean distance.
    pub mean: f64,
    /// Its standard error.
    pub se: f64,
    /// Paired episodes that reached the step in both simulators.
    pub n: usize,
}

/// The whole comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutcomeReport {
    /// The environment.
    pub env: EnvKind,
    /// Every (task, seed).
    pub pairs: Vec<OutcomePair>,
    /// Paired distance of the visited states over high-level steps, per state group.
    pub divergence: Vec<DivergencePoint>,
}

/// The distance between two states over `dims`.
fn distance(a: &[f32], b: &[f32], dims: &Range<usize>) -> f64 {
    dims.clone()
        .map(|i| (f64::from(a[i]) - f64::from(b[i])).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Distances of `group` between paired episodes' visited states, per high-level step both
/// reached.
fn paired_distances(high: &ZeroShot, low: &ZeroShot, dims: &Range<usize>) -> Vec<Vec<f64>> {
    high.visited
        .iter()
        .zip(&low.visited)
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| distance(x, y, dims)).collect())
        .collect()
}

fn mean(v: impl IntoIterator<Item = f64>) -> f64 {
    let (sum, n) = v
        .into_iter()
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

fn pair(task: usize, seed: u64, env: EnvKind, high: &ZeroShot, low: &ZeroShot) -> OutcomePair {
    let s = |r: &EpisodeRow| score(r, env);
    let scores = |rows: &[EpisodeRow]| mean(rows.iter().map(s));
    let returns = |rows: &[EpisodeRow]| mean(rows.iter().map(|r| r.ret));
    let dims = &state_groups(env)[0].1;
    let distances = paired_distances(high, low, dims);
    OutcomePair {
        task,
        seed,
        high_conditioning: scores(&high.conditioning),
        low_conditioning: scores(&low.conditioning),
        high_score: scores(&high.evaluation),
        low_score: scores(&low.evaluation),
        high_return: returns(&high.evaluation),
        low_return: returns(&low.evaluation),
        agreement: mean(
            high.evaluation
                .iter()
                .zip(&low.evaluation)
                .map(|(a, b)| f64::from(u8::from(s(a) == s(b)))),
        ),
        divergence_mean: mean(
            distances
                .iter()
                .filter(|d| d.len() > 1)
                .map(|d| mean(d[1..].iter().copied())),
        ),
        divergence_end: mean(distances.iter().filter_map(|d| d.last().copied())),
        episodes: high.evaluation.len(),
    }
}

/// Runs SiMPL zero-shot with `episodes` evaluation episodes on every (task, seed) of `stage`
/// in both simulators of its environment, on `stage.threads` workers (the results do not
/// depend on them).
pub fn outcome_fidelity(
    artefacts: &TrainedArtefacts,
    stage: &TargetStage,
    episodes: usize,
    device: Device,
) -> Result<OutcomeReport, EvalError> {
    artefacts.meta()?;
    if episodes == 0 {
        return Err(TargetError::Config(
            "outcome fidelity needs at least one evaluation episode".into(),
        )
        .into());
    }
    let high = in_simulator(stage, Fidelity::High)?;
    let low = in_simulator(stage, Fidelity::Low)?;
    let jobs: Vec<(usize, u64, Fidelity)> = stage
        .tasks
        .indices()
        .map_err(TargetError::from)?
        .into_iter()
        .flat_map(|t| {
            stage
                .seeds
                .iter()
                .flat_map(move |&s| [(t, s, Fidelity::High), (t, s, Fidelity::Low)])
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(stage.threads)
        .build()?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let (high_name, low_name) = simulator_names(stage.env);
    let runs = pool.install(|| {
        jobs.par_iter()
            .map(|&(task, seed, fidelity)| {
                let (stage, name) = if fidelity == Fidelity::High {
                    (&high, high_name)
                } else {
                    (&low, low_name)
                };
                let config = stage.config(Method::Simpl, task, seed)?;
                let run = zero_shot(&config, artefacts.for_target(), device, episodes)?;
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                tracing::info!(
                    "outcome fidelity: task {task}, seed {seed} in the {name} done ({n} of {} runs)",
                    jobs.len()
                );
                Ok(run)
            })
            .collect::<Result<Vec<_>, TargetError>>()
    })?;
    let env = stage.env;
    let pairs: Vec<OutcomePair> = jobs
        .chunks(2)
        .zip(runs.chunks(2))
        .map(|(job, run)| pair(job[0].0, job[0].1, env, &run[0], &run[1]))
        .collect();
    let mut divergence = Vec::new();
    for (name, dims) in state_groups(env) {
        let all: Vec<Vec<f64>> = runs
            .chunks(2)
            .flat_map(|run| paired_distances(&run[0], &run[1], dims))
            .collect();
        let steps = all.iter().map(Vec::len).max().unwrap_or(0);
        for step in 0..steps {
            let at: Vec<f64> = all.iter().filter_map(|d| d.get(step).copied()).collect();
            let (m, _, se) = mean_std_se(&at);
            divergence.push(DivergencePoint {
                group: (*name).to_string(),
                step,
                mean: m,
                se,
                n: at.len(),
            });
        }
    }
    Ok(OutcomeReport {
        env,
        pairs,
        divergence,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_environment_has_its_pair_of_simulators_and_the_ant_none() {
        let maze = TargetStage::default();
        let low = in_simulator(&maze, Fidelity::Low).unwrap();
        assert_eq!(low.maze.physics, MazePhysics::Light);
        assert_eq!(in_simulator(&low, Fidelity::High).unwrap(), maze);
        let kitchen = TargetStage {
            env: EnvKind::Kitchen,
            ..TargetStage::default()
        };
        let high = in_simulator(&kitchen, Fidelity::High).unwrap();
        assert_eq!(high.kitchen_scene, KitchenSceneKind::Mesh);
        assert_eq!(
            high.maze, kitchen.maze,
            "the kitchen's maze site is left alone"
        );
        let ant = TargetStage {
            env: EnvKind::Ant,
            ..TargetStage::default()
        };
        let e = in_simulator(&ant, Fidelity::Low).unwrap_err().to_string();
        assert!(e.contains("ant maze"), "{e}");
        // The kitchen's groups are the arm joints and the objects, within its 30 qpos values.
        assert!(
            state_groups(EnvKind::Kitchen)
                .iter()
                .all(|(_, r)| r.end <= 30)
        );
    }

    fn row(ret: f64, success: bool) -> EpisodeRow {
        EpisodeRow {
            ret,
            success,
            ..EpisodeRow::default()
        }
    }

    fn run(rows: &[EpisodeRow], visited: Vec<Vec<Vec<f32>>>) -> ZeroShot {
        ZeroShot {
            conditioning: vec![row(0.0, false), row(1.0, true)],
            evaluation: rows.to_vec(),
            e_star: vec![0.0],
            visited,
        }
    }

    #[test]
    fn a_pair_scores_each_side_and_measures_the_paths_apart() {
        let s = |x: f32, y: f32| vec![x, y, 0.0, 0.0];
        let high = run(
            &[row(1.0, true), row(0.0, false)],
            vec![
                vec![s(0.0, 0.0), s(1.0, 0.0), s(2.0, 0.0)],
                vec![s(0.0, 0.0), s(0.0, 1.0)],
            ],
        );
        let low = run(
            &[row(1.0, true), row(1.0, true)],
            vec![
                vec![s(0.0, 0.0), s(1.0, 3.0), s(2.0, 4.0)],
                vec![s(0.0, 0.0), s(0.0, 2.0), s(0.0, 9.0)],
            ],
        );
        let p = pair(3, 7, EnvKind::Maze, &high, &low);
        assert_eq!((p.task, p.seed, p.episodes), (3, 7, 2));
        assert_eq!((p.high_conditioning, p.low_conditioning), (0.5, 0.5));
        assert_eq!((p.high_score, p.low_score), (0.5, 1.0));
        assert_eq!((p.high_return, p.low_return), (0.5, 1.0));
        assert_eq!(p.agreement, 0.5);
        // Episode 1: steps 1 and 2 are 3 and 4 apart; episode 2: step 1 is 1 apart (the
        // longer episode's third state has no partner).
        assert_eq!(p.divergence_mean, (3.5 + 1.0) / 2.0);
        assert_eq!(p.divergence_end, (4.0 + 1.0) / 2.0);
    }

    #[test]
    fn distances_are_euclidean_over_the_group() {
        let (a, b) = ([0.0f32, 0.0, 9.0], [3.0f32, 4.0, -9.0]);
        assert_eq!(distance(&a, &b, &(0..2)), 5.0);
        assert_eq!(distance(&a, &b, &(2..3)), 18.0);
        assert!(mean(std::iter::empty()).is_nan());
        assert_eq!(mean([1.0, 2.0]), 1.5);
    }
}
