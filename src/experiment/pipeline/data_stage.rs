//! The data stage: the preset's dataset (point maze, kitchen or ant maze) generated into, or
//! found complete in, the shared cache folder, under its lock.

use std::path::Path;

use super::PipelineError;
use super::dataset_dirs::dataset_lock;
use crate::data::ant::AntSource;
use crate::data::kitchen::generate_kitchen;
use crate::data::maze::MazeSource;
use crate::data::{Target, generate};
use crate::env::EnvKind;
use crate::experiment::ant_controller::AntController;
use crate::experiment::preset::Preset;

/// Generates (or resumes, or finds complete) the preset's dataset in `dir`; its report
/// section.
pub(super) fn run_data_stage(preset: &Preset, dir: &Path) -> Result<String, PipelineError> {
    let _lock = dataset_lock(dir)?;
    match preset.env {
        EnvKind::Kitchen => {
            let threads = (preset.data_threads > 0).then_some(preset.data_threads);
            let s = generate_kitchen(dir, preset.kitchen_data.clone(), threads)?;
            Ok(format!(
                "## Kitchen dataset\n\n{} trajectories, {} transitions (mean length {:.0}) in `{}`; planner success {}/{} attempts.\n\n",
                s.generate.episodes,
                s.generate.transitions,
                s.mean_length,
                dir.display(),
                s.trajectory.successes,
                s.trajectory.attempts
            ))
        }
        EnvKind::Ant => {
            let config = &preset.ant_data;
            let controller = AntController::load(Path::new(&config.controller), tch::Device::Cpu)?;
            let gait = controller.gait();
            let source = AntSource::new(config.clone(), &gait)?;
            let started = std::time::Instant::now();
            let s = data_pool(preset.data_threads)?
                .install(|| generate(dir, &source, config.target()))?;
            let seconds = started.elapsed().as_secs_f64();
            Ok(format!(
                "## Ant dataset\n\n{} episodes, {} transitions in `{}` from {} episode indices (only episodes that reach their goal are kept; {} of {} shards reused) in {seconds:.0} s, {:.0} kept env steps/s, with the controller `{}`.\n\n",
                s.episodes,
                s.transitions,
                dir.display(),
                s.indices,
                s.resumed_shards,
                s.shards,
                s.transitions as f64 / seconds.max(1e-9),
                config.controller
            ))
        }
        EnvKind::Maze => {
            let source = MazeSource::new(preset.data.clone())?;
            let target = Target {
                transitions: Some(preset.data.transitions),
                episodes: None,
                shard_size: 256,
                max_indices: u64::MAX,
            };
            let s = data_pool(preset.data_threads)?.install(|| generate(dir, &source, target))?;
            Ok(format!(
                "## Dataset\n\n{} episodes, {} transitions in `{}` ({} of {} shards reused from an earlier run).\n\n",
                s.episodes,
                s.transitions,
                dir.display(),
                s.resumed_shards,
                s.shards
            ))
        }
    }
}

/// The data stage's worker pool (0 threads: every core).
fn data_pool(threads: usize) -> Result<rayon::ThreadPool, PipelineError> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if threads > 0 {
        pool = pool.num_threads(threads);
    }
    pool.build()
        .map_err(|source| PipelineError::Threads { threads, source })
}
