//! `simpl eval`: trained artefacts' zero-shot numbers on a task list, without fine-tuning.
//! For each (task, seed): SiMPL's conditioning episodes under e ~ p(e), e* = E[q(e | their
//! transitions)], then evaluation episodes with e* frozen ([`zero_shot`]). The first
//! evaluation episode of each run is the fine-tuning run's episode 20 itself (same streams),
//! so the table's "episode 20" column is the report's; the mean over all evaluation
//! episodes estimates the same quantity with less noise.

use rayon::prelude::*;
use serde::Serialize;
use tch::Device;

use super::artefacts::{ArtefactError, TrainedArtefacts};
use super::curves::mean_std_se;
use super::target::{EnvKind, TargetError, zero_shot};
use super::targets::TargetStage;
use super::task_lists::TargetTasks;
use crate::env::EnvError;
use crate::env::kitchen::KitchenTaskSet;
use crate::env::maze::GoalSet;

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The artefacts cannot be opened or lack the meta-trained networks.
    #[error(transparent)]
    Artefacts(#[from] ArtefactError),
    /// A run failed, or the task list cannot be used.
    #[error(transparent)]
    Target(#[from] TargetError),
    /// The worker threads could not start.
    #[error("cannot start the evaluation's threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
}

/// Which tasks and seeds to evaluate instead of the preset's own target tasks.
#[derive(Debug, Clone, Default)]
pub struct TaskChoice {
    /// A maze goal list: every goal of it is a task.
    pub goals: Option<GoalSet>,
    /// A kitchen task list: every task of it.
    pub kitchen_tasks: Option<KitchenTaskSet>,
    /// Only this task of the list.
    pub task: Option<usize>,
    /// These seeds instead of the preset's.
    pub seeds: Option<Vec<u64>>,
}

/// The preset's target stage pointed at the chosen tasks and seeds: a new goal or task list
/// brings all its tasks (or `task` alone); otherwise the preset's own tasks.
pub fn retarget(stage: &TargetStage, choice: &TaskChoice) -> Result<TargetStage, TargetError> {
    let mut out = stage.clone();
    if let Some(goals) = &choice.goals {
        if !stage.env.is_maze_like() {
            return Err(TargetError::Config(format!(
                "goals {goals}: a goal list applies to the maze, not the kitchen (use a task list)"
            )));
        }
        out.goals = goals.clone();
        out.tasks = TargetTasks::Indices((0..goals.goals()?.len()).collect());
    }
    if let Some(list) = &choice.kitchen_tasks {
        if stage.env != EnvKind::Kitchen {
            return Err(TargetError::Config(format!(
                "tasks {list}: a task list applies to the kitchen, not the maze (use a goal list)"
            )));
        }
        out.tasks = TargetTasks::Every(list.clone());
    }
    if let Some(task) = choice.task {
        let n = match (&out.tasks, out.env) {
            (TargetTasks::Indices(_), EnvKind::Maze | EnvKind::Ant) => out.goals.goals()?.len(),
            (TargetTasks::Indices(_), EnvKind::Kitchen) => KitchenTaskSet::TARGET
                .tasks()
                .map_err(EnvError::from)?
                .len(),
            (TargetTasks::Every(list), _) => list.tasks().map_err(EnvError::from)?.len(),
        };
        if task >= n {
            return Err(TargetError::Config(format!(
                "task {task} does not exist: the list has {n} tasks (0-{})",
                n.saturating_sub(1)
            )));
        }
        out.tasks = match out.tasks {
            TargetTasks::Every(list) if list != KitchenTaskSet::TARGET => {
                return Err(TargetError::Config(format!(
                    "task {task} of {list}: a kitchen task list runs every task of it; for one task, give a list of that task alone"
                )));
            }
            _ => TargetTasks::Indices(vec![task]),
        };
    }
    if let Some(seeds) = &choice.seeds {
        out.seeds = seeds.clone();
    }
    Ok(out)
}

/// One (task, seed) of a zero-shot evaluation.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct EvalRow {
    /// Index into the task list.
    pub task: usize,
    /// The run's seed.
    pub seed: u64,
    /// The conditioning episodes' mean score (success, or subtasks in the kitchen).
    pub conditioning_score: f64,
    /// Whether any conditioning episode was rewarded (else e* comes from a reward-free context).
    pub context_rewarded: bool,
    /// The first evaluation episode's score: the fine-tuning run's episode 20.
    pub first_score: f64,
    /// The mean score over the evaluation episodes.
    pub score: f64,
    /// Evaluation episodes.
    pub episodes: usize,
}

/// Evaluates every (task, seed) of `stage` zero-shot with `episodes` evaluation episodes each,
/// in parallel on `stage.threads` workers (the results do not depend on them).
pub fn evaluate_zero_shot(
    artefacts: &TrainedArtefacts,
    stage: &TargetStage,
    episodes: usize,
    device: Device,
) -> Result<Vec<EvalRow>, EvalError> {
    artefacts.meta()?;
    let jobs: Vec<(usize, u64)> = stage
        .tasks
        .indices()
        .map_err(TargetError::from)?
        .into_iter()
        .flat_map(|t| stage.seeds.iter().map(move |&s| (t, s)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(stage.threads)
        .build()?;
    let env = stage.env;
    let rows = pool.install(|| {
        jobs.par_iter()
            .map(|&(task, seed)| {
                let config = stage.config(super::target::Method::Simpl, task, seed)?;
                let z = zero_shot(&config, artefacts.for_target(), device, episodes)?;
                let s = |r: &super::target::EpisodeRow| super::targets::score(r, env);
                let mean = |rows: &[super::target::EpisodeRow]| {
                    rows.iter().map(s).sum::<f64>() / rows.len().max(1) as f64
                };
                Ok(EvalRow {
                    task,
                    seed,
                    conditioning_score: mean(&z.conditioning),
                    context_rewarded: z.conditioning.iter().any(|r| r.ret > 0.0),
                    first_score: z.evaluation.first().map_or(f64::NAN, s),
                    score: mean(&z.evaluation),
                    episodes: z.evaluation.len(),
                })
            })
            .collect::<Result<Vec<_>, TargetError>>()
    })?;
    Ok(rows)
}

/// The evaluation as markdown: overall mean ± standard error over the runs, then per task
/// (mean over its seeds).
pub fn eval_markdown(
    rows: &[EvalRow],
    env: EnvKind,
    goals: Option<&[[f64; 2]]>,
    conditioning: usize,
) -> String {
    let what = match env {
        EnvKind::Maze | EnvKind::Ant => "success",
        EnvKind::Kitchen => "completed subtasks",
    };
    let col = |f: fn(&EvalRow) -> f64| -> Vec<f64> { rows.iter().map(f).collect() };
    let fmt = |v: &[f64]| {
        let (m, _, se) = mean_std_se(v);
        if se.is_nan() {
            format!("{m:.3}")
        } else {
            format!("{m:.3} ± {se:.3}")
        }
    };
    let mut out = format!(
        "# Zero-shot evaluation\n\n{} runs (tasks × seeds), {} evaluation episodes each, {what} as mean ± standard error over the runs; the conditioning context held a reward in {} of them.\n\n| | {what} |\n|---|---|\n| conditioning episodes (e ~ p(e)) | {} |\n| episode {conditioning} (the first with e*) | {} |\n| mean over the evaluation episodes | {} |\n\n",
        rows.len(),
        rows.first().map_or(0, |r| r.episodes),
        rows.iter().filter(|r| r.context_rewarded).count(),
        fmt(&col(|r| r.conditioning_score)),
        fmt(&col(|r| r.first_score)),
        fmt(&col(|r| r.score)),
    );
    out.push_str(&format!(
        "## Per task (mean over seeds)\n\n| task | goal | seeds | conditioning | episode {conditioning} | evaluation |\n|---|---|---|---|---|---|\n"
    ));
    let mut tasks: Vec<usize> = rows.iter().map(|r| r.task).collect();
    tasks.dedup();
    for task in tasks {
        let of: Vec<&EvalRow> = rows.iter().filter(|r| r.task == task).collect();
        let mean = |f: fn(&EvalRow) -> f64| of.iter().map(|r| f(r)).sum::<f64>() / of.len() as f64;
        let goal = goals
            .and_then(|g| g.get(task))
            .map_or("–".to_string(), |g| format!("({}, {})", g[0], g[1]));
        out.push_str(&format!(
            "| {task} | {goal} | {} | {:.2} | {:.2} | {:.2} |\n",
            of.len(),
            mean(|r| r.conditioning_score),
            mean(|r| r.first_score),
            mean(|r| r.score),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn maze_stage() -> TargetStage {
        TargetStage {
            seeds: vec![0, 1, 2],
            ..TargetStage::default()
        }
    }

    #[test]
    fn a_goal_list_brings_all_its_goals_and_a_task_picks_one() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mine.csv");
        std::fs::write(&path, "x,y\n12,7\n1,19\n10,13\n").unwrap();
        let goals = GoalSet::File(path);
        let all = retarget(
            &maze_stage(),
            &TaskChoice {
                goals: Some(goals.clone()),
                seeds: Some(vec![4]),
                ..TaskChoice::default()
            },
        )
        .unwrap();
        assert_eq!(all.tasks, TargetTasks::Indices(vec![0, 1, 2]));
        assert_eq!(all.seeds, vec![4]);
        let one = TaskChoice {
            goals: Some(goals.clone()),
            task: Some(2),
            ..TaskChoice::default()
        };
        assert_eq!(
            retarget(&maze_stage(), &one).unwrap().tasks,
            TargetTasks::Indices(vec![2])
        );
        let beyond = TaskChoice {
            task: Some(3),
            ..one
        };
        let e = retarget(&maze_stage(), &beyond).unwrap_err().to_string();
        assert!(e.contains("task 3") && e.contains("3 tasks"), "{e}");
        // The preset's own list when none is given.
        let same = retarget(&maze_stage(), &TaskChoice::default()).unwrap();
        assert_eq!(same, maze_stage());
        let kitchen = TaskChoice {
            kitchen_tasks: Some(KitchenTaskSet::TARGET),
            ..TaskChoice::default()
        };
        let e = retarget(&maze_stage(), &kitchen).unwrap_err().to_string();
        assert!(e.contains("kitchen"), "{e}");
    }

    #[test]
    fn the_table_gives_each_task_and_the_mean_with_its_standard_error() {
        let row = |task, seed, first: f64, score: f64| EvalRow {
            task,
            seed,
            conditioning_score: 0.1,
            context_rewarded: task == 0,
            first_score: first,
            score,
            episodes: 10,
        };
        let rows = [
            row(0, 0, 1.0, 0.9),
            row(0, 1, 1.0, 0.7),
            row(1, 0, 0.0, 0.1),
            row(1, 1, 0.0, 0.3),
        ];
        let md = eval_markdown(&rows, EnvKind::Maze, Some(&[[12.0, 7.0], [1.0, 19.0]]), 20);
        assert!(
            md.contains("| episode 20 (the first with e*) | 0.500 ± 0.289 |"),
            "{md}"
        );
        assert!(
            md.contains("| mean over the evaluation episodes | 0.500 ± 0.183 |"),
            "{md}"
        );
        assert!(
            md.contains("| 1 | (1, 19) | 2 | 0.10 | 0.00 | 0.20 |"),
            "{md}"
        );
        assert!(md.contains("held a reward in 2 of them"), "{md}");
    }
}
