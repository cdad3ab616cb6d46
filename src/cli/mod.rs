//! The `simpl` executable's subcommands, one module each; `main.rs` only dispatches. The
//! library is `simpl`; these modules belong to the executable.

use anyhow::Result;
use clap::Args;
use simpl::env::maze::LAYOUT_NAMES;
use simpl::nn::{DevicePreference, select_device};
use tch::Device;

pub mod ant_controller;
pub mod artefacts;
pub mod data;
pub mod expert;
pub mod info;
pub mod meta;
pub mod render;
pub mod run;
pub mod skills;
pub mod sweep;
pub mod target;

/// Options every subcommand takes, given before or after its name.
#[derive(Args, Debug, Clone)]
pub struct Common {
    /// Where the networks run.
    #[arg(long, global = true, default_value = "auto")]
    pub device: DevicePreference,
    /// Worker threads for rollouts and data generation; for `skills train`, libtorch's in
    /// phase 1 (which change its floating-point results, so a run keeps the number it started
    /// with) [default: the preset's; without a preset every core].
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

    /// The device. libtorch's thread count is set where it matters: by phase 1 from its
    /// config's `threads`, and to one by the RL loops.
    pub fn torch_device(&self) -> Result<Device> {
        Ok(select_device(self.device, 0)?)
    }
}

/// `--layout`: one of the bundled maze layouts, as a value clap parses, checks and lists in
/// `--help` (its variants are the layout table's names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayoutName(&'static str);

impl LayoutName {
    /// The layout's name, as `Layout::named` takes it.
    pub fn name(self) -> &'static str {
        self.0
    }
}

impl clap::ValueEnum for LayoutName {
    fn value_variants<'a>() -> &'a [Self] {
        static ALL: std::sync::OnceLock<Vec<LayoutName>> = std::sync::OnceLock::new();
        ALL.get_or_init(|| LAYOUT_NAMES.iter().map(|&n| LayoutName(n)).collect())
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.0))
    }
}
