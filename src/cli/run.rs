//! `simpl run`: a preset's whole pipeline.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use simpl::experiment::{Preset, run_pipeline};

use super::Common;

/// Run a preset's pipeline: expert check, dataset, skills, meta-training, SiMPL and the
/// baselines on the target tasks, and the report (resumes where it stopped).
#[derive(Args)]
pub struct RunArgs {
    /// A preset name in presets/ or a path to a TOML file.
    #[arg(long, default_value = "maze-quick")]
    preset: String,
    /// Parent folder of the run directory.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
}

impl RunArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let mut preset = Preset::load(&self.preset)?;
        preset.seed = common.seed_or(preset.seed);
        if let Some(n) = common.threads {
            preset.expert.threads = n;
            preset.meta.threads = n;
            preset.target.threads = n;
            preset.data_threads = n;
        }
        // Phase 1 keeps the preset's libtorch threads: they change its results (its
        // checkpoint refuses another number).
        let device = common.torch_device()?;
        let report = run_pipeline(&preset, &self.out, device)?;
        println!("{report}");
        println!("results in {}", self.out.join(&preset.name).display());
        Ok(())
    }
}
