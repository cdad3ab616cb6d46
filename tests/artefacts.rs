//! Trained artefacts beside a report: a finished tiny run published into a report directory
//! holds its skills, meta-trained networks and preset with a sha256 manifest; SiMPL runs from
//! the report directory as from the run; a changed or missing artefact is refused with its
//! name; the zero-shot evaluation's first episode is the fine-tuning run's episode 20.

mod common;

use std::path::Path;

use simpl::experiment::Preset;
use simpl::experiment::artefacts::{ArtefactError, TrainedArtefacts, publish};
use simpl::experiment::evaluate::{TaskChoice, evaluate_zero_shot, retarget};
use simpl::experiment::few_episode::{FewEpisodeStudy, run_few_episode_study};
use simpl::experiment::fidelity::{outcome_fidelity, write_outcome_report};
use simpl::experiment::pipeline::run_pipeline;
use simpl::experiment::target::read_rows;
use simpl::experiment::target::{Method, zero_shot};
use tch::Device;

fn preset(goals: &Path) -> Preset {
    let text = format!(
        r#"
name = "tiny"
stages = ["data", "skills", "meta", "simpl"]

{phases}
[target]
goals = {targets:?}
tasks = [0, 2]
seeds = [0]
episodes = 22
horizon = 150
conditioning_episodes = 20

[target.prior_sac]
batch = 8
"#,
        phases = common::tiny_phases_32(goals),
        targets = goals.with_file_name("targets.csv").display().to_string()
    );
    Preset::parse(&text, Path::new("tiny.toml")).unwrap()
}

#[test]
fn a_published_report_carries_checked_artefacts_that_reproduce_its_runs() {
    let tmp = tempfile::tempdir().unwrap();
    // The dataset goes to `datasets/generated/` under the working directory.
    std::env::set_current_dir(tmp.path()).unwrap();
    let goals = tmp.path().join("near.csv");
    std::fs::write(&goals, "x,y\n10,13\n8,10\n10,8\n").unwrap();
    // Target goals a step or two from the start (10, 10), so that some episodes reach them.
    let targets = tmp.path().join("targets.csv");
    std::fs::write(&targets, "x,y\n10,11.3\n8,10\n11.2,10\n").unwrap();
    let runs = tmp.path().join("runs");
    run_pipeline(&preset(&goals), &runs, Device::Cpu).unwrap();
    let run = runs.join("tiny");

    let report = tmp.path().join("reports/tiny");
    let published = publish(&run, &report).unwrap();
    let names: Vec<&str> = published
        .manifest
        .files
        .iter()
        .map(|f| f.name.as_str())
        .collect();
    assert_eq!(
        names,
        ["skills.safetensors", "meta.safetensors", "preset.toml"]
    );
    for f in &published.manifest.files {
        let bytes = std::fs::read(report.join("artefacts").join(&f.name)).unwrap();
        assert_eq!(bytes.len() as u64, f.bytes, "{}", f.name);
    }
    assert!(report.join("report.md").is_file());
    // The qualitative figure: the first task's paths at the recorded episodes.
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(
        md.contains("### Paths on task 0, seed 0") && md.contains("](targets/paths-simpl.png)"),
        "{md}"
    );
    assert!(report.join("targets/paths-simpl.png").is_file());
    let paths =
        simpl::experiment::target::paths::read_paths(&run.join("targets/simpl-task0-seed0"))
            .unwrap();
    assert_eq!(paths.keys().copied().collect::<Vec<_>>(), [0, 20, 21]);
    // An episode of 150 steps in skills of 10: its 15 segments' starts and the last end.
    assert!(
        paths.values().all(|p| p.len() >= 2 && p.len() <= 16),
        "{paths:?}"
    );
    assert!(
        report
            .join("targets/simpl-task2-seed0/metrics.csv")
            .is_file()
    );
    assert!(
        !report
            .join("targets/simpl-task2-seed0/success.png")
            .exists()
    );
    assert!(!report.join("skills/checkpoints").exists());
    assert!(!report.join("meta/meta.safetensors").exists());

    // The report directory's artefacts give the run's target runs again, row for row.
    let trained = TrainedArtefacts::open(&report).unwrap();
    assert!(trained.manifest().is_some());
    let stage = trained.preset().unwrap().target;
    let config = stage.config(Method::Simpl, 2, 0).unwrap();
    let again = simpl::experiment::target::run_target_with(
        &tmp.path().join("again"),
        &config,
        trained.for_target(),
        Device::Cpu,
        None,
    )
    .unwrap();
    // The pipeline's finished run, restored from its checkpoint.
    let original = simpl::experiment::target::run_target_with(
        &run.join("targets/simpl-task2-seed0"),
        &config,
        TrainedArtefacts::open(&run).unwrap().for_target(),
        Device::Cpu,
        None,
    )
    .unwrap();
    assert_eq!(original.len(), 22);
    assert_eq!(again, original);

    // Zero-shot: the conditioning episodes are the run's, and the first evaluation episode is
    // its episode 20 (the same streams, before any update).
    let z = zero_shot(&config, trained.for_target(), Device::Cpu, 3).unwrap();
    assert_eq!(z.conditioning.len(), 20);
    assert_eq!(z.evaluation.len(), 3);
    for (a, b) in z.conditioning.iter().zip(&original) {
        assert_eq!((a.ret, a.success, a.steps), (b.ret, b.success, b.steps));
    }
    let (e20, r20) = (&z.evaluation[0], &original[20]);
    assert_eq!(
        (e20.episode, e20.ret, e20.success, e20.steps),
        (20, r20.ret, r20.success, r20.steps)
    );
    assert!(z.evaluation.iter().all(|r| !r.conditioning));
    // The visited high-level states: each 10-step segment's start, then the last one's end;
    // they begin at the maze's start (10, 10) and are 4-d (position, velocity).
    assert_eq!(z.visited.len(), 3);
    for (states, row) in z.visited.iter().zip(&z.evaluation) {
        assert_eq!(states.len(), row.steps.div_ceil(10) + 1, "{row:?}");
        assert!(states.iter().all(|s| s.len() == 4));
        assert!((states[0][0] - 10.0).abs() < 0.2 && (states[0][1] - 10.0).abs() < 0.2);
    }
    // The comparison means something only if episodes differ: near goals, some reached.
    let outcomes: std::collections::BTreeSet<usize> = original.iter().map(|r| r.steps).collect();
    assert!(outcomes.len() > 1, "every episode alike: {original:?}");
    assert!(z.e_star.iter().all(|e| e.is_finite()) && z.e_star.len() == 3);
    // Over the stage's tasks, on two workers: the same numbers as one by one.
    let rows = evaluate_zero_shot(&trained, &stage, 3, Device::Cpu).unwrap();
    assert_eq!(rows.len(), 2);
    let two = rows.iter().find(|r| r.task == 2).unwrap();
    let mean = z.evaluation.iter().filter(|r| r.success).count() as f64 / 3.0;
    assert_eq!(two.score, mean);
    assert_eq!(two.first_score, f64::from(u8::from(r20.success)));
    // Outcome fidelity: the same agent in MuJoCo and in the light maze, from the same streams.
    // The MuJoCo side is the zero-shot evaluation itself; both start every evaluation episode
    // from the same state, and part as the physics differs.
    let outcome = outcome_fidelity(&trained, &stage, 3, Device::Cpu).unwrap();
    assert_eq!(outcome.pairs.len(), 2);
    let pair = outcome.pairs.iter().find(|p| p.task == 2).unwrap();
    assert_eq!((pair.high_score, pair.episodes), (mean, 3));
    let of = |rows: &[simpl::experiment::target::EpisodeRow],
              f: fn(&simpl::experiment::target::EpisodeRow) -> f64| {
        rows.iter().map(f).sum::<f64>() / rows.len() as f64
    };
    assert_eq!(pair.high_return, of(&z.evaluation, |r| r.ret));
    assert_eq!(
        pair.high_conditioning,
        of(&z.conditioning, |r| f64::from(u8::from(r.success)))
    );
    assert!((0.0..=1.0).contains(&pair.low_score) && (0.0..=1.0).contains(&pair.agreement));
    assert!(pair.divergence_mean.is_finite() && pair.divergence_end >= 0.0);
    let at = |step: usize| outcome.divergence.iter().find(|d| d.step == step).unwrap();
    assert_eq!((at(0).mean, at(0).n), (0.0, 6), "the same start in both");
    assert!(
        outcome.divergence.iter().any(|d| d.mean > 0.0),
        "the simulators never part: {:?}",
        outcome.divergence
    );
    let md = write_outcome_report(&tmp.path().join("outcome"), &outcome, "tiny", 1.0).unwrap();
    assert!(md.contains("MuJoCo maze vs light maze"), "{md}");
    for file in [
        "outcome.csv",
        "outcome-divergence.csv",
        "outcome-divergence.png",
        "outcome.json",
    ] {
        assert!(tmp.path().join("outcome").join(file).is_file(), "{file}");
    }
    // A goal list of one's own: every goal is a task.
    let mine = tmp.path().join("mine.csv");
    std::fs::write(&mine, "x,y\n10,13\n8,10\n").unwrap();
    let choice = TaskChoice {
        goals: Some(mine.display().to_string().parse().unwrap()),
        ..TaskChoice::default()
    };
    let custom = retarget(&stage, &choice).unwrap();
    assert_eq!(
        evaluate_zero_shot(&trained, &custom, 1, Device::Cpu)
            .unwrap()
            .len(),
        2
    );

    // The few-episode study: SiMPL conditioned on 1 and on 5 episodes, SPiRL beside it.
    let study_dir = tmp.path().join("few");
    let study = FewEpisodeStudy {
        conditioning: vec![1, 5],
        episodes: 7,
        baselines: vec![Method::Spirl],
    };
    let lines = run_few_episode_study(&study_dir, &trained, &stage, &study, Device::Cpu).unwrap();
    assert_eq!(lines.len(), 3);
    for (k, name) in [(1, "simpl-k1"), (5, "simpl-k5"), (0, "spirl")] {
        for task in [0, 2] {
            let method = if k == 0 { "spirl" } else { "simpl" };
            let rows =
                read_rows(&study_dir.join(format!("{name}/{method}-task{task}-seed0/metrics.csv")))
                    .unwrap();
            assert_eq!(rows.len(), 7, "{name} task {task}");
            // The count is honoured: exactly the first k episodes are conditioning episodes.
            let flags: Vec<bool> = rows.iter().map(|r| r["conditioning"] == 1.0).collect();
            assert_eq!(flags, (0..7).map(|e| e < k).collect::<Vec<_>>(), "{name}");
        }
    }
    // Episode 0 is drawn from the same streams before any update, whatever k.
    let (k1, k5) = (&lines[0].curve, &lines[1].curve);
    assert_eq!((k1.conditioning, k5.conditioning), (1, 5));
    assert_eq!(k1.runs[0].scores[0], k5.runs[0].scores[0]);
    let md = std::fs::read_to_string(study_dir.join("few-episode.md")).unwrap();
    let (m5, _, se5) = k5.at(5).unwrap();
    assert!(md.contains(&format!("| 5 | {m5:.2} ± {se5:.2} |")), "{md}");
    for f in [
        "few-episode.csv",
        "few-episode.png",
        "few-episode-curves.svg",
    ] {
        assert!(study_dir.join(f).is_file(), "{f}");
    }
    // Run again, it reads the finished runs back.
    let again = run_few_episode_study(&study_dir, &trained, &stage, &study, Device::Cpu).unwrap();
    assert_eq!(again[1].curve.runs[1].scores, k5.runs[1].scores);
    // A count that leaves nothing to score is refused.
    let bad = FewEpisodeStudy {
        conditioning: vec![7],
        ..study.clone()
    };
    let e = run_few_episode_study(&study_dir, &trained, &stage, &bad, Device::Cpu).unwrap_err();
    assert!(e.to_string().contains("conditioning on 7"), "{e}");

    // A changed artefact is refused, naming the file.
    let meta = report.join("artefacts/meta.safetensors");
    let good = std::fs::read(&meta).unwrap();
    let mut bad = good.clone();
    let last = bad.len() - 1;
    bad[last] ^= 1;
    std::fs::write(&meta, &bad).unwrap();
    let e = TrainedArtefacts::open(&report).unwrap_err();
    assert!(matches!(e, ArtefactError::Tampered { .. }), "{e}");
    assert!(e.to_string().contains("meta.safetensors"), "{e}");
    // A missing one too.
    std::fs::remove_file(&meta).unwrap();
    let e = TrainedArtefacts::open(&report).unwrap_err().to_string();
    assert!(
        e.contains("meta.safetensors") && e.contains("missing"),
        "{e}"
    );
    std::fs::write(&meta, &good).unwrap();
    assert!(TrainedArtefacts::open(&report).is_ok());

    // A run directory serves as well (nothing to check it against).
    let from_run = TrainedArtefacts::open(&run).unwrap();
    assert!(from_run.manifest().is_none() && from_run.meta().is_ok());
    // A preset without a meta stage has no meta-trained networks: SiMPL says what is missing.
    std::fs::remove_file(run.join("meta/meta.safetensors")).unwrap();
    let e = TrainedArtefacts::open(&run)
        .unwrap()
        .meta()
        .unwrap_err()
        .to_string();
    assert!(e.contains("meta.safetensors") && e.contains("SiMPL"), "{e}");
}
