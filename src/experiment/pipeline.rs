//! `simpl run`: the preset's stages in order, each resumable, into one run directory with a
//! combined `report.md`. SPiRL needs only the skills, so when the preset has both it runs
//! beside meta-training (which keeps libtorch on one thread and leaves the second core mostly
//! idle), one target run at a time; SiMPL's target runs and SAC follow as before.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use tch::Device;

use super::expert::run_expert_stage;
use super::preset::DatasetKind;
use super::preset::{Preset, Stage};
use super::run_dir::{RunDir, expert_markdown};
use super::skills::{eval_markdown, evaluate_kitchen_skills, evaluate_skills};
use super::target::Artefacts;
use super::target::EnvKind;
use super::target::Method;
use super::target_report::{marks_table, per_task_table, window_table};
use super::targets::{
    Curve, PAPER_KITCHEN_SAC, PAPER_KITCHEN_SIMPL, PAPER_KITCHEN_SPIRL, PAPER_MAZE_SAC,
    PAPER_MAZE_SIMPL, PAPER_MAZE_SPIRL, TargetStage, run_targets, run_targets_one_by_one,
    write_curves,
};
use super::timing::{StageClock, StageTiming};
use crate::data::kitchen::{KitchenDataConfig, generate_kitchen};
use crate::data::maze::{MazeDataConfig, MazeSource};
use crate::data::{Dataset, Target, generate};
use crate::meta::{MetaConfig, MetaReport, MetaRow, run_meta};
use crate::skill::{FrozenSkills, train_skills};

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("expert stage: {0}")]
    Expert(#[from] crate::env::EnvError),
    #[error(transparent)]
    RunDir(#[from] super::run_dir::RunDirError),
    #[error("data stage: {0}")]
    MazeData(#[from] crate::data::maze::MazeDataError),
    #[error("data stage: {0}")]
    KitchenData(#[from] crate::data::kitchen::KitchenDataError),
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
    #[error("stage timing: {0}")]
    Timing(#[from] super::timing::TimingError),
    #[error("{what} panicked: {message}")]
    Panicked { what: &'static str, message: String },
    #[error("meta-training failed: {meta}; SPiRL beside it failed too: {spirl}")]
    Both {
        meta: Box<PipelineError>,
        spirl: Box<PipelineError>,
    },
    #[error("SPiRL beside meta-training: {0}")]
    Beside(Box<PipelineError>),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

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
fn reconstruction_mse(nll: f64) -> f64 {
    2.0 * (nll - 0.5 * (2.0 * std::f64::consts::PI).ln())
}

/// The phase-2 section of the report: success and returns over the epochs, the diagnostics
/// table, the plots.
fn meta_markdown(r: &MetaReport, config: &MetaConfig, timing: &StageTiming) -> String {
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
    writeln!(
        md,
        "{} training tasks (goals {}), {} epochs after {} warm-up episodes; the stage took {:.0} s over {} invocation(s){}. Success over the first {k} epochs → the last {k} (mean over tasks): prior-embedding episodes {:.2} → {:.2}, posterior-embedding episodes {:.2} → {:.2}; posterior return {:.2} → {:.2}.\n",
        config_tasks(config),
        config.goals,
        r.rows.len(),
        r.warmup_episodes,
        timing.seconds,
        timing.invocations,
        r.resumed_from.map_or(String::new(), |e| format!(" (resumed at epoch {e})")),
        window(head, |x| x.prior_success),
        window(tail, |x| x.prior_success),
        window(head, |x| x.post_success),
        window(tail, |x| x.post_success),
        first.post_return,
        last.post_return,
    )
    .expect("String write");
    md.push_str(
        "Diagnostics (means over each epoch's updates): success of the episodes under e ~ p(e) and under e ~ q(e | c); mean |Q|; KL(π ‖ p) on the prior-context and posterior-context tasks; the four KL coefficients (encoder prior, encoder posterior (mean), policy prior, policy posterior); the share of posterior contexts without any reward; KL(q(e | c) ‖ p(e)) on posterior contexts and the spread of E[q(e | c)] across them (0: the encoder answers every context alike).\n\n| epoch | success prior / posterior | mean \\|Q\\| | KL(π ‖ p) prior / posterior ctx | enc prior coef | enc post coef | policy prior coef | policy post coef | reward-free posterior contexts | KL(q ‖ p) posterior ctx | spread of E[q] |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for row in diagnostic_rows(&r.rows) {
        let s = &row.stats;
        let c = &row.coefficients;
        writeln!(
            md,
            "| {} | {:.2} / {:.2} | {:.3} | {:.3} / {:.3} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.1} % | {:.2} | {:.3} |",
            row.epoch,
            row.prior_success,
            row.post_success,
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
    md.push_str(&success_blocks(&r.rows));
    md.push_str(
        "\n![success](meta/success.png) ![diagnostics](meta/diagnostics.png)\n\n![returns](meta/returns.png) ![coefficients](meta/coefficients.png)\n\n",
    );
    md
}

/// Success by blocks of epochs (one epoch's 40 episodes are too few to read): the prior and
/// posterior episodes, and on the tasks whose posterior context held a reward, the posterior
/// beside the same tasks' prior episodes.
fn success_blocks(rows: &[MetaRow]) -> String {
    let block = (rows.len() / 12).max(10);
    let mut md = format!(
        "\nSuccess by blocks of {block} epochs (mean over the block's episodes; the informed tasks are those whose posterior context held a reward):\n\n| epochs | prior | posterior | informed: posterior / prior | informed share |\n|---|---|---|---|---|\n"
    );
    for chunk in rows.chunks(block) {
        let n = chunk.len() as f64;
        let mean = |f: fn(&MetaRow) -> f64| chunk.iter().map(f).sum::<f64>() / n;
        // Informed rates weighted by each epoch's informed share (NaN epochs had none).
        let weight: f64 = chunk
            .iter()
            .filter(|r| !r.informed_success.is_nan())
            .map(|r| r.informed_share)
            .sum();
        let weighted = |f: fn(&MetaRow) -> f64| {
            chunk
                .iter()
                .filter(|r| !r.informed_success.is_nan())
                .map(|r| r.informed_share * f(r))
                .sum::<f64>()
                / weight
        };
        let informed = if weight > 0.0 {
            format!(
                "{:.3} / {:.3}",
                weighted(|r| r.informed_success),
                weighted(|r| r.informed_prior_success)
            )
        } else {
            "—".to_string()
        };
        writeln!(
            md,
            "| {}–{} | {:.3} | {:.3} | {} | {:.2} |",
            chunk[0].epoch,
            chunk[chunk.len() - 1].epoch,
            mean(|r| r.prior_success),
            mean(|r| r.post_success),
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
        EnvKind::Maze => config.goals.goals().map_or(0, |g| g.len()),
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

/// The directory whose `timing.json` holds a stage's wall clock: the stage's own output
/// directory in the run where it has one.
pub fn stage_dir(run: &Path, stage: Stage) -> PathBuf {
    match stage {
        Stage::Expert => run.join("expert"),
        Stage::Data => run.join("data"),
        Stage::Skills => run.join("skills"),
        Stage::SkillEval => run.join("skills").join("eval"),
        Stage::Meta => run.join("meta"),
        Stage::Simpl => run.join("targets").join("simpl"),
        Stage::Spirl => run.join("targets").join("spirl"),
        Stage::Sac => run.join("targets").join("sac"),
    }
}

/// The stage as presets spell it (`skill-eval`).
fn stage_name(stage: Stage) -> String {
    serde_json::to_value(stage)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .expect("stages serialise as strings")
}

/// Where the wall clock of meta-training and SPiRL running side by side is kept.
fn overlap_dir(run: &Path) -> PathBuf {
    run.join("meta-and-spirl")
}

/// One row of the report's wall-clock table.
struct TimingRow {
    label: String,
    timing: StageTiming,
    /// Counted in the run's sum (false for the two stages inside an overlapped pair, whose
    /// pair row counts instead).
    in_sum: bool,
}

/// The run's paths and settings every stage reads.
struct Ctx<'a> {
    preset: &'a Preset,
    run: &'a RunDir,
    data_dir: PathBuf,
    skills: PathBuf,
    meta_dir: PathBuf,
    targets_dir: PathBuf,
    device: Device,
}

impl Ctx<'_> {
    fn target_method(&self, method: Method, stage: &TargetStage) -> Result<Curve, PipelineError> {
        let meta = self.meta_dir.join("meta.safetensors");
        let artefacts = Artefacts {
            skills: (method != Method::Sac).then_some(self.skills.as_path()),
            meta: (method == Method::Simpl).then_some(meta.as_path()),
        };
        Ok(run_targets(
            &self.targets_dir,
            method,
            stage,
            artefacts,
            self.device,
        )?)
    }

    fn meta(&self) -> Result<MetaReport, PipelineError> {
        Ok(run_meta(
            &self.meta_dir,
            &self.preset.meta,
            &self.skills,
            self.preset.seed,
            self.device,
            None,
        )?)
    }
}

/// What a stage adds to the report.
#[derive(Default)]
struct StageOutput {
    markdown: Option<String>,
    curve: Option<Curve>,
    meta: Option<MetaReport>,
}

fn run_stage(ctx: &Ctx<'_>, stage: Stage) -> Result<StageOutput, PipelineError> {
    let preset = ctx.preset;
    let device = ctx.device;
    let md = |s: String| {
        Ok(StageOutput {
            markdown: Some(s),
            ..StageOutput::default()
        })
    };
    match stage {
        Stage::Expert => {
            let r = run_expert_stage(&preset.expert, preset.seed)?;
            ctx.run.write_expert(&r)?;
            md(expert_markdown(&r).replacen("# ", "## ", 1))
        }
        Stage::Data if preset.dataset == DatasetKind::Kitchen => {
            let s = generate_kitchen(&ctx.data_dir, preset.kitchen_data.clone(), None)?;
            md(format!(
                "## Kitchen dataset\n\n{} trajectories, {} transitions (mean length {:.0}) in `{}`; planner success {}/{} attempts.\n\n",
                s.generate.episodes,
                s.generate.transitions,
                s.mean_length,
                ctx.data_dir.display(),
                s.trajectory.successes,
                s.trajectory.attempts
            ))
        }
        Stage::Data => {
            let source = MazeSource::new(preset.data.clone())?;
            let target = Target {
                transitions: Some(preset.data.transitions),
                episodes: None,
                shard_size: 256,
                max_indices: u64::MAX,
            };
            let s = generate(&ctx.data_dir, &source, target)?;
            md(format!(
                "## Dataset\n\n{} episodes, {} transitions in `{}` ({} of {} shards reused from an earlier run).\n\n",
                s.episodes,
                s.transitions,
                ctx.data_dir.display(),
                s.resumed_shards,
                s.shards
            ))
        }
        Stage::Skills => {
            let dataset = Dataset::load(&ctx.data_dir)?;
            let skills_dir = ctx.run.path().join("skills");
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
            md(format!(
                "## Skill model (phase 1)\n\n{} steps at batch {}{}. Validation reconstruction NLL {:.4} → {:.4} (mean squared action error {:.4} → {:.4}), prior NLL {:.3} → {:.3}.\n\n![losses](skills/plots/losses.png)\n\n",
                preset.skills.steps,
                preset.skills.batch,
                r.resumed_from
                    .map_or(String::new(), |s| format!(" (resumed at step {s})")),
                first.map_or(f64::NAN, |m| m.reconstruction),
                last.map_or(f64::NAN, |m| m.reconstruction),
                first.map_or(f64::NAN, |m| reconstruction_mse(m.reconstruction)),
                last.map_or(f64::NAN, |m| reconstruction_mse(m.reconstruction)),
                first.map_or(f64::NAN, |m| m.prior_nll),
                last.map_or(f64::NAN, |m| m.prior_nll),
            ))
        }
        Stage::Spirl | Stage::Sac | Stage::Simpl => {
            let method = match stage {
                Stage::Spirl => Method::Spirl,
                Stage::Sac => Method::Sac,
                _ => Method::Simpl,
            };
            Ok(StageOutput {
                curve: Some(ctx.target_method(method, &preset.target)?),
                ..StageOutput::default()
            })
        }
        // Its section needs the stage's accumulated time: the caller writes it.
        Stage::Meta => Ok(StageOutput {
            meta: Some(ctx.meta()?),
            ..StageOutput::default()
        }),
        Stage::SkillEval if preset.dataset == DatasetKind::Kitchen => {
            let frozen = FrozenSkills::load(&ctx.skills, device)?;
            let (_, md_text) = evaluate_kitchen_skills(
                &frozen,
                preset.skill_eval.episodes,
                280,
                preset.seed,
                &ctx.run.path().join("skills").join("eval"),
            )?;
            md(md_text)
        }
        Stage::SkillEval => {
            let frozen = FrozenSkills::load(&ctx.skills, device)?;
            let arms = evaluate_skills(
                &frozen,
                &preset.skill_eval,
                preset.seed,
                &ctx.run.path().join("skills").join("eval"),
            )?;
            md(
                eval_markdown(&arms, &preset.skill_eval)
                    .replace("(visits-", "(skills/eval/visits-"),
            )
        }
    }
}

/// Sets `stop` when dropped unless disarmed: a thread that fails or panics tells the other.
struct StopOnExit<'a> {
    stop: &'a AtomicBool,
    armed: bool,
}

impl Drop for StopOnExit<'_> {
    fn drop(&mut self) {
        if self.armed {
            self.stop.store(true, Ordering::SeqCst);
        }
    }
}

fn joined<T>(
    what: &'static str,
    handle: std::thread::ScopedJoinHandle<'_, Result<T, PipelineError>>,
) -> Result<T, PipelineError> {
    handle.join().unwrap_or_else(|panic| {
        let message = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(no message)".into());
        Err(PipelineError::Panicked { what, message })
    })
}

/// What the meta stage and SPiRL beside it produced.
struct Beside {
    meta: MetaReport,
    meta_timing: StageTiming,
    spirl: Curve,
    spirl_timing: StageTiming,
    overlap: StageTiming,
}

/// Meta-training on one thread and SPiRL's target runs, one at a time on one worker, on
/// another. Neither reads what the other writes, and each target run draws from its own
/// seeded streams, so the results are those of running them one after the other. libtorch's
/// thread count is not touched here: both loops set it to one (`one_torch_thread`), the same
/// value, so there is no set-and-restore to race.
///
/// A failure of meta-training stops SPiRL before its next run; a failure of SPiRL is logged
/// at once but cannot stop meta-training, which ends its epochs (checkpointed as usual)
/// before the error is returned. Both errors are returned if both fail.
fn meta_beside_spirl(ctx: &Ctx<'_>) -> Result<Beside, PipelineError> {
    let overlap = StageClock::start(&overlap_dir(ctx.run.path()))?;
    let stop = AtomicBool::new(false);
    let spirl_stage = TargetStage {
        threads: 1,
        ..ctx.preset.target.clone()
    };
    let (meta, spirl) = std::thread::scope(|s| {
        let meta = s.spawn(|| -> Result<(MetaReport, StageTiming), PipelineError> {
            let mut guard = StopOnExit {
                stop: &stop,
                armed: true,
            };
            let clock = StageClock::start(&stage_dir(ctx.run.path(), Stage::Meta))?;
            let report = ctx.meta()?;
            let timing = clock.finish()?;
            guard.armed = false;
            Ok((report, timing))
        });
        let spirl = s.spawn(|| -> Result<Option<(Curve, StageTiming)>, PipelineError> {
            let clock = StageClock::start(&stage_dir(ctx.run.path(), Stage::Spirl))?;
            let artefacts = Artefacts {
                skills: Some(&ctx.skills),
                meta: None,
            };
            let result = run_targets_one_by_one(
                &ctx.targets_dir,
                Method::Spirl,
                &spirl_stage,
                artefacts,
                ctx.device,
                &stop,
            );
            match result {
                Ok(Some(curve)) => Ok(Some((curve, clock.finish()?))),
                Ok(None) => Ok(None),
                Err(e) => {
                    tracing::error!(
                        "SPiRL beside meta-training failed: {e}; meta-training continues to its end (checkpointed), then the run stops with this error"
                    );
                    Err(e.into())
                }
            }
        });
        (joined("meta-training", meta), joined("SPiRL", spirl))
    });
    let overlap = overlap.finish()?;
    match (meta, spirl) {
        (Ok((meta, meta_timing)), Ok(Some((spirl, spirl_timing)))) => Ok(Beside {
            meta,
            meta_timing,
            spirl,
            spirl_timing,
            overlap,
        }),
        (Ok(_), Ok(None)) => unreachable!("SPiRL stops early only when meta-training fails"),
        (Err(meta), Ok(_)) => Err(meta),
        (Ok(_), Err(spirl)) => Err(PipelineError::Beside(Box::new(spirl))),
        (Err(meta), Err(spirl)) => Err(PipelineError::Both {
            meta: Box::new(meta),
            spirl: Box::new(spirl),
        }),
    }
}

/// Runs every stage of the preset; returns the markdown report it wrote.
pub fn run_pipeline(preset: &Preset, out: &Path, device: Device) -> Result<String, PipelineError> {
    let run = RunDir::create(out, preset)?;
    let whole = StageClock::start(run.path())?;
    let ctx = Ctx {
        preset,
        run: &run,
        data_dir: match preset.dataset {
            DatasetKind::Maze => dataset_dir(&preset.data),
            DatasetKind::Kitchen => kitchen_dataset_dir(&preset.kitchen_data),
        },
        skills: run.path().join("skills").join("skills.safetensors"),
        meta_dir: run.path().join("meta"),
        targets_dir: run.path().join("targets"),
        device,
    };
    let beside = preset.stages.contains(&Stage::Meta) && preset.stages.contains(&Stage::Spirl);
    let stages: Vec<String> = preset.stages.iter().map(|&s| stage_name(s)).collect();
    let mut report = format!(
        "# Run {}\n\nSeed {}; stages {}{}.\n\n",
        preset.name,
        preset.seed,
        stages.join(", "),
        if beside {
            "; SPiRL's target runs beside meta-training"
        } else {
            ""
        }
    );
    let mut curves: Vec<Curve> = Vec::new();
    let mut timings: Vec<TimingRow> = Vec::new();
    for &stage in &preset.stages {
        match stage {
            // It ran beside meta-training.
            Stage::Spirl if beside => {}
            Stage::Meta if beside => {
                let b = meta_beside_spirl(&ctx)?;
                report.push_str(&meta_markdown(&b.meta, &preset.meta, &b.meta_timing));
                curves.push(b.spirl);
                timings.push(TimingRow {
                    label: "meta (beside spirl)".into(),
                    timing: b.meta_timing,
                    in_sum: false,
                });
                timings.push(TimingRow {
                    label: "spirl (beside meta, one worker)".into(),
                    timing: b.spirl_timing,
                    in_sum: false,
                });
                timings.push(TimingRow {
                    label: "meta ‖ spirl, overlapped".into(),
                    timing: b.overlap,
                    in_sum: true,
                });
                tracing::info!(
                    "stages meta and spirl done side by side in {:.1} s (meta {:.1} s, spirl {:.1} s)",
                    b.overlap.last_seconds,
                    b.meta_timing.last_seconds,
                    b.spirl_timing.last_seconds
                );
            }
            stage => {
                let clock = StageClock::start(&stage_dir(run.path(), stage))?;
                let output = run_stage(&ctx, stage)?;
                let timing = clock.finish()?;
                if let Some(md) = output.markdown {
                    report.push_str(&md);
                }
                if let Some(r) = output.meta {
                    report.push_str(&meta_markdown(&r, &preset.meta, &timing));
                }
                curves.extend(output.curve);
                tracing::info!("stage {stage:?} done in {:.1} s", timing.last_seconds);
                timings.push(TimingRow {
                    label: stage_name(stage),
                    timing,
                    in_sum: true,
                });
            }
        }
    }
    if !curves.is_empty() {
        // The paper's order, whatever order the stages ran in.
        curves.sort_by_key(|c| {
            [Method::Simpl, Method::Spirl, Method::Sac]
                .iter()
                .position(|m| *m == c.method)
        });
        report.push_str(&targets_markdown(&ctx, &curves)?);
    }
    let whole = whole.finish()?;
    report.push_str(&timing_markdown(&timings, &whole));
    let path = run.path().join("report.md");
    std::fs::write(&path, &report).map_err(|source| PipelineError::Io { path, source })?;
    Ok(report)
}

/// The target-task section: mean ± standard error at the paper's episodes, the figure, the
/// mean over episodes 20–60 with SiMPL's margin over SPiRL, and the per-task table.
fn targets_markdown(ctx: &Ctx<'_>, curves: &[Curve]) -> Result<String, PipelineError> {
    let t = &ctx.preset.target;
    write_curves(&ctx.targets_dir, curves, t.env)?;
    let goals = t.goal_list()?;
    let marks = [0, 20, 30, 60, 100, 200];
    let paper = paper_numbers(t.env);
    let runs = t.tasks.len() * t.seeds.len();
    let score = if t.env == EnvKind::Maze {
        "success"
    } else {
        "number of completed subtasks"
    };
    let mut md = String::new();
    writeln!(
        md,
        "## Target tasks\n\nTasks {:?}{}, seeds {:?}, {} episodes each: {runs} runs (tasks × seeds) per method. Each number is the mean over runs of the per-episode {score} (stochastic policy, as the paper logs it) ± its standard error over runs (sample std / √runs){}.\n\n{}\n![curves](targets/curves.png)\n\nThe figure's lines are the means over runs and its bands ± 1 standard deviation across runs (not standard errors), both smoothed over a trailing window of 10 episodes.\n",
        t.tasks,
        if t.env == EnvKind::Maze {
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
        per_task_table(curves, 20, 60, goals.as_deref())
    )
    .expect("String write");
    Ok(md)
}

/// The wall-clock table: per stage this invocation's seconds and the total over every
/// invocation that worked on it.
fn timing_markdown(rows: &[TimingRow], whole: &StageTiming) -> String {
    let mut md = String::from(
        "## Wall-clock time\n\n| stage | this invocation (s) | total over invocations (s) | invocations |\n|---|---|---|---|\n",
    );
    for r in rows {
        writeln!(
            md,
            "| {} | {:.0} | {:.0} | {} |",
            r.label, r.timing.last_seconds, r.timing.seconds, r.timing.invocations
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
        "| sum of the stages | | {sum:.0} | |\n| `simpl run` as a whole | {:.0} | {:.0} | {} |\n\nTotals add up every invocation that worked on a stage, including ones that were killed (each running stage records its time every {} s in its `timing.json`). Stages run side by side count once in the sum, by their overlapped wall clock.",
        whole.last_seconds,
        whole.seconds,
        whole.invocations,
        super::timing::HEARTBEAT.as_secs()
    )
    .expect("String write");
    md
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
            transitions: 100,
            gradient_steps: 1,
            stats: Default::default(),
            coefficients: [1e-5, 3e-6, 3e-3, 1e-3],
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
        let md = success_blocks(&rows);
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
        assert!(success_blocks(&none).contains("| 0–2 | 0.100 | 0.100 | — | 0.00 |"));
    }

    #[test]
    fn reconstruction_nll_converts_to_mean_squared_error() {
        assert!(reconstruction_mse(0.5 * (2.0 * std::f64::consts::PI).ln()).abs() < 1e-12);
        assert!((reconstruction_mse(0.9584) - 0.0790).abs() < 1e-3);
    }

    #[test]
    fn a_panic_or_failure_beside_is_reported() {
        let stop = AtomicBool::new(false);
        let (panicked, failed) = std::thread::scope(|s| {
            let p = s.spawn(|| -> Result<(), PipelineError> {
                let _guard = StopOnExit {
                    stop: &stop,
                    armed: true,
                };
                panic!("epoch 3 went wrong")
            });
            let f = s.spawn(|| -> Result<(), PipelineError> {
                Err(PipelineError::Io {
                    path: "no dataset".into(),
                    source: std::io::ErrorKind::NotFound.into(),
                })
            });
            (joined("meta-training", p), joined("SPiRL", f))
        });
        // The panicking side told the other to stop.
        assert!(stop.load(Ordering::SeqCst));
        let panicked = panicked.unwrap_err();
        assert_eq!(
            panicked.to_string(),
            "meta-training panicked: epoch 3 went wrong"
        );
        let both = PipelineError::Both {
            meta: Box::new(panicked),
            spirl: Box::new(failed.unwrap_err()),
        };
        let msg = both.to_string();
        assert!(
            msg.contains("epoch 3 went wrong") && msg.contains("no dataset"),
            "{msg}"
        );
    }

    #[test]
    fn stage_dirs_are_distinct_and_named_as_presets_spell_stages() {
        let run = Path::new("runs/x");
        let stages = [
            Stage::Expert,
            Stage::Data,
            Stage::Skills,
            Stage::SkillEval,
            Stage::Meta,
            Stage::Simpl,
            Stage::Spirl,
            Stage::Sac,
        ];
        let mut dirs: Vec<PathBuf> = stages.iter().map(|&s| stage_dir(run, s)).collect();
        dirs.push(overlap_dir(run));
        let n = dirs.len();
        dirs.sort();
        dirs.dedup();
        assert_eq!(dirs.len(), n);
        assert_eq!(stage_name(Stage::SkillEval), "skill-eval");
    }
}
