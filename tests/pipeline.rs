//! `simpl run` on a tiny preset: SPiRL's target runs beside meta-training give the same
//! results as run alone, every stage's wall clock accumulates over invocations, and the
//! report has the standard-error tables and the meta diagnostics.

mod common;

use std::path::Path;

use simpl::experiment::Preset;
use simpl::experiment::pipeline::{run_pipeline, stage_dir};
use simpl::experiment::preset::Stage;
use simpl::experiment::target::{Artefacts, Method};
use simpl::experiment::targets::{TargetStage, run_targets};
use simpl::experiment::timing::read_timing;
use tch::Device;

fn preset(goals: &Path) -> Preset {
    let text = format!(
        r#"
name = "tiny"
stages = ["data", "skills", "meta", "spirl"]

{phases}
[target]
tasks = [0, 7]
seeds = [0]
episodes = 22
horizon = 150
"#,
        phases = common::tiny_phases_32(goals)
    );
    Preset::parse(&text, Path::new("tiny.toml")).unwrap()
}

#[test]
fn spirl_beside_meta_matches_spirl_alone_and_time_accumulates() {
    let tmp = tempfile::tempdir().unwrap();
    // The dataset goes to `datasets/generated/` under the working directory.
    std::env::set_current_dir(tmp.path()).unwrap();
    let goals = tmp.path().join("near.csv");
    std::fs::write(&goals, "x,y\n10,13\n8,10\n10,8\n").unwrap();
    let preset = preset(&goals);
    let runs = tmp.path().join("runs");

    let report = run_pipeline(&preset, &runs, Device::Cpu).unwrap();
    let run = runs.join("tiny");
    for needle in [
        "SPiRL's target runs beside meta-training",
        "| meta (beside spirl) |",
        "| spirl (beside meta, one worker) |",
        "| meta ‖ spirl, overlapped |",
        "meta/diagnostics.png",
        "meta/success.png",
        "reward-free posterior contexts",
        "3 training tasks (goals ",
        "| SPiRL (measured) | 2 |",
        "| SPiRL | 2 | ",
        "### Per task",
        "| 7 | (7, 8) |",
    ] {
        assert!(
            report.contains(needle),
            "report lacks {needle:?}:\n{report}"
        );
    }
    assert!(!report.contains("Spirl"), "Debug names in:\n{report}");
    assert!(
        !report.contains("conditioning episodes"),
        "no SiMPL here:\n{report}"
    );
    let first = read_timing(&stage_dir(&run, Stage::Meta)).unwrap();
    assert_eq!((first.invocations, first.finished), (1, true));
    let spirl_first = read_timing(&stage_dir(&run, Stage::Spirl)).unwrap();
    assert_eq!(spirl_first.invocations, 1);

    // SPiRL alone, in other directories, on two workers (the runs side by side) and on one:
    // the same rows, episode for episode. (Before the skills' throw-away initialisation went
    // under the generator lock, one run loading its skills could shift the initial weights of
    // the run beside it.)
    let skills = run.join("skills/skills.safetensors");
    let artefacts = Artefacts {
        skills: Some(&skills),
        meta: None,
        pearl: None,
        maml: None,
        mtrl: None,
    };
    let two = tmp.path().join("two-workers");
    let stage = TargetStage {
        threads: 2,
        ..preset.target.clone()
    };
    run_targets(&two, Method::Spirl, &stage, artefacts, Device::Cpu).unwrap();
    let one = tmp.path().join("one-worker");
    let stage = TargetStage {
        threads: 1,
        ..preset.target.clone()
    };
    run_targets(&one, Method::Spirl, &stage, artefacts, Device::Cpu).unwrap();
    for task in [0, 7] {
        let name = format!("spirl-task{task}-seed0/metrics.csv");
        let rows = |d: &Path| std::fs::read_to_string(d.join(&name)).unwrap();
        let beside = rows(&run.join("targets"));
        assert_eq!(beside.lines().count(), 23, "{beside}");
        let updates = beside.lines().last().and_then(|l| l.split(',').nth(7));
        assert_ne!(
            updates,
            Some("0"),
            "the last episodes update the agent:\n{beside}"
        );
        assert_eq!(beside, rows(&two), "{name}: beside meta vs two workers");
        assert_eq!(beside, rows(&one), "{name}: beside meta vs one worker");
    }

    // A second invocation resumes every stage and adds its time to the first's.
    run_pipeline(&preset, &runs, Device::Cpu).unwrap();
    for stage in [Stage::Data, Stage::Skills, Stage::Meta, Stage::Spirl] {
        let t = read_timing(&stage_dir(&run, stage)).unwrap();
        assert_eq!(t.invocations, 2, "{stage:?}");
        assert!(t.seconds > t.last_seconds, "{stage:?}: {t:?}");
    }
    let second = read_timing(&stage_dir(&run, Stage::Meta)).unwrap();
    assert!(
        (second.seconds - (first.seconds + second.last_seconds)).abs() < 1e-6,
        "{first:?} then {second:?}"
    );
    let whole = read_timing(&run).unwrap();
    assert_eq!(whole.invocations, 2);
}
