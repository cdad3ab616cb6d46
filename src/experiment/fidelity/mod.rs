//! `simpl fidelity`: how far the lightweight point maze drifts from MuJoCo (and, in
//! [`kitchen`], the primitive kitchen from the original mesh kitchen).
//!
//! The same start states and action sequences (open loop), and the same expert (closed loop),
//! run in both simulators; the report gives the position error over time, contact events,
//! success agreement over the SiMPL goal lists, and the measured size of each modelling
//! difference that can be switched off (contact softness and margin, damping treatment,
//! integrator, velocity clip).

mod compare;
mod effects;
pub mod kitchen;
mod outcome;
mod outcome_report;
mod report;

use std::sync::Arc;

use rand::Rng as _;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use compare::{Drive, ErrorStats, Trace, contact_counts, position_errors, trace};
use effects::measure_effects;
pub use outcome::{
    DivergencePoint, Fidelity, OutcomePair, OutcomeReport, in_simulator, outcome_fidelity,
    simulator_names, state_groups,
};
pub use outcome_report::write_outcome_report;
pub use report::{ReportError, write_report};

use crate::config::InvalidField;
use crate::env::EnvError;
use crate::env::light::{LightMazeEnv, LightParams};
use crate::env::maze::{
    GoalSet, Layout, MazeTask, PointMazeEnv, SIMPL_START, Start, point_maze_model,
};
use crate::mujoco::{Model, MujocoError};
use crate::planner::waypoint::{WaypointConfig, WaypointExpert};
use crate::rng;

/// What to compare.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FidelityConfig {
    /// Name of the maze layout both simulators run.
    pub layout: String,
    /// Seed of the random starts, the random action sequences and the experts.
    pub seed: u64,
    /// Random reachable start cells in addition to SiMPL's start (10, 10).
    pub random_starts: usize,
    /// Length of each open-loop sequence.
    pub open_loop_steps: usize,
    /// Random open-loop sequences per start.
    pub random_sequences: usize,
    /// Goal lists for the closed-loop (expert) comparison.
    pub goal_sets: Vec<GoalSet>,
    /// Threads running the cases; 0 uses every core.
    pub threads: usize,
}

impl Default for FidelityConfig {
    fn default() -> Self {
        FidelityConfig {
            layout: "simpl-seed0".into(),
            seed: 0,
            random_starts: 4,
            open_loop_steps: 500,
            random_sequences: 2,
            goal_sets: vec![GoalSet::Target, GoalSet::Train40],
            threads: 0,
        }
    }
}

/// One compared case.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    /// The case's label: its start and action sequence, or its goal list and goal.
    pub name: String,
    /// "open-loop" or "closed-loop".
    pub kind: &'static str,
    /// Start position (x, y), at zero velocity.
    pub start: [f64; 2],
    /// Steps the MuJoCo episode ran.
    pub steps_mujoco: usize,
    /// Steps the lightweight simulator's episode ran.
    pub steps_light: usize,
    /// Summary of the position error between the two runs.
    pub error: ErrorStats,
    /// Steps at which the MuJoCo point mass touched a wall.
    pub contact_steps_mujoco: usize,
    /// Steps at which the lightweight simulator's point mass touched a wall.
    pub contact_steps_light: usize,
    /// Separate wall contacts (onsets) in the MuJoCo run.
    pub contact_events_mujoco: usize,
    /// Separate wall contacts (onsets) in the lightweight simulator's run.
    pub contact_events_light: usize,
    /// Whether the MuJoCo run reached the task's goal.
    pub success_mujoco: bool,
    /// Whether the lightweight simulator's run reached the task's goal.
    pub success_light: bool,
    /// Position error between the runs at each step (the shorter run held at its end).
    #[serde(skip)]
    pub errors: Vec<f64>,
    /// The two runs: MuJoCo's, then the lightweight simulator's.
    #[serde(skip)]
    pub traces: (Trace, Trace),
}

/// Success agreement of the expert over one goal list.
#[derive(Debug, Clone, Serialize)]
pub struct Agreement {
    /// The goal list.
    pub goals: GoalSet,
    /// Goals in the list (one expert run per goal in each simulator).
    pub n: usize,
    /// Goals the expert reached in MuJoCo.
    pub success_mujoco: usize,
    /// Goals the expert reached in the lightweight simulator.
    pub success_light: usize,
    /// Goals on which both simulators had the same outcome.
    pub agree: usize,
}

/// The size of one modelling difference: the error with it present and with it removed.
#[derive(Debug, Clone, Serialize)]
pub struct Effect {
    /// The modelling difference, e.g. "contact margin".
    pub factor: String,
    /// How the difference was switched off (or on).
    pub how_switched: String,
    /// The cases it was measured on, e.g. "20 wall-push sequences" (their count and kind).
    pub cases: String,
    /// Mean over the cases of their mean position error, with the difference present.
    pub mean_error_with: f64,
    /// Largest position error of any case, with the difference present.
    pub max_error_with: f64,
    /// Mean over the cases of their mean position error, with the difference removed.
    pub mean_error_without: f64,
    /// Largest position error of any case, with the difference removed.
    pub max_error_without: f64,
}

/// The whole comparison: every case, the expert's success agreement and the effect sizes.
#[derive(Debug, Clone, Serialize)]
pub struct FidelityReport {
    /// The config it ran with.
    pub config: FidelityConfig,
    /// Every case: the open-loop ones, then the closed-loop (expert) ones.
    pub cases: Vec<CaseResult>,
    /// The expert's success agreement, one entry per goal list of `config.goal_sets`.
    pub agreement: Vec<Agreement>,
    /// The measured size of each modelling difference that can be switched off.
    pub effects: Vec<Effect>,
}

/// Why the fidelity comparison could not run.
#[derive(Debug, thiserror::Error)]
pub enum FidelityError {
    /// A layout, goal list or environment could not be built, or a step failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A MuJoCo model (the point maze or one of its variants) could not be compiled.
    #[error(transparent)]
    Mujoco(#[from] MujocoError),
    /// The config is invalid (`open_loop_steps` is 0).
    #[error("fidelity config: {0}")]
    Invalid(#[from] InvalidField),
    /// A variant's XML edit changed nothing: the point-maze XML no longer has what it replaces.
    #[error("the `{0}` variant's edit matched nothing in the point-maze XML")]
    EditMatchedNothing(String),
    /// The worker thread pool could not be built.
    #[error("cannot start the fidelity workers: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
}

/// A task that never ends early: the comparison runs the full open-loop sequence.
fn open_task(steps: usize) -> MazeTask {
    MazeTask {
        start: Start::Point(SIMPL_START),
        start_noise: 0.0,
        velocity_noise: 0.0,
        goal: [-100.0, -100.0],
        success_radius: 0.5,
        terminate_on_success: false,
        horizon: steps.max(1),
        reward: crate::env::maze::Reward::Sparse,
    }
}

/// The open-loop sequences of one start: random (held for 10 steps), four wall pushes and a
/// Lissajous sweep.
fn sequences(
    steps: usize,
    n_random: usize,
    seed: u64,
    start_index: usize,
) -> Vec<(String, Vec<[f64; 2]>)> {
    let mut out = Vec::new();
    for k in 0..n_random {
        let mut rng = rng::stream(seed, "fidelity-actions", (start_index * 100 + k) as u64);
        let mut a = [0.0; 2];
        let seq = (0..steps)
            .map(|t| {
                if t % 10 == 0 {
                    a = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
                }
                a
            })
            .collect();
        out.push((format!("random{k}"), seq));
    }
    for (name, dir) in [
        ("push+x", [1.0, 0.0]),
        ("push-x", [-1.0, 0.0]),
        ("push+y", [0.0, 1.0]),
        ("push-y", [0.0, -1.0]),
    ] {
        out.push((name.to_string(), vec![dir; steps]));
    }
    let sweep = (0..steps)
        .map(|t| {
            let s = t as f64 * 0.01;
            [(2.0 * s).sin(), (2.6 * s).cos()]
        })
        .collect();
    out.push(("sweep".into(), sweep));
    out
}

/// Everything needed to run cases: the layout, the compiled models and light parameters.
struct Bench {
    layout: Arc<Layout>,
    mujoco: Arc<Model>,
}

impl Bench {
    fn pair(
        &self,
        model: &Arc<Model>,
        light: &LightParams,
        task: MazeTask,
    ) -> Result<(PointMazeEnv, LightMazeEnv), EnvError> {
        Ok((
            PointMazeEnv::with_model(model.clone(), self.layout.clone(), task.clone())?,
            LightMazeEnv::light(self.layout.clone(), task, light.clone())?,
        ))
    }

    fn run_case(
        &self,
        model: &Arc<Model>,
        light: &LightParams,
        name: String,
        task: MazeTask,
        start: [f64; 2],
        drive: &Drive,
    ) -> Result<CaseResult, EnvError> {
        let (mut mj, mut li) = self.pair(model, light, task)?;
        let experts = |seed| {
            let cfg = WaypointConfig::default();
            (
                WaypointExpert::new((*self.layout).clone(), cfg.clone(), seed),
                WaypointExpert::new((*self.layout).clone(), cfg, seed),
            )
        };
        let (a, b, kind) = match drive {
            Drive::OpenLoop(_) => (
                trace(&mut mj, None, start, drive)?,
                trace(&mut li, None, start, drive)?,
                "open-loop",
            ),
            Drive::Expert { expert_seed } => {
                let (mut e1, mut e2) = experts(*expert_seed);
                (
                    trace(&mut mj, Some(&mut e1), start, drive)?,
                    trace(&mut li, Some(&mut e2), start, drive)?,
                    "closed-loop",
                )
            }
        };
        let errors = position_errors(&a, &b);
        let (cm, em) = contact_counts(&a.contact);
        let (cl, el) = contact_counts(&b.contact);
        Ok(CaseResult {
            name,
            kind,
            start,
            steps_mujoco: a.positions.len() - 1,
            steps_light: b.positions.len() - 1,
            error: ErrorStats::of(&errors),
            contact_steps_mujoco: cm,
            contact_steps_light: cl,
            contact_events_mujoco: em,
            contact_events_light: el,
            success_mujoco: a.success,
            success_light: b.success,
            errors,
            traces: (a, b),
        })
    }
}

/// The start states: SiMPL's start and `n` random cells reachable from it.
fn starts(layout: &Layout, n: usize, seed: u64) -> Vec<[f64; 2]> {
    let reachable = layout.reachable_from((SIMPL_START[0] as usize, SIMPL_START[1] as usize));
    let mut rng = rng::stream(seed, "fidelity-starts", 0);
    let mut out = vec![SIMPL_START];
    for _ in 0..n.min(reachable.len()) {
        let (r, c) = reachable[rng.random_range(0..reachable.len())];
        out.push([r as f64, c as f64]);
    }
    out
}

fn mean_max(cases: &[CaseResult]) -> (f64, f64) {
    let n = cases.len().max(1) as f64;
    let mean = cases.iter().map(|c| c.error.mean).sum::<f64>() / n;
    let max = cases.iter().map(|c| c.error.max).fold(0.0, f64::max);
    (mean, max)
}

type Job = (String, MazeTask, [f64; 2], Drive);

fn run_jobs(
    bench: &Bench,
    model: &Arc<Model>,
    light: &LightParams,
    jobs: &[Job],
) -> Result<Vec<CaseResult>, EnvError> {
    jobs.par_iter()
        .map(|(name, task, start, drive)| {
            bench.run_case(model, light, name.clone(), task.clone(), *start, drive)
        })
        .collect()
}

/// Runs the whole comparison.
pub fn run_fidelity(config: &FidelityConfig) -> Result<FidelityReport, FidelityError> {
    if config.open_loop_steps == 0 {
        return Err(InvalidField::new("open_loop_steps", "must be at least 1").into());
    }
    let layout = Arc::new(Layout::named(&config.layout).map_err(EnvError::from)?);
    let bench = Bench {
        mujoco: point_maze_model(&layout)?,
        layout: layout.clone(),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .build()?;
    pool.install(|| run_all(config, &bench))
}

fn run_all(config: &FidelityConfig, bench: &Bench) -> Result<FidelityReport, FidelityError> {
    let light = LightParams::default();
    let steps = config.open_loop_steps;
    let mut open_jobs: Vec<Job> = Vec::new();
    for (i, start) in starts(&bench.layout, config.random_starts, config.seed)
        .into_iter()
        .enumerate()
    {
        for (name, seq) in sequences(steps, config.random_sequences, config.seed, i) {
            let label = format!("start({}, {}) {name}", start[0], start[1]);
            open_jobs.push((label, open_task(steps), start, Drive::OpenLoop(seq)));
        }
    }
    let mut closed_jobs: Vec<Job> = Vec::new();
    for set in &config.goal_sets {
        let goals = set.goals().map_err(EnvError::from)?;
        for (g, goal) in goals.into_iter().enumerate() {
            let task = MazeTask {
                start_noise: 0.0,
                velocity_noise: 0.0,
                ..MazeTask::simpl(goal)
            };
            let seed = config.seed.wrapping_add(g as u64);
            closed_jobs.push((
                format!("{set:?} goal {g} ({}, {})", goal[0], goal[1]),
                task,
                SIMPL_START,
                Drive::Expert { expert_seed: seed },
            ));
        }
    }
    let open = run_jobs(bench, &bench.mujoco, &light, &open_jobs)?;
    let closed = run_jobs(bench, &bench.mujoco, &light, &closed_jobs)?;

    let agreement = config
        .goal_sets
        .iter()
        .map(|set| {
            let label = format!("{set:?} goal ");
            let cases: Vec<_> = closed
                .iter()
                .filter(|c| c.name.starts_with(&label))
                .collect();
            Agreement {
                goals: set.clone(),
                n: cases.len(),
                success_mujoco: cases.iter().filter(|c| c.success_mujoco).count(),
                success_light: cases.iter().filter(|c| c.success_light).count(),
                agree: cases
                    .iter()
                    .filter(|c| c.success_mujoco == c.success_light)
                    .count(),
            }
        })
        .collect();

    let effects = measure_effects(config, bench, &open_jobs, &open)?;
    let mut cases = open;
    cases.extend(closed);
    Ok(FidelityReport {
        config: config.clone(),
        cases,
        agreement,
        effects,
    })
}

/// A wall-free layout as large as `like` plus a margin, so open-loop sequences stay in the
/// open.
fn open_plane(name: &str, like: &Layout) -> Layout {
    let n = like.rows().max(like.cols()) * 3;
    let rows: Vec<String> = (0..n).map(|_| "O".repeat(n)).collect();
    Layout::parse(&format!("{name}-open-plane"), &rows.join("\n")).expect("a grid of O parses")
}
