//! `simpl run`: the preset's stages in order, each resumable, into one run directory with a
//! combined `report.md`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use tch::Device;

use super::expert::run_expert_stage;
use super::preset::DatasetKind;
use super::preset::{Preset, Stage};
use super::run_dir::{RunDir, expert_markdown};
use super::skills::{eval_markdown, evaluate_kitchen_skills, evaluate_skills};
use super::target::Artefacts;
use super::target::EnvKind;
use super::target::Method;
use super::targets::{
    PAPER_KITCHEN_SAC, PAPER_KITCHEN_SIMPL, PAPER_KITCHEN_SPIRL, PAPER_MAZE_SAC, PAPER_MAZE_SIMPL,
    PAPER_MAZE_SPIRL, run_targets, write_curves,
};
use crate::data::kitchen::{KitchenDataConfig, generate_kitchen};
use crate::data::maze::{MazeDataConfig, MazeSource};
use crate::data::{Dataset, Target, generate};
use crate::meta::{MetaConfig, MetaReport, run_meta};
use crate::skill::{FrozenSkills, train_skills};

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("expert stage: {0}")]
    Expert(#[from] crate::env::EnvError),
    #[error(transparent)]
    RunDir(#[from] super::run_dir::RunDirError),
    #[error("data stage: {0}")]
    Data(String),
    #[error(transparent)]
    Generate(#[from] crate::data::GenerateError),
    #[error(transparent)]
    Dataset(#[from] crate::data::DataError),
    #[error(transparent)]
    Skills(#[from] crate::skill::SkillError),
    #[error(transparent)]
    Frozen(#[from] crate::skill::FrozenError),
    #[error(transparent)]
    SkillEval(#[from] super::skills::SkillEvalError),
    #[error(transparent)]
    Target(#[from] super::target::TargetError),
    #[error(transparent)]
    Curves(#[from] super::targets::CurveError),
    #[error("meta-training stage: {0}")]
    Meta(#[from] crate::meta::MetaError),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// The phase-2 section of the report: returns over the epochs, coefficients, wall time.
fn meta_markdown(r: &MetaReport, config: &MetaConfig) -> String {
    let mut md = String::from("## Meta-training (phase 2)\n\n");
    let (Some(first), Some(last)) = (r.rows.first(), r.rows.last()) else {
        md.push_str("No epochs ran.\n");
        return md;
    };
    let window = |rows: &[crate::meta::MetaRow]| {
        rows.iter().map(|x| x.post_success).sum::<f64>() / rows.len().max(1) as f64
    };
    let k = (r.rows.len() / 10).max(1);
    writeln!(
        md,
        "{} training tasks ({:?}), {} epochs after {} warm-up episodes, {:.0} s in total{}. Posterior-episode success (mean over tasks) {:.2} over the first {k} epochs → {:.2} over the last {k}; return {:.2} → {:.2}. Coefficients at the end: encoder prior {:.3e}, encoder posterior (mean) {:.3e}, policy prior {:.3e}, policy posterior {:.3e}.\n\n![returns](meta/returns.png) ![coefficients](meta/coefficients.png)\n",
        r.rows.first().map_or(0, |_| config_tasks(config)),
        config.goals,
        r.rows.len(),
        r.warmup_episodes,
        last.seconds,
        r.resumed_from.map_or(String::new(), |e| format!(" (resumed at epoch {e})")),
        window(&r.rows[..k]),
        window(&r.rows[r.rows.len() - k..]),
        first.post_return,
        last.post_return,
        last.coefficients[0],
        last.coefficients[1],
        last.coefficients[2],
        last.coefficients[3],
    )
    .expect("String write");
    md
}

fn config_tasks(config: &MetaConfig) -> usize {
    match config.env {
        EnvKind::Maze => config.goals.goals().len(),
        EnvKind::Kitchen => crate::env::kitchen::TaskList::Train.tasks().len(),
    }
}

/// The paper's curves for the table (algorithms.md §D, read off the published figures).
fn paper_numbers(env: EnvKind) -> [(Method, &'static [(usize, f64)]); 3] {
    match env {
        EnvKind::Maze => [
            (Method::Simpl, PAPER_MAZE_SIMPL),
            (Method::Spirl, PAPER_MAZE_SPIRL),
            (Method::Sac, PAPER_MAZE_SAC),
        ],
        EnvKind::Kitchen => [
            (Method::Simpl, PAPER_KITCHEN_SIMPL),
            (Method::Spirl, PAPER_KITCHEN_SPIRL),
            (Method::Sac, PAPER_KITCHEN_SAC),
        ],
    }
}

/// Where a preset's kitchen dataset lives.
pub fn kitchen_dataset_dir(config: &KitchenDataConfig) -> PathBuf {
    PathBuf::from("datasets/generated")
        .join(format!("kitchen-{}-s{}", config.episodes, config.seed))
}

/// Where a preset's maze dataset lives: one folder per generator config, shared by runs.
pub fn dataset_dir(config: &MazeDataConfig) -> PathBuf {
    let noise = if config.action_noise > 0.0 {
        format!("-noise{}", config.action_noise)
    } else {
        String::new()
    };
    PathBuf::from("datasets/generated").join(format!(
        "maze-{}-{}-s{}{noise}",
        config.layout, config.transitions, config.seed
    ))
}

/// Runs every stage of the preset; returns the markdown report it wrote.
pub fn run_pipeline(preset: &Preset, out: &Path, device: Device) -> Result<String, PipelineError> {
    let run = RunDir::create(out, preset)?;
    let mut report = format!(
        "# Run {}\n\nSeed {}; stages {:?}.\n\n",
        preset.name, preset.seed, preset.stages
    );
    let data_dir = match preset.dataset {
        DatasetKind::Maze => dataset_dir(&preset.data),
        DatasetKind::Kitchen => kitchen_dataset_dir(&preset.kitchen_data),
    };
    let skills_dir = run.path().join("skills");
    let targets_dir = run.path().join("targets");
    let meta_dir = run.path().join("meta");
    let mut curves = Vec::new();
    let mut timings = Vec::new();
    for stage in &preset.stages {
        let start = std::time::Instant::now();
        match stage {
            Stage::Expert => {
                let r = run_expert_stage(&preset.expert, preset.seed)?;
                run.write_expert(&r)?;
                report.push_str(&expert_markdown(&r).replacen("# ", "## ", 1));
            }
            Stage::Data if preset.dataset == DatasetKind::Kitchen => {
                let s = generate_kitchen(&data_dir, preset.kitchen_data.clone(), None)
                    .map_err(|e| PipelineError::Data(e.to_string()))?;
                writeln!(
                    report,
                    "## Kitchen dataset\n\n{} trajectories, {} transitions (mean length {:.0}) in `{}`; planner success {}/{} attempts.\n",
                    s.generate.episodes,
                    s.generate.transitions,
                    s.mean_length,
                    data_dir.display(),
                    s.trajectory.successes,
                    s.trajectory.attempts
                )
                .expect("String write");
            }
            Stage::Data => {
                let source = MazeSource::new(preset.data.clone()).map_err(PipelineError::Data)?;
                let target = Target {
                    transitions: Some(preset.data.transitions),
                    episodes: None,
                    shard_size: 256,
                    max_indices: u64::MAX,
                };
                let s = generate(&data_dir, &source, target)?;
                writeln!(
                    report,
                    "## Dataset\n\n{} episodes, {} transitions in `{}` ({} of {} shards reused from an earlier run).\n",
                    s.episodes,
                    s.transitions,
                    data_dir.display(),
                    s.resumed_shards,
                    s.shards
                )
                .expect("String write");
            }
            Stage::Skills => {
                let dataset = Dataset::load(&data_dir)?;
                let r = train_skills(
                    &skills_dir,
                    &dataset,
                    &preset.skills,
                    preset.seed,
                    device,
                    None,
                )?;
                let val = r.validation();
                let (first, last) = (val.first(), val.last());
                writeln!(
                    report,
                    "## Skill model (phase 1)\n\n{} steps at batch {} in {:.0} s{}. Validation reconstruction NLL {:.4} → {:.4}, prior NLL {:.3} → {:.3}.\n\n![losses](skills/plots/losses.png)\n",
                    preset.skills.steps,
                    preset.skills.batch,
                    r.seconds,
                    r.resumed_from.map_or(String::new(), |s| format!(" (resumed at step {s})")),
                    first.map_or(f64::NAN, |m| m.reconstruction),
                    last.map_or(f64::NAN, |m| m.reconstruction),
                    first.map_or(f64::NAN, |m| m.prior_nll),
                    last.map_or(f64::NAN, |m| m.prior_nll),
                )
                .expect("String write");
            }
            Stage::Spirl | Stage::Sac => {
                let method = if *stage == Stage::Spirl {
                    Method::Spirl
                } else {
                    Method::Sac
                };
                let skills = skills_dir.join("skills.safetensors");
                let artefacts = Artefacts {
                    skills: Some(&skills),
                    meta: None,
                };
                curves.push(run_targets(
                    &targets_dir,
                    method,
                    &preset.target,
                    artefacts,
                    device,
                )?);
            }
            Stage::Meta => {
                let r = run_meta(
                    &meta_dir,
                    &preset.meta,
                    &skills_dir.join("skills.safetensors"),
                    preset.seed,
                    device,
                    None,
                )?;
                report.push_str(&meta_markdown(&r, &preset.meta));
            }
            Stage::Simpl => {
                let skills = skills_dir.join("skills.safetensors");
                let meta = meta_dir.join("meta.safetensors");
                let artefacts = Artefacts {
                    skills: Some(&skills),
                    meta: Some(&meta),
                };
                curves.push(run_targets(
                    &targets_dir,
                    Method::Simpl,
                    &preset.target,
                    artefacts,
                    device,
                )?);
            }
            Stage::SkillEval if preset.dataset == DatasetKind::Kitchen => {
                let frozen = FrozenSkills::load(&skills_dir.join("skills.safetensors"), device)?;
                let (_, md) = evaluate_kitchen_skills(
                    &frozen,
                    preset.skill_eval.episodes,
                    280,
                    preset.seed,
                    &skills_dir.join("eval"),
                )?;
                report.push_str(&md);
            }
            Stage::SkillEval => {
                let frozen = FrozenSkills::load(&skills_dir.join("skills.safetensors"), device)?;
                let arms = evaluate_skills(
                    &frozen,
                    &preset.skill_eval,
                    preset.seed,
                    &skills_dir.join("eval"),
                )?;
                report.push_str(
                    &eval_markdown(&arms, &preset.skill_eval)
                        .replace("(visits-", "(skills/eval/visits-"),
                );
            }
        }
        let seconds = start.elapsed().as_secs_f64();
        tracing::info!("stage {stage:?} done in {seconds:.1} s");
        timings.push((*stage, seconds));
    }
    if !curves.is_empty() {
        let marks = [0, 20, 30, 60, 100, 200];
        let paper = paper_numbers(preset.target.env);
        let table = write_curves(&targets_dir, &curves, preset.target.env, &marks, &paper)?;
        writeln!(
            report,
            "## Target tasks\n\nTasks {:?}, seeds {:?}, {} episodes each; mean ± std over runs of the per-episode {} (stochastic policy, as the paper logs it; SiMPL's first {} episodes are its conditioning episodes).\n\n{table}\n![curves](targets/curves.png)\n",
            preset.target.tasks,
            preset.target.seeds,
            preset.target.episodes,
            if preset.target.env == EnvKind::Maze { "success" } else { "number of completed subtasks" },
            preset.target.conditioning_episodes
        )
        .expect("String write");
        report.push_str("| method | mean over episodes 20–60 |\n|---|---|\n");
        for c in &curves {
            let window: Vec<f64> = c.mean.iter().skip(20).take(41).copied().collect();
            if window.is_empty() {
                continue;
            }
            let m = window.iter().sum::<f64>() / window.len() as f64;
            writeln!(
                report,
                "| {:?} | {m:.3} (episodes 20–{}) |",
                c.method,
                19 + window.len()
            )
            .expect("String write");
        }
        report.push('\n');
    }
    report.push_str("## Wall-clock time of this invocation\n\n| stage | seconds |\n|---|---|\n");
    for (stage, seconds) in &timings {
        writeln!(report, "| {stage:?} | {seconds:.0} |").expect("String write");
    }
    report.push_str(
        "\nA stage resumed from an earlier invocation shows only the time spent in this one.\n",
    );
    let path = run.path().join("report.md");
    std::fs::write(&path, &report).map_err(|source| PipelineError::Io { path, source })?;
    Ok(report)
}
