//! `simpl train` (SAC or SPiRL) and `simpl adapt` (SiMPL's phase 3) on one target task.
//!
//! With `--preset`, the run is the one the preset's pipeline makes for that task and seed
//! (its `[target]` table: episodes, horizon, widths, goal list), so a report's runs can be
//! reproduced one by one; without it, the paper's settings.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use simpl::env::kitchen::{KitchenSceneKind, KitchenTaskSet};
use simpl::env::maze::GoalSet;
use simpl::experiment::Preset;
use simpl::experiment::target::{
    Artefacts, EnvKind, EpisodeRow, Method, TargetConfig, run_target_with,
};
use simpl::experiment::targets::with_goals;
use simpl::experiment::task_lists::with_kitchen_tasks;

use super::Common;

/// Which task, and where its settings come from.
#[derive(Args)]
pub struct TaskArgs {
    /// A preset whose `[target]` table sets the run (name in presets/ or a TOML path);
    /// `--env`, `--goals` and `--horizon` then come from it.
    #[arg(long)]
    preset: Option<String>,
    #[arg(long, default_value = "maze", conflicts_with = "preset")]
    env: EnvKind,
    /// Index into the goal list (maze) or into the kitchen task list (`--tasks`).
    #[arg(long, default_value_t = 0)]
    task: usize,
    /// The maze's goal list: `target` (SiMPL's 10), another bundled name, or a CSV file
    /// (`x,y` header, one goal per line).
    #[arg(long, default_value = "target", conflicts_with = "preset")]
    goals: GoalSet,
    /// The kitchen's task list `--task` indexes: `target` (SiMPL's 10), `train` or a task CSV
    /// file (a header, then four distinct subtask indices 0-6 per row).
    #[arg(long, default_value = "target", conflicts_with = "preset")]
    tasks: KitchenTaskSet,
    /// Total episodes (SiMPL: the conditioning episodes included) [default: the preset's,
    /// else the paper's].
    #[arg(long)]
    episodes: Option<usize>,
    /// Low-level horizon (0: the task's).
    #[arg(long, default_value_t = 0, conflicts_with = "preset")]
    horizon: usize,
    /// The kitchen model the episodes run in [default: primitive, or the preset's
    /// `target.kitchen_scene`].
    #[arg(long, value_enum)]
    scene: Option<KitchenSceneKind>,
    #[arg(long)]
    out: PathBuf,
}

impl TaskArgs {
    /// The run's config: the preset's for this task and seed, or the paper's.
    fn config(&self, method: Method, common: &Common) -> Result<TargetConfig> {
        let mut config = match &self.preset {
            Some(name) => {
                let preset = Preset::load(name)?;
                let seed = common.seed_or(preset.seed);
                preset.target.config(method, self.task, seed)?
            }
            None => {
                let paper = TargetConfig {
                    task: self.task,
                    seed: common.seed_or(0),
                    horizon: self.horizon,
                    ..TargetConfig::paper(method, self.env)
                };
                with_kitchen_tasks(with_goals(paper, &self.goals)?, &self.tasks)?
            }
        };
        if let Some(n) = self.episodes {
            config.episodes = n;
        }
        config.kitchen_scene = self.scene.unwrap_or(config.kitchen_scene);
        Ok(config)
    }
}

/// Train SAC or SPiRL on one target task (resumes from the run directory's checkpoint).
#[derive(Args)]
pub struct TrainArgs {
    #[arg(long, default_value = "spirl")]
    method: Method,
    #[command(flatten)]
    task: TaskArgs,
    /// The skills artefact (SPiRL).
    #[arg(long)]
    skills: Option<PathBuf>,
}

impl TrainArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        if self.method == Method::Simpl {
            bail!("SiMPL's target runs are `simpl adapt` (they need the meta-trained artefact)");
        }
        let config = self.task.config(self.method, common)?;
        let device = common.torch_device()?;
        let start = std::time::Instant::now();
        let artefacts = Artefacts {
            skills: self.skills.as_deref(),
            meta: None,
        };
        let rows = run_target_with(&self.task.out, &config, artefacts, device, None)?;
        let last = &rows[rows.len().saturating_sub(20)..];
        println!(
            "{} episodes in {:.0} s; success over the last {}: {:.0}% → {}",
            rows.len(),
            start.elapsed().as_secs_f64(),
            last.len(),
            100.0 * success_rate(last.iter()),
            self.task.out.display()
        );
        Ok(())
    }
}

/// Phase 3: SiMPL on one target task: conditioning episodes, then fine-tuning.
#[derive(Args)]
pub struct AdaptArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// The phase-1 skills artefact.
    #[arg(long)]
    skills: PathBuf,
    /// The phase-2 artefact (`meta.safetensors`).
    #[arg(long)]
    meta: PathBuf,
    /// Conditioning episodes [default: the preset's, else 20].
    #[arg(long)]
    conditioning: Option<usize>,
}

impl AdaptArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let mut config = self.task.config(Method::Simpl, common)?;
        if let Some(n) = self.conditioning {
            config.conditioning_episodes = n;
        }
        let device = common.torch_device()?;
        let artefacts = Artefacts {
            skills: Some(&self.skills),
            meta: Some(&self.meta),
        };
        let rows = run_target_with(&self.task.out, &config, artefacts, device, None)?;
        let tuned: Vec<&EpisodeRow> = rows.iter().filter(|r| !r.conditioning).collect();
        println!(
            "{} episodes ({} conditioning); success over the fine-tuning episodes {:.0}% → {}",
            rows.len(),
            rows.len() - tuned.len(),
            100.0 * success_rate(tuned.into_iter()),
            self.task.out.display()
        );
        Ok(())
    }
}

fn success_rate<'a>(rows: impl Iterator<Item = &'a EpisodeRow>) -> f64 {
    let (n, wins) = rows.fold((0usize, 0usize), |(n, w), r| {
        (n + 1, w + usize::from(r.success))
    });
    wins as f64 / n.max(1) as f64
}
