//! `simpl fidelity`: how far the lightweight point maze drifts from MuJoCo.
//!
//! The same start states and action sequences (open loop), and the same expert (closed loop),
//! run in both simulators; the report gives the position error over time, contact events,
//! success agreement over the SiMPL goal lists, and the measured size of each modelling
//! difference that can be switched off (contact softness and margin, damping treatment,
//! integrator, velocity clip).

mod compare;
mod report;

use std::sync::Arc;

use rand::Rng as _;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use compare::{Drive, ErrorStats, Trace, contact_counts, position_errors, trace};
pub use report::write_report;

use crate::config::InvalidField;
use crate::env::EnvError;
use crate::env::light::{LightMazeEnv, LightParams};
use crate::env::maze::{
    GoalSet, Layout, MazeTask, PointMazeEnv, SIMPL_START, Start, point_maze_model, point_maze_xml,
};
use crate::mujoco::{Model, MujocoError};
use crate::planner::waypoint::{WaypointConfig, WaypointExpert};
use crate::rng;

/// What to compare.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FidelityConfig {
    pub layout: String,
    pub seed: u64,
    /// Random reachable start cells in addition to SiMPL's start (10, 10).
    pub random_starts: usize,
    /// Length of each open-loop sequence.
    pub open_loop_steps: usize,
    /// Random open-loop sequences per start.
    pub random_sequences: usize,
    /// Goal lists for the closed-loop (expert) comparison.
    pub goal_sets: Vec<GoalSet>,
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
    pub name: String,
    /// "open-loop" or "closed-loop".
    pub kind: &'static str,
    pub start: [f64; 2],
    pub steps_mujoco: usize,
    pub steps_light: usize,
    pub error: ErrorStats,
    pub contact_steps_mujoco: usize,
    pub contact_steps_light: usize,
    pub contact_events_mujoco: usize,
    pub contact_events_light: usize,
    pub success_mujoco: bool,
    pub success_light: bool,
    #[serde(skip)]
    pub errors: Vec<f64>,
    #[serde(skip)]
    pub traces: (Trace, Trace),
}

/// Success agreement of the expert over one goal list.
#[derive(Debug, Clone, Serialize)]
pub struct Agreement {
    pub goals: GoalSet,
    pub n: usize,
    pub success_mujoco: usize,
    pub success_light: usize,
    pub agree: usize,
}

/// The size of one modelling difference: the error with it present and with it removed.
#[derive(Debug, Clone, Serialize)]
pub struct Effect {
    pub factor: String,
    pub how_switched: String,
    pub cases: String,
    pub mean_error_with: f64,
    pub max_error_with: f64,
    pub mean_error_without: f64,
    pub max_error_without: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct FidelityReport {
    pub config: FidelityConfig,
    pub cases: Vec<CaseResult>,
    pub agreement: Vec<Agreement>,
    pub effects: Vec<Effect>,
}

#[derive(Debug, thiserror::Error)]
pub enum FidelityError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Mujoco(#[from] MujocoError),
    #[error("fidelity config: {0}")]
    Invalid(#[from] InvalidField),
    #[error("the `{0}` variant's edit matched nothing in the point-maze XML")]
    EditMatchedNothing(String),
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

/// A MuJoCo point maze whose XML was changed by `edit` (for the effect measurements).
/// An edit that changes nothing (the model's XML moved on) is an error, not a silent
/// measurement of the unchanged model.
fn variant(
    layout: &Layout,
    what: &str,
    edit: impl Fn(&str) -> String,
) -> Result<Arc<Model>, FidelityError> {
    let original = point_maze_xml(layout);
    let xml = edit(&original);
    if xml == original {
        return Err(FidelityError::EditMatchedNothing(what.to_string()));
    }
    let name = format!("pointmaze[{}, {what}].xml", layout.name());
    Ok(Arc::new(Model::from_xml_str_with_assets(&name, &xml, &[])?))
}

const DEFAULT_GEOM: &str = r#"<geom friction=".5 .1 .1" density="1000" margin="0.002""#;

fn zero_margin(xml: &str) -> String {
    xml.replace(
        DEFAULT_GEOM,
        r#"<geom friction=".5 .1 .1" density="1000" margin="0""#,
    )
}

/// Margin 0 and the stiffest contact MuJoCo allows at this timestep (time constant 2·dt).
fn hard_contacts(xml: &str) -> String {
    xml.replace(
        DEFAULT_GEOM,
        r#"<geom friction=".5 .1 .1" density="1000" margin="0" solref="0.02 1" solimp="0.99 0.99 0.001""#,
    )
}

fn rk4(xml: &str) -> String {
    xml.replace(r#"integrator="Euler""#, r#"integrator="RK4""#)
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

/// Each switchable difference, measured on the cases where it matters.
fn measure_effects(
    config: &FidelityConfig,
    bench: &Bench,
    open_jobs: &[Job],
    open: &[CaseResult],
) -> Result<Vec<Effect>, FidelityError> {
    let light = LightParams::default();
    let layout = &bench.layout;
    let pushes: Vec<Job> = open_jobs
        .iter()
        .filter(|j| j.0.contains("push"))
        .cloned()
        .collect();
    let push_base: Vec<CaseResult> = open
        .iter()
        .filter(|c| c.name.contains("push"))
        .cloned()
        .collect();
    let (with_mean, with_max) = mean_max(&push_base);
    let mut effects = Vec::new();
    for (factor, how, edit) in [
        (
            "contact margin",
            "MuJoCo geom margin 0.002 → 0",
            zero_margin as fn(&str) -> String,
        ),
        (
            "soft contacts (and margin)",
            "MuJoCo margin 0, solref (0.02 1), solimp (0.99 0.99 0.001): the stiffest contact at dt 0.01",
            hard_contacts,
        ),
    ] {
        let model = variant(layout, factor, edit)?;
        let (m, x) = mean_max(&run_jobs(bench, &model, &light, &pushes)?);
        effects.push(Effect {
            factor: factor.into(),
            how_switched: how.into(),
            cases: format!("{} wall-push sequences", pushes.len()),
            mean_error_with: with_mean,
            max_error_with: with_max,
            mean_error_without: m,
            max_error_without: x,
        });
    }

    // Open space: a layout without walls, so only the integration differs.
    let plane = Arc::new(open_plane(&config.layout, layout));
    let free_bench = Bench {
        mujoco: point_maze_model(&plane)?,
        layout: plane.clone(),
    };
    let centre = [plane.rows() as f64 / 2.0, plane.cols() as f64 / 2.0];
    let free_jobs: Vec<Job> = sequences(
        config.open_loop_steps,
        config.random_sequences.max(1),
        config.seed,
        999,
    )
    .into_iter()
    .map(|(name, seq)| {
        (
            name,
            open_task(config.open_loop_steps),
            centre,
            Drive::OpenLoop(seq),
        )
    })
    .collect();
    let base = mean_max(&run_jobs(
        &free_bench,
        &free_bench.mujoco,
        &light,
        &free_jobs,
    )?);
    let explicit = LightParams {
        implicit_damping: false,
        ..light.clone()
    };
    let exp = mean_max(&run_jobs(
        &free_bench,
        &free_bench.mujoco,
        &explicit,
        &free_jobs,
    )?);
    effects.push(Effect {
        factor: "damping treatment".into(),
        how_switched: "light simulator damping explicit instead of implicit (MuJoCo's Euler)"
            .into(),
        cases: format!("{} open-space sequences", free_jobs.len()),
        mean_error_with: exp.0,
        max_error_with: exp.1,
        mean_error_without: base.0,
        max_error_without: base.1,
    });
    let no_clip = LightParams {
        clip_velocity: false,
        ..light.clone()
    };
    let clip = mean_max(&run_jobs(
        &free_bench,
        &free_bench.mujoco,
        &no_clip,
        &free_jobs,
    )?);
    effects.push(Effect {
        factor: "velocity clip".into(),
        how_switched: "light simulator without D4RL's ±5 velocity clip".into(),
        cases: format!("{} open-space sequences", free_jobs.len()),
        mean_error_with: clip.0,
        max_error_with: clip.1,
        mean_error_without: base.0,
        max_error_without: base.1,
    });
    let rk = variant(&plane, "rk4", rk4)?;
    let rk_err = mean_max(&run_jobs(&free_bench, &rk, &light, &free_jobs)?);
    effects.push(Effect {
        factor: "integrator".into(),
        how_switched: "MuJoCo RK4 instead of Euler (the light simulator stays semi-implicit Euler)"
            .into(),
        cases: format!("{} open-space sequences", free_jobs.len()),
        mean_error_with: rk_err.0,
        max_error_with: rk_err.1,
        mean_error_without: base.0,
        max_error_without: base.1,
    });
    Ok(effects)
}

/// A wall-free layout as large as `like` plus a margin, so open-loop sequences stay in the
/// open.
fn open_plane(name: &str, like: &Layout) -> Layout {
    let n = like.rows().max(like.cols()) * 3;
    let rows: Vec<String> = (0..n).map(|_| "O".repeat(n)).collect();
    Layout::parse(&format!("{name}-open-plane"), &rows.join("\n")).expect("a grid of O parses")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variant_edit_changes_the_model_and_one_that_matches_nothing_is_refused() {
        let layout = Layout::simpl();
        for (what, edit) in [
            ("margin", zero_margin as fn(&str) -> String),
            ("hard", hard_contacts),
            ("rk4", rk4),
        ] {
            let model = variant(&layout, what, edit).unwrap();
            assert_ne!(point_maze_xml(&layout), edit(&point_maze_xml(&layout)));
            assert_eq!(model.ngeom(), point_maze_model(&layout).unwrap().ngeom());
        }
        assert_eq!(
            variant(&layout, "rk4", rk4).unwrap().integrator(),
            crate::mujoco::Integrator::Rk4
        );
        let stale = variant(&layout, "stale", |x| x.replace("no such attribute", "x"));
        match stale {
            Err(FidelityError::EditMatchedNothing(what)) => assert_eq!(what, "stale"),
            other => panic!("expected a refused edit, got {:?}", other.map(|_| ())),
        }
    }
}
