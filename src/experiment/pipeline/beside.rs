//! Meta-training and SPiRL's target runs side by side, one per core: a failure or panic of
//! either is reported, and meta-training's stops the other.

use std::sync::atomic::{AtomicBool, Ordering};

use super::{Ctx, PipelineError, overlap_dir, stage_dir};
use crate::experiment::preset::Stage;
use crate::experiment::target::{Artefacts, Method};
use crate::experiment::targets::{Curve, TargetStage, run_targets_one_by_one};
use crate::experiment::timing::{StageClock, StageTiming};
use crate::meta::MetaReport;

/// Sets `stop` when dropped unless disarmed: a thread that fails or panics tells the other.
struct StopOnExit<'a> {
    stop: &'a AtomicBool,
    armed: bool,
}

impl Drop for StopOnExit<'_> {
    fn drop(&mut self) {
        if self.armed {
            self.stop.store(true, Ordering::SeqCst);
        }
    }
}

fn joined<T>(
    what: &'static str,
    handle: std::thread::ScopedJoinHandle<'_, Result<T, PipelineError>>,
) -> Result<T, PipelineError> {
    handle.join().unwrap_or_else(|panic| {
        let message = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(no message)".into());
        Err(PipelineError::Panicked { what, message })
    })
}

/// What the meta stage and SPiRL beside it produced.
pub(super) struct Beside {
    pub(super) meta: MetaReport,
    pub(super) meta_timing: StageTiming,
    pub(super) spirl: Curve,
    pub(super) spirl_timing: StageTiming,
    pub(super) overlap: StageTiming,
}

/// Meta-training on one thread and SPiRL's target runs, one at a time on one worker, on
/// another. The two share the process's CPU time, which only the pair's clock counts. Neither reads what the other writes, and each target run draws from its own
/// seeded streams, so the results are those of running them one after the other. libtorch's
/// thread count is not touched here: both loops set it to one (`one_torch_thread`), the same
/// value, so there is no set-and-restore to race.
///
/// A failure of meta-training stops SPiRL before its next run; a failure of SPiRL is logged
/// at once but cannot stop meta-training, which ends its epochs (checkpointed as usual)
/// before the error is returned. Both errors are returned if both fail.
pub(super) fn meta_beside_spirl(ctx: &Ctx<'_>) -> Result<Beside, PipelineError> {
    let overlap = StageClock::start(&overlap_dir(ctx.run.path()))?;
    let stop = AtomicBool::new(false);
    let spirl_stage = TargetStage {
        threads: 1,
        ..ctx.preset.target.clone()
    };
    let (meta, spirl) = std::thread::scope(|s| {
        let meta = s.spawn(|| -> Result<(MetaReport, StageTiming), PipelineError> {
            let mut guard = StopOnExit {
                stop: &stop,
                armed: true,
            };
            let clock = StageClock::start_wall_only(&stage_dir(ctx.run.path(), Stage::Meta))?;
            let report = ctx.meta()?;
            let timing = clock.finish()?;
            guard.armed = false;
            Ok((report, timing))
        });
        let spirl = s.spawn(|| -> Result<Option<(Curve, StageTiming)>, PipelineError> {
            let clock = StageClock::start_wall_only(&stage_dir(ctx.run.path(), Stage::Spirl))?;
            let artefacts = Artefacts {
                skills: Some(&ctx.skills),
                ..Artefacts::default()
            };
            let result = run_targets_one_by_one(
                &ctx.targets_dir,
                Method::Spirl,
                &spirl_stage,
                artefacts,
                ctx.device,
                &stop,
            );
            match result {
                Ok(Some(curve)) => Ok(Some((curve, clock.finish()?))),
                Ok(None) => Ok(None),
                Err(e) => {
                    tracing::error!(
                        "SPiRL beside meta-training failed: {e}; meta-training continues to its end (checkpointed), then the run stops with this error"
                    );
                    Err(e.into())
                }
            }
        });
        (joined("meta-training", meta), joined("SPiRL", spirl))
    });
    let overlap = overlap.finish()?;
    match (meta, spirl) {
        (Ok((meta, meta_timing)), Ok(Some((spirl, spirl_timing)))) => Ok(Beside {
            meta,
            meta_timing,
            spirl,
            spirl_timing,
            overlap,
        }),
        (Ok(_), Ok(None)) => unreachable!("SPiRL stops early only when meta-training fails"),
        (Err(meta), Ok(_)) => Err(meta),
        (Ok(_), Err(spirl)) => Err(PipelineError::Beside(Box::new(spirl))),
        (Err(meta), Err(spirl)) => Err(PipelineError::Both {
            meta: Box::new(meta),
            spirl: Box::new(spirl),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_or_failure_beside_is_reported() {
        let stop = AtomicBool::new(false);
        let (panicked, failed) = std::thread::scope(|s| {
            let p = s.spawn(|| -> Result<(), PipelineError> {
                let _guard = StopOnExit {
                    stop: &stop,
                    armed: true,
                };
                panic!("epoch 3 went wrong")
            });
            let f = s.spawn(|| -> Result<(), PipelineError> {
                Err(PipelineError::Io {
                    path: "no dataset".into(),
                    source: std::io::ErrorKind::NotFound.into(),
                })
            });
            (joined("meta-training", p), joined("SPiRL", f))
        });
        // The panicking side told the other to stop.
        assert!(stop.load(Ordering::SeqCst));
        let panicked = panicked.unwrap_err();
        assert_eq!(
            panicked.to_string(),
            "meta-training panicked: epoch 3 went wrong"
        );
        let both = PipelineError::Both {
            meta: Box::new(panicked),
            spirl: Box::new(failed.unwrap_err()),
        };
        let msg = both.to_string();
        assert!(
            msg.contains("epoch 3 went wrong") && msg.contains("no dataset"),
            "{msg}"
        );
    }
}
