//! `simpl sweep`: run a plan's cells locally or on Slurm, show their state, collect them.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use simpl::experiment::sweep::{
    Plan, UnitCommand, collect, is_done, run_local, run_unit, status, submit,
};

use super::Common;

/// Where a sweep's units run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// Child processes on this machine.
    Local,
    /// Slurm job arrays (`sbatch`), one per dependency level.
    Slurm,
}

/// The plan and where its runs go.
#[derive(Args, Clone)]
pub struct PlanArgs {
    /// The plan (TOML: `name`, `preset`, `[axes]`, `[slurm]`).
    plan: PathBuf,
    /// Parent folder of the sweep's directory (`<out>/<plan name>/`).
    #[arg(long, default_value = "runs")]
    out: PathBuf,
}

impl PlanArgs {
    fn load(&self) -> Result<Plan> {
        Ok(Plan::load(&self.plan, &self.out)?)
    }

    fn command(&self) -> Result<UnitCommand> {
        let abs = |p: &PathBuf| std::path::absolute(p).with_context(|| p.display().to_string());
        Ok(UnitCommand {
            exe: std::env::current_exe().context("the simpl executable's path")?,
            plan: abs(&self.plan)?,
            out: abs(&self.out)?,
        })
    }
}

/// Run every cell of a plan (resuming unfinished ones), or `status`, `collect`, `unit`.
#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    #[command(flatten)]
    plan: Option<PlanArgs>,
    /// Where the units run.
    #[arg(long, value_enum, default_value = "local")]
    backend: Backend,
    /// Local backend: units at once (each gets the cores divided among them).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Each unit's state: done, queued or running (Slurm), failed (with its log), not started.
    Status(PlanArgs),
    /// Every finished cell into `report.md`, `summary.csv` and `curves.png` of the sweep.
    Collect(PlanArgs),
    /// Run one unit (what each backend's worker runs).
    Unit {
        #[command(flatten)]
        plan: PlanArgs,
        /// The unit's name (see `status`).
        unit: String,
    },
}

impl SweepArgs {
    pub fn run(self, common: &Common) -> Result<()> {
        match self.command {
            Some(SweepCommand::Status(p)) => {
                let plan = p.load()?;
                let record = status(&plan)
                    .map_err(|e| eprintln!("warning: no Slurm state ({e}); the markers only"))
                    .ok();
                println!("| unit | kind | state | log |\n|---|---|---|---|");
                for u in &plan.units {
                    let (state, log) = match record
                        .as_ref()
                        .and_then(|r| r.iter().find(|s| s.unit == u.name))
                    {
                        Some(s) => (s.state.clone(), s.log.clone()),
                        None => (
                            if is_done(u) { "done" } else { "not done" }.to_string(),
                            None,
                        ),
                    };
                    let log = log
                        .or_else(|| {
                            let l = simpl::experiment::sweep::local::log_path(&plan, u);
                            l.is_file().then_some(l)
                        })
                        .map_or("–".to_string(), |l| l.display().to_string());
                    println!("| {} | {:?} | {state} | {log} |", u.name, u.kind);
                }
                Ok(())
            }
            Some(SweepCommand::Collect(p)) => {
                let plan = p.load()?;
                let md = collect(&plan)?;
                println!("{md}");
                println!("collected into {}", plan.root.join("report.md").display());
                Ok(())
            }
            Some(SweepCommand::Unit { plan: p, unit }) => {
                let plan = p.load()?;
                let threads = common.threads.unwrap_or(0);
                let ran = run_unit(&plan, &unit, threads, common.torch_device()?)?;
                println!(
                    "unit {unit} {}",
                    if ran {
                        "finished"
                    } else {
                        "was already finished"
                    }
                );
                Ok(())
            }
            None => {
                let Some(p) = self.plan else {
                    bail!("give a plan file (or one of: status, collect, unit)");
                };
                let plan = p.load()?;
                let cmd = p.command()?;
                match self.backend {
                    Backend::Local => {
                        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
                        let threads = common.threads.unwrap_or((cores / self.jobs.max(1)).max(1));
                        let s = run_local(&plan, &cmd, self.jobs, threads)?;
                        println!(
                            "sweep {}: {} units run, {} already finished, {:.1} s with --jobs {}; `simpl sweep collect {}` makes its report",
                            plan.name,
                            s.ran,
                            s.skipped,
                            s.seconds,
                            self.jobs,
                            p.plan.display()
                        );
                    }
                    Backend::Slurm => {
                        let arrays = submit(&plan, &cmd)?;
                        if arrays.is_empty() {
                            println!("sweep {}: every unit has finished", plan.name);
                        }
                        for a in &arrays {
                            println!(
                                "level {}: job array {} ({} units: {})",
                                a.level,
                                a.job_id,
                                a.units.len(),
                                a.units.join(", ")
                            );
                        }
                    }
                }
                Ok(())
            }
        }
    }
}
