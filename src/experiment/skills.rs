//! The skill-evaluation stage: the three arms of `skill::eval`, their files and summary.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::env::maze::Layout;
use crate::env::{Env, EnvError};
use crate::plot::{PlotError, visitation_map};
use crate::skill::FrozenSkills;
use rand::Rng as _;
use serde::Serialize;
use tch::Tensor;

use crate::env::EnvKind;
use crate::nn::seeding::standard_normal;
use crate::skill::eval::{Arm, ArmResult, SkillEvalConfig, ant_arm, maze_arm};

/// Why the skill evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum SkillEvalError {
    /// The layout or an environment could not be built, or a step failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A visitation map could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The output folder or a file in it could not be created or written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// The three ways of choosing skills (or actions) the evaluation compares.
const ARMS: [Arm; 3] = [Arm::Prior, Arm::StandardNormal, Arm::RandomActions];

fn write(path: PathBuf, text: &str) -> Result<(), SkillEvalError> {
    std::fs::write(&path, text).map_err(|source| SkillEvalError::Io { path, source })
}

/// Runs prior, N(0, I) and random-action rollouts in the point maze (or, for `EnvKind::Ant`,
/// the ant maze) and writes `eval.json`, `eval.md` and one visitation map per arm into `out`.
pub fn evaluate_skills(
    env: EnvKind,
    skills: &FrozenSkills,
    config: &SkillEvalConfig,
    seed: u64,
    out: &Path,
) -> Result<Vec<ArmResult>, SkillEvalError> {
    crate::files::create_dir_all(out).map_err(|source| SkillEvalError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let arms = ARMS
        .into_iter()
        .map(|arm| match env {
            EnvKind::Ant => ant_arm(Some(skills), arm, config, seed),
            EnvKind::Maze | EnvKind::Kitchen => maze_arm(Some(skills), arm, config, seed),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let layout = Layout::named(&config.layout).map_err(EnvError::from)?;
    for a in &arms {
        let name = serde_json::to_value(a.arm).expect("arm serialises");
        let name = name.as_str().expect("arm is a string");
        visitation_map(
            &out.join(format!("visits-{name}")),
            &format!("Cells visited: {name}"),
            &layout,
            &a.visits,
        )?;
    }
    let json = serde_json::to_string_pretty(&arms).expect("results serialise");
    write(out.join("eval.json"), &json)?;
    write(out.join("eval.md"), &eval_markdown(&arms, config))?;
    Ok(arms)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The maze evaluation's `eval.md`: coverage, goals touched and path length per arm, then
/// each arm's success per target task.
pub fn eval_markdown(arms: &[ArmResult], config: &SkillEvalConfig) -> String {
    let mut md = format!(
        "## Skill-space coverage ({} episodes of {} steps from ({}, {}) in {}; target goals {})\n\n| arm | cells visited | coverage | target goals touched | success on the target tasks (mean) | mean path length |\n|---|---|---|---|---|---|\n",
        config.episodes,
        config.horizon,
        config.start[0],
        config.start[1],
        config.layout,
        config.goals
    );
    for a in arms {
        writeln!(
            md,
            "| {:?} | {}/{} | {:.1}% | {:.0}% | {:.3} | {:.1} |",
            a.arm,
            a.cells_visited,
            a.cells_reachable,
            100.0 * a.coverage,
            100.0 * a.target_goals_touched,
            mean(&a.target_success),
            a.mean_path_length
        )
        .expect("String write");
    }
    // The paper's figure is for SiMPL's maze only.
    let paper = if config.layout == "simpl-seed0" {
        ", the paper's ≈0.22"
    } else {
        ""
    };
    write!(md, "\nSuccess per target task (share of episodes that reach the goal within the horizon; the prior's is SPiRL's episode-0 success{paper}):\n\n| arm |").expect("String write");
    let goals = arms.first().map_or(0, |a| a.target_success.len());
    for g in 0..goals {
        write!(md, " {g} |").expect("String write");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(goals));
    md.push('\n');
    for a in arms {
        write!(md, "| {:?} |", a.arm).expect("String write");
        for v in &a.target_success {
            write!(md, " {v:.2} |").expect("String write");
        }
        md.push('\n');
    }
    md.push_str("\n![prior](visits-prior.png) ![N(0, I)](visits-standard-normal.png) ![random](visits-random-actions.png)\n");
    md
}

/// Kitchen arm result: subtasks completed by chance (any order, all seven subtasks count), and
/// on each target task as the task credits them (in its order).
#[derive(Debug, Clone, Serialize)]
pub struct KitchenArmResult {
    /// How the arm chose skills or actions.
    pub arm: Arm,
    /// Episodes run.
    pub episodes: usize,
    /// Mean subtasks completed per episode.
    pub mean_subtasks: f64,
    /// Most subtasks completed in one episode.
    pub max_subtasks: usize,
    /// How often each subtask was completed, over all episodes.
    pub per_subtask: std::collections::BTreeMap<String, usize>,
    /// Per target task (SiMPL's 10), the mean completed subtasks of `episodes` episodes under
    /// the task's ordered crediting: for the prior, SPiRL's episode-0 value (the paper's ≈0.6).
    pub target_subtasks: Vec<f64>,
}

/// The subtasks each of `episodes` episodes of `arm` completed on `task` (streams keyed by
/// `purpose`).
fn arm_episodes(
    skills: &FrozenSkills,
    arm: Arm,
    task: &crate::env::kitchen::KitchenTask,
    config: &crate::env::kitchen::KitchenConfig,
    episodes: usize,
    (seed, purpose): (u64, &str),
) -> Result<Vec<Vec<(&'static str, usize)>>, EnvError> {
    use crate::env::kitchen::{KitchenEnv, kitchen_scene_model};
    let model = kitchen_scene_model(config.scene)?;
    let mut envs = (0..episodes)
        .map(|_| KitchenEnv::with_model(model.clone(), task.clone(), config.clone()))
        .collect::<Result<Vec<_>, _>>()?;
    let seeds: Vec<u64> = (0..episodes as u64)
        .map(|i| crate::rng::stream(seed, purpose, i).random())
        .collect();
    let mut rng = crate::rng::stream(seed, &format!("{purpose}-arm"), arm as u64);
    let z_dim = skills.sizes.z_dim as i64;
    match arm {
        Arm::RandomActions => {
            let mut out = Vec::new();
            for (env, &s) in envs.iter_mut().zip(&seeds) {
                let (_, _) = env.reset(Some(s))?;
                loop {
                    let a: Vec<f64> = (0..9).map(|_| rng.random_range(-1.0..1.0)).collect();
                    if env.step(&a)?.done() {
                        break;
                    }
                }
                out.push(env.completed().to_vec());
            }
            Ok(out)
        }
        _ => {
            let mut select = |s: &Tensor, _: &[usize]| {
                let eps = standard_normal(&[s.size()[0], z_dim], &mut rng, s.device());
                if arm == Arm::Prior {
                    skills.prior(s).sample_with(&eps)
                } else {
                    eps
                }
            };
            crate::rollout::hierarchical_episodes(&mut envs, skills, &seeds, &mut select, None)?;
            Ok(envs.iter().map(|e| e.completed().to_vec()).collect())
        }
    }
}

/// Prior / N(0, I) / random-action rollouts in the MuJoCo kitchen from D4RL's init state: all
/// seven subtasks in any order, then each target task in its order.
pub fn kitchen_arm(
    skills: &FrozenSkills,
    arm: Arm,
    episodes: usize,
    horizon: usize,
    seed: u64,
) -> Result<KitchenArmResult, EnvError> {
    use crate::env::kitchen::{Crediting, KitchenConfig, KitchenTask, Subtask, TaskList};
    let any_order = KitchenConfig {
        crediting: Crediting::AnyOrder,
        horizon,
        ..KitchenConfig::default()
    };
    let all = KitchenTask(Subtask::ALL.to_vec());
    let completed = arm_episodes(
        skills,
        arm,
        &all,
        &any_order,
        episodes,
        (seed, "skill-eval-kitchen"),
    )?;
    let ordered = KitchenConfig {
        crediting: Crediting::Ordered,
        ..any_order
    };
    let target_subtasks = TaskList::Target
        .tasks()
        .iter()
        .enumerate()
        .map(|(t, task)| {
            let done = arm_episodes(
                skills,
                arm,
                task,
                &ordered,
                episodes,
                (seed, &format!("skill-eval-kitchen-target{t}")),
            )?;
            Ok(done.iter().map(Vec::len).sum::<usize>() as f64 / episodes.max(1) as f64)
        })
        .collect::<Result<Vec<f64>, EnvError>>()?;
    let mut per_subtask = std::collections::BTreeMap::new();
    for c in completed.iter().flatten() {
        *per_subtask.entry(c.0.to_string()).or_insert(0) += 1;
    }
    Ok(KitchenArmResult {
        arm,
        episodes,
        mean_subtasks: completed.iter().map(Vec::len).sum::<usize>() as f64
            / episodes.max(1) as f64,
        max_subtasks: completed.iter().map(Vec::len).max().unwrap_or(0),
        per_subtask,
        target_subtasks,
    })
}

/// The kitchen evaluation: each arm's results, and the markdown section written as `eval.md`.
pub struct KitchenEval {
    /// The prior, N(0, I) and random-action arms.
    pub arms: Vec<KitchenArmResult>,
    /// The report section.
    pub markdown: String,
}

/// Runs the three arms in the kitchen and writes `eval-kitchen.json` and `eval.md` into `out`.
pub fn evaluate_kitchen_skills(
    skills: &FrozenSkills,
    episodes: usize,
    horizon: usize,
    seed: u64,
    out: &Path,
) -> Result<KitchenEval, SkillEvalError> {
    crate::files::create_dir_all(out).map_err(|source| SkillEvalError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let arms = ARMS
        .into_iter()
        .map(|arm| kitchen_arm(skills, arm, episodes, horizon, seed))
        .collect::<Result<Vec<_>, _>>()?;
    let mut md = format!(
        "## Skill-space exploration in the kitchen ({episodes} episodes of {horizon} steps from D4RL's init state)\n\n| arm | mean subtasks completed | max | per subtask |\n|---|---|---|---|\n"
    );
    for a in &arms {
        writeln!(
            md,
            "| {:?} | {:.2} | {} | {:?} |",
            a.arm, a.mean_subtasks, a.max_subtasks, a.per_subtask
        )
        .expect("String write");
    }
    md.push_str("\nCompleted subtasks per target task (mean over the episodes; a subtask counts only after the task's earlier ones, as on the target tasks; the prior's is SPiRL's episode-0 value, the paper's ≈0.6):\n\n| arm | mean |");
    let tasks = arms.first().map_or(0, |a| a.target_subtasks.len());
    for t in 0..tasks {
        write!(md, " {t} |").expect("String write");
    }
    md.push_str("\n|---|---|");
    md.push_str(&"---|".repeat(tasks));
    md.push('\n');
    for a in &arms {
        let mean = a.target_subtasks.iter().sum::<f64>() / tasks.max(1) as f64;
        write!(md, "| {:?} | {mean:.2} |", a.arm).expect("String write");
        for v in &a.target_subtasks {
            write!(md, " {v:.2} |").expect("String write");
        }
        md.push('\n');
    }
    write(
        out.join("eval-kitchen.json"),
        &serde_json::to_string_pretty(&arms).expect("serialises"),
    )?;
    write(out.join("eval.md"), &md)?;
    Ok(KitchenEval { arms, markdown: md })
}
