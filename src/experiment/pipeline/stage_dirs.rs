//! Where each stage of a run keeps its outputs and wall clock, and stages' names as presets
//! spell them.

use std::path::{Path, PathBuf};

use super::super::preset::Stage;
use super::super::target::{Artefacts, Method};
use crate::baselines::{BC_MAML_ARTEFACT, MTRL_ARTEFACT, PEARL_ARTEFACT};
use crate::skill::BC_ARTEFACT;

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
pub fn stage_name(stage: Stage) -> String {
    serde_json::to_value(stage)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .expect("stages serialise as strings")
}

/// Where the wall clock of meta-training and SPiRL running side by side is kept.
pub(super) fn overlap_dir(run: &Path) -> PathBuf {
    run.join("meta-and-spirl")
}

/// The trained artefacts a method's target runs read in a run directory: its skills (the BC
/// policy for BC+PEARL and BC+MAML) and meta-trained networks.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodArtefacts {
    method: Method,
    skills: PathBuf,
    meta: PathBuf,
    pearl: PathBuf,
    mtrl: PathBuf,
    maml: PathBuf,
}

impl MethodArtefacts {
    /// Where `run`'s stages keep `method`'s artefacts.
    pub fn of(run: &Path, method: Method) -> Self {
        let (skills, meta) = if matches!(method, Method::BcPearl | Method::BcMaml) {
            (
                run.join("bc").join(BC_ARTEFACT),
                run.join("bc-pearl").join("meta.safetensors"),
            )
        } else {
            (
                run.join("skills").join("skills.safetensors"),
                run.join("meta").join("meta.safetensors"),
            )
        };
        MethodArtefacts {
            method,
            skills,
            meta,
            pearl: run.join("pearl").join(PEARL_ARTEFACT),
            mtrl: run.join("mtrl").join("distill").join(MTRL_ARTEFACT),
            maml: run.join("bc-maml").join(BC_MAML_ARTEFACT),
        }
    }

    /// The ones the method reads, as a target run takes them.
    pub fn for_target(&self) -> Artefacts<'_> {
        let m = self.method;
        Artefacts {
            skills: m.uses_skills().then_some(self.skills.as_path()),
            meta: m.is_simpl_like().then_some(self.meta.as_path()),
            pearl: m.is_pearl().then_some(self.pearl.as_path()),
            mtrl: (m == Method::Mtrl).then_some(self.mtrl.as_path()),
            maml: (m == Method::BcMaml).then_some(self.maml.as_path()),
        }
    }
}
