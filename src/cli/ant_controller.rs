//! `simpl ant-controller`: train and evaluate the ant maze's goal-reaching controller.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Subcommand;
use simpl::experiment::ant_controller::{
    AntController, AntControllerConfig, ControllerEvaluation, EVALUATION_FILE, evaluate_controller,
    train_ant_controller,
};

use super::Common;

#[derive(Subcommand)]
pub enum AntControllerCommand {
    /// Train (or resume, or extend) the controller with SAC in open space; writes
    /// controller.safetensors, evaluation.json, metrics.csv and curves to `--out`.
    Train {
        #[arg(long, default_value = "runs/ant-controller")]
        out: PathBuf,
        /// A TOML `AntControllerConfig`; fields left out keep their defaults.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Training episodes [default: 600, or the config's].
        #[arg(long)]
        episodes: Option<usize>,
    },
    /// Evaluate a trained controller on random targets.
    Eval {
        /// A controller.safetensors, or the run directory holding one.
        controller: PathBuf,
        #[arg(long, default_value_t = 100)]
        targets: usize,
        /// Write the evaluation here as JSON [default: print only].
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

impl AntControllerCommand {
    pub fn run(self, common: &Common) -> Result<()> {
        match self {
            AntControllerCommand::Train {
                out,
                config,
                episodes,
            } => {
                let mut config = match config {
                    Some(path) => {
                        let text = std::fs::read_to_string(&path)
                            .with_context(|| format!("reading {}", path.display()))?;
                        toml::from_str::<AntControllerConfig>(&text)
                            .with_context(|| format!("parsing {}", path.display()))?
                    }
                    None => AntControllerConfig::default(),
                };
                if let Some(n) = episodes {
                    config.episodes = n;
                }
                let eval =
                    train_ant_controller(&out, &config, common.seed_or(0), common.torch_device()?)?;
                print_evaluation(&eval);
                println!("results in {}", out.display());
                Ok(())
            }
            AntControllerCommand::Eval {
                controller,
                targets,
                out,
            } => {
                let file = controller_file(&controller);
                let c = AntController::load(&file, common.torch_device()?)?;
                let eval = evaluate_controller(&c, &c.task, targets, common.seed_or(0))?;
                print_evaluation(&eval);
                if let Some(out) = out {
                    eval.write(&out)?;
                }
                Ok(())
            }
        }
    }
}

/// A run directory stands for its controller file.
pub fn controller_file(path: &Path) -> PathBuf {
    if path.is_dir() {
        path.join(simpl::experiment::ant_controller::CONTROLLER_FILE)
    } else {
        path.to_path_buf()
    }
}

fn print_evaluation(eval: &ControllerEvaluation) {
    println!(
        "{} random targets within {:.0} s: success {:.2}, mean speed toward the target {:.2} m/s, \
         {:.1} s to reach on average, {} falls ({} in a run directory)",
        eval.targets,
        eval.horizon_seconds,
        eval.success_rate,
        eval.mean_speed,
        eval.mean_seconds_to_reach,
        eval.falls,
        EVALUATION_FILE
    );
}
