//! Where each stage of a run keeps its outputs and wall clock, and stages' names as presets
//! spell them.

use std::path::{Path, PathBuf};

use super::super::preset::Stage;

/// The directory whose `timing.json` holds a stage's wall clock: the stage's own output
/// directory in the run where it has one.
pub fn stage_dir(run: &Path, stage: Stage) -> PathBuf {
    match stage {
        Stage::Expert => run.join("expert"),
        Stage::Data => run.join("data"),
        Stage::Skills => run.join("skills"),
        Stage::SkillEval => run.join("skills").join("eval"),
        Stage::Meta => run.join("meta"),
        Stage::Simpl => run.join("targets").join("simpl"),
        Stage::Spirl => run.join("targets").join("spirl"),
        Stage::Sac => run.join("targets").join("sac"),
        Stage::PearlMeta => run.join("pearl"),
        Stage::Pearl => run.join("targets").join("pearl"),
        Stage::PearlFt => run.join("targets").join("pearl-ft"),
        Stage::Bc => run.join("bc"),
        Stage::BcPearlMeta => run.join("bc-pearl"),
        Stage::BcPearl => run.join("targets").join("bc-pearl"),
        Stage::MtrlExperts => run.join("mtrl").join("experts"),
        Stage::MtrlDistill => run.join("mtrl").join("distill"),
        Stage::Mtrl => run.join("targets").join("mtrl"),
        Stage::BcMamlMeta => run.join("bc-maml"),
        Stage::BcMaml => run.join("targets").join("bc-maml"),
    }
}

/// The stage as presets spell it (`skill-eval`).
pub(super) fn stage_name(stage: Stage) -> String {
    serde_json::to_value(stage)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .expect("stages serialise as strings")
}

/// Where the wall clock of meta-training and SPiRL running side by side is kept.
pub(super) fn overlap_dir(run: &Path) -> PathBuf {
    run.join("meta-and-spirl")
}
