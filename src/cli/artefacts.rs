//! `simpl publish` (a finished run's report and trained artefacts into a report directory),
//! `simpl eval` (the artefacts' zero-shot numbers on a task list), `simpl few-episode`
//! (the methods after only a few episodes of experience, from the artefacts) and `simpl
//! outcome-fidelity` (the artefacts' agent in both simulators of its environment).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use simpl::env::kitchen::KitchenTaskSet;
use simpl::env::maze::GoalSet;
use simpl::experiment::Preset;
use simpl::experiment::artefacts::{ARTEFACTS_DIR, MANIFEST, TrainedArtefacts, publish};
use simpl::experiment::evaluate::{TaskChoice, eval_markdown, evaluate_zero_shot, retarget};
use simpl::experiment::few_episode::{FewEpisodeStudy, run_few_episode_study};
use simpl::experiment::fidelity::{outcome_fidelity, write_outcome_report};
use simpl::experiment::target::Method;
use simpl::experiment::targets::TargetStage;
use simpl::table::write_csv;

use super::Common;
use super::target::open_from;

/// Copy a finished run's report (tables, figures, timings, configs; no checkpoints) into a
/// report directory, with its trained artefacts and their sha256 manifest in `artefacts/`.
#[derive(Args)]
pub struct PublishArgs {
    /// The run directory (`runs/<preset>`).
    run: PathBuf,
    /// The report directory (e.g. `reports/<preset>`).
    #[arg(long)]
    out: PathBuf,
}

impl PublishArgs {
    pub fn run(self, _: &Common) -> Result<()> {
        let p = publish(&self.run, &self.out)
            .with_context(|| format!("publishing {}", self.run.display()))?;
        println!(
            "{} report files ({:.1} MB) and {} artefacts in {}:",
            p.report_files,
            p.report_bytes as f64 / 1e6,
            p.manifest.files.len(),
            self.out.join(ARTEFACTS_DIR).display()
        );
        for f in &p.manifest.files {
            println!(
                "  {:<20} {:>10} bytes  sha256 {}",
                f.name, f.bytes, f.sha256
            );
        }
        println!(
            "manifest: {}",
            self.out.join(ARTEFACTS_DIR).join(MANIFEST).display()
        );
        Ok(())
    }
}

/// Copy a run directory for another machine, every finished stage's checkpoints sealed
/// (metadata and rows, no networks or replay buffers): the copy resumes the run where it stood,
/// reads its finished stages back as they were, and cannot extend them.
#[derive(Args)]
pub struct CarryArgs {
    /// The run directory (`runs/<preset>`).
    run: PathBuf,
    /// A new (or empty) directory for the copy, e.g. `carry/<preset>`.
    #[arg(long)]
    to: PathBuf,
    /// Leave out the PNG and SVG figures: each stage draws them again when the run reads it
    /// back (a third of a maze run's size).
    #[arg(long)]
    without_figures: bool,
}

impl CarryArgs {
    pub fn run(self, _: &Common) -> Result<()> {
        let stages = simpl::experiment::carry::carry(&self.run, &self.to, !self.without_figures)
            .with_context(|| format!("carrying {}", self.run.display()))?;
        for s in &stages {
            if s.finished {
                println!(
                    "  {:<14} finished: {} checkpoints sealed, {:.1} MB -> {:.3} MB",
                    s.stage,
                    s.sealed,
                    s.bytes_before as f64 / 1e6,
                    s.bytes_after as f64 / 1e6
                );
            } else {
                println!("  {:<14} unfinished: copied whole", s.stage);
            }
        }
        println!("{} carried to {}", self.run.display(), self.to.display());
        Ok(())
    }
}

/// Which trained agent runs zero-shot on which tasks and seeds: shared by `simpl eval` and
/// `simpl outcome-fidelity`.
#[derive(Args)]
pub struct ZeroShotSelection {
    /// A report directory (`artefacts/`, checked against the manifest) or a run directory.
    #[arg(long)]
    from: PathBuf,
    /// A maze goal list (`target`, another bundled name or an `x,y` CSV): every goal is
    /// evaluated [default: the preset's target tasks].
    #[arg(long)]
    goals: Option<GoalSet>,
    /// A kitchen task list (`target`, `train` or a CSV): every task is evaluated.
    #[arg(long, conflicts_with = "goals")]
    tasks: Option<KitchenTaskSet>,
    /// Only this task of the list.
    #[arg(long)]
    task: Option<usize>,
    /// Seeds, comma-separated [default: `--seed`, else the preset's target seeds].
    #[arg(long, value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    /// Evaluation episodes per task and seed (and simulator) after the conditioning ones.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
}

impl ZeroShotSelection {
    /// The artefacts, their preset and its target stage pointed at the chosen tasks and seeds,
    /// on `--threads` workers.
    fn open(&self, common: &Common) -> Result<(TrainedArtefacts, Preset, TargetStage)> {
        let trained = open_from(&self.from)?;
        let preset = trained.preset()?;
        let choice = TaskChoice {
            goals: self.goals.clone(),
            kitchen_tasks: self.tasks.clone(),
            task: self.task,
            seeds: self.seeds.clone().or(common.seed.map(|s| vec![s])),
        };
        let mut stage = retarget(&preset.target, &choice)?;
        stage.threads = common.workers_or(stage.threads);
        Ok((trained, preset, stage))
    }
}

/// Zero-shot SiMPL from trained artefacts: per task and seed, the conditioning episodes, e*,
/// then evaluation episodes with e* frozen and no fine-tuning; a table of the results.
#[derive(Args)]
pub struct EvalArgs {
    #[command(flatten)]
    select: ZeroShotSelection,
    /// Also write `zero-shot.md` and `zero-shot.csv` here.
    #[arg(long)]
    out: Option<PathBuf>,
}

impl EvalArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let start = std::time::Instant::now();
        let (trained, _, stage) = self.select.open(common)?;
        let episodes = self.select.episodes;
        let rows = evaluate_zero_shot(&trained, &stage, episodes, common.torch_device()?)?;
        let goals = stage.goal_list()?;
        let mut md = eval_markdown(
            &rows,
            stage.env,
            goals.as_deref(),
            stage.conditioning_episodes,
        );
        md.push_str(&format!(
            "\nArtefacts from `{}`{}; {:.0} s.\n",
            self.select.from.display(),
            trained.manifest().map_or(String::new(), |m| format!(
                " (preset {}, sha256 checked)",
                m.preset
            )),
            start.elapsed().as_secs_f64()
        ));
        println!("{md}");
        if let Some(out) = &self.out {
            simpl::files::create_dir_all(out).with_context(|| out.display().to_string())?;
            let path = out.join("zero-shot.md");
            std::fs::write(&path, &md).with_context(|| path.display().to_string())?;
            write_csv(&out.join("zero-shot.csv"), &rows)?;
        }
        Ok(())
    }
}

/// Fidelity of learning outcomes: the artefacts' SiMPL agent zero-shot in the high- and the
/// low-fidelity simulator of its environment (MuJoCo vs the light point maze, the mesh vs the
/// primitive kitchen), every task and seed in both from the same streams; `outcome.md`, `.csv`,
/// `.json` and the visited states' divergence (CSV and figure) in `--out`.
#[derive(Args)]
pub struct OutcomeFidelityArgs {
    #[command(flatten)]
    select: ZeroShotSelection,
    /// The report's directory.
    #[arg(long)]
    out: PathBuf,
}

impl OutcomeFidelityArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let start = std::time::Instant::now();
        let (trained, preset, stage) = self.select.open(common)?;
        let episodes = self.select.episodes;
        let report = outcome_fidelity(&trained, &stage, episodes, common.torch_device()?)?;
        let source = format!("{} (preset {})", self.select.from.display(), preset.name);
        let md = write_outcome_report(&self.out, &report, &source, start.elapsed().as_secs_f64())?;
        println!("{md}");
        println!("results in {}", self.out.display());
        Ok(())
    }
}

/// The few-episode study from trained artefacts: SiMPL conditioned on each of `--conditioning`
/// episodes then fine-tuned, SPiRL and SAC beside it, every run `--episodes` long on the
/// artefacts' target tasks; `few-episode.md`, `.csv` and figures in `--out`. Resumable: a
/// finished run is read back, an unfinished one resumes from its checkpoint.
#[derive(Args)]
pub struct FewEpisodeArgs {
    /// A report directory (`artefacts/`, checked against the manifest) or a run directory.
    #[arg(long)]
    from: PathBuf,
    /// SiMPL's conditioning counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2,5,10,20")]
    conditioning: Vec<usize>,
    /// Episodes per run (0 to N − 1), the same for every method.
    #[arg(long, default_value_t = 21)]
    episodes: usize,
    /// Baselines beside SiMPL, comma-separated (`spirl`, `sac`).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "spirl,sac")]
    baselines: Vec<Method>,
    /// Seeds, comma-separated [default: the preset's target seeds].
    #[arg(long, value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    /// The study's directory.
    #[arg(long)]
    out: PathBuf,
}

impl FewEpisodeArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        let start = std::time::Instant::now();
        let trained = open_from(&self.from)?;
        let preset = trained.preset()?;
        let choice = TaskChoice {
            seeds: self.seeds.clone(),
            ..TaskChoice::default()
        };
        let mut stage = retarget(&preset.target, &choice)?;
        stage.threads = common.workers_or(stage.threads);
        // The study refuses a method it does not run, naming it.
        let study = FewEpisodeStudy {
            conditioning: self.conditioning.clone(),
            episodes: self.episodes,
            baselines: self.baselines.clone(),
        };
        simpl::files::create_dir_all(&self.out).with_context(|| self.out.display().to_string())?;
        let lines =
            run_few_episode_study(&self.out, &trained, &stage, &study, common.torch_device()?)?;
        println!(
            "{} lines, {} runs each, in {:.0} s: {}",
            lines.len(),
            lines.first().map_or(0, |l| l.curve.runs.len()),
            start.elapsed().as_secs_f64(),
            self.out.join("few-episode.md").display()
        );
        Ok(())
    }
}
