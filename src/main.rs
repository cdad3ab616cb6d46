//! The `simpl` command line.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use simpl::data::maze::{MazeDataConfig, MazeSource};
use simpl::data::{Dataset, Target, export_npz, generate};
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
    /// Generate, inspect or export offline datasets.
    Data {
        #[command(subcommand)]
        command: DataCommand,
    },
    /// Print the linked MuJoCo and libtorch versions and check that both run.
    Info {
        #[arg(long, default_value = "auto")]
        device: DevicePreference,
    },
}

#[derive(Subcommand)]
enum DataCommand {
    /// The maze dataset: the waypoint expert between random reachable cells (resumable).
    Maze {
        #[arg(long, default_value = "datasets/generated/maze")]
        out: PathBuf,
        #[arg(long, default_value_t = 1_000_000)]
        transitions: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Gaussian action noise σ (D4RL's noisy variant: 0.5).
        #[arg(long, default_value_t = 0.0)]
        noise: f64,
        #[arg(long, default_value = "simpl-seed0")]
        layout: String,
        /// 0 = every core.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Validate a dataset and print its counts.
    Info { dataset: PathBuf },
    /// Export a dataset as a D4RL-style .npz.
    Export {
        dataset: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?)
}

fn run_data(command: DataCommand) -> Result<()> {
    match command {
        DataCommand::Maze {
            out,
            transitions,
            seed,
            noise,
            layout,
            threads,
        } => {
            let config = MazeDataConfig {
                layout,
                seed,
                transitions,
                action_noise: noise,
                ..MazeDataConfig::default()
            };
            let source = MazeSource::new(config).map_err(anyhow::Error::msg)?;
            let target = Target {
                transitions: Some(transitions),
                episodes: None,
                shard_size: 256,
                max_indices: u64::MAX,
            };
            let start = std::time::Instant::now();
            let summary = thread_pool(threads)?.install(|| generate(&out, &source, target))?;
            println!(
                "{} episodes, {} transitions in {} shards ({} resumed) in {:.1} s → {}",
                summary.episodes,
                summary.transitions,
                summary.shards,
                summary.resumed_shards,
                start.elapsed().as_secs_f64(),
                out.display()
            );
        }
        DataCommand::Info { dataset } => {
            let d = Dataset::load(&dataset)?;
            let lengths: Vec<usize> = d.episodes.iter().map(|e| e.len()).collect();
            let mean = lengths.iter().sum::<usize>() as f64 / lengths.len().max(1) as f64;
            println!(
                "{}: env {}, generator {}, {} episodes, {} transitions (mean length {mean:.1}), layout {:?}",
                dataset.display(),
                d.manifest.env,
                d.manifest.generator,
                d.episodes.len(),
                d.transitions(),
                d.manifest.layout
            );
        }
        DataCommand::Export { dataset, out } => {
            let d = Dataset::load(&dataset)?;
            export_npz(&d, &out)?;
            println!("{} transitions → {}", d.transitions(), out.display());
        }
    }
    Ok(())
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
        Command::Data { command } => run_data(command)?,
        Command::Info { device } => {
            println!("MuJoCo {}", simpl::mujoco::version());
            let device = select_device(device, 0)?;
            let backend = Backend::probe(device);
            println!("libtorch: {}", serde_json::to_string(&backend)?);
        }
    }
    Ok(())
}
