//! `simpl expert` and `simpl fidelity`: the physics checks.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use simpl::env::kitchen::KitchenSceneKind;
use simpl::env::maze::GoalSet;
use simpl::experiment::ant_controller::AntController;
use simpl::experiment::ant_expert::run_ant_expert;
use simpl::experiment::fidelity::kitchen::{
    KitchenFidelityConfig, run_kitchen_fidelity, write_kitchen_report,
};
use simpl::experiment::fidelity::{FidelityConfig, run_fidelity, write_report};
use simpl::experiment::run_dir::{expert_markdown, waypoint_expert_title};
use simpl::experiment::target::EnvKind;
use simpl::experiment::{ExpertStage, run_expert_stage};

use super::{Common, LayoutName};

/// Which expert `simpl expert` rolls out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExpertEnv {
    /// D4RL's maze2d waypoint expert in the point maze.
    Maze,
    /// The trained goal-reaching controller along the waypoint planner's path in the ant maze.
    Ant,
}

/// Roll out the D4RL waypoint expert on a goal list (point maze), or the ant controller on a
/// layout's D4RL task (ant maze), and print success and steps/s.
#[derive(Args)]
pub struct ExpertArgs {
    #[arg(long, value_enum, default_value = "maze")]
    env: ExpertEnv,
    /// Point maze: a bundled goal list (train40, train20, train10, target, narrow-...) or a
    /// CSV file (the ant runs its layout's D4RL task, whose goals are its `G` cells).
    #[arg(long, default_value = "target")]
    goals: GoalSet,
    /// The layout [default: simpl-seed0 for the maze, ant-umaze for the ant].
    #[arg(long, value_enum)]
    layout: Option<LayoutName>,
    /// Episodes per goal (maze) or in all (ant).
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// Ant: the trained controller (a controller.safetensors or its run directory; the
    /// published one by default).
    #[arg(long, default_value = "reports/ant-controller")]
    controller: PathBuf,
}

impl ExpertArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        if self.env == ExpertEnv::Ant {
            let layout = self.layout.map_or("ant-umaze", LayoutName::name);
            let file = super::ant_controller::controller_file(&self.controller);
            let controller = AntController::load(&file, tch::Device::Cpu)?;
            let report = run_ant_expert(
                layout,
                &controller.gait(),
                self.episodes.max(1),
                common.seed_or(0),
                common.workers_or(0),
            )?;
            println!(
                "{}",
                expert_markdown(&report, &format!("Ant controller on {layout}"))
            );
            return Ok(());
        }
        let stage = ExpertStage {
            layout: self
                .layout
                .map_or("simpl-seed0", LayoutName::name)
                .to_string(),
            goals: self.goals,
            episodes_per_goal: self.episodes.max(1),
            threads: common.workers_or(0),
            ..ExpertStage::default()
        };
        let report = run_expert_stage(&stage, common.seed_or(0))?;
        println!(
            "{}",
            expert_markdown(&report, &waypoint_expert_title(&stage.layout))
        );
        Ok(())
    }
}

/// Compare simulators of different fidelity (JSON, CSV, plots, report): the MuJoCo point maze
/// with the lightweight one, or the primitive kitchen with the original mesh kitchen.
#[derive(Args)]
pub struct FidelityArgs {
    #[arg(long, default_value = "maze")]
    env: EnvKind,
    #[arg(long, default_value = "runs/fidelity")]
    out: PathBuf,
    /// Kitchen: the dataset whose trajectories are replayed in both scenes.
    #[arg(long, default_value = "datasets/generated/kitchen-600-s0")]
    dataset: PathBuf,
    /// Kitchen: the scene the dataset was recorded in.
    #[arg(long, value_enum, default_value = "primitive")]
    recorded_in: KitchenSceneKind,
    /// Kitchen: replay only the first this many trajectories (0: all).
    #[arg(long, default_value_t = 0)]
    episodes: usize,
    /// Kitchen: arm configurations sampled to find the link pairs that can touch.
    #[arg(long, default_value_t = 20_000)]
    pair_samples: usize,
    /// Kitchen: random action sequences run in both scenes.
    #[arg(long, default_value_t = 20)]
    random_sequences: usize,
    /// Kitchen: env steps of each random sequence.
    #[arg(long, default_value_t = 200)]
    random_steps: usize,
    /// Kitchen: env steps each replay holds the last servo targets after the recording ends,
    /// in both scenes (subtasks can still be credited).
    #[arg(long, default_value_t = 0)]
    hold: usize,
    /// Kitchen: first-step offsets ε (comma-separated) with which every trajectory is replayed
    /// again in the recording scene, the ceiling the other scene's share is read against
    /// (`--self-perturb` with no value: none).
    #[arg(long, value_delimiter = ',', num_args = 0.., default_value = "1e-6,1e-3")]
    self_perturb: Vec<f64>,
    /// Random start cells besides SiMPL's start.
    #[arg(long, default_value_t = 4)]
    starts: usize,
    /// Steps of each open-loop sequence.
    #[arg(long, default_value_t = 500)]
    steps: usize,
}

impl FidelityArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        if self.env == EnvKind::Ant {
            anyhow::bail!(
                "the ant maze has no lightweight counterpart to compare with: fidelity runs on `--env maze` or `--env kitchen`"
            );
        }
        if self.env == EnvKind::Kitchen {
            let config = KitchenFidelityConfig {
                dataset: self.dataset,
                recorded_in: self.recorded_in,
                episodes: self.episodes,
                threads: common.workers_or(0),
                pair_samples: self.pair_samples,
                random_sequences: self.random_sequences,
                random_steps: self.random_steps,
                seed: common.seed_or(0),
                hold_steps: self.hold,
                self_perturbations: self.self_perturb,
            };
            let report = run_kitchen_fidelity(&config)?;
            println!("{}", write_kitchen_report(&self.out, &report)?);
            println!("results in {}", self.out.display());
            return Ok(());
        }
        let config = FidelityConfig {
            seed: common.seed_or(0),
            random_starts: self.starts,
            open_loop_steps: self.steps,
            threads: common.workers_or(0),
            ..FidelityConfig::default()
        };
        let report = run_fidelity(&config)?;
        write_report(&self.out, &report)?;
        println!("{}", std::fs::read_to_string(self.out.join("report.md"))?);
        println!("results in {}", self.out.display());
        Ok(())
    }
}
