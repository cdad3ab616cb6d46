//! `simpl data`: generate, inspect and export the offline datasets.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use simpl::data::ant::{AntDataConfig, AntSource};
use simpl::data::kitchen::{KitchenDataConfig, generate_kitchen};
use simpl::data::maze::{MazeDataConfig, MazeSource};
use simpl::data::{Dataset, Target, export_npz, generate};
use simpl::env::kitchen::KitchenSceneKind;
use simpl::env::maze::MazePhysics;
use simpl::experiment::ant_controller::AntController;

use super::{Common, LayoutName};

#[derive(Subcommand)]
pub enum DataCommand {
    /// The maze dataset: the waypoint expert between random reachable cells (resumable).
    Maze {
        #[arg(long, default_value = "datasets/generated/maze")]
        out: PathBuf,
        #[arg(long, default_value_t = 1_000_000)]
        transitions: usize,
        /// Gaussian action noise σ (D4RL's noisy variant: 0.5).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        noise: f64,
        #[arg(long, value_enum, default_value = "simpl-seed0")]
        layout: LayoutName,
        /// The simulator the episodes are recorded in.
        #[arg(long, value_enum, default_value_t = MazePhysics::Mujoco)]
        physics: MazePhysics,
    },
    /// The ant maze dataset (D4RL antmaze style): the trained goal-reaching controller along
    /// the waypoint planner's path between random free cells, N(0, 0.2²) action noise; only
    /// episodes that reach their goal are kept (resumable).
    Ant {
        #[arg(long, default_value = "datasets/generated/ant")]
        out: PathBuf,
        /// The trained controller (a controller.safetensors or its run directory) [default:
        /// the published one, or the config's].
        #[arg(long)]
        controller: Option<PathBuf>,
        /// A TOML `AntDataConfig`; fields left out keep their defaults.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Transitions to keep [default: 1M, or the config's].
        #[arg(long)]
        transitions: Option<usize>,
        /// The ant layout [default: ant-big, or the config's].
        #[arg(long, value_enum)]
        layout: Option<LayoutName>,
    },
    /// The kitchen dataset: IK-planned, teleop-style trajectories of 4 subtasks in the 24
    /// recorded orders (resumable). Writes stats.json with per-subtask and per-order success.
    Kitchen {
        #[arg(long, default_value = "datasets/generated/kitchen")]
        out: PathBuf,
        /// A TOML `KitchenDataConfig` (teleop style, env, attempts); fields left out keep
        /// their defaults.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Trajectories to keep [default: 600, or the config's].
        #[arg(long)]
        episodes: Option<usize>,
        /// The kitchen model to record in [default: primitive, or the config's `env.scene`].
        #[arg(long, value_enum)]
        scene: Option<KitchenSceneKind>,
    },
    /// Validate a dataset and print its counts.
    Info {
        dataset: PathBuf,
        /// Count what is readable of a damaged dataset, and list the damage.
        #[arg(long)]
        partial: bool,
    },
    /// Export a dataset as a D4RL-style .npz, or as a Minari dataset (through the Python
    /// package: `--out` is then the Minari dataset id, written under MINARI_DATASETS_PATH or
    /// ~/.minari/datasets).
    Export {
        dataset: PathBuf,
        /// The .npz file, or the Minari dataset id (`namespace/name-v0`).
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_enum, default_value_t = ExportFormat::Npz)]
        format: ExportFormat,
        /// Export what is readable of a damaged dataset (the damage is listed).
        #[arg(long)]
        partial: bool,
    },
}

/// What `data export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// D4RL-style arrays in one .npz (float32, as D4RL's).
    Npz,
    /// A Minari dataset (float64, each episode with its final observation), written by the
    /// Python package `simpl_gym` in the project's `.venv`.
    Minari,
}

/// The Python that has `simpl_gym`: `SIMPL_PYTHON`, else the project's `.venv`.
fn package_python() -> PathBuf {
    std::env::var_os("SIMPL_PYTHON").map_or_else(
        || std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"),
        PathBuf::from,
    )
}

/// Runs the Python package's Minari exporter on `dataset`, as dataset id `id`.
fn export_minari(dataset: &std::path::Path, id: &std::path::Path, partial: bool) -> Result<()> {
    if partial {
        bail!("--partial is for npz exports: a Minari dataset is written from a whole dataset");
    }
    let python = package_python();
    let probe = std::process::Command::new(&python)
        .args(["-c", "import simpl_gym.minari_export, minari"])
        .output();
    match probe {
        Ok(out) if out.status.success() => {}
        Ok(out) => bail!(
            "the Minari export runs through the Python package, which {} cannot import ({}): run scripts/setup",
            python.display(),
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
                .trim()
        ),
        Err(e) => bail!(
            "the Minari export runs through the Python package: cannot run {} ({e}); run scripts/setup or set SIMPL_PYTHON",
            python.display()
        ),
    }
    let status = std::process::Command::new(&python)
        .args(["-m", "simpl_gym.minari_export"])
        .arg(dataset)
        .arg(id)
        .status()
        .with_context(|| format!("running {}", python.display()))?;
    if !status.success() {
        bail!(
            "the Minari export of {} as {} failed (above)",
            dataset.display(),
            id.display()
        );
    }
    Ok(())
}

/// The dataset; with `partial`, what is readable of it, the damage printed to stderr.
fn load(dir: &std::path::Path, partial: bool) -> Result<Dataset> {
    if !partial {
        return Ok(Dataset::load(dir)?);
    }
    let (d, damage) = Dataset::load_partial(dir)?;
    for x in &damage {
        eprintln!(
            "damaged: {} ({}): {} of {} episodes readable",
            x.file.display(),
            x.reason,
            x.recovered,
            x.expected
        );
    }
    Ok(d)
}

fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?)
}

/// Runs one `simpl data` subcommand.
/// (`--seed`: the dataset's seed, default 0 or the config's; `--threads`: generator workers,
/// default every core.)
pub fn run(command: DataCommand, common: &Common) -> Result<()> {
    let threads = common.workers_or(0);
    match command {
        DataCommand::Maze {
            out,
            transitions,
            noise,
            layout,
            physics,
        } => {
            let config = MazeDataConfig {
                layout: layout.name().to_string(),
                seed: common.seed_or(0),
                transitions,
                action_noise: noise,
                physics,
                ..MazeDataConfig::default()
            };
            let source = MazeSource::new(config)?;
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
        DataCommand::Ant {
            out,
            controller,
            config,
            transitions,
            layout,
        } => {
            let mut config = match config {
                Some(path) => {
                    let text = std::fs::read_to_string(&path)
                        .with_context(|| format!("reading {}", path.display()))?;
                    toml::from_str::<AntDataConfig>(&text)
                        .with_context(|| format!("parsing {}", path.display()))?
                }
                None => AntDataConfig::default(),
            };
            config.transitions = transitions.unwrap_or(config.transitions);
            if let Some(l) = layout {
                config.layout = l.name().to_string();
            }
            config.seed = common.seed_or(config.seed);
            if let Some(c) = controller {
                config.controller = super::ant_controller::controller_file(&c)
                    .display()
                    .to_string();
            }
            let gait = AntController::load(Path::new(&config.controller), tch::Device::Cpu)?.gait();
            let source = AntSource::new(config.clone(), &gait)?;
            let start = std::time::Instant::now();
            let summary =
                thread_pool(threads)?.install(|| generate(&out, &source, config.target()))?;
            let seconds = start.elapsed().as_secs_f64();
            println!(
                "{} episodes, {} transitions in {} shards ({} resumed) in {seconds:.1} s \
                 ({:.0} env steps/s kept) → {}",
                summary.episodes,
                summary.transitions,
                summary.shards,
                summary.resumed_shards,
                summary.transitions as f64 / seconds.max(1e-9),
                out.display()
            );
        }
        DataCommand::Kitchen {
            out,
            config,
            episodes,
            scene,
        } => {
            let mut config = match config {
                Some(path) => KitchenDataConfig::from_toml_file(&path)?,
                None => KitchenDataConfig::default(),
            };
            config.episodes = episodes.unwrap_or(config.episodes);
            config.env.scene = scene.unwrap_or(config.env.scene);
            config.seed = common.seed_or(config.seed);
            let summary = generate_kitchen(&out, config, (threads > 0).then_some(threads))?;
            println!("{}", serde_json::to_string_pretty(&summary)?);
            println!(
                "{} trajectories in the {} scene in {:.0} s → {}",
                summary.generate.episodes,
                summary.scene,
                summary.seconds,
                out.display()
            );
        }
        DataCommand::Info { dataset, partial } => {
            let d = load(&dataset, partial)?;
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
        DataCommand::Export {
            dataset,
            out,
            format: ExportFormat::Minari,
            partial,
        } => export_minari(&dataset, &out, partial)?,
        DataCommand::Export {
            dataset,
            out,
            format: ExportFormat::Npz,
            partial,
        } => {
            let d = load(&dataset, partial)?;
            export_npz(&d, &out)?;
            println!("{} transitions → {}", d.transitions(), out.display());
        }
    }
    Ok(())
}
