//! `simpl run`: the preset's stages in order, each resumable, into one run directory with a
//! combined `report.md`. SPiRL needs only the skills, so when the preset has both it runs
//! beside meta-training (which keeps libtorch on one thread and leaves the second core mostly
//! idle), one target run at a time; SiMPL's target runs and SAC follow as before.

use std::path::{Path, PathBuf};

use tch::Device;

use super::expert::run_expert_stage;
use super::preset::{Preset, Stage};
use super::run_dir::{RunDir, expert_markdown, waypoint_expert_title};
use super::skills::{eval_markdown, evaluate_kitchen_skills, evaluate_skills};
use super::target::{EnvKind, Method};
use super::targets::{Curve, TargetStage, run_targets};
use super::timing::StageClock;
use crate::baselines::{
    BC_MAML_ARTEFACT, MTRL_ARTEFACT, PEARL_ARTEFACT, PearlMetaConfig, PearlMetaReport,
    TrainingTasks, run_pearl_meta,
};
use crate::data::Dataset;
use crate::meta::{MetaConfig, MetaReport, run_meta};
use crate::skill::{BC_ARTEFACT, FrozenSkills, train_bc, train_skills};

mod beside;
mod data_stage;
mod dataset_dirs;
mod error;
mod maml_stages;
mod mtrl_stages;
pub use dataset_dirs::{ant_dataset_dir, dataset_dir, dataset_lock, kitchen_dataset_dir};
pub use error::PipelineError;
mod report;
mod skill_eval_reuse;
mod stage_dirs;
mod targets_section;
use skill_eval_reuse::{eval_key, finished_skill_eval, record_skill_eval};
use stage_dirs::overlap_dir;
pub use stage_dirs::{MethodArtefacts, stage_dir, stage_name};

use beside::meta_beside_spirl;
use report::{
    TimingRow, bc_markdown, meta_markdown, pearl_meta_markdown, reconstruction_mse, timing_markdown,
};
use targets_section::targets_markdown;

/// The run's paths and settings every stage reads.
pub(super) struct Ctx<'a> {
    preset: &'a Preset,
    run: &'a RunDir,
    data_dir: PathBuf,
    skills: PathBuf,
    meta_dir: PathBuf,
    pearl_dir: PathBuf,
    bc_dir: PathBuf,
    bc_pearl_dir: PathBuf,
    bc_maml_dir: PathBuf,
    mtrl_dir: PathBuf,
    targets_dir: PathBuf,
    device: Device,
}

impl Ctx<'_> {
    fn target_method(&self, method: Method, stage: &TargetStage) -> Result<Curve, PipelineError> {
        let artefacts = MethodArtefacts::of(self.run.path(), method);
        Ok(run_targets(
            &self.targets_dir,
            method,
            stage,
            artefacts.for_target(),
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

    /// BC+PEARL's meta-training: SiMPL's over the BC policy's flat artefact.
    fn bc_pearl_meta(&self) -> Result<(MetaReport, MetaConfig), PipelineError> {
        let config = self.preset.bc_pearl.meta_config(&self.preset.meta);
        let r = run_meta(
            &self.bc_pearl_dir,
            &config,
            &self.bc_dir.join(BC_ARTEFACT),
            self.preset.seed,
            self.device,
            None,
        )?;
        Ok((r, config))
    }

    fn pearl_meta(&self) -> Result<PearlMetaReport, PipelineError> {
        let config = PearlMetaConfig {
            training: TrainingTasks::of_meta(&self.preset.meta),
            settings: self.preset.pearl.clone(),
        };
        run_pearl_meta(
            &self.pearl_dir,
            &config,
            self.preset.seed,
            self.device,
            None,
        )
        .map_err(|e| Box::new(e).into())
    }
}

/// What a stage adds to the report.
#[derive(Default)]
struct StageOutput {
    markdown: Option<String>,
    curve: Option<Curve>,
    /// A meta-training's report, its config, and the directory its figures are in.
    meta: Option<(MetaReport, MetaConfig, &'static str)>,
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
            let title = waypoint_expert_title(&preset.expert.layout);
            ctx.run.write_expert(&r, &title)?;
            md(expert_markdown(&r, &title).replacen("# ", "## ", 1))
        }
        Stage::Data => md(data_stage::run_data_stage(preset, &ctx.data_dir)?),
        Stage::Skills => {
            let dataset = Dataset::load(&ctx.data_dir)?;
            preset.check_dataset(&dataset)?;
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
        Stage::Spirl
        | Stage::Sac
        | Stage::Simpl
        | Stage::Pearl
        | Stage::PearlFt
        | Stage::BcPearl
        | Stage::BcMaml
        | Stage::Mtrl => {
            let method = match stage {
                Stage::Mtrl => Method::Mtrl,
                Stage::BcMaml => Method::BcMaml,
                Stage::Spirl => Method::Spirl,
                Stage::Sac => Method::Sac,
                Stage::Pearl => Method::Pearl,
                Stage::PearlFt => Method::PearlFt,
                Stage::BcPearl => Method::BcPearl,
                _ => Method::Simpl,
            };
            Ok(StageOutput {
                curve: Some(ctx.target_method(method, &preset.target)?),
                ..StageOutput::default()
            })
        }
        // Its section needs the stage's accumulated time: the caller writes it.
        Stage::Meta => Ok(StageOutput {
            meta: Some((ctx.meta()?, preset.meta.clone(), "meta")),
            ..StageOutput::default()
        }),
        Stage::BcPearlMeta => {
            let (r, config) = ctx.bc_pearl_meta()?;
            Ok(StageOutput {
                meta: Some((r, config, "bc-pearl")),
                ..StageOutput::default()
            })
        }
        Stage::Bc => {
            let dataset = Dataset::load(&ctx.data_dir)?;
            preset.check_dataset(&dataset)?;
            let r = train_bc(&ctx.bc_dir, &dataset, &preset.bc, preset.seed, device, None)?;
            md(bc_markdown(&r, &preset.bc))
        }
        Stage::PearlMeta => md(pearl_meta_markdown(&ctx.pearl_meta()?)),
        Stage::MtrlExperts => md(mtrl_stages::run_experts(ctx)?),
        Stage::MtrlDistill => md(mtrl_stages::run_distill(ctx)?),
        Stage::BcMamlMeta => md(maml_stages::run_bc_maml_meta_stage(ctx)?),
        Stage::SkillEval if preset.env == EnvKind::Kitchen => {
            let frozen = FrozenSkills::load(&ctx.skills, device)?;
            let md_text = evaluate_kitchen_skills(
                &frozen,
                preset.skill_eval.episodes,
                280,
                preset.seed,
                &ctx.run.path().join("skills").join("eval"),
            )?
            .markdown;
            md(md_text)
        }
        Stage::SkillEval => {
            let frozen = FrozenSkills::load(&ctx.skills, device)?;
            let arms = evaluate_skills(
                preset.env,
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

/// Runs every stage of the preset; returns the markdown report it wrote.
pub fn run_pipeline(preset: &Preset, out: &Path, device: Device) -> Result<String, PipelineError> {
    let run = RunDir::create(out, preset)?;
    let whole = StageClock::start(run.path())?;
    let ctx = Ctx {
        preset,
        run: &run,
        data_dir: match preset.env {
            EnvKind::Maze => dataset_dir(&preset.data),
            EnvKind::Kitchen => kitchen_dataset_dir(&preset.kitchen_data),
            EnvKind::Ant => ant_dataset_dir(&preset.ant_data),
        },
        skills: run.path().join("skills").join("skills.safetensors"),
        meta_dir: run.path().join("meta"),
        pearl_dir: run.path().join("pearl"),
        bc_dir: run.path().join("bc"),
        bc_pearl_dir: run.path().join("bc-pearl"),
        bc_maml_dir: run.path().join("bc-maml"),
        mtrl_dir: run.path().join("mtrl"),
        targets_dir: run.path().join("targets"),
        device,
    };
    // Phase 3 without phase 2 starts from the run's own meta artefact: say so before hours of
    // other stages, not at the end.
    let meta = ctx.meta_dir.join("meta.safetensors");
    if preset.stages.contains(&Stage::Simpl)
        && !preset.stages.contains(&Stage::Meta)
        && !meta.is_file()
    {
        return Err(PipelineError::MissingMeta { path: meta });
    }
    for (stage, maker, path) in [
        (
            Stage::Pearl,
            Stage::PearlMeta,
            ctx.pearl_dir.join(PEARL_ARTEFACT),
        ),
        (
            Stage::PearlFt,
            Stage::PearlMeta,
            ctx.pearl_dir.join(PEARL_ARTEFACT),
        ),
        (Stage::BcPearlMeta, Stage::Bc, ctx.bc_dir.join(BC_ARTEFACT)),
        (
            Stage::BcPearl,
            Stage::BcPearlMeta,
            ctx.bc_pearl_dir.join("meta.safetensors"),
        ),
        (Stage::BcPearl, Stage::Bc, ctx.bc_dir.join(BC_ARTEFACT)),
        (
            Stage::BcMaml,
            Stage::BcMamlMeta,
            ctx.bc_maml_dir.join(BC_MAML_ARTEFACT),
        ),
        (Stage::BcMamlMeta, Stage::Bc, ctx.bc_dir.join(BC_ARTEFACT)),
        (
            Stage::Mtrl,
            Stage::MtrlDistill,
            ctx.mtrl_dir.join("distill").join(MTRL_ARTEFACT),
        ),
    ] {
        if preset.stages.contains(&stage) && !preset.stages.contains(&maker) && !path.is_file() {
            return Err(PipelineError::MissingArtefact {
                stage: stage_name(stage),
                maker: stage_name(maker),
                path,
            });
        }
    }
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
            Stage::SkillEval => {
                let key = eval_key(preset, &ctx.skills)?;
                let (md, timing) = match finished_skill_eval(run.path(), &key)? {
                    Some((md, mut timing)) => {
                        tracing::info!("stage SkillEval done before on these skills: reused");
                        timing.last_seconds = 0.0;
                        (md, timing)
                    }
                    None => {
                        let clock = StageClock::start(&stage_dir(run.path(), stage))?;
                        let output = run_stage(&ctx, stage)?;
                        let timing = clock.finish()?;
                        record_skill_eval(run.path(), &key)?;
                        (output.markdown.unwrap_or_default(), timing)
                    }
                };
                report.push_str(&md);
                tracing::info!("stage {stage:?} done in {:.1} s", timing.last_seconds);
                timings.push(TimingRow {
                    label: stage_name(stage),
                    timing,
                    in_sum: true,
                });
            }
            stage => {
                let clock = StageClock::start(&stage_dir(run.path(), stage))?;
                let output = run_stage(&ctx, stage)?;
                let timing = clock.finish()?;
                if let Some(md) = output.markdown {
                    report.push_str(&md);
                }
                if let Some((r, config, figures)) = output.meta {
                    let md = meta_markdown(&r, &config, &timing);
                    report.push_str(&if figures == "meta" {
                        md
                    } else {
                        md.replacen(
                            "## Meta-training (phase 2)",
                            "## BC+PEARL meta-training (SiMPL's over raw actions and the BC policy)",
                            1,
                        )
                        .replace("(meta/", &format!("({figures}/"))
                    });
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
            [
                Method::Simpl,
                Method::BcPearl,
                Method::BcMaml,
                Method::Spirl,
                Method::Mtrl,
                Method::PearlFt,
                Method::Pearl,
                Method::Sac,
            ]
            .iter()
            .position(|m| *m == c.method)
        });
        report.push_str(&targets_markdown(
            &ctx.preset.target,
            &ctx.targets_dir,
            &curves,
        )?);
    }
    let whole = whole.finish()?;
    report.push_str(&timing_markdown(&timings, &whole));
    let path = run.path().join("report.md");
    std::fs::write(&path, &report).map_err(|source| PipelineError::Io { path, source })?;
    Ok(report)
}

#[cfg(test)]
#[path = "tests.rs"]
mod tests;
