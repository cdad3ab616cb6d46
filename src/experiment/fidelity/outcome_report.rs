//! The outcome-fidelity report: `outcome.md`, `outcome.csv` (one row per task and seed),
//! `outcome-divergence.csv` and its figure, `outcome.json`.

use std::fmt::Write as _;
use std::path::Path;

use super::outcome::{OutcomePair, OutcomeReport, simulator_names, state_groups};
use super::report::{ReportError, write};
use crate::experiment::curves::mean_std_se;
use crate::experiment::target::EnvKind;
use crate::plot::{Series, line_chart};
use crate::table::write_csv;

fn mean_se(v: &[f64]) -> String {
    let (m, _, se) = mean_std_se(v);
    if se.is_nan() {
        format!("{m:.3}")
    } else {
        format!("{m:.3} ± {se:.3}")
    }
}

/// Writes the report into `dir` (created if needed) and returns its markdown; `source` names
/// the artefacts and `seconds` is the run's wall clock.
pub fn write_outcome_report(
    dir: &Path,
    report: &OutcomeReport,
    source: &str,
    seconds: f64,
) -> Result<String, ReportError> {
    crate::files::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    write_csv(&dir.join("outcome.csv"), &report.pairs)?;
    write_csv(&dir.join("outcome-divergence.csv"), &report.divergence)?;
    write(
        dir.join("outcome.json"),
        &serde_json::to_string_pretty(report)?,
    )?;
    let series: Vec<Series> = state_groups(report.env)
        .iter()
        .map(|(name, _)| Series {
            name: (*name).to_string(),
            points: report
                .divergence
                .iter()
                .filter(|p| p.group == *name)
                .map(|p| (p.step as f64, p.mean))
                .collect(),
        })
        .collect();
    let (high, low) = simulator_names(report.env);
    line_chart(
        &dir.join("outcome-divergence"),
        &format!("Visited states, {high} vs {low} (same agent, same streams)"),
        "high-level step (skill segment)",
        "mean paired distance",
        &series,
    )?;
    let md = markdown(report, source, seconds);
    write(dir.join("outcome.md"), &md)?;
    Ok(md)
}

fn markdown(report: &OutcomeReport, source: &str, seconds: f64) -> String {
    let (high, low) = simulator_names(report.env);
    let what = match report.env {
        EnvKind::Kitchen => "completed subtasks",
        EnvKind::Maze | EnvKind::Ant => "success",
    };
    let col = |f: fn(&OutcomePair) -> f64| -> Vec<f64> { report.pairs.iter().map(f).collect() };
    let episodes = report.pairs.first().map_or(0, |p| p.episodes);
    let mut md = format!(
        "# Fidelity of learning outcomes: {high} vs {low}\n\n\
         One meta-trained SiMPL agent (`{source}`), zero-shot (the conditioning episodes under e ~ p(e), e* from them, then {episodes} evaluation episodes with e* frozen, no fine-tuning), run on {} (task, seed) pairs in both simulators from the same random streams. Mean ± standard error over the pairs; {seconds:.0} s.\n\n\
         | | {high} | {low} | paired difference (high − low) |\n|---|---|---|---|\n",
        report.pairs.len()
    );
    type Side = fn(&OutcomePair) -> f64;
    let rows: [(String, Side, Side); 3] = [
        (
            format!("conditioning episodes, {what}"),
            |p| p.high_conditioning,
            |p| p.low_conditioning,
        ),
        (
            format!("evaluation episodes, {what}"),
            |p| p.high_score,
            |p| p.low_score,
        ),
        (
            "evaluation episodes, return".into(),
            |p| p.high_return,
            |p| p.low_return,
        ),
    ];
    for (label, high, low) in rows {
        let paired: Vec<f64> = report.pairs.iter().map(|p| high(p) - low(p)).collect();
        let _ = writeln!(
            md,
            "| {label} | {} | {} | {} |",
            mean_se(&col(high)),
            mean_se(&col(low)),
            mean_se(&paired),
        );
    }
    let (group, _) = &state_groups(report.env)[0];
    let _ = write!(
        md,
        "\nPaired evaluation episodes agree on the {what} in {} of cases. The visited {group} states (the first state of each skill segment, then the episode's end state) lie {} apart on average over the segments after the first (where both start alike) that both episodes reached, {} at the last of them (the shorter episode's end state against the other's state at that segment) (`outcome-divergence.csv`, `outcome-divergence.png`).\n\n",
        mean_se(&col(|p| p.agreement)),
        mean_se(&col(|p| p.divergence_mean)),
        mean_se(&col(|p| p.divergence_end)),
    );
    md.push_str("| high-level step |");
    for (name, _) in state_groups(report.env) {
        let _ = write!(md, " {name} distance (n) |");
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(state_groups(report.env).len()));
    md.push('\n');
    let steps = report.divergence.iter().map(|p| p.step).max().unwrap_or(0);
    let mut marks: Vec<usize> = [0, 1, 2, 5, 10, 20, 50, 100, 150, 199]
        .into_iter()
        .filter(|&s| s <= steps)
        .collect();
    marks.push(steps);
    marks.dedup();
    for step in marks {
        let _ = write!(md, "| {step} |");
        for (name, _) in state_groups(report.env) {
            match report
                .divergence
                .iter()
                .find(|p| p.group == *name && p.step == step)
            {
                Some(p) => {
                    let _ = write!(md, " {:.3} ± {:.3} ({}) |", p.mean, p.se, p.n);
                }
                None => md.push_str(" – |"),
            }
        }
        md.push('\n');
    }
    md.push_str(&format!(
        "\n## Per task and seed\n\n| task | seed | {high} | {low} | agreement | divergence (mean / end) |\n|---|---|---|---|---|---|\n"
    ));
    for p in &report.pairs {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.3} / {:.3} |",
            p.task,
            p.seed,
            p.high_score,
            p.low_score,
            p.agreement,
            p.divergence_mean,
            p.divergence_end
        );
    }
    md
}
