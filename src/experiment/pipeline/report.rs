//! The report's phase-2 and wall-clock sections, written from what the stages returned.

use std::fmt::Write as _;

use crate::baselines::PearlMetaReport;
use crate::experiment::target::{EnvKind, Method};
use crate::experiment::target_report::{
    PAPER_KITCHEN_MTRL, PAPER_KITCHEN_PEARL, PAPER_KITCHEN_PEARL_FT, PAPER_KITCHEN_SAC,
    PAPER_KITCHEN_SIMPL, PAPER_KITCHEN_SPIRL, PAPER_MAZE_MTRL, PAPER_MAZE_PEARL,
    PAPER_MAZE_PEARL_FT, PAPER_MAZE_SAC, PAPER_MAZE_SIMPL, PAPER_MAZE_SPIRL,
};
use crate::experiment::timing::{HEARTBEAT, StageTiming};
use crate::meta::{MetaConfig, MetaReport, MetaRow};
use crate::skill::{BcConfig, BcReport, BcRow, Split};

/// The rows of the diagnostics table: epochs 0, 10, 60 and the last one, as far as they ran.
fn diagnostic_rows(rows: &[MetaRow]) -> Vec<&MetaRow> {
    let mut picked: Vec<&MetaRow> = [0, 10, 60]
        .iter()
        .filter_map(|&e| rows.iter().find(|r| r.epoch == e))
        .collect();
    if let Some(last) = rows.last()
        && !picked.iter().any(|r| r.epoch == last.epoch)
    {
        picked.push(last);
    }
    picked
}

/// The mean squared action error behind a unit-variance Gaussian NLL per action dimension
/// (NLL = ½·MSE + ½·log 2π, SPiRL's reconstruction loss).
pub(super) fn reconstruction_mse(nll: f64) -> f64 {
    2.0 * (nll - 0.5 * (2.0 * std::f64::consts::PI).ln())
}

/// The phase-2 section of the report: success and returns over the epochs, the diagnostics
/// table, the plots.
pub(super) fn meta_markdown(r: &MetaReport, config: &MetaConfig, timing: &StageTiming) -> String {
    let mut md = String::from("## Meta-training (phase 2)\n\n");
    let (Some(first), Some(last)) = (r.rows.first(), r.rows.last()) else {
        md.push_str("No epochs ran.\n");
        return md;
    };
    let window = |rows: &[MetaRow], f: fn(&MetaRow) -> f64| {
        rows.iter().map(f).sum::<f64>() / rows.len().max(1) as f64
    };
    let k = (r.rows.len() / 10).max(1);
    let (head, tail) = (&r.rows[..k], &r.rows[r.rows.len() - k..]);
    let score = Score::of(config.env);
    writeln!(
        md,
        "{} training tasks ({}), {} epochs after {} warm-up episodes; the stage took {:.0} s over {} invocation(s){}. {} over the first {k} epochs → the last {k} (mean over tasks): prior-embedding episodes {:.2} → {:.2}, posterior-embedding episodes {:.2} → {:.2}{}.\n",
        config_tasks(config),
        match config.env {
            EnvKind::Maze | EnvKind::Ant => format!("goals {}", config.goals),
            EnvKind::Kitchen => format!("tasks {}", config.tasks),
        },
        r.rows.len(),
        r.warmup_episodes,
        timing.seconds,
        timing.invocations,
        r.resumed_from.map_or(String::new(), |e| format!(" (resumed at epoch {e})")),
        score.title,
        window(head, score.prior),
        window(tail, score.prior),
        window(head, score.post),
        window(tail, score.post),
        match config.env {
            EnvKind::Maze | EnvKind::Ant => format!(
                "; posterior return {:.2} → {:.2}",
                first.post_return, last.post_return
            ),
            EnvKind::Kitchen => String::new(),
        },
    )
    .expect("String write");
    write!(
        md,
        "Diagnostics (means over each epoch's updates): {} of the episodes under e ~ p(e) and under e ~ q(e | c); mean |Q|; KL(π ‖ p) on the prior-context and posterior-context tasks; the four KL coefficients (encoder prior, encoder posterior (mean), policy prior, policy posterior); the share of posterior contexts without any reward; KL(q(e | c) ‖ p(e)) on posterior contexts and the spread of E[q(e | c)] across them (0: the encoder answers every context alike).\n\n| epoch | {} prior / posterior | mean \\|Q\\| | KL(π ‖ p) prior / posterior ctx | enc prior coef | enc post coef | policy prior coef | policy post coef | reward-free posterior contexts | KL(q ‖ p) posterior ctx | spread of E[q] |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        score.noun, score.noun
    )
    .expect("String write");
    for row in diagnostic_rows(&r.rows) {
        let s = &row.stats;
        let c = row.coefficients.to_array();
        writeln!(
            md,
            "| {} | {:.2} / {:.2} | {:.3} | {:.3} / {:.3} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.1} % | {:.2} | {:.3} |",
            row.epoch,
            (score.prior)(row),
            (score.post)(row),
            s.q_abs,
            s.policy_prior_kl,
            s.policy_post_kl,
            c[0],
            c[1],
            c[2],
            c[3],
            100.0 * s.post_empty,
            s.enc_post_kl,
            s.enc_spread
        )
        .expect("String write");
    }
    md.push_str(&success_blocks(&r.rows, &score));
    md.push_str(
        "\n![success](meta/success.png) ![diagnostics](meta/diagnostics.png)\n\n![returns](meta/returns.png) ![coefficients](meta/coefficients.png)\n\n",
    );
    md
}

/// What a meta-training episode scores: success in the maze, completed subtasks (the return)
/// in the kitchen, for the prior- and posterior-embedding episodes and on the informed tasks.
struct Score {
    title: &'static str,
    noun: &'static str,
    prior: fn(&MetaRow) -> f64,
    post: fn(&MetaRow) -> f64,
    informed_post: fn(&MetaRow) -> f64,
    informed_prior: fn(&MetaRow) -> f64,
}

impl Score {
    fn of(env: EnvKind) -> Score {
        match env {
            EnvKind::Maze | EnvKind::Ant => Score {
                title: "Success",
                noun: "success",
                prior: |r| r.prior_success,
                post: |r| r.post_success,
                informed_post: |r| r.informed_success,
                informed_prior: |r| r.informed_prior_success,
            },
            EnvKind::Kitchen => Score {
                title: "Completed subtasks",
                noun: "completed subtasks",
                prior: |r| r.prior_return,
                post: |r| r.post_return,
                informed_post: |r| r.informed_return,
                informed_prior: |r| r.informed_prior_return,
            },
        }
    }
}

/// Scores by blocks of epochs (one epoch's episodes are too few to read): the prior and
/// posterior episodes, and on the tasks whose posterior context held a reward, the posterior
/// beside the same tasks' prior episodes.
fn success_blocks(rows: &[MetaRow], score: &Score) -> String {
    let block = (rows.len() / 12).max(10);
    let mut md = format!(
        "\n{} by blocks of {block} epochs (mean over the block's episodes; the informed tasks are those whose posterior context held a reward):\n\n| epochs | prior | posterior | informed: posterior / prior | informed share |\n|---|---|---|---|---|\n",
        score.title
    );
    for chunk in rows.chunks(block) {
        let n = chunk.len() as f64;
        let mean = |f: fn(&MetaRow) -> f64| chunk.iter().map(f).sum::<f64>() / n;
        // Informed scores weighted by each epoch's informed share (NaN epochs had none).
        let measured = |r: &&MetaRow| !(score.informed_post)(r).is_nan();
        let weight: f64 = chunk
            .iter()
            .filter(measured)
            .map(|r| r.informed_share)
            .sum();
        let weighted = |f: fn(&MetaRow) -> f64| {
            chunk
                .iter()
                .filter(measured)
                .map(|r| r.informed_share * f(r))
                .sum::<f64>()
                / weight
        };
        let informed = if weight > 0.0 {
            format!(
                "{:.3} / {:.3}",
                weighted(score.informed_post),
                weighted(score.informed_prior)
            )
        } else {
            "—".to_string()
        };
        writeln!(
            md,
            "| {}–{} | {:.3} | {:.3} | {} | {:.2} |",
            chunk[0].epoch,
            chunk[chunk.len() - 1].epoch,
            mean(score.prior),
            mean(score.post),
            informed,
            mean(|r| r.informed_share)
        )
        .expect("String write");
    }
    md
}

fn config_tasks(config: &MetaConfig) -> usize {
    match config.env {
        // The preset's validation read the list; a file changed since shows as 0 tasks here
        // and fails the stage itself.
        EnvKind::Maze | EnvKind::Ant => config.goals.goals().map_or(0, |g| g.len()),
        EnvKind::Kitchen => config.tasks.tasks().map_or(0, |t| t.len()),
    }
}

/// The paper's curves for the table (docs/reference.md §D, read off the published figures).
pub(super) fn paper_numbers(env: EnvKind) -> [(Method, &'static [(usize, f64)]); 6] {
    match env {
        EnvKind::Maze => [
            (Method::Simpl, PAPER_MAZE_SIMPL),
            (Method::Spirl, PAPER_MAZE_SPIRL),
            (Method::Mtrl, PAPER_MAZE_MTRL),
            (Method::PearlFt, PAPER_MAZE_PEARL_FT),
            (Method::Pearl, PAPER_MAZE_PEARL),
            (Method::Sac, PAPER_MAZE_SAC),
        ],
        // The paper has no ant maze.
        EnvKind::Ant => [
            (Method::Simpl, &[]),
            (Method::Spirl, &[]),
            (Method::Mtrl, &[]),
            (Method::PearlFt, &[]),
            (Method::Pearl, &[]),
            (Method::Sac, &[]),
        ],
        EnvKind::Kitchen => [
            (Method::Simpl, PAPER_KITCHEN_SIMPL),
            (Method::Spirl, PAPER_KITCHEN_SPIRL),
            (Method::Mtrl, PAPER_KITCHEN_MTRL),
            (Method::PearlFt, PAPER_KITCHEN_PEARL_FT),
            (Method::Pearl, PAPER_KITCHEN_PEARL),
            (Method::Sac, PAPER_KITCHEN_SAC),
        ],
    }
}

/// One row of the report's wall-clock table.
pub(super) struct TimingRow {
    pub(super) label: String,
    pub(super) timing: StageTiming,
    /// Counted in the run's sum (false for the two stages inside an overlapped pair, whose
    /// pair row counts instead).
    pub(super) in_sum: bool,
}

/// The wall-clock table: per stage this invocation's seconds and the total over every
/// invocation that worked on it.
pub(super) fn timing_markdown(rows: &[TimingRow], whole: &StageTiming) -> String {
    let mut md = String::from(
        "## Wall-clock time\n\n| stage | this invocation (s) | total over invocations (s) | invocations | CPU (s) | cores busy |\n|---|---|---|---|---|---|\n",
    );
    let cpu = |t: &StageTiming| match t.utilisation() {
        Some(u) => format!("{:.0} | {u:.2}", t.cpu_seconds),
        None => "– | –".into(),
    };
    for r in rows {
        writeln!(
            md,
            "| {} | {:.0} | {:.0} | {} | {} |",
            r.label,
            r.timing.last_seconds,
            r.timing.seconds,
            r.timing.invocations,
            cpu(&r.timing)
        )
        .expect("String write");
    }
    let sum: f64 = rows
        .iter()
        .filter(|r| r.in_sum)
        .map(|r| r.timing.seconds)
        .sum();
    writeln!(
        md,
        "| sum of the stages | | {sum:.0} | | | |\n| `simpl run` as a whole | {:.0} | {:.0} | {} | {} |\n\nTotals add up every invocation that worked on a stage, including ones that were killed (each running stage records its time every {} s in its `timing.json`). Stages run side by side count once in the sum, by their overlapped wall clock. Cores busy is the process's CPU seconds (every thread, user and system) over the wall seconds of the invocations that measured them (records from before CPU time was kept have none); stages side by side share the process, so only their pair's row has it.",
        whole.last_seconds,
        whole.seconds,
        whole.invocations,
        cpu(whole),
        HEARTBEAT.as_secs()
    )
    .expect("String write");
    md
}

/// The rows a training log's table shows of `n`: the first, the 11th, the middle one and the
/// last (those that exist, each once).
pub(super) fn shown_rows(n: usize) -> Vec<usize> {
    let mut shown: Vec<usize> = [0, 10, n / 2, n.saturating_sub(1)]
        .into_iter()
        .filter(|&e| e < n)
        .collect();
    shown.sort_unstable();
    shown.dedup();
    shown
}

/// The report's section on PEARL's meta-training: returns and success under the prior and
/// the posterior z, the encoder's spread across tasks, α, at a few epochs.
pub(super) fn pearl_meta_markdown(r: &PearlMetaReport) -> String {
    let mut s = String::from(
        "## PEARL meta-training\n\nFlat actions, no offline data, on SiMPL's training tasks (metrics in `pearl/metrics.csv`).\n\n| epoch | prior return | posterior return | prior success | posterior success | contexts with a reward | z spread across tasks | KL(q ‖ p) | α | mean Q |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let n = r.rows.len();
    for e in shown_rows(n) {
        let row = &r.rows[e];
        s.push_str(&format!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.4} | {:.3} | {:.4} | {:.2} |\n",
            row.epoch,
            row.prior_return,
            row.post_return,
            row.prior_success,
            row.post_success,
            row.informed_share,
            row.z_spread,
            row.stats.kl,
            row.stats.alpha,
            row.stats.q
        ));
    }
    s.push_str(&format!(
        "\n{} epochs{} (the wall clock is in the timing table below).\n\n![returns](pearl/returns.png)\n\n",
        n,
        r.resumed_from
            .map_or(String::new(), |e| format!(" (resumed at epoch {e})")),
    ));
    s
}

/// The report's section on the BC policy: validation NLL and action error, first and last.
pub(super) fn bc_markdown(r: &BcReport, config: &BcConfig) -> String {
    let val: Vec<&BcRow> = r
        .rows
        .iter()
        .filter(|row| row.split == Split::Validation)
        .collect();
    let (first, last) = (val.first(), val.last());
    format!(
        "## Behaviour-cloning policy (BC+PEARL's prior)\n\n{} steps at batch {}{}: validation −log p(a | s) {:.3} → {:.3}, mean squared action error {:.4} → {:.4}, smallest σ of the policy on the validation states {:.4} (BC+PEARL's residual policy has a floor of 0.001; metrics in `bc/metrics.csv`).\n\n![nll](bc/nll.png)\n\n",
        config.steps,
        config.batch,
        r.resumed_from
            .map_or(String::new(), |s| format!(" (resumed at step {s})")),
        first.map_or(f64::NAN, |m| m.nll),
        last.map_or(f64::NAN, |m| m.nll),
        first.map_or(f64::NAN, |m| m.mse),
        last.map_or(f64::NAN, |m| m.mse),
        last.map_or(f64::NAN, |m| m.min_std),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(epoch: usize, prior: f64, post: f64, informed: (f64, f64, f64)) -> MetaRow {
        MetaRow {
            epoch,
            prior_return: prior,
            post_return: post,
            prior_success: prior,
            post_success: post,
            informed_share: informed.0,
            informed_success: informed.1,
            informed_prior_success: informed.2,
            informed_return: informed.1,
            informed_prior_return: informed.2,
            transitions: 100,
            gradient_steps: 1,
            stats: Default::default(),
            coefficients: [1e-5, 3e-6, 3e-3, 1e-3].into(),
            rollout_seconds: 0.0,
            update_seconds: 0.0,
            seconds: 0.0,
        }
    }

    #[test]
    fn success_blocks_weight_the_informed_tasks_by_their_share() {
        // 20 epochs, two blocks of 10. Block 1: half the epochs had no informed task.
        let rows: Vec<MetaRow> = (0..20)
            .map(|e| {
                if e < 10 {
                    if e % 2 == 0 {
                        row(e, 0.2, 0.3, (0.5, 0.6, 0.4))
                    } else {
                        row(e, 0.2, 0.3, (0.0, f64::NAN, f64::NAN))
                    }
                } else if e % 2 == 0 {
                    row(e, 0.25, 0.5, (0.25, 1.0, 0.0))
                } else {
                    row(e, 0.25, 0.5, (0.75, 0.0, 1.0))
                }
            })
            .collect();
        let md = success_blocks(&rows, &Score::of(EnvKind::Maze));
        assert!(
            md.contains("| 0–9 | 0.200 | 0.300 | 0.600 / 0.400 | 0.25 |"),
            "{md}"
        );
        // Weighted by share: (0.25·1 + 0.75·0) / 1 and (0.25·0 + 0.75·1) / 1.
        assert!(
            md.contains("| 10–19 | 0.250 | 0.500 | 0.250 / 0.750 | 0.50 |"),
            "{md}"
        );
        let none: Vec<MetaRow> = (0..3)
            .map(|e| row(e, 0.1, 0.1, (0.0, f64::NAN, f64::NAN)))
            .collect();
        assert!(
            success_blocks(&none, &Score::of(EnvKind::Maze))
                .contains("| 0–2 | 0.100 | 0.100 | — | 0.00 |")
        );
    }

    #[test]
    fn kitchen_blocks_read_the_completed_subtasks() {
        // Kitchen episodes rarely succeed at all four subtasks: the blocks read the returns.
        let rows: Vec<MetaRow> = (0..10)
            .map(|e| MetaRow {
                prior_return: 0.5,
                post_return: 1.5,
                informed_return: 2.0,
                informed_prior_return: 1.0,
                ..row(e, 0.0, 0.0, (0.5, 0.0, 0.0))
            })
            .collect();
        let md = success_blocks(&rows, &Score::of(EnvKind::Kitchen));
        assert!(md.contains("Completed subtasks by blocks"), "{md}");
        assert!(
            md.contains("| 0–9 | 0.500 | 1.500 | 2.000 / 1.000 | 0.50 |"),
            "{md}"
        );
    }

    #[test]
    fn reconstruction_nll_converts_to_mean_squared_error() {
        assert!(reconstruction_mse(0.5 * (2.0 * std::f64::consts::PI).ln()).abs() < 1e-12);
        assert!((reconstruction_mse(0.9584) - 0.0790).abs() < 1e-3);
    }

    #[test]
    fn the_timing_table_says_how_many_cores_each_stage_kept_busy() {
        let t = |seconds: f64, cpu: f64, cpu_wall: f64| StageTiming {
            seconds,
            invocations: 1,
            last_seconds: seconds,
            finished: true,
            cpu_seconds: cpu,
            cpu_wall_seconds: cpu_wall,
        };
        let rows = [
            TimingRow {
                label: "skills".into(),
                timing: t(100.0, 190.0, 100.0),
                in_sum: true,
            },
            TimingRow {
                label: "meta (beside spirl)".into(),
                timing: t(50.0, 0.0, 0.0),
                in_sum: false,
            },
        ];
        let md = timing_markdown(&rows, &t(160.0, 250.0, 160.0));
        assert!(
            md.contains("| skills | 100 | 100 | 1 | 190 | 1.90 |"),
            "{md}"
        );
        assert!(
            md.contains("| meta (beside spirl) | 50 | 50 | 1 | – | – |"),
            "{md}"
        );
        assert!(
            md.contains("| `simpl run` as a whole | 160 | 160 | 1 | 250 | 1.56 |"),
            "{md}"
        );
    }
}
