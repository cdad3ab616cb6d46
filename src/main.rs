//! The `simpl` command line.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use simpl::env::maze::GoalSet;
use simpl::experiment::fidelity::{FidelityConfig, run_fidelity, write_report};
use simpl::experiment::{ExpertStage, Preset, RunDir, run_expert_stage};
use simpl::nn::{Backend, DevicePreference, select_device};

#[derive(Parser)]
#[command(
    name = "simpl",
    version,
    about = "Skill-based meta-RL (SiMPL) on MuJoCo physics"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a preset's pipeline (for now: the waypoint expert on the SiMPL maze goals).
    Run {
        /// A preset name in presets/ or a path to a TOML file.
        #[arg(long, default_value = "maze-quick")]
        preset: String,
        /// Parent folder of the run directory.
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        /// Overrides the preset's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Roll out the D4RL waypoint expert on a SiMPL goal list and print success and steps/s.
    Expert {
        #[arg(long, default_value = "target")]
        goals: GoalSet,
        #[arg(long, default_value = "simpl-seed0")]
        layout: String,
        #[arg(long, default_value_t = 1)]
        episodes: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// 0 = every core.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Compare the MuJoCo point maze with the lightweight simulator (JSON, CSV, plots, report).
    Fidelity {
        #[arg(long, default_value = "runs/fidelity")]
        out: PathBuf,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Random start cells besides SiMPL's start.
        #[arg(long, default_value_t = 4)]
        starts: usize,
        /// Steps of each open-loop sequence.
        #[arg(long, default_value_t = 500)]
        steps: usize,
        /// 0 = every core.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Print the linked MuJoCo and libtorch versions and check that both run.
    Info {
        #[arg(long, default_value = "auto")]
        device: DevicePreference,
    },
}

fn print_expert(report: &simpl::experiment::ExpertReport) {
    println!("{}", simpl::experiment::run_dir::expert_markdown(report));
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Run { preset, out, seed } => {
            let mut preset = Preset::load(&preset)?;
            if let Some(seed) = seed {
                preset.seed = seed;
            }
            let run = RunDir::create(&out, &preset)?;
            tracing::info!("run {} → {}", preset.name, run.path().display());
            let report =
                run_expert_stage(&preset.expert, preset.seed).context("expert stage failed")?;
            run.write_expert(&report)?;
            print_expert(&report);
            println!("results in {}", run.path().display());
        }
        Command::Expert {
            goals,
            layout,
            episodes,
            seed,
            threads,
        } => {
            let stage = ExpertStage {
                layout,
                goals,
                episodes_per_goal: episodes.max(1),
                threads,
                ..ExpertStage::default()
            };
            let report = run_expert_stage(&stage, seed)?;
            print_expert(&report);
        }
        Command::Fidelity {
            out,
            seed,
            starts,
            steps,
            threads,
        } => {
            let config = FidelityConfig {
                seed,
                random_starts: starts,
                open_loop_steps: steps,
                threads,
                ..FidelityConfig::default()
            };
            let report = run_fidelity(&config)?;
            write_report(&out, &report)?;
            println!("{}", std::fs::read_to_string(out.join("report.md"))?);
            println!("results in {}", out.display());
        }
        Command::Info { device } => {
            println!("MuJoCo {}", simpl::mujoco::version());
            let device = select_device(device, 0)?;
            let backend = Backend::probe(device);
            println!("libtorch: {}", serde_json::to_string(&backend)?);
        }
    }
    Ok(())
}
