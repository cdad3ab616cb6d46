//! Several target-task runs (tasks × seeds) in parallel, aggregated into mean ± std curves,
//! a table at fixed episodes, and a figure.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tch::Device;

use super::plot::{Band, PlotError, band_chart};
use super::target::{
    Artefacts, EnvKind, EpisodeRow, Method, TargetConfig, TargetError, run_target_with,
};

/// Which target tasks and seeds a preset runs for each method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetStage {
    pub env: EnvKind,
    pub tasks: Vec<usize>,
    pub seeds: Vec<u64>,
    pub episodes: usize,
    /// Low-level horizon (0: the task's).
    pub horizon: usize,
    /// Runs in parallel; 0 uses every core.
    pub threads: usize,
    /// Flat SAC's gradient steps per low-level transition (the paper's 1 costs 2000 updates
    /// per maze episode; quick presets lower it).
    pub sac_updates_per_transition: f64,
    /// SiMPL's conditioning episodes (the paper's 20).
    pub conditioning_episodes: usize,
}

impl Default for TargetStage {
    fn default() -> Self {
        TargetStage {
            env: EnvKind::Maze,
            tasks: (0..10).collect(),
            seeds: vec![0],
            episodes: 200,
            horizon: 0,
            threads: 0,
            sac_updates_per_transition: 1.0,
            conditioning_episodes: 20,
        }
    }
}

/// The mean and standard deviation over runs of the per-episode score (maze success,
/// kitchen completed subtasks).
#[derive(Debug, Clone, Serialize)]
pub struct Curve {
    pub method: Method,
    pub runs: usize,
    /// Leading episodes that were SiMPL conditioning episodes (0 for the baselines).
    pub conditioning: usize,
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

impl Curve {
    pub fn at(&self, episode: usize) -> Option<(f64, f64)> {
        Some((*self.mean.get(episode)?, *self.std.get(episode)?))
    }
}

fn score(r: &EpisodeRow, env: EnvKind) -> f64 {
    match env {
        EnvKind::Maze => f64::from(u8::from(r.success)),
        EnvKind::Kitchen => r.subtasks as f64,
    }
}

/// Runs every (task, seed) of `stage` with `method`, each in `dir/<method>-task<t>-seed<s>`.
pub fn run_targets(
    dir: &Path,
    method: Method,
    stage: &TargetStage,
    artefacts: Artefacts<'_>,
    device: Device,
) -> Result<Curve, TargetError> {
    let jobs: Vec<(usize, u64)> = stage
        .tasks
        .iter()
        .flat_map(|&t| stage.seeds.iter().map(move |&s| (t, s)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(stage.threads)
        .build()
        .map_err(|e| TargetError::Config(format!("thread pool: {e}")))?;
    let name = |t: usize, s: u64| {
        dir.join(format!(
            "{}-task{t}-seed{s}",
            format!("{method:?}").to_lowercase()
        ))
    };
    let results: Vec<Vec<EpisodeRow>> = pool.install(|| {
        jobs.par_iter()
            .map(|&(t, s)| {
                let mut config = TargetConfig {
                    task: t,
                    seed: s,
                    episodes: stage.episodes,
                    horizon: stage.horizon,
                    conditioning_episodes: stage.conditioning_episodes,
                    ..TargetConfig::paper(method, stage.env)
                };
                if method == Method::Sac {
                    config.updates_per_transition = stage.sac_updates_per_transition;
                }
                run_target_with(&name(t, s), &config, artefacts, device, None)
            })
            .collect::<Result<_, _>>()
    })?;
    let n = results.iter().map(Vec::len).min().unwrap_or(0);
    let (mut mean, mut std) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for e in 0..n {
        let v: Vec<f64> = results.iter().map(|r| score(&r[e], stage.env)).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        mean.push(m);
        std.push((v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt());
    }
    Ok(Curve {
        method,
        runs: results.len(),
        conditioning: results
            .first()
            .map_or(0, |r| r.iter().take_while(|row| row.conditioning).count()),
        mean,
        std,
    })
}

/// Trailing-window smoothing for the figure (the table uses the raw means).
fn smooth(v: &[f64], w: usize) -> Vec<(f64, f64)> {
    (0..v.len())
        .map(|i| {
            let lo = i.saturating_sub(w - 1);
            (
                i as f64,
                v[lo..=i].iter().sum::<f64>() / (i + 1 - lo) as f64,
            )
        })
        .collect()
}

/// Writes `curves.csv`, `curves.{png,svg}` and returns the markdown table at `episodes`.
pub fn write_curves(
    dir: &Path,
    curves: &[Curve],
    env: EnvKind,
    marks: &[usize],
    paper: &[(Method, &[(usize, f64)])],
) -> Result<String, CurveError> {
    std::fs::create_dir_all(dir).map_err(|source| CurveError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut csv = String::from("method,episode,mean,std,runs\n");
    for c in curves {
        for (e, (m, s)) in c.mean.iter().zip(&c.std).enumerate() {
            writeln!(csv, "{:?},{e},{m},{s},{}", c.method, c.runs).expect("String write");
        }
    }
    let path = dir.join("curves.csv");
    std::fs::write(&path, csv).map_err(|source| CurveError::Io { path, source })?;
    let w = 10;
    let bands: Vec<Band> = curves
        .iter()
        .map(|c| {
            let upper: Vec<f64> = c.mean.iter().zip(&c.std).map(|(m, s)| m + s).collect();
            let lower: Vec<f64> = c.mean.iter().zip(&c.std).map(|(m, s)| m - s).collect();
            Band {
                name: format!("{:?} (mean ± std over {} runs)", c.method, c.runs),
                mean: smooth(&c.mean, w),
                lower: smooth(&lower, w),
                upper: smooth(&upper, w),
            }
        })
        .collect();
    let (y, top) = if env == EnvKind::Maze {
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
        &format!("Target-task learning ({env:?}), smoothed over {w} episodes"),
        "target-task episode",
        y,
        &bands,
        (0.0, top),
        &markers,
    )?;
    let mut md = String::from("| method | runs |");
    for m in marks {
        write!(md, " ep {m} |").expect("String write");
    }
    md.push_str("\n|---|---|");
    md.push_str(&"---|".repeat(marks.len()));
    md.push('\n');
    for c in curves {
        write!(md, "| {:?} (measured) | {} |", c.method, c.runs).expect("String write");
        for &m in marks {
            match c.at(m) {
                Some((mean, std)) => write!(md, " {mean:.2} ± {std:.2} |",).expect("String write"),
                None => md.push_str(" – |"),
            }
        }
        md.push('\n');
        if let Some((_, values)) = paper.iter().find(|(pm, _)| *pm == c.method) {
            write!(md, "| {:?} (paper, read off its figure) | |", c.method).expect("String write");
            for m in marks {
                match values.iter().find(|(e, _)| e == m) {
                    Some((_, v)) => write!(md, " ≈{v:.2} |").expect("String write"),
                    None => md.push_str(" – |"),
                }
            }
            md.push('\n');
        }
    }
    Ok(md)
}

#[derive(Debug, thiserror::Error)]
pub enum CurveError {
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// The paper's maze numbers (algorithms.md §D, read off the published figure).
pub const PAPER_MAZE_SPIRL: &[(usize, f64)] = &[(0, 0.22), (100, 0.58), (200, 0.78)];
pub const PAPER_MAZE_SIMPL: &[(usize, f64)] =
    &[(20, 0.43), (30, 0.75), (60, 0.90), (100, 0.93), (200, 0.95)];
pub const PAPER_MAZE_SAC: &[(usize, f64)] = &[(0, 0.10), (200, 0.04)];

/// The paper's kitchen numbers (completed subtasks; algorithms.md §D).
pub const PAPER_KITCHEN_SIMPL: &[(usize, f64)] = &[(20, 1.7), (60, 2.45), (100, 2.6), (200, 2.65)];
pub const PAPER_KITCHEN_SPIRL: &[(usize, f64)] = &[(0, 0.6), (20, 1.0), (100, 2.0), (200, 2.3)];
pub const PAPER_KITCHEN_SAC: &[(usize, f64)] = &[(0, 0.1), (200, 0.1)];
