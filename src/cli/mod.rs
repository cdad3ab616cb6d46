//! The `simpl` executable's subcommands, one module each; `main.rs` only dispatches. The
//! library is `simpl`; these modules belong to the executable.

use anyhow::Result;
use clap::Args;
use simpl::env::maze::LAYOUT_NAMES;
use simpl::nn::{DevicePreference, select_device};
use tch::Device;

pub mod data;
pub mod expert;
pub mod info;
pub mod meta;
pub mod run;
pub mod skills;
pub mod target;

/// Options every subcommand takes, given before or after its name.
#[derive(Args, Debug, Clone)]
pub struct Common {
    /// Where the networks run.
    #[arg(long, global = true, default_value = "auto")]
    pub device: DevicePreference,
    /// Worker threads for rollouts and data generation, and libtorch's in phase 1 (the RL
    /// loops keep libtorch on one) [default: the preset's; without a preset every core].
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// The run's seed [default: the preset's; without a preset 0].
    #[arg(long, global = true)]
    pub seed: Option<u64>,
}

impl Common {
    /// The seed, falling back to the preset's (or 0).
    pub fn seed_or(&self, preset: u64) -> u64 {
        self.seed.unwrap_or(preset)
    }

    /// Worker threads for rollouts and generation (0: every core); results do not depend on
    /// them.
    pub fn workers_or(&self, preset: usize) -> usize {
        self.threads.unwrap_or(preset)
    }

    /// The device, with libtorch's thread count set (0 leaves libtorch's default): the one
    /// place the executable sets it.
    pub fn torch_device(&self, preset_threads: usize) -> Result<Device> {
        Ok(select_device(
            self.device,
            self.threads.unwrap_or(preset_threads),
        )?)
    }
}

/// `--layout`: one of the bundled maze layouts, checked (and listed in `--help`) by clap.
pub fn layout_parser() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(LAYOUT_NAMES)
}
