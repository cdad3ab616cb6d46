//! `simpl meta-train`: phase 2 on a preset's training tasks; PEARL's and BC+MAML's
//! meta-training on them.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use simpl::baselines::{PearlMetaConfig, TrainingTasks, run_bc_maml_meta, run_pearl_meta};
use simpl::env::kitchen::KitchenSceneKind;
use simpl::experiment::Preset;
use simpl::meta::run_meta;

use super::Common;

/// Phase 2: SiMPL meta-training on the training tasks (resumes from `--out`'s checkpoint).
#[derive(Args)]
pub struct MetaTrainArgs {
    /// A preset whose `[meta]` table and seed to use (name in presets/ or a TOML path).
    #[arg(long, default_value = "maze-quick")]
    preset: String,
    /// The phase-1 skills artefact.
    #[arg(long)]
    skills: PathBuf,
    #[arg(long)]
    out: PathBuf,
    /// Overrides the preset's epochs.
    #[arg(long)]
    epochs: Option<usize>,
    /// The kitchen model the episodes run in [default: the preset's `meta.kitchen_scene`].
    #[arg(long, value_enum)]
    scene: Option<KitchenSceneKind>,
}

/// PEARL's meta-training on a preset's training tasks (`[meta]`'s) with its `[pearl]`
/// settings (resumes from `--out`'s checkpoint).
#[derive(Args)]
pub struct PearlMetaTrainArgs {
    /// A preset whose `[meta]` tasks, `[pearl]` table and seed to use.
    #[arg(long, default_value = "maze-quick")]
    preset: String,
    #[arg(long)]
    out: PathBuf,
    /// Overrides the preset's epochs.
    #[arg(long)]
    epochs: Option<usize>,
    /// The kitchen model the episodes run in [default: the preset's `meta.kitchen_scene`].
    #[arg(long, value_enum)]
    scene: Option<KitchenSceneKind>,
}

impl PearlMetaTrainArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let preset = Preset::load(&self.preset)?;
        let mut config = PearlMetaConfig {
            training: TrainingTasks::of_meta(&preset.meta),
            settings: preset.pearl,
        };
        if let Some(n) = self.epochs {
            config.settings.epochs = n;
        }
        if let Some(scene) = self.scene {
            config.training.kitchen_scene = scene;
        }
        config.settings.threads = common.workers_or(config.settings.threads);
        let device = common.torch_device()?;
        let seed = common.seed_or(preset.seed);
        let r = run_pearl_meta(&self.out, &config, seed, device, None)?;
        let last = r.rows.last();
        println!(
            "{} epochs in {:.0} s; last posterior-episode return {:.2}, z spread {:.4} → {}",
            r.rows.len(),
            r.seconds,
            last.map_or(f64::NAN, |l| l.post_return),
            last.map_or(f64::NAN, |l| l.z_spread),
            r.artefact.display()
        );
        Ok(())
    }
}

impl MetaTrainArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let preset = Preset::load(&self.preset)?;
        let mut config = preset.meta;
        if let Some(n) = self.epochs {
            config.epochs = n;
        }
        config.kitchen_scene = self.scene.unwrap_or(config.kitchen_scene);
        config.threads = common.workers_or(config.threads);
        let device = common.torch_device()?;
        let seed = common.seed_or(preset.seed);
        let r = run_meta(&self.out, &config, &self.skills, seed, device, None)?;
        let last = r.rows.last();
        println!(
            "{} epochs ({} warm-up episodes) in {:.0} s; last posterior-episode return {:.2} → {}",
            r.rows.len(),
            r.warmup_episodes,
            r.seconds,
            last.map_or(f64::NAN, |l| l.post_return),
            r.artefact.display()
        );
        Ok(())
    }
}

/// BC+MAML's meta-training on a preset's training tasks (`[meta]`'s) with its `[bc_maml]`
/// settings, over a BC policy (resumes from `--out`'s checkpoint).
#[derive(Args)]
pub struct BcMamlMetaTrainArgs {
    /// A preset whose `[meta]` tasks, `[bc_maml]` table and seed to use.
    #[arg(long, default_value = "maze-quick")]
    preset: String,
    /// The BC policy's artefact (`RUN/bc/bc.safetensors`, from `simpl skills bc`).
    #[arg(long)]
    bc: PathBuf,
    #[arg(long)]
    out: PathBuf,
    /// Overrides the preset's outer steps.
    #[arg(long)]
    iterations: Option<usize>,
}

impl BcMamlMetaTrainArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let preset = Preset::load(&self.preset)?;
        let mut settings = preset.bc_maml;
        if let Some(n) = self.iterations {
            settings.iterations = n;
        }
        settings.threads = common.workers_or(settings.threads);
        let device = common.torch_device()?;
        let seed = common.seed_or(preset.seed);
        let training = TrainingTasks::of_meta(&preset.meta);
        let r = run_bc_maml_meta(
            &self.out, &training, &settings, &self.bc, seed, device, None,
        )?;
        let last = r.rows.last();
        println!(
            "{} outer steps in {:.0} s; last success before / after adaptation {:.3} / {:.3} → {}",
            r.rows.len(),
            r.seconds,
            last.map_or(f64::NAN, |l| l.pre_success),
            last.map_or(f64::NAN, |l| l.post_success),
            r.artefact.display()
        );
        Ok(())
    }
}
