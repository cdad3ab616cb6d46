//! `simpl skills`: phase 1, training the skill model or evaluating a trained one.

use std::path::PathBuf;

use anyhow::Result;
use clap::Subcommand;
use simpl::data::Dataset;
use simpl::env::EnvKind;
use simpl::experiment::Preset;
use simpl::experiment::skill_reconstruction::reconstruction_report;
use simpl::experiment::skills::{evaluate_kitchen_skills, evaluate_skills};
use simpl::skill::eval::ArmResult;
use simpl::skill::{
    FrozenSkills, SkillConfig, SkillTrainReport, Split, load_trained_model, train_bc, train_skills,
};

use super::Common;

#[derive(Subcommand)]
pub enum SkillsCommand {
    /// Train on a dataset (resumes from the run directory's checkpoint).
    Train {
        #[arg(long, default_value = "maze-quick")]
        preset: String,
        #[arg(long)]
        dataset: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Train the behaviour-cloning policy (BC+PEARL's prior) on a dataset, with the preset's
    /// `[bc]` settings (resumes from the run directory's checkpoint).
    Bc {
        #[arg(long, default_value = "maze-quick")]
        preset: String,
        #[arg(long)]
        dataset: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Prior rollouts in the maze against N(0, I) skills and random actions.
    Eval {
        #[arg(long, default_value = "maze-quick")]
        preset: String,
        /// A skills.safetensors artefact.
        #[arg(long)]
        skills: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Kitchen: follow dataset trajectories with the skills the encoder reads from them, decoded
    /// closed loop and from the recorded states (what phase 1 can do, apart from the prior).
    Reconstruct {
        /// A phase-1 run directory (its checkpoint holds the encoder).
        #[arg(long)]
        run: PathBuf,
        /// The kitchen dataset it was trained on.
        #[arg(long)]
        dataset: PathBuf,
        /// Trajectories probed, spread evenly over the dataset.
        #[arg(long, default_value_t = 48)]
        episodes: usize,
        /// Where reconstruction.json and reconstruction.md go.
        #[arg(long)]
        out: PathBuf,
    },
}

/// The preset and the dataset it trains on, checked against each other.
fn preset_and_dataset(preset: &str, dataset: &std::path::Path) -> Result<(Preset, Dataset)> {
    let preset = Preset::load(preset)?;
    let data = Dataset::load(dataset)?;
    preset.check_dataset(&data)?;
    Ok((preset, data))
}

impl SkillsCommand {
    pub fn run(self, common: &Common) -> Result<()> {
        match self {
            SkillsCommand::Train {
                preset,
                dataset,
                out,
            } => {
                let (preset, data) = preset_and_dataset(&preset, &dataset)?;
                let (device, seed) = (common.torch_device()?, common.seed_or(preset.seed));
                let config = SkillConfig {
                    threads: common.threads.unwrap_or(preset.skills.threads),
                    ..preset.skills
                };
                let report = train_skills(&out, &data, &config, seed, device, None)?;
                print_skill_report(&report);
            }
            SkillsCommand::Bc {
                preset,
                dataset,
                out,
            } => {
                let (preset, data) = preset_and_dataset(&preset, &dataset)?;
                let (device, seed) = (common.torch_device()?, common.seed_or(preset.seed));
                let r = train_bc(&out, &data, &preset.bc, seed, device, None)?;
                let val: Vec<_> = r
                    .rows
                    .iter()
                    .filter(|m| m.split == Split::Validation)
                    .collect();
                println!(
                    "{} steps in {:.0} s; validation NLL {:.3} → {:.3} → {}",
                    preset.bc.steps,
                    r.seconds,
                    val.first().map_or(f64::NAN, |m| m.nll),
                    val.last().map_or(f64::NAN, |m| m.nll),
                    r.artefact.display()
                );
            }
            SkillsCommand::Eval {
                preset,
                skills,
                out,
            } => {
                let preset = Preset::load(&preset)?;
                let device = common.torch_device()?;
                let frozen = FrozenSkills::load(&skills, device)?;
                let seed = common.seed_or(preset.seed);
                if preset.env == EnvKind::Kitchen {
                    let md = evaluate_kitchen_skills(
                        &frozen,
                        preset.skill_eval.episodes,
                        280,
                        seed,
                        &out,
                    )?
                    .markdown;
                    println!("{md}");
                } else {
                    print_eval(&evaluate_skills(
                        preset.env,
                        &frozen,
                        &preset.skill_eval,
                        seed,
                        &out,
                    )?);
                }
            }
            SkillsCommand::Reconstruct {
                run,
                dataset,
                episodes,
                out,
            } => {
                if let Some(threads) = common.threads {
                    tch::set_num_threads(threads as i32);
                }
                let data = Dataset::load(&dataset)?;
                let trained = load_trained_model(&run, &data, common.torch_device()?)?;
                let (_, md) = reconstruction_report(
                    (&trained, &run),
                    &data,
                    episodes,
                    common.seed_or(0),
                    &out,
                )?;
                println!("{md}");
            }
        }
        Ok(())
    }
}

fn print_skill_report(report: &SkillTrainReport) {
    for m in report.validation() {
        println!(
            "step {:>6} validation reconstruction {:.5} kl {:.4} prior NLL {:.4}",
            m.step, m.reconstruction, m.kl, m.prior_nll
        );
    }
    println!(
        "artefact {} ({:.1} s)",
        report.artefact.display(),
        report.seconds
    );
}

fn print_eval(arms: &[ArmResult]) {
    for a in arms {
        println!(
            "{:?}: coverage {:.1}% ({}/{}), target goals touched {:.0}%, success on the target tasks {:.3}",
            a.arm,
            100.0 * a.coverage,
            a.cells_visited,
            a.cells_reachable,
            100.0 * a.target_goals_touched,
            a.target_success.iter().sum::<f64>() / a.target_success.len().max(1) as f64
        );
    }
}
