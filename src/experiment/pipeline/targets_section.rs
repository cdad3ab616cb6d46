//! The report's target-task section: the curves at the paper's episodes, the window means and
//! the per-task table, and for the kitchen the per-subtask breakdown.

use std::fmt::Write as _;
use std::path::Path;

use super::PipelineError;
use super::report::paper_numbers;
use crate::env::EnvError;
use crate::env::maze::{Layout, PARTICLE_OFFSET, Start};
use crate::experiment::curves::method_name;
use crate::experiment::subtask_report::kitchen_subtask_section;
use crate::experiment::target::paths::read_paths;
use crate::experiment::target::{EnvKind, Method, TargetError};
use crate::experiment::target_report::{
    TaskLabels, marks_table, per_task_table, window_table, write_curves,
};
use crate::experiment::targets::{Curve, TargetStage, run_dir_name};
use crate::plot::{MazeMark, Series, maze_paths};

/// The target-task section: mean ± standard error at the paper's episodes, the figure, the
/// mean over episodes 20–60 with SiMPL's margin over SPiRL, and the per-task table.
pub(super) fn targets_markdown(
    t: &TargetStage,
    targets_dir: &Path,
    curves: &[Curve],
) -> Result<String, PipelineError> {
    write_curves(targets_dir, curves, t.env)?;
    let goals = t.goal_list()?;
    let kitchen_tasks = match t.env {
        EnvKind::Maze | EnvKind::Ant => Vec::new(),
        EnvKind::Kitchen => t.tasks.kitchen_list().tasks()?,
    };
    let labels: Vec<String> = match &goals {
        Some(goals) => goals.iter().map(|[x, y]| format!("({x}, {y})")).collect(),
        None => kitchen_tasks.iter().map(|k| k.label()).collect(),
    };
    let marks = [0, 20, 30, 60, 100, 200];
    let paper = paper_numbers(t.env);
    let tasks = t.tasks.indices().map_err(TargetError::from)?;
    let runs = tasks.len() * t.seeds.len();
    let score = if t.env.is_maze_like() {
        "success"
    } else {
        "number of completed subtasks"
    };
    let mut md = String::new();
    writeln!(
        md,
        "## Target tasks\n\nTasks {}{}, seeds {:?}, {} episodes each: {runs} runs (tasks × seeds) per method. Each number is the mean over runs of the per-episode {score} (stochastic policy, as the paper logs it) ± its standard error over runs (sample std / √runs){}.\n\n{}\n![curves](targets/curves.png)\n\nThe figure's lines are the means over runs and its bands ± 1 standard deviation across runs (not standard errors), both smoothed over a trailing window of 10 episodes.\n",
        t.tasks,
        if t.env.is_maze_like() {
            format!(" of goal list {}", t.goals)
        } else {
            String::new()
        },
        t.seeds,
        t.episodes,
        match curves.iter().find(|c| c.method == Method::Simpl) {
            Some(c) => format!(
                "; SiMPL's first {} episodes are its conditioning episodes",
                c.conditioning
            ),
            None => String::new(),
        },
        marks_table(curves, &marks, &paper),
    )
    .expect("String write");
    writeln!(
        md,
        "### Mean over episodes 20–60\n\nEach run's mean {score} over its episodes 20–60, then the mean, spread and standard error of those means over the runs.\n\n{}",
        window_table(curves, 20, 60)
    )
    .expect("String write");
    writeln!(
        md,
        "### Per task\n\nMean over seeds of each run's mean {score} over episodes 20–60 (± standard error over seeds when there are several).\n\n{}",
        per_task_table(
            curves,
            20,
            60,
            Some(TaskLabels {
                header: if goals.is_some() {
                    "goal (x, y)"
                } else {
                    "subtasks, in order"
                },
                labels: &labels,
            })
        )
    )
    .expect("String write");
    if t.env == EnvKind::Kitchen {
        md.push_str(&kitchen_subtask_section(curves, &kitchen_tasks, t.episodes));
    }
    if let (Some(&task), Some(&seed)) = (tasks.first(), t.seeds.first()) {
        // The target runs' maze tasks are SiMPL's at the stage's site: its start, the goal,
        // the success radius.
        let mut marks = Vec::new();
        if let Some(&goal) = goals.as_ref().and_then(|g| g.get(task)) {
            let m = t.maze.task(goal);
            if let Start::Point([x, y]) = m.start {
                marks.push(MazeMark::Start(x, y));
            }
            marks.push(MazeMark::Goal {
                at: (goal[0], goal[1]),
                radius: m.success_radius,
            });
        }
        if t.env.is_maze_like() {
            let layout =
                Layout::named(&t.maze.layout).map_err(|e| TargetError::from(EnvError::from(e)))?;
            md.push_str(&paths_section(
                targets_dir,
                curves,
                (task, seed),
                &labels,
                (&layout, &marks),
            )?);
        }
    }
    Ok(md)
}

/// The paper's qualitative figure: each method's paths on the first task and seed at the
/// recorded episodes (`target::paths`), drawn over the maze; empty without recorded paths.
fn paths_section(
    targets_dir: &Path,
    curves: &[Curve],
    (task, seed): (usize, u64),
    labels: &[String],
    (layout, marks): (&Layout, &[MazeMark]),
) -> Result<String, PipelineError> {
    let mut md = String::new();
    for c in curves {
        let dir = targets_dir.join(run_dir_name(c.method, task, seed));
        let recorded = read_paths(&dir).map_err(TargetError::from)?;
        if recorded.is_empty() {
            continue;
        }
        let series: Vec<Series> = recorded
            .into_iter()
            .map(|(episode, points)| Series {
                name: format!("episode {episode}"),
                points,
            })
            .collect();
        let name = method_name(c.method);
        let stem = format!("paths-{}", format!("{:?}", c.method).to_lowercase());
        let goal = labels
            .get(task)
            .map_or(String::new(), |l| format!(", goal {l}"));
        maze_paths(
            &targets_dir.join(&stem),
            &format!("{name} on task {task}{goal}, seed {seed}"),
            layout,
            1.0 - PARTICLE_OFFSET[0],
            &series,
            marks,
        )
        .map_err(TargetError::from)?;
        writeln!(md, "![{name}'s paths](targets/{stem}.png)").expect("String write");
    }
    if md.is_empty() {
        return Ok(md);
    }
    Ok(format!(
        "### Paths on task {task}, seed {seed}\n\nThe paper's qualitative figure: the states each method's run visited on the recorded episodes (0, 20, 100 and the last), over the maze's walls, with the task's start (black) and its goal's success disk (green).\n\n{md}\n"
    ))
}
