//! `simpl meta-train`: phase 2 on a preset's training tasks.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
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
