//! Sweeps: a plan (a preset and the axes to vary) expanded into cells, each its own run
//! directory `runs/<plan>/cells/<cell>/`, with the stages the cells share (the dataset and
//! phase 1; phase 2 where an axis does not touch it) run once in `runs/<plan>/shared/` and
//! reused; a baseline's cell does not read `[meta]`, so axes over it leave the baseline one
//! cell. Two backends run the same units the same way (`simpl sweep unit`): local child
//! processes, at most `--jobs` at once, and Slurm job arrays, one per dependency level.
//! `collect` turns the finished cells into one report.

pub mod collect;
pub mod local;
pub mod overrides;
pub mod plan;
pub mod slurm;
pub mod unit;

pub use collect::{CollectError, collect};
pub use local::{LocalError, LocalSummary, UnitCommand, run_local};
pub use plan::{Plan, PlanError, Unit, UnitKind};
pub use slurm::SlurmSettings;
pub use slurm::{SlurmError, status, submit};
pub use unit::{UnitError, is_done, run_unit};
