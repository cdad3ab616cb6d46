//! `simpl run`: a preset's whole pipeline; `simpl ablation`: the meta-RL ablation's report from runs.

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

/// The meta-RL ablation's report: the meta-training success of SiMPL, PEARL, BC+PEARL and
/// BC+MAML against environment steps, from one run directory per training distribution.
#[derive(Args)]
pub struct AblationArgs {
    /// A distribution's label and its run directory, `LABEL=DIR` (e.g. `easy=runs/maze-ablation-easy-quick`); repeat for each.
    #[arg(long = "run", required = true, value_parser = label_and_dir)]
    runs: Vec<(String, PathBuf)>,
    /// Where `report.md`, `ablation.csv` and the figures go.
    #[arg(long)]
    out: PathBuf,
}

fn label_and_dir(s: &str) -> Result<(String, PathBuf)> {
    let Some((label, dir)) = s.split_once('=') else {
        anyhow::bail!("{s:?}: expected LABEL=DIR");
    };
    if label.is_empty() || label.contains(['/', '\\']) {
        anyhow::bail!(
            "{s:?}: the label names a figure file, so it cannot be empty or hold a slash"
        );
    }
    Ok((label.to_string(), PathBuf::from(dir)))
}

impl AblationArgs {
    pub fn run(self) -> Result<()> {
        let report = simpl::experiment::ablation::ablation_report(&self.runs, &self.out)?;
        println!("{report}");
        println!("results in {}", self.out.display());
        Ok(())
    }
}
