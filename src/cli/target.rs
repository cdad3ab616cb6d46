//! `simpl train` (SAC or SPiRL) and `simpl adapt` (SiMPL's phase 3) on target tasks.
//!
//! With `--preset`, the run is the one the preset's pipeline makes for that task and seed
//! (its `[target]` table: episodes, horizon, widths, goal list), so a report's runs can be
//! reproduced one by one; with `--from`, the same from a report (or run) directory's trained
//! artefacts and preset, on its target tasks or on a goal or task list of one's own; without
//! either, the paper's settings.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use simpl::env::kitchen::{KitchenSceneKind, KitchenTaskSet};
use simpl::env::maze::GoalSet;
use simpl::experiment::Preset;
use simpl::experiment::artefacts::TrainedArtefacts;
use simpl::experiment::evaluate::{TaskChoice, retarget};
use simpl::experiment::target::{
    Artefacts, EnvKind, EpisodeRow, Method, TargetConfig, run_target_with,
};
use simpl::experiment::targets::{TargetStage, run_targets, with_goals};
use simpl::experiment::task_lists::with_kitchen_tasks;

use super::Common;

/// Which task, and where its settings come from.
#[derive(Args)]
pub struct TaskArgs {
    /// A preset whose `[target]` table sets the run (name in presets/ or a TOML path);
    /// `--env`, `--goals` and `--horizon` then come from it.
    #[arg(long)]
    preset: Option<String>,
    /// A report directory (its `artefacts/`, checked against their manifest) or a run
    /// directory: the trained artefacts, and the preset whose `[target]` table sets the runs.
    /// Without `--task`, every task of the list runs, each in `OUT/<method>-task<T>-seed<S>`.
    #[arg(long, conflicts_with_all = ["preset", "env", "horizon"])]
    from: Option<PathBuf>,
    #[arg(long, default_value = "maze", conflicts_with = "preset")]
    env: EnvKind,
    /// Index into the goal list (maze) or into the kitchen task list (`--tasks`) [default:
    /// 0; with `--from`, every task of the list].
    #[arg(long)]
    task: Option<usize>,
    /// The maze's goal list: `target` (SiMPL's 10), another bundled name, or a CSV file
    /// (`x,y` header, one goal per line) [default: target, or the preset's with `--from`].
    #[arg(long, conflicts_with = "preset")]
    goals: Option<GoalSet>,
    /// The kitchen's task list `--task` indexes: `target` (SiMPL's 10), `train` or a task CSV
    /// file (a header, then four distinct subtask indices 0-6 per row).
    #[arg(long, conflicts_with = "preset")]
    tasks: Option<KitchenTaskSet>,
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
        let task = self.task.unwrap_or(0);
        let mut config = match &self.preset {
            Some(name) => {
                let preset = Preset::load(name)?;
                let seed = common.seed_or(preset.seed);
                preset.target.config(method, task, seed)?
            }
            None => {
                let paper = TargetConfig {
                    task,
                    seed: common.seed_or(0),
                    horizon: self.horizon,
                    ..TargetConfig::paper(method, self.env)
                };
                let goals = self.goals.clone().unwrap_or(if self.env == EnvKind::Ant {
                    GoalSet::AntTarget
                } else {
                    GoalSet::Target
                });
                let tasks = self.tasks.clone().unwrap_or(KitchenTaskSet::TARGET);
                with_kitchen_tasks(with_goals(paper, &goals)?, &tasks)?
            }
        };
        if let Some(n) = self.episodes {
            config.episodes = n;
        }
        config.kitchen_scene = self.scene.unwrap_or(config.kitchen_scene);
        Ok(config)
    }

    /// The runs `--from` makes: the artefacts' preset's target stage on the chosen tasks, one
    /// seed (`--seed`, else the preset's).
    fn stage_of(&self, artefacts: &TrainedArtefacts, common: &Common) -> Result<TargetStage> {
        let preset = artefacts.preset()?;
        let choice = TaskChoice {
            goals: self.goals.clone(),
            kitchen_tasks: self.tasks.clone(),
            task: self.task,
            seeds: Some(vec![common.seed_or(preset.seed)]),
        };
        let mut stage = retarget(&preset.target, &choice)?;
        if let Some(n) = self.episodes {
            stage.episodes = n;
        }
        stage.kitchen_scene = self.scene.unwrap_or(stage.kitchen_scene);
        if let Some(n) = common.threads {
            stage.threads = n;
        }
        Ok(stage)
    }

    /// Runs `method` as the arguments say: one run in `--out`, or with `--from` and no
    /// `--task` every task of the list beside each other; prints each run's result.
    fn run(
        &self,
        method: Method,
        common: &Common,
        artefacts: Artefacts<'_>,
        conditioning: Option<usize>,
    ) -> Result<()> {
        let start = std::time::Instant::now();
        let Some(from) = &self.from else {
            let mut config = self.config(method, common)?;
            if let Some(n) = conditioning {
                config.conditioning_episodes = n;
            }
            let rows =
                run_target_with(&self.out, &config, artefacts, common.torch_device()?, None)?;
            println!(
                "{} in {:.0} s → {}",
                summary(&rows),
                start.elapsed().as_secs_f64(),
                self.out.display()
            );
            return Ok(());
        };
        let trained = open_from(from)?;
        let artefacts = Artefacts {
            meta: (method == Method::Simpl)
                .then(|| trained.meta())
                .transpose()?,
            ..trained.for_target()
        };
        let mut stage = self.stage_of(&trained, common)?;
        if let Some(n) = conditioning {
            stage.conditioning_episodes = n;
        }
        let device = common.torch_device()?;
        if let Some(task) = self.task {
            let config = stage.config(method, task, stage.seeds[0])?;
            let rows = run_target_with(&self.out, &config, artefacts, device, None)?;
            println!("task {task}: {} → {}", summary(&rows), self.out.display());
            return Ok(());
        }
        let curve = run_targets(&self.out, method, &stage, artefacts, device)?;
        for run in &curve.runs {
            let tuned = &run.scores[curve.conditioning.min(run.scores.len())..];
            println!(
                "task {} seed {}: mean score over the {} episodes after conditioning {:.2}",
                run.task,
                run.seed,
                tuned.len(),
                tuned.iter().sum::<f64>() / tuned.len().max(1) as f64
            );
        }
        println!(
            "{} runs in {:.0} s → {}",
            curve.runs.len(),
            start.elapsed().as_secs_f64(),
            self.out.display()
        );
        Ok(())
    }
}

/// Opens `--from`, saying which option named the directory.
pub fn open_from(dir: &Path) -> Result<TrainedArtefacts> {
    TrainedArtefacts::open(dir).with_context(|| format!("--from {}", dir.display()))
}

/// A run's rows in one line: episodes, conditioning, success after conditioning.
fn summary(rows: &[EpisodeRow]) -> String {
    let tuned: Vec<&EpisodeRow> = rows.iter().filter(|r| !r.conditioning).collect();
    let conditioning = rows.len() - tuned.len();
    let last = &tuned[tuned.len().saturating_sub(20)..];
    format!(
        "{} episodes{}; success over the last {}: {:.0}%",
        rows.len(),
        if conditioning > 0 {
            format!(" ({conditioning} conditioning)")
        } else {
            String::new()
        },
        last.len(),
        100.0 * success_rate(last.iter().copied())
    )
}

/// Train SAC, SPiRL, PEARL, PEARL-ft, BC+PEARL, MTRL or BC+MAML on target tasks (resumes from the run directory's checkpoint).
#[derive(Args)]
pub struct TrainArgs {
    #[arg(long, default_value = "spirl")]
    method: Method,
    #[command(flatten)]
    task: TaskArgs,
    /// The skills artefact (SPiRL) [with `--from`: the directory's].
    #[arg(long, conflicts_with = "from")]
    skills: Option<PathBuf>,
    /// PEARL's meta-trained artefact, `pearl.safetensors` (PEARL, PEARL-ft).
    #[arg(long, conflicts_with = "from")]
    pearl: Option<PathBuf>,
    /// BC+PEARL's meta-trained artefact, `RUN/bc-pearl/meta.safetensors` (with `--skills
    /// RUN/bc/bc.safetensors`).
    #[arg(long, conflicts_with = "from")]
    meta: Option<PathBuf>,
    /// MTRL's distilled policy, `RUN/mtrl/distill/mtrl.safetensors` (with `--skills`).
    #[arg(long, conflicts_with = "from")]
    mtrl: Option<PathBuf>,
    /// BC+MAML's meta-trained policy, `RUN/bc-maml/bc-maml.safetensors` (with `--skills
    /// RUN/bc/bc.safetensors`).
    #[arg(long, conflicts_with = "from")]
    maml: Option<PathBuf>,
}

impl TrainArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        if self.method == Method::Simpl {
            bail!("SiMPL's target runs are `simpl adapt` (they need the meta-trained artefact)");
        }
        for (method, given, what) in [
            (
                Method::BcPearl,
                self.meta.is_some(),
                "--meta RUN/bc-pearl/meta.safetensors",
            ),
            (
                Method::Mtrl,
                self.mtrl.is_some(),
                "--mtrl RUN/mtrl/distill/mtrl.safetensors",
            ),
            (
                Method::BcMaml,
                self.maml.is_some(),
                "--maml RUN/bc-maml/bc-maml.safetensors",
            ),
        ] {
            if self.method == method && (!given || self.task.from.is_some()) {
                bail!("--method {method:?} needs {what} and --skills, and no --from");
            }
        }
        if self.method.is_pearl() && (self.pearl.is_none() || self.task.from.is_some()) {
            bail!(
                "--method {:?} needs --pearl PATH (PEARL's pearl.safetensors) and no --from (report directories do not carry PEARL's artefact)",
                self.method
            );
        }
        let artefacts = Artefacts {
            skills: self.skills.as_deref(),
            pearl: self.pearl.as_deref(),
            meta: self.meta.as_deref(),
            mtrl: self.mtrl.as_deref(),
            maml: self.maml.as_deref(),
        };
        self.task.run(self.method, common, artefacts, None)
    }
}

/// Phase 3: SiMPL on target tasks: conditioning episodes, then fine-tuning.
#[derive(Args)]
pub struct AdaptArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// The phase-1 skills artefact [with `--from`: the directory's].
    #[arg(long, required_unless_present = "from", conflicts_with = "from")]
    skills: Option<PathBuf>,
    /// The phase-2 artefact (`meta.safetensors`) [with `--from`: the directory's].
    #[arg(long, required_unless_present = "from", conflicts_with = "from")]
    meta: Option<PathBuf>,
    /// Conditioning episodes [default: the preset's, else 20].
    #[arg(long)]
    conditioning: Option<usize>,
}

impl AdaptArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let artefacts = Artefacts {
            skills: self.skills.as_deref(),
            meta: self.meta.as_deref(),
            ..Artefacts::default()
        };
        self.task
            .run(Method::Simpl, common, artefacts, self.conditioning)
    }
}

fn success_rate<'a>(rows: impl Iterator<Item = &'a EpisodeRow>) -> f64 {
    let (n, wins) = rows.fold((0usize, 0usize), |(n, w), r| {
        (n + 1, w + usize::from(r.success))
    });
    wins as f64 / n.max(1) as f64
}
