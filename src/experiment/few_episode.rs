//! The few-episode study (the paper's appendix "Learning Efficiency on Target Tasks with Few
//! Episodes of Experience"): how well each method does on a target task after only n episodes
//! of interaction with it.
//!
//! From trained artefacts (a report's or a run's), SiMPL runs the target tasks once per
//! conditioning count k: its first k episodes gather the context from which the task
//! embedding is inferred, then it fine-tunes; SPiRL and SAC learn from episode 0. Every run
//! has the same episodes (0..E), so the score of episode n is what a method does after n
//! episodes of experience. The headline compares SiMPL conditioned on k = n episodes, scored
//! on its episode n, with the baselines' episode n.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use tch::Device;

use super::artefacts::{ArtefactError, TrainedArtefacts};
use super::curves::{Curve, mean_std_se, method_name};
use super::target::{Artefacts, EnvKind, Method, TargetError};
use super::target_report::pm;
use super::targets::{TargetStage, run_targets};
use crate::plot::{Band, PlotError, Series, band_chart, line_chart};
use crate::table::{TableError, write_csv};

/// What the study runs.
#[derive(Debug, Clone, PartialEq)]
pub struct FewEpisodeStudy {
    /// SiMPL's conditioning counts (the paper's: 1, 2, 5, 10 and 20).
    pub conditioning: Vec<usize>,
    /// Episodes per run, the same for every method (21: episodes 0 to 20).
    pub episodes: usize,
    /// The baselines beside SiMPL (SPiRL and SAC; neither is meta-trained).
    pub baselines: Vec<Method>,
}

impl Default for FewEpisodeStudy {
    fn default() -> Self {
        FewEpisodeStudy {
            conditioning: vec![1, 2, 5, 10, 20],
            episodes: 21,
            baselines: vec![Method::Spirl, Method::Sac],
        }
    }
}

/// Why the study could not run or write its report.
#[derive(Debug, thiserror::Error)]
pub enum FewEpisodeError {
    /// The study asks for something it cannot do.
    #[error("few-episode study: {0}")]
    Config(String),
    /// The artefacts could not be opened.
    #[error(transparent)]
    Artefacts(#[from] ArtefactError),
    /// A target run failed.
    #[error(transparent)]
    Target(#[from] TargetError),
    /// The table could not be written.
    #[error(transparent)]
    Table(#[from] TableError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The report could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// One line of the study: SiMPL with k conditioning episodes, or a baseline.
#[derive(Debug, Clone)]
pub struct StudyLine {
    /// The method.
    pub method: Method,
    /// Its curve over every task and seed (SiMPL's `conditioning` is k).
    pub curve: Curve,
}

impl StudyLine {
    /// Its label in tables and figures.
    pub fn label(&self) -> String {
        match self.method {
            Method::Simpl => format!("SiMPL, k = {}", self.curve.conditioning),
            m => method_name(m).to_string(),
        }
    }

    /// Its directory under the study's.
    fn dir_name(method: Method, k: usize) -> String {
        match method {
            Method::Simpl => format!("simpl-k{k}"),
            m => key(m),
        }
    }
}

/// A method's name in directories and tables (`spirl`), as the target runs' directories.
fn key(method: Method) -> String {
    format!("{method:?}").to_lowercase()
}

/// One row of `few-episode.csv`: a line's mean score at one episode.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StudyRow {
    /// `simpl`, `spirl` or `sac`.
    pub method: String,
    /// SiMPL's conditioning episodes (0 for the baselines).
    pub conditioning: usize,
    /// The episode (= episodes of experience before it).
    pub episode: usize,
    /// Mean score over the runs.
    pub mean: f64,
    /// Standard error over the runs.
    pub se: f64,
    /// Runs (tasks × seeds).
    pub runs: usize,
}

/// Runs (or resumes) the study from `trained` into `out` and writes its report there:
/// `few-episode.md`, `few-episode.csv` and the figures `few-episode-curves.{png,svg}` and
/// `few-episode.{png,svg}`.
pub fn run_few_episode_study(
    out: &Path,
    trained: &TrainedArtefacts,
    stage: &TargetStage,
    study: &FewEpisodeStudy,
    device: Device,
) -> Result<Vec<StudyLine>, FewEpisodeError> {
    if study.conditioning.is_empty() {
        return Err(FewEpisodeError::Config(
            "no conditioning counts: give at least one".into(),
        ));
    }
    if let Some(&k) = study.conditioning.iter().find(|&&k| k >= study.episodes) {
        return Err(FewEpisodeError::Config(format!(
            "conditioning on {k} episodes leaves none of the {} to fine-tune or score",
            study.episodes
        )));
    }
    if let Some(m) = study
        .baselines
        .iter()
        .find(|m| !matches!(m, Method::Spirl | Method::Sac))
    {
        return Err(FewEpisodeError::Config(format!(
            "baseline {m:?}: the study runs SPiRL and SAC beside SiMPL"
        )));
    }
    let mut lines = Vec::new();
    let runs: Vec<(Method, usize)> = study
        .conditioning
        .iter()
        .map(|&k| (Method::Simpl, k))
        .chain(study.baselines.iter().map(|&m| (m, 0)))
        .collect();
    for (method, k) in runs {
        let stage = TargetStage {
            episodes: study.episodes,
            conditioning_episodes: if method == Method::Simpl {
                k
            } else {
                stage.conditioning_episodes
            },
            ..stage.clone()
        };
        let artefacts = Artefacts {
            meta: (method == Method::Simpl)
                .then(|| trained.meta())
                .transpose()?,
            ..trained.for_target()
        };
        let dir = out.join(StudyLine::dir_name(method, k));
        tracing::info!(
            "few-episode study: {method:?} (k = {k}) into {}",
            dir.display()
        );
        let curve = run_targets(&dir, method, &stage, artefacts, device)?;
        lines.push(StudyLine { method, curve });
    }
    write_report(out, trained, stage.env, study, &lines)?;
    Ok(lines)
}

fn score_name(env: EnvKind) -> &'static str {
    match env {
        EnvKind::Kitchen => "completed subtasks",
        _ => "success rate",
    }
}

fn cell(curve: &Curve, episode: usize) -> String {
    match curve.at(episode) {
        Some((m, _, se)) => pm(m, se),
        None => "–".into(),
    }
}

fn write_report(
    out: &Path,
    trained: &TrainedArtefacts,
    env: EnvKind,
    study: &FewEpisodeStudy,
    lines: &[StudyLine],
) -> Result<(), FewEpisodeError> {
    let score = score_name(env);
    let env = format!("{env:?}").to_lowercase();
    let last = study.episodes - 1;
    let mut rows = Vec::new();
    for line in lines {
        for episode in 0..line.curve.episodes() {
            let (mean, _, se) = line.curve.at(episode).expect("within the episodes");
            rows.push(StudyRow {
                method: key(line.method),
                conditioning: line.curve.conditioning,
                episode,
                mean,
                se: if se.is_finite() { se } else { 0.0 },
                runs: line.curve.runs.len(),
            });
        }
    }
    write_csv(&out.join("few-episode.csv"), &rows)?;

    let simpl = |k: usize| {
        lines
            .iter()
            .find(|l| l.method == Method::Simpl && l.curve.conditioning == k)
    };
    let baselines: Vec<&StudyLine> = lines.iter().filter(|l| l.method != Method::Simpl).collect();
    let runs = lines.first().map_or(0, |l| l.curve.runs.len());
    let mut md = format!(
        "# Few episodes of experience ({env})\n\nFrom the artefacts in `{}`, on its target tasks: {runs} runs per line (tasks × seeds), episodes 0–{last}, {score} as mean ± standard error over the runs. SiMPL's first k episodes gather the context its task embedding is inferred from (the prior's exploration), then it fine-tunes; SPiRL and SAC learn from episode 0. Episode n comes after n episodes of experience with the task.\n\n## After n episodes of experience\n\nSiMPL conditioned on k = n episodes, scored on its episode n (the first with the inferred embedding), beside the baselines' episode n.\n\n| n |",
        trained.dir().display()
    );
    md.push_str(" SiMPL (k = n) |");
    for b in &baselines {
        write!(md, " {} |", b.label()).expect("String write");
    }
    md.push_str("\n|---|---|");
    md.push_str(&"---|".repeat(baselines.len()));
    md.push('\n');
    let mut summary: Vec<Series> = vec![Series {
        name: "SiMPL (k = n)".into(),
        points: Vec::new(),
    }];
    summary.extend(baselines.iter().map(|b| Series {
        name: b.label(),
        points: Vec::new(),
    }));
    for &n in &study.conditioning {
        let s = simpl(n).expect("every conditioning count ran");
        write!(md, "| {n} | {} |", cell(&s.curve, n)).expect("String write");
        if let Some((m, _, _)) = s.curve.at(n) {
            summary[0].points.push((n as f64, m));
        }
        for (i, b) in baselines.iter().enumerate() {
            write!(md, " {} |", cell(&b.curve, n)).expect("String write");
            if let Some((m, _, _)) = b.curve.at(n) {
                summary[i + 1].points.push((n as f64, m));
            }
        }
        md.push('\n');
    }
    write!(
        md,
        "\n## Each line over the episodes\n\n| line | episode 0 | first after conditioning | mean over the episodes after conditioning | episode {last} |\n|---|---|---|---|---|\n"
    )
    .expect("String write");
    for line in lines {
        let k = line.curve.conditioning;
        let after = match line.curve.window(k, last) {
            Some((means, _)) => {
                let (m, _, se) = mean_std_se(&means);
                pm(m, se)
            }
            None => "–".into(),
        };
        writeln!(
            md,
            "| {} | {} | {} | {after} | {} |",
            line.label(),
            cell(&line.curve, 0),
            cell(&line.curve, k),
            cell(&line.curve, last)
        )
        .expect("String write");
    }
    md.push_str("\n![score after n episodes](few-episode.png)\n\n![every line over the episodes](few-episode-curves.png)\n\nTables: `few-episode.csv` (every line's mean and standard error per episode); each run's rows under `<line>/<method>-task<T>-seed<S>/metrics.csv`.\n");

    let y_max = if env == "kitchen" { 4.0 } else { 1.0 };
    line_chart(
        &out.join("few-episode"),
        &format!("{env}: after n episodes of experience"),
        "episodes of experience n",
        score,
        &summary,
    )?;
    let bands: Vec<Band> = lines
        .iter()
        .map(|l| {
            let pts = |f: &dyn Fn(f64, f64) -> f64| {
                (0..l.curve.episodes())
                    .map(|e| {
                        let (m, _, se) = l.curve.at(e).expect("within the episodes");
                        (e as f64, f(m, if se.is_finite() { se } else { 0.0 }))
                    })
                    .collect()
            };
            Band {
                name: l.label(),
                mean: pts(&|m, _| m),
                lower: pts(&|m, se| m - se),
                upper: pts(&|m, se| m + se),
            }
        })
        .collect();
    band_chart(
        &out.join("few-episode-curves"),
        &format!("{env}: the first {} target episodes", study.episodes),
        "target episode",
        &format!("{score} (mean ± SE)"),
        &bands,
        (0.0, y_max),
        &[],
    )?;
    let path = out.join("few-episode.md");
    std::fs::write(&path, md).map_err(|source| FewEpisodeError::Io { path, source })
}
