//! Reusing a finished skill evaluation on resume: only when it evaluated the same skills with
//! the same settings and seed, recorded as a key beside its report.

use std::path::Path;

use sha2::{Digest, Sha256};

use super::PipelineError;
use super::stage_dirs::stage_dir;
use crate::experiment::preset::{Preset, Stage};
use crate::experiment::timing::{StageTiming, read_timing};

/// The file beside `eval.md` holding the key of the evaluation it reports.
const KEY_FILE: &str = "input.sha256";

/// What the evaluation's result depends on: the environment, the seed, the `[skill_eval]`
/// settings and the skill artefact's bytes.
pub(super) fn eval_key(preset: &Preset, skills: &Path) -> Result<String, PipelineError> {
    let bytes = std::fs::read(skills).map_err(|source| PipelineError::Read {
        path: skills.to_path_buf(),
        source,
    })?;
    let settings = serde_json::to_vec(&(preset.env, preset.seed, &preset.skill_eval))
        .expect("settings serialise");
    let mut h = Sha256::new();
    h.update(Sha256::digest(&bytes));
    h.update(settings);
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// The report and timing of a skill evaluation this run finished before with this `key`;
/// None when there is none, it did not finish, or it evaluated other skills or settings.
pub(super) fn finished_skill_eval(
    run: &Path,
    key: &str,
) -> Result<Option<(String, StageTiming)>, PipelineError> {
    let dir = stage_dir(run, Stage::SkillEval);
    let timing = read_timing(&dir)?;
    if !timing.finished || read_if_present(&dir.join(KEY_FILE))?.as_deref() != Some(key) {
        return Ok(None);
    }
    Ok(read_if_present(&dir.join("eval.md"))?
        .map(|md| (md.replace("(visits-", "(skills/eval/visits-"), timing)))
}

/// Records `key` as the finished evaluation's.
pub(super) fn record_skill_eval(run: &Path, key: &str) -> Result<(), PipelineError> {
    let path = stage_dir(run, Stage::SkillEval).join(KEY_FILE);
    std::fs::write(&path, key).map_err(|source| PipelineError::Io { path, source })
}

fn read_if_present(path: &Path) -> Result<Option<String>, PipelineError> {
    match std::fs::read_to_string(path) {
        Ok(text) => Ok(Some(text)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(PipelineError::Read {
            path: path.to_path_buf(),
            source,
        }),
    }
}
