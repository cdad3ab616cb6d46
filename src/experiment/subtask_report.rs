//! Which kitchen subtasks the target runs complete: per subtask (which ones the agent learns)
//! and per position in its task (how far along the task it gets), by blocks of episodes, so the
//! report shows the order in which they are learned.

use std::fmt::Write as _;

use super::curves::{Curve, method_name};
use super::target::Method;
use crate::env::kitchen::{KitchenTask, Subtask};

/// Episode blocks of the tables: SiMPL's conditioning episodes (if any), then the rest in up
/// to three blocks of equal length.
pub fn episode_blocks(episodes: usize, conditioning: usize) -> Vec<(usize, usize)> {
    if episodes == 0 {
        return Vec::new();
    }
    let mut blocks = Vec::new();
    let start = if conditioning > 0 && conditioning < episodes {
        blocks.push((0, conditioning - 1));
        conditioning
    } else {
        0
    };
    let rest = episodes - start;
    let n = rest.min(3);
    for i in 0..n {
        let a = start + rest * i / n;
        let b = start + rest * (i + 1) / n - 1;
        blocks.push((a, b));
    }
    blocks
}

/// The share of `(run, episode)` cells in `block` for which `hit` holds, over the runs `keep`
/// accepts; None when no run is kept or none reached the block.
fn share(
    curve: &Curve,
    (first, last): (usize, usize),
    keep: impl Fn(usize) -> bool,
    hit: impl Fn(usize, &[&str]) -> bool,
) -> Option<f64> {
    let (mut hits, mut cells) = (0usize, 0usize);
    for run in curve.runs.iter().filter(|r| keep(r.task)) {
        for episode in run.completed.iter().take(last + 1).skip(first) {
            let names: Vec<&str> = episode.split('+').filter(|n| !n.is_empty()).collect();
            cells += 1;
            hits += usize::from(hit(run.task, &names));
        }
    }
    (cells > 0).then(|| hits as f64 / cells as f64)
}

fn header(curves: &[Curve], blocks: &[(usize, usize)], first: &str) -> String {
    let mut md = format!("| {first} |");
    for c in curves {
        for (a, b) in blocks {
            write!(md, " {} ep {a}–{b} |", method_name(c.method)).expect("String write");
        }
    }
    md.push_str("\n|---|---|");
    md.push_str(&"---|".repeat(curves.len() * blocks.len()));
    md.push('\n');
    md
}

fn cell(v: Option<f64>) -> String {
    v.map_or_else(|| " – |".to_string(), |v| format!(" {v:.2} |"))
}

/// Per subtask, the share of episodes that completed it, over the runs whose task contains it
/// (the second column: in how many of the run tasks), per method and episode block.
pub fn per_subtask_table(
    curves: &[Curve],
    tasks: &[KitchenTask],
    blocks: &[(usize, usize)],
) -> String {
    let run_tasks: Vec<usize> = {
        let mut t: Vec<usize> = curves
            .iter()
            .flat_map(|c| c.runs.iter().map(|r| r.task))
            .collect();
        t.sort_unstable();
        t.dedup();
        t
    };
    let contains = |task: usize, s: Subtask| tasks.get(task).is_some_and(|t| t.0.contains(&s));
    let mut md = header(curves, blocks, "subtask | in tasks");
    for s in Subtask::ALL {
        let n = run_tasks.iter().filter(|&&t| contains(t, s)).count();
        if n == 0 {
            continue;
        }
        write!(md, "| {} | {n} |", s.name()).expect("String write");
        for c in curves {
            for &block in blocks {
                let v = share(
                    c,
                    block,
                    |t| contains(t, s),
                    |_, names| names.contains(&s.name()),
                );
                md.push_str(&cell(v));
            }
        }
        md.push('\n');
    }
    md
}

/// Per position k in the task (its first, second, … subtask), the share of episodes that
/// completed the task's k-th subtask, per method and episode block.
pub fn by_position_table(
    curves: &[Curve],
    tasks: &[KitchenTask],
    blocks: &[(usize, usize)],
) -> String {
    let longest = tasks.iter().map(|t| t.0.len()).max().unwrap_or(0);
    let mut md = header(curves, blocks, "subtask of the task | runs (task × seed)");
    for k in 0..longest {
        // The (task, seed) runs of any method whose task has a k-th subtask.
        let mut jobs: Vec<(usize, u64)> = curves
            .iter()
            .flat_map(|c| c.runs.iter())
            .filter(|r| tasks.get(r.task).is_some_and(|t| t.0.len() > k))
            .map(|r| (r.task, r.seed))
            .collect();
        jobs.sort_unstable();
        jobs.dedup();
        let runs = jobs.len();
        write!(md, "| {} | {runs} |", ordinal(k + 1)).expect("String write");
        for c in curves {
            for &block in blocks {
                let v = share(
                    c,
                    block,
                    |t| tasks.get(t).is_some_and(|t| t.0.len() > k),
                    |t, names| names.contains(&tasks[t].0[k].name()),
                );
                md.push_str(&cell(v));
            }
        }
        md.push('\n');
    }
    md
}

/// The report's "Per subtask" section: both tables over SiMPL's conditioning block and thirds
/// of the remaining `episodes`.
pub fn kitchen_subtask_section(curves: &[Curve], tasks: &[KitchenTask], episodes: usize) -> String {
    let conditioning = curves
        .iter()
        .find(|c| c.method == Method::Simpl)
        .map_or(0, |c| c.conditioning);
    let blocks = episode_blocks(episodes, conditioning);
    format!(
        "### Per subtask\n\nWhich subtasks the runs complete, and in which order they learn them: per subtask, the share of episodes that completed it, over the runs whose task holds it (`in tasks`: how many of the run tasks do), by blocks of episodes. A subtask counts only while every earlier subtask of the task is done (SiMPL's crediting: one already in place when the earlier ones finish is credited at the same step, so the order is that of crediting, not of the arm's work). SiMPL's first block is its conditioning episodes, under e ~ p(e).\n\n{}\nBy position in the task: the share of episodes that completed the task's first, second, third and fourth subtask.\n\n{}\n",
        per_subtask_table(curves, tasks, &blocks),
        by_position_table(curves, tasks, &blocks)
    )
}

fn ordinal(k: usize) -> String {
    match k {
        1 => "1st".into(),
        2 => "2nd".into(),
        3 => "3rd".into(),
        k => format!("{k}th"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::curves::RunScores;

    fn run(task: usize, completed: &[&str]) -> RunScores {
        RunScores {
            task,
            seed: 0,
            scores: completed
                .iter()
                .map(|c| c.split('+').filter(|n| !n.is_empty()).count() as f64)
                .collect(),
            completed: completed.iter().map(|c| c.to_string()).collect(),
        }
    }

    #[test]
    fn blocks_split_off_the_conditioning_episodes_then_thirds() {
        assert_eq!(
            episode_blocks(61, 20),
            vec![(0, 19), (20, 32), (33, 46), (47, 60)]
        );
        assert_eq!(episode_blocks(60, 0), vec![(0, 19), (20, 39), (40, 59)]);
        assert_eq!(episode_blocks(2, 0), vec![(0, 0), (1, 1)]);
        assert!(episode_blocks(0, 20).is_empty());
    }

    #[test]
    fn rates_count_the_runs_whose_task_holds_the_subtask() {
        use Subtask::*;
        let tasks = vec![
            KitchenTask(vec![Microwave, Kettle, BottomBurner, LightSwitch]),
            KitchenTask(vec![Kettle, TopBurner, SlideCabinet, HingeCabinet]),
        ];
        let simpl = Curve {
            method: Method::Simpl,
            conditioning: 0,
            runs: vec![
                // Task 0: microwave in both episodes, the kettle in the second.
                run(0, &["microwave", "microwave+kettle"]),
                // Task 1: nothing, then the kettle.
                run(1, &["", "kettle"]),
            ],
        };
        let blocks = [(0, 0), (1, 1)];
        let md = per_subtask_table(std::slice::from_ref(&simpl), &tasks, &blocks);
        assert!(md.contains("| microwave | 1 | 1.00 | 1.00 |"), "{md}");
        // The kettle is in both tasks: 0 of 2 episodes in block 0, 2 of 2 in block 1.
        assert!(md.contains("| kettle | 2 | 0.00 | 1.00 |"), "{md}");
        assert!(md.contains("| light switch | 1 | 0.00 | 0.00 |"), "{md}");
        assert!(md.contains("| hinge cabinet | 1 | 0.00 | 0.00 |"), "{md}");
        assert!(md.contains("SiMPL ep 0–0 | SiMPL ep 1–1 |"), "{md}");
        let md = by_position_table(std::slice::from_ref(&simpl), &tasks, &blocks);
        // 1st subtask: task 0 (microwave) yes, yes; task 1 (kettle) no, yes.
        assert!(md.contains("| 1st | 2 | 0.50 | 1.00 |"), "{md}");
        assert!(md.contains("runs (task × seed)"), "{md}");
        // 2nd: task 0's kettle in episode 1 only; task 1's top burner never.
        assert!(md.contains("| 2nd | 2 | 0.00 | 0.50 |"), "{md}");
        assert!(md.contains("| 4th | 2 | 0.00 | 0.00 |"), "{md}");
        // Runs that never reached a block show a dash.
        let md = per_subtask_table(&[simpl], &tasks, &[(5, 9)]);
        assert!(md.contains("| microwave | 1 | – |"), "{md}");
    }
}
