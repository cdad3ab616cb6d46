//! The target-task part of a run's report: the tables, `curves.csv` and the curves figure, and
//! the paper's numbers they are read against. Every number is over runs (tasks × seeds) and
//! comes with its standard error: a report asks whether SiMPL's margin over SPiRL is larger
//! than the spread between runs.

use std::fmt::Write as _;
use std::path::Path;

use super::target::{EnvKind, Method};
use super::targets::{Curve, mean_std_se, method_name};
use serde::Serialize;

use crate::plot::{Band, OutputError, band_chart};
use crate::table::{trailing_mean, write_csv};

/// SiMPL's (or any method's) margin over another over an episode window.
#[derive(Debug, Clone, PartialEq)]
pub struct Margin {
    /// The one method's mean minus the other's, each over its runs' means in the window.
    pub difference: f64,
    /// √(SE_a² + SE_b²): the runs treated as independent samples.
    pub se: f64,
    /// The same difference over the runs both methods have (same task and seed), with the
    /// standard error of those paired differences; None if fewer than two pairs.
    pub paired: Option<(usize, f64)>,
}

impl Margin {
    /// The difference in units of its (unpaired) standard error `se`.
    pub fn in_se(&self) -> f64 {
        self.difference / self.se
    }
}

/// `a` − `b` over episodes `first..=last` (each run's mean over the window).
pub fn margin(a: &Curve, b: &Curve, first: usize, last: usize) -> Option<Margin> {
    let (wa, _) = a.window(first, last)?;
    let (wb, _) = b.window(first, last)?;
    let (ma, _, sa) = mean_std_se(&wa);
    let (mb, _, sb) = mean_std_se(&wb);
    let diffs: Vec<f64> = a
        .runs
        .iter()
        .zip(&wa)
        .filter_map(|(ra, va)| {
            let j = b
                .runs
                .iter()
                .position(|rb| (rb.task, rb.seed) == (ra.task, ra.seed))?;
            Some(va - wb[j])
        })
        .collect();
    let paired = (diffs.len() >= 2).then(|| {
        let (_, _, se) = mean_std_se(&diffs);
        (diffs.len(), se)
    });
    Some(Margin {
        difference: ma - mb,
        se: (sa * sa + sb * sb).sqrt(),
        paired,
    })
}

/// `mean ± se` to two decimals, the mean alone when there is no standard error (one run).
pub(crate) fn pm(mean: f64, se: f64) -> String {
    if se.is_nan() {
        format!("{mean:.2}")
    } else {
        format!("{mean:.2} ± {se:.2}")
    }
}

/// Mean ± standard error over runs at each of `marks`, with the paper's values beneath.
pub fn marks_table(
    curves: &[Curve],
    marks: &[usize],
    paper: &[(Method, &[(usize, f64)])],
) -> String {
    let mut md = String::from("| method | runs |");
    for m in marks {
        write!(md, " ep {m} |").expect("String write");
    }
    md.push_str("\n|---|---|");
    md.push_str(&"---|".repeat(marks.len()));
    md.push('\n');
    for c in curves {
        let name = method_name(c.method);
        write!(md, "| {name} (measured) | {} |", c.runs.len()).expect("String write");
        for &m in marks {
            match c.at(m) {
                Some((mean, _, se)) => write!(md, " {} |", pm(mean, se)).expect("String write"),
                None => md.push_str(" – |"),
            }
        }
        md.push('\n');
        if let Some((_, values)) = paper.iter().find(|(pm, _)| *pm == c.method) {
            write!(md, "| {name} (paper, read off its figure) | |").expect("String write");
            for m in marks {
                match values.iter().find(|(e, _)| e == m) {
                    Some((_, v)) => write!(md, " ≈{v:.2} |").expect("String write"),
                    None => md.push_str(" – |"),
                }
            }
            md.push('\n');
        }
    }
    md
}

/// Per method, the mean over episodes `first..=last` with its spread across runs, then
/// SiMPL − SPiRL in standard errors when both ran.
pub fn window_table(curves: &[Curve], first: usize, last: usize) -> String {
    if curves.iter().all(|c| c.window(first, last).is_none()) {
        return format!("No method has runs that reached episode {first}.\n");
    }
    let mut md = format!(
        "| method | runs | mean over episodes {first}–{last} | std across runs | standard error |\n|---|---|---|---|---|\n"
    );
    for c in curves {
        let Some((w, end)) = c.window(first, last) else {
            continue;
        };
        let (m, s, se) = mean_std_se(&w);
        let dash = |v: f64| {
            if v.is_nan() {
                "–".to_string()
            } else {
                format!("{v:.3}")
            }
        };
        let upto = if end < last {
            format!(" (episodes {first}–{end})")
        } else {
            String::new()
        };
        writeln!(
            md,
            "| {} | {} | {m:.3}{upto} | {} | {} |",
            method_name(c.method),
            c.runs.len(),
            dash(s),
            dash(se)
        )
        .expect("String write");
    }
    let find = |m: Method| curves.iter().find(|c| c.method == m);
    if let (Some(simpl), Some(spirl)) = (find(Method::Simpl), find(Method::Spirl))
        && let Some(d) = margin(simpl, spirl, first, last)
    {
        write!(
            md,
            "\nSiMPL − SPiRL over episodes {first}–{last}: {:+.3} = {:+.1} standard errors (√(SE²_SiMPL + SE²_SPiRL) = {:.3})",
            d.difference,
            d.in_se(),
            d.se
        )
        .expect("String write");
        if let Some((n, se)) = d.paired {
            write!(
                md,
                "; paired by task and seed over {n} runs: {:+.1} standard errors ({se:.3})",
                d.difference / se
            )
            .expect("String write");
        }
        md.push_str(".\n");
    }
    md
}

/// A column that names each task in the per-task table: its header and one label per task
/// index ("(12, 7)" for a maze goal, "microwave → kettle → …" for a kitchen task).
pub struct TaskLabels<'a> {
    /// The column's header.
    pub header: &'a str,
    /// One label per task index.
    pub labels: &'a [String],
}

/// Per task and method: the mean over seeds of each run's mean over episodes `first..=last`
/// (± the standard error over seeds when there are several).
pub fn per_task_table(
    curves: &[Curve],
    first: usize,
    last: usize,
    labels: Option<TaskLabels<'_>>,
) -> String {
    let mut tasks: Vec<usize> = curves
        .iter()
        .flat_map(|c| c.runs.iter().map(|r| r.task))
        .collect();
    tasks.sort_unstable();
    tasks.dedup();
    let windows: Vec<_> = curves.iter().map(|c| c.window(first, last)).collect();
    let mut md = match &labels {
        Some(l) => format!("| task | {} |", l.header),
        None => "| task |".to_string(),
    };
    for c in curves {
        write!(md, " {} |", method_name(c.method)).expect("String write");
    }
    md.push_str(if labels.is_some() {
        "\n|---|---|"
    } else {
        "\n|---|"
    });
    md.push_str(&"---|".repeat(curves.len()));
    md.push('\n');
    for t in tasks {
        write!(md, "| {t} |").expect("String write");
        if let Some(l) = &labels {
            match l.labels.get(t) {
                Some(label) => write!(md, " {label} |").expect("String write"),
                None => md.push_str(" – |"),
            }
        }
        for (c, w) in curves.iter().zip(&windows) {
            let values: Vec<f64> = w.as_ref().map_or(Vec::new(), |(w, _)| {
                c.runs
                    .iter()
                    .zip(w)
                    .filter(|(r, _)| r.task == t)
                    .map(|(_, v)| *v)
                    .collect()
            });
            if values.is_empty() {
                md.push_str(" – |");
            } else {
                let (m, _, se) = mean_std_se(&values);
                write!(md, " {} |", pm(m, se)).expect("String write");
            }
        }
        md.push('\n');
    }
    md
}

/// Trailing-window smoothing for the figure (the table uses the raw means).
fn smooth(v: &[f64], w: usize) -> Vec<(f64, f64)> {
    trailing_mean(v, w)
        .into_iter()
        .enumerate()
        .map(|(i, m)| (i as f64, m))
        .collect()
}

/// One row of `curves.csv`: a method's statistics over runs at one episode.
#[derive(Serialize, Default)]
struct CurveRow {
    method: &'static str,
    episode: usize,
    mean: f64,
    std: f64,
    se: f64,
    runs: usize,
}

/// Writes `curves.csv` (per method and episode: mean, std and standard error over runs) and
/// the figure `curves.{png,svg}`: mean lines with ± 1 std bands, both smoothed.
pub fn write_curves(dir: &Path, curves: &[Curve], env: EnvKind) -> Result<(), OutputError> {
    crate::files::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let stats: Vec<Vec<(f64, f64, f64)>> = curves
        .iter()
        .map(|c| (0..c.episodes()).filter_map(|e| c.at(e)).collect())
        .collect();
    let rows: Vec<CurveRow> = curves
        .iter()
        .zip(&stats)
        .flat_map(|(c, stats)| {
            stats
                .iter()
                .enumerate()
                .map(|(episode, &(mean, std, se))| CurveRow {
                    method: method_name(c.method),
                    episode,
                    mean,
                    std,
                    se,
                    runs: c.runs.len(),
                })
        })
        .collect();
    write_csv(&dir.join("curves.csv"), &rows)?;
    let w = 10;
    let bands: Vec<Band> = curves
        .iter()
        .zip(&stats)
        .map(|(c, stats)| {
            // One run has no spread: its band is the line itself.
            let spread = |s: f64| if s.is_nan() { 0.0 } else { s };
            let mean: Vec<f64> = stats.iter().map(|x| x.0).collect();
            let upper: Vec<f64> = stats.iter().map(|x| x.0 + spread(x.1)).collect();
            let lower: Vec<f64> = stats.iter().map(|x| x.0 - spread(x.1)).collect();
            Band {
                name: format!(
                    "{}: mean of {} runs, band ± 1 std across runs",
                    method_name(c.method),
                    c.runs.len()
                ),
                mean: smooth(&mean, w),
                lower: smooth(&lower, w),
                upper: smooth(&upper, w),
            }
        })
        .collect();
    let (y, top) = if env.is_maze_like() {
        ("success rate", 1.0)
    } else {
        ("completed subtasks", 4.0)
    };
    // SiMPL's first episodes only condition the task encoder: mark where fine-tuning starts.
    let markers: Vec<(f64, String)> = curves
        .iter()
        .filter(|c| c.method == Method::Simpl && c.conditioning > 0)
        .map(|c| {
            (
                c.conditioning as f64,
                format!("SiMPL: end of its {} conditioning episodes", c.conditioning),
            )
        })
        .collect();
    band_chart(
        &dir.join("curves"),
        &format!("Target-task learning ({env:?}); lines and bands smoothed over {w} episodes"),
        "target-task episode",
        y,
        &bands,
        (0.0, top),
        &markers,
    )?;
    Ok(())
}

/// SPiRL's maze success in the paper, as (target-task episode, success) points read off the
/// published figure (docs/reference.md §D).
pub const PAPER_MAZE_SPIRL: &[(usize, f64)] = &[(0, 0.22), (100, 0.58), (200, 0.78)];
/// SiMPL's maze success in the paper, as (target-task episode, success) points.
pub const PAPER_MAZE_SIMPL: &[(usize, f64)] =
    &[(20, 0.43), (30, 0.75), (60, 0.90), (100, 0.93), (200, 0.95)];
/// SAC's maze success in the paper, as (target-task episode, success) points.
pub const PAPER_MAZE_SAC: &[(usize, f64)] = &[(0, 0.10), (200, 0.04)];

/// SiMPL's kitchen completed subtasks in the paper, as (target-task episode, subtasks) points
/// read off the published figure (docs/reference.md §D).
pub const PAPER_KITCHEN_SIMPL: &[(usize, f64)] = &[(20, 1.7), (60, 2.45), (100, 2.6), (200, 2.65)];
/// SPiRL's kitchen completed subtasks in the paper, as (target-task episode, subtasks) points.
pub const PAPER_KITCHEN_SPIRL: &[(usize, f64)] = &[(0, 0.6), (20, 1.0), (100, 2.0), (200, 2.3)];
/// SAC's kitchen completed subtasks in the paper, as (target-task episode, subtasks) points.
pub const PAPER_KITCHEN_SAC: &[(usize, f64)] = &[(0, 0.1), (200, 0.1)];

/// MTRL's maze success in the paper: ≈0.3 at episode 0, ≈0.8 at 200.
pub const PAPER_MAZE_MTRL: &[(usize, f64)] = &[(0, 0.3), (200, 0.8)];
/// MTRL's kitchen completed subtasks in the paper: ≈0.8 at 0, ≈1.0 at 50, ≈2.0 at 100.
pub const PAPER_KITCHEN_MTRL: &[(usize, f64)] = &[(0, 0.8), (100, 2.0), (200, 2.2)];
/// PEARL's maze success in the paper (meta-test, no fine-tuning): ≈0 throughout.
pub const PAPER_MAZE_PEARL: &[(usize, f64)] = &[(20, 0.0), (200, 0.0)];
/// PEARL-ft's maze success in the paper: ≈0–0.07 until episode 350.
pub const PAPER_MAZE_PEARL_FT: &[(usize, f64)] = &[(20, 0.0), (200, 0.05)];
/// PEARL's kitchen completed subtasks in the paper: ≈0–0.15 throughout.
pub const PAPER_KITCHEN_PEARL: &[(usize, f64)] = &[(20, 0.1), (200, 0.1)];
/// PEARL-ft's kitchen completed subtasks in the paper: ≈0–0.15 throughout.
pub const PAPER_KITCHEN_PEARL_FT: &[(usize, f64)] = &[(20, 0.1), (200, 0.1)];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::targets::RunScores;

    fn curve(method: Method, runs: &[(usize, u64, f64)]) -> Curve {
        Curve {
            method,
            conditioning: 0,
            runs: runs
                .iter()
                .map(|&(task, seed, v)| RunScores {
                    task,
                    seed,
                    // Episodes 0-19 score 0, episodes 20-60 score v.
                    scores: (0..61).map(|e| if e < 20 { 0.0 } else { v }).collect(),
                    completed: Vec::new(),
                })
                .collect(),
        }
    }

    #[test]
    fn standard_errors_and_margin_are_over_runs() {
        let simpl = curve(
            Method::Simpl,
            &[(0, 0, 0.9), (0, 1, 0.7), (1, 0, 0.5), (1, 1, 0.7)],
        );
        let spirl = curve(
            Method::Spirl,
            &[(0, 0, 0.4), (0, 1, 0.3), (1, 0, 0.3), (1, 1, 0.2)],
        );
        let (m, s, se) = simpl.at(30).unwrap();
        assert!((m - 0.7).abs() < 1e-12);
        // Sample std of (0.9, 0.7, 0.5, 0.7) = √(0.08 / 3).
        assert!((s - (0.08f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((se - s / 2.0).abs() < 1e-12);
        let d = margin(&simpl, &spirl, 20, 60).unwrap();
        assert!((d.difference - 0.4).abs() < 1e-12);
        let (_, _, se_b) = spirl.at(30).unwrap();
        assert!((d.se - (se * se + se_b * se_b).sqrt()).abs() < 1e-12);
        // Paired differences (0.5, 0.4, 0.2, 0.5).
        let (_, _, se_pair) = mean_std_se(&[0.5, 0.4, 0.2, 0.5]);
        assert_eq!(d.paired.map(|p| p.0), Some(4));
        assert!((d.paired.unwrap().1 - se_pair).abs() < 1e-12);

        let md = window_table(&[simpl.clone(), spirl.clone()], 20, 60);
        assert!(md.contains("| SiMPL | 4 | 0.700 |"), "{md}");
        assert!(md.contains("| SPiRL | 4 | 0.300 |"), "{md}");
        assert!(
            md.contains("SiMPL − SPiRL over episodes 20–60: +0.400"),
            "{md}"
        );
        assert!(!md.contains("Simpl"), "{md}");

        let goal = ["(12, 7)".to_string()];
        let labels = TaskLabels {
            header: "goal (x, y)",
            labels: &goal,
        };
        let table = per_task_table(&[simpl.clone(), spirl], 20, 60, Some(labels));
        assert!(
            table.contains("| 0 | (12, 7) | 0.80 ± 0.10 | 0.35 ± 0.05 |"),
            "{table}"
        );
        assert!(
            table.contains("| 1 | – | 0.60 ± 0.10 | 0.25 ± 0.05 |"),
            "{table}"
        );

        let marks = marks_table(&[simpl], &[0, 20, 100], &[(Method::Simpl, &[(20, 0.43)])]);
        assert!(
            marks.contains("| SiMPL (measured) | 4 | 0.00 ± 0.00 | 0.70 ± 0.08 | – |"),
            "{marks}"
        );
        assert!(marks.contains("≈0.43"), "{marks}");
    }

    #[test]
    fn one_run_has_no_standard_error() {
        let one = curve(Method::Sac, &[(3, 0, 0.25)]);
        let md = window_table(std::slice::from_ref(&one), 20, 60);
        assert!(md.contains("| SAC | 1 | 0.250 | – | – |"), "{md}");
        let short = Curve {
            runs: vec![RunScores {
                task: 0,
                seed: 0,
                scores: vec![1.0; 30],
                completed: Vec::new(),
            }],
            ..one
        };
        let md = window_table(&[short], 20, 60);
        assert!(md.contains("1.000 (episodes 20–29)"), "{md}");
    }
}
