//! The pipeline's own checks: stage order and artefacts before any stage runs, stage directories.
use super::*;

#[test]
fn simpl_without_meta_and_without_its_artefact_stops_before_any_stage() {
    let dir = tempfile::tempdir().unwrap();
    let preset = Preset::parse(
        "name = \"p\"\nstages = [\"data\", \"simpl\"]\n",
        Path::new("p.toml"),
    )
    .unwrap();
    let e = run_pipeline(&preset, dir.path(), Device::Cpu).unwrap_err();
    assert!(matches!(e, PipelineError::MissingMeta { .. }), "{e}");
    assert!(e.to_string().contains("meta.safetensors"), "{e}");
    // Nothing ran: no dataset was started.
    assert!(!dir.path().join("p/data/timing.json").exists());
}

#[test]
fn stage_dirs_are_distinct_and_named_as_presets_spell_stages() {
    let run = Path::new("runs/x");
    let stages = [
        Stage::Expert,
        Stage::Data,
        Stage::Skills,
        Stage::SkillEval,
        Stage::Meta,
        Stage::Simpl,
        Stage::Spirl,
        Stage::Sac,
        Stage::PearlMeta,
        Stage::Pearl,
        Stage::PearlFt,
        Stage::Bc,
        Stage::BcPearlMeta,
        Stage::BcPearl,
        Stage::MtrlExperts,
        Stage::MtrlDistill,
        Stage::Mtrl,
    ];
    let mut dirs: Vec<PathBuf> = stages.iter().map(|&s| stage_dir(run, s)).collect();
    dirs.push(overlap_dir(run));
    let n = dirs.len();
    dirs.sort();
    dirs.dedup();
    assert_eq!(dirs.len(), n);
    assert_eq!(stage_name(Stage::SkillEval), "skill-eval");
}

#[test]
fn a_finished_skill_evaluation_is_reused_only_for_the_same_skills_and_settings() {
    use skill_eval_reuse::{eval_key, finished_skill_eval, record_skill_eval};
    let run = tempfile::tempdir().unwrap();
    let skills = run.path().join("skills.safetensors");
    std::fs::write(&skills, b"weights").unwrap();
    let preset = Preset::parse("name = \"p\"\n", Path::new("p.toml")).unwrap();
    let key = eval_key(&preset, &skills).unwrap();
    let dir = stage_dir(run.path(), Stage::SkillEval);
    assert!(
        finished_skill_eval(run.path(), &key).unwrap().is_none(),
        "nothing ran yet"
    );
    let clock = StageClock::start(&dir).unwrap();
    std::fs::write(dir.join("eval.md"), "## Skills\n![map](visits-prior.png)\n").unwrap();
    assert!(
        finished_skill_eval(run.path(), &key).unwrap().is_none(),
        "a running (or killed) evaluation is not reused"
    );
    clock.finish().unwrap();
    assert!(
        finished_skill_eval(run.path(), &key).unwrap().is_none(),
        "a finished evaluation without its key is not reused"
    );
    record_skill_eval(run.path(), &key).unwrap();
    let (md, timing) = finished_skill_eval(run.path(), &key)
        .unwrap()
        .expect("reused");
    assert!(timing.finished);
    assert!(md.contains("(skills/eval/visits-prior.png)"), "{md}");
    // Other settings, another seed or other skills give another key: evaluated again.
    let mut other = preset.clone();
    other.skill_eval.episodes += 1;
    let reseeded = Preset {
        seed: preset.seed + 1,
        ..preset.clone()
    };
    let k_settings = eval_key(&other, &skills).unwrap();
    let k_seed = eval_key(&reseeded, &skills).unwrap();
    std::fs::write(&skills, b"retrained").unwrap();
    let k_skills = eval_key(&preset, &skills).unwrap();
    for k in [k_settings, k_seed, k_skills] {
        assert_ne!(k, key);
        assert!(finished_skill_eval(run.path(), &k).unwrap().is_none());
    }
    std::fs::remove_file(dir.join("eval.md")).unwrap();
    assert!(
        finished_skill_eval(run.path(), &key).unwrap().is_none(),
        "no report, no reuse"
    );
}
