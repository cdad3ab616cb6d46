//! Skill-quality evaluation: what the skill space reaches when skills are drawn at random.
//!
//! From the task's start, every K steps a skill z is drawn (from the learned prior p(z | s),
//! or from N(0, I)) and decoded for K steps; a third arm takes uniformly random actions. For
//! the maze it reports the fraction of reachable cells visited and of target goals touched;
//! episodes run in lockstep so the networks see one batch per step.

use std::sync::Arc;

use rand::Rng as _;
use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use super::frozen::FrozenSkills;
use crate::config::InvalidField;
use crate::env::maze::{
    ANT_ACTION_DIM, ANT_CELL_SIZE, AntMazeEnv, AntMazeFrame, AntMazeTask, GoalSet, Layout,
    MazeSite, MazeTask, PointMazeEnv, SIMPL_START, WallGeometry, ant_maze_model_with,
    point_maze_model_with,
};
use crate::env::{Env, EnvError};
use crate::nn::seeding::standard_normal;
use crate::rng;

/// Settings of the skill-quality evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SkillEvalConfig {
    /// Episodes per arm, run in lockstep.
    pub episodes: usize,
    /// Low-level steps per episode (no early termination).
    pub horizon: usize,
    /// Name of the maze layout to run in.
    pub layout: String,
    /// Where every episode starts: a free cell's (row, column), in qpos coordinates (SiMPL's
    /// (10, 10), left out of written configs then).
    #[serde(skip_serializing_if = "is_simpl_start")]
    pub start: [f64; 2],
    /// The target goals whose touches are counted (SiMPL's `target`, left out of written
    /// configs then), checked against the layout.
    #[serde(skip_serializing_if = "is_simpl_target")]
    pub goals: GoalSet,
    /// How MuJoCo builds the walls (one box per cell, left out of written configs then).
    #[serde(skip_serializing_if = "WallGeometry::is_cells")]
    pub walls: WallGeometry,
}

fn is_simpl_start(start: &[f64; 2]) -> bool {
    *start == SIMPL_START
}

fn is_simpl_target(goals: &GoalSet) -> bool {
    *goals == GoalSet::Target
}

impl SkillEvalConfig {
    /// Checks the episode count, the horizon and the layout; an error names the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        if self.episodes == 0 || self.horizon == 0 {
            let field = if self.episodes == 0 {
                "episodes"
            } else {
                "horizon"
            };
            return Err(InvalidField::new(field, "must be at least 1"));
        }
        let layout =
            Layout::named(&self.layout).map_err(|e| InvalidField::new("layout", e.to_string()))?;
        // Whole numbers: the cell a fractional start lies in depends on the particle's offset.
        let [r, c] = self.start;
        if r.fract() != 0.0 || c.fract() != 0.0 {
            return Err(InvalidField::new(
                "start",
                format!(
                    "{:?} must be a cell's whole-number (row, column)",
                    self.start
                ),
            ));
        }
        if !(r >= 0.0 && c >= 0.0 && layout.is_free(r as i64, c as i64)) {
            return Err(InvalidField::new(
                "start",
                format!("{:?} is not a free cell of {}", self.start, self.layout),
            ));
        }
        if let Err(e) = self.goals.goals_in(&layout, self.start) {
            return Err(InvalidField::new("goals", e.to_string()));
        }
        Ok(())
    }
}

impl Default for SkillEvalConfig {
    fn default() -> Self {
        SkillEvalConfig {
            episodes: 20,
            horizon: 2000,
            layout: "simpl-seed0".into(),
            start: SIMPL_START,
            goals: GoalSet::Target,
            walls: WallGeometry::Cells,
        }
    }
}

/// How skills (or actions) are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Arm {
    /// z ~ p(z | s) every K steps.
    Prior,
    /// z ~ N(0, I) every K steps.
    StandardNormal,
    /// a ~ U(−1, 1) every step.
    RandomActions,
}

/// What one arm's episodes reached.
#[derive(Debug, Clone, Serialize)]
pub struct ArmResult {
    /// How the arm chose skills or actions.
    pub arm: Arm,
    /// Episodes run.
    pub episodes: usize,
    /// Fraction of the cells reachable from the start that some episode visited.
    pub coverage: f64,
    /// Cells reachable from the start that some episode visited (the numerator of `coverage`).
    pub cells_visited: usize,
    /// Cells reachable from the start (the denominator of `coverage`).
    pub cells_reachable: usize,
    /// Fraction of the target goals (SiMPL's 10 by default) that some episode came within 1.0
    /// of (a cell; 0.5 m in the ant maze).
    pub target_goals_touched: f64,
    /// Per target goal, the share of episodes that came within 1.0 of it: the success this
    /// arm would have on that target task (its episode ends at the first touch), SPiRL's
    /// episode-0 success when the arm is the prior.
    pub target_success: Vec<f64>,
    /// Mean distance travelled per episode (path length), in cells.
    pub mean_path_length: f64,
    /// Steps spent in each free cell over all episodes, row-major over the layout's grid.
    #[serde(skip)]
    pub visits: Vec<u64>,
}

/// Runs one arm on the maze.
pub fn maze_arm(
    skills: Option<&FrozenSkills>,
    arm: Arm,
    config: &SkillEvalConfig,
    seed: u64,
) -> Result<ArmResult, EnvError> {
    let layout = Arc::new(Layout::named(&config.layout)?);
    let model = point_maze_model_with(&layout, config.walls)?;
    // An image artefact draws its views in this maze.
    let in_maze = skills.filter(|s| s.needs_maze()).map(|s| {
        let mut copy = s.duplicate();
        copy.set_maze(layout.clone(), model.timestep());
        copy
    });
    let skills = in_maze.as_ref().or(skills);
    let task = MazeTask {
        horizon: config.horizon,
        terminate_on_success: false,
        ..MazeSite {
            layout: config.layout.clone(),
            start: config.start,
            ..MazeSite::default()
        }
        .task([-100.0, -100.0])
    };
    let envs = (0..config.episodes)
        .map(|_| {
            PointMazeEnv::with_model(model.clone(), layout.clone(), task.clone())
                .map(|e| Box::new(e) as Box<dyn Env>)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let site = ArmSite {
        layout: &layout,
        action_dim: 2,
        cell: |obs: &[f64]| [obs[0], obs[1]],
        touch: 1.0,
    };
    run_arm(skills, arm, config, seed, envs, &site)
}

/// Runs one arm in the ant maze of `config.layout` (positions mapped to cells of 4 m, a target
/// touched within D4RL's 0.5 m).
pub fn ant_arm(
    skills: Option<&FrozenSkills>,
    arm: Arm,
    config: &SkillEvalConfig,
    seed: u64,
) -> Result<ArmResult, EnvError> {
    let layout = Layout::named(&config.layout)?;
    let model = ant_maze_model_with(&layout, config.walls)?;
    let task = AntMazeTask {
        horizon: config.horizon,
        terminate_on_success: false,
        ..AntMazeTask::at_cells(&layout, config.start, [-100.0, -100.0])
    };
    let envs = (0..config.episodes)
        .map(|_| {
            AntMazeEnv::with_model(model.clone(), &layout, task.clone())
                .map(|e| Box::new(e) as Box<dyn Env>)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let frame = AntMazeFrame::of(&layout);
    let (r0, c0) = (frame.start.0 as f64, frame.start.1 as f64);
    let site = ArmSite {
        layout: &layout,
        action_dim: ANT_ACTION_DIM,
        cell: move |obs: &[f64]| [r0 + obs[1] / ANT_CELL_SIZE, c0 + obs[0] / ANT_CELL_SIZE],
        touch: 0.5 / ANT_CELL_SIZE,
    };
    run_arm(skills, arm, config, seed, envs, &site)
}

/// What the shared rollout needs to know of a maze family.
struct ArmSite<'a, F> {
    layout: &'a Layout,
    action_dim: usize,
    /// An observation's position in cell coordinates (row, column).
    cell: F,
    /// Distance in cells within which a target goal counts as touched.
    touch: f64,
}

/// The arm's episodes in lockstep on `envs` (one per episode); positions, paths and touches
/// are measured in cells.
fn run_arm<F: Fn(&[f64]) -> [f64; 2]>(
    skills: Option<&FrozenSkills>,
    arm: Arm,
    config: &SkillEvalConfig,
    seed: u64,
    mut envs: Vec<Box<dyn Env>>,
    site: &ArmSite<'_, F>,
) -> Result<ArmResult, EnvError> {
    let layout = site.layout;
    let n = envs.len();
    let mut obs: Vec<Vec<f64>> = envs
        .iter_mut()
        .enumerate()
        .map(|(i, e)| {
            e.reset(Some(
                rng::stream(seed, "skill-eval-reset", i as u64).random(),
            ))
            .map(|(o, _)| o)
        })
        .collect::<Result<_, _>>()?;
    let obs_dim = obs.first().map_or(0, Vec::len) as i64;
    if let Some(s) = skills
        && (s.sizes.state_dim != obs_dim as usize || s.sizes.action_dim != site.action_dim)
    {
        return Err(EnvError::Config(format!(
            "skills for {}-d states and {}-d actions cannot run in {} ({obs_dim}-d states, {}-d actions)",
            s.sizes.state_dim,
            s.sizes.action_dim,
            layout.name(),
            site.action_dim
        )));
    }
    let cols = layout.cols();
    let mut visits = vec![0u64; layout.rows() * cols];
    let targets = config.goals.goals_in(layout, config.start)?;
    let mut touched = vec![vec![false; targets.len()]; n];
    let mut path = 0.0;
    let mut rng = rng::stream(seed, "skill-eval", arm as u64);
    let k = skills.map_or(1, |s| s.sizes.horizon);
    let z_dim = skills.map_or(0, |s| s.sizes.z_dim) as i64;
    let mut z = Tensor::zeros(
        [n as i64, z_dim.max(1)],
        (Kind::Float, skills.map_or(tch::Device::Cpu, |s| s.device())),
    );
    for t in 0..config.horizon {
        let states = || {
            let flat: Vec<f32> = obs.iter().flatten().map(|&v| v as f32).collect();
            Tensor::from_slice(&flat).reshape([n as i64, obs_dim])
        };
        let actions: Vec<Vec<f64>> = match (arm, skills) {
            (Arm::RandomActions, _) | (_, None) => (0..n)
                .map(|_| {
                    (0..site.action_dim)
                        .map(|_| rng.random_range(-1.0..1.0))
                        .collect()
                })
                .collect(),
            (_, Some(s)) => {
                let st = states().to_device(s.device());
                if t % k == 0 {
                    let eps = standard_normal(&[n as i64, z_dim], &mut rng, s.device());
                    z = match arm {
                        Arm::Prior => s.prior(&st).sample_with(&eps),
                        _ => eps,
                    };
                }
                let a = Vec::<f32>::try_from(
                    s.decode(&st, &z).to_device(tch::Device::Cpu).flatten(0, -1),
                )
                .expect("f32 actions");
                a.chunks(site.action_dim)
                    .map(|c| c.iter().map(|&v| f64::from(v)).collect())
                    .collect()
            }
        };
        for (i, env) in envs.iter_mut().enumerate() {
            let step = env.step(&actions[i])?;
            let [x, y] = (site.cell)(&step.obs);
            let [px, py] = (site.cell)(&obs[i]);
            path += (x - px).hypot(y - py);
            let (r, c) = (x.round() as i64, y.round() as i64);
            if layout.is_free(r, c) {
                visits[r as usize * cols + c as usize] += 1;
            }
            for (g, goal) in targets.iter().enumerate() {
                touched[i][g] |= (x - goal[0]).hypot(y - goal[1]) <= site.touch;
            }
            obs[i] = step.obs;
        }
    }
    let reachable = layout.reachable_from((
        config.start[0].round() as usize,
        config.start[1].round() as usize,
    ));
    let cells_visited = reachable
        .iter()
        .filter(|&&(r, c)| visits[r * cols + c] > 0)
        .count();
    let target_success: Vec<f64> = (0..targets.len())
        .map(|g| touched.iter().filter(|ep| ep[g]).count() as f64 / n.max(1) as f64)
        .collect();
    let any = (0..targets.len())
        .filter(|&g| touched.iter().any(|ep| ep[g]))
        .count();
    Ok(ArmResult {
        arm,
        episodes: n,
        coverage: cells_visited as f64 / reachable.len() as f64,
        cells_visited,
        cells_reachable: reachable.len(),
        target_goals_touched: any as f64 / targets.len() as f64,
        target_success,
        mean_path_length: path / n as f64,
        visits,
    })
}
