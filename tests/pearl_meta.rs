//! PEARL's meta-training and its target-task methods: learning on two tasks that only the
//! reward tells apart, exact resumption, the PEARL / PEARL-ft target runs from its artefact.

mod common;

use std::path::Path;

use common::toy::{PointLine, line_tasks, two_lines};
use simpl::baselines::{
    PEARL_ARTEFACT, PearlConfig, PearlMetaConfig, PearlMetaRow, PearlMetaSettings, TrainingTasks,
    load_pearl_artefact, pearl_meta_train, run_pearl_meta,
};
use simpl::env::EnvKind;
use simpl::env::maze::GoalSet;
use simpl::experiment::target::{Artefacts, Method, TargetConfig, run_target_with};
use tch::Device;

fn settings(epochs: usize) -> PearlMetaSettings {
    PearlMetaSettings {
        epochs,
        initial_episodes: 2,
        tasks_per_epoch: 2,
        prior_episodes: 1,
        posterior_episodes: 1,
        gradient_steps: 40,
        enc_buffer: 200,
        buffer: 2000,
        checkpoint_every: 2,
        threads: 1,
        agent: PearlConfig {
            latent: 2,
            hidden: vec![32, 32],
            encoder_hidden: vec![32],
            meta_batch: 2,
            context: 16,
            batch: 64,
            lr: 3e-3,
            // A short effective horizon, so that the critics settle within the test's updates.
            gamma: 0.9,
            kl_lambda: 0.01,
            ..PearlConfig::default()
        },
    }
}

fn learning(rows: &[PearlMetaRow]) -> Vec<(f64, f64, f64, f64, f64, usize)> {
    rows.iter()
        .map(|r| {
            (
                r.prior_return,
                r.post_return,
                r.informed_share,
                r.z_spread,
                r.stats.critic_loss,
                r.transitions,
            )
        })
        .collect()
}

#[test]
fn pearl_learns_to_tell_two_tasks_apart_and_resumes_exactly() {
    let config = PearlMetaConfig {
        training: line_tasks(),
        settings: settings(60),
    };
    let dir = tempfile::tempdir().unwrap();
    let learned = dir.path().join("learned");
    let r = pearl_meta_train(&learned, &mut two_lines(), &config, 3, Device::Cpu, None).unwrap();
    assert_eq!(r.rows.len(), 60);
    assert!(learned.join(PEARL_ARTEFACT).is_file());
    assert!(learned.join("metrics.csv").is_file() && learned.join("returns.png").is_file());
    // Every reward is informative here, so every posterior context holds one.
    assert!(r.rows.iter().all(|row| row.informed_share == 1.0));
    let mean = |f: fn(&PearlMetaRow) -> f64, rows: &[PearlMetaRow]| {
        rows.iter().map(f).sum::<f64>() / rows.len() as f64
    };
    let (first, last) = (&r.rows[..20], &r.rows[40..]);
    let (post0, post1) = (
        mean(|r| r.post_return, first),
        mean(|r| r.post_return, last),
    );
    let prior1 = mean(|r| r.prior_return, last);
    let spread = mean(|r| r.z_spread, last);
    println!("posterior return {post0:.2} → {post1:.2}, prior {prior1:.2}, z spread {spread:.3}");
    // The posterior episodes improve, beat the prior ones (whose z says nothing about the
    // task), and the encoder separates the two goals.
    assert!(post1 > post0 + 1.0, "{post0} → {post1}");
    assert!(post1 > prior1 + 1.0, "posterior {post1}, prior {prior1}");
    assert!(spread > 0.1, "z spread {spread}");

    // Stopped after 7 epochs (a checkpoint at 6, so one epoch is redone) and resumed: the same
    // rows and the same artefact as a run straight through.
    let config = PearlMetaConfig {
        training: line_tasks(),
        settings: settings(10),
    };
    let whole = dir.path().join("whole");
    let r = pearl_meta_train(&whole, &mut two_lines(), &config, 3, Device::Cpu, None).unwrap();
    let split = dir.path().join("split");
    let a = pearl_meta_train(&split, &mut two_lines(), &config, 3, Device::Cpu, Some(7)).unwrap();
    assert_eq!(a.rows.len(), 7);
    let mut fresh = two_lines();
    let b = pearl_meta_train(&split, &mut fresh, &config, 3, Device::Cpu, None).unwrap();
    assert_eq!(b.resumed_from, Some(7));
    assert_eq!(learning(&b.rows), learning(&r.rows));
    assert_eq!(
        std::fs::read(split.join(PEARL_ARTEFACT)).unwrap(),
        std::fs::read(whole.join(PEARL_ARTEFACT)).unwrap()
    );
    // Without posterior episodes the posterior columns are NaN, and the run still resumes.
    let prior_only = PearlMetaConfig {
        training: line_tasks(),
        settings: PearlMetaSettings {
            posterior_episodes: 0,
            checkpoint_every: 1,
            ..settings(2)
        },
    };
    let p = dir.path().join("prior-only");
    pearl_meta_train(&p, &mut two_lines(), &prior_only, 3, Device::Cpu, Some(1)).unwrap();
    let rows = pearl_meta_train(&p, &mut two_lines(), &prior_only, 3, Device::Cpu, None)
        .unwrap()
        .rows;
    assert!(rows.len() == 2 && rows.iter().all(|r| r.post_return.is_nan()));
    // Another seed is refused in the same directory.
    let e = pearl_meta_train(&split, &mut two_lines(), &config, 4, Device::Cpu, None).unwrap_err();
    assert!(e.to_string().contains("seed"), "{e}");
}

/// PEARL meta-trained for a few epochs on two maze goals near the start, in `dir`.
fn maze_artefact(dir: &Path) -> std::path::PathBuf {
    let goals = dir.join("goals.csv");
    std::fs::write(&goals, "x,y\n12,7\n7,8\n").unwrap();
    let config = PearlMetaConfig {
        training: TrainingTasks {
            goals: GoalSet::File(goals.clone()),
            horizon: 60,
            ..line_tasks()
        },
        settings: PearlMetaSettings {
            gradient_steps: 3,
            ..settings(2)
        },
    };
    let out = dir.join("pearl");
    let r = run_pearl_meta(&out, &config, 0, Device::Cpu, None).unwrap();
    assert_eq!(r.rows.len(), 2);
    // Flat maze transitions: 60 steps per episode, two tasks, one prior and one posterior
    // episode each (or fewer steps where an episode reached its goal).
    assert!(
        r.rows
            .iter()
            .all(|row| row.transitions <= 4 * 60 && row.transitions > 0)
    );
    let agent = load_pearl_artefact(&r.artefact, Device::Cpu).unwrap();
    assert_eq!(agent.config.latent, 2);
    r.artefact
}

fn target(method: Method, episodes: usize) -> TargetConfig {
    let mut c = TargetConfig::paper(method, EnvKind::Maze);
    c.task = 7;
    c.episodes = episodes;
    c.horizon = 60;
    c.conditioning_episodes = 2;
    c.checkpoint_every = 2;
    c.sac.batch = 32;
    c.updates_per_transition = 0.05;
    c
}

#[test]
fn pearl_and_pearl_ft_run_on_a_target_task_from_the_artefact_and_resume_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let artefact = maze_artefact(dir.path());
    let artefacts = Artefacts {
        pearl: Some(&artefact),
        ..Artefacts::default()
    };
    let pearl = run_target_with(
        &dir.path().join("pearl-run"),
        &target(Method::Pearl, 4),
        artefacts,
        Device::Cpu,
        None,
    )
    .unwrap();
    assert_eq!(pearl.len(), 4);
    assert!(pearl[..2].iter().all(|r| r.conditioning));
    assert!(pearl[2..].iter().all(|r| !r.conditioning && r.updates == 0));

    let ft = |out: &str, stop: Option<usize>| {
        run_target_with(
            &dir.path().join(out),
            &target(Method::PearlFt, 6),
            artefacts,
            Device::Cpu,
            stop,
        )
        .unwrap()
    };
    let whole = ft("ft", None);
    assert_eq!(whole.len(), 6);
    assert!(whole[..2].iter().all(|r| r.conditioning && r.updates == 0));
    // Fine-tuning updates once its buffer holds a batch (60-step episodes, batch 32).
    assert!(whole[2..].iter().all(|r| !r.conditioning && r.updates > 0));
    // The conditioning episodes are the same in both methods (the same streams).
    assert_eq!(
        whole[..2].iter().map(|r| r.ret).collect::<Vec<_>>(),
        pearl[..2].iter().map(|r| r.ret).collect::<Vec<_>>()
    );
    let first = ft("ft-split", Some(3));
    assert_eq!(first.len(), 3);
    let resumed = ft("ft-split", None);
    let key = |rows: &[simpl::experiment::target::EpisodeRow]| {
        rows.iter()
            .map(|r| (r.ret, r.steps, r.updates, r.critic_loss, r.alpha))
            .collect::<Vec<_>>()
    };
    assert_eq!(key(&resumed), key(&whole));

    // Without the artefact, a clear error.
    let e = run_target_with(
        &dir.path().join("none"),
        &target(Method::Pearl, 4),
        Artefacts::default(),
        Device::Cpu,
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("pearl.safetensors"), "{e}");
}

#[test]
fn lockstep_flat_episodes_equal_one_at_a_time() {
    use simpl::rollout::{flat_episode, flat_episodes};
    let policy = |x: f64| (0.7 - x).clamp(-1.0, 1.0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut envs = [
        PointLine::new(-0.5, 7).unwrap(),
        PointLine::new(0.5, 13).unwrap(),
        PointLine::new(0.2, 3).unwrap(),
    ];
    let mut refs: Vec<&mut PointLine> = envs.iter_mut().collect();
    let mut act = |s: &tch::Tensor, idx: &[usize]| {
        assert_eq!(s.size()[0] as usize, idx.len());
        (s.neg() + 0.7).clamp(-1.0, 1.0)
    };
    let together = flat_episodes(&mut refs, &[1, 2, 3], &mut act, &pool).unwrap();
    for (i, goal, horizon) in [(0, -0.5, 7), (1, 0.5, 13), (2, 0.2, 3)] {
        let mut env = PointLine::new(goal, horizon).unwrap();
        let mut one = |obs: &[f64]| vec![policy(obs[0])];
        let alone = flat_episode(&mut env, i as u64 + 1, &mut one).unwrap();
        assert_eq!(together[i].steps, horizon);
        assert_eq!(together[i].transitions.len(), alone.transitions.len());
        for (a, b) in together[i].transitions.iter().zip(&alone.transitions) {
            // The lockstep policy sees f32 states, the single one f64.
            assert!((a.s[0] - b.s[0]).abs() < 1e-5 && (a.a[0] - b.a[0]).abs() < 1e-5);
            assert!((a.r - b.r).abs() < 1e-5 && a.done == b.done);
        }
        assert!((together[i].ret - alone.ret).abs() < 1e-5);
    }
}

#[test]
fn the_pipeline_runs_pearls_stages_and_reports_them() {
    use simpl::experiment::{Preset, run_pipeline};
    let dir = tempfile::tempdir().unwrap();
    let goals = dir.path().join("goals.csv");
    std::fs::write(&goals, "x,y\n12,7\n7,8\n").unwrap();
    let text = format!(
        r#"name = "pearl-tiny"
stages = ["pearl-meta", "pearl", "pearl-ft"]
[meta]
goals = "{}"
horizon = 40
{}
[target]
tasks = [7]
seeds = [0]
episodes = 3
horizon = 40
conditioning_episodes = 2
sac_updates_per_transition = 0.05
[target.sac]
batch = 16
"#,
        goals.display(),
        common::TINY_BASELINES
    );
    let preset = Preset::parse(&text, Path::new("pearl-tiny.toml")).unwrap();
    let report = run_pipeline(&preset, dir.path(), Device::Cpu).unwrap();
    let run = dir.path().join("pearl-tiny");
    assert!(run.join("pearl").join(PEARL_ARTEFACT).is_file());
    assert!(report.contains("## PEARL meta-training"), "{report}");
    assert!(
        report.contains("PEARL-ft") && report.contains("| PEARL |"),
        "{report}"
    );
    for m in ["pearl", "pearlft"] {
        let rows = simpl::experiment::target::read_rows(
            &run.join("targets")
                .join(format!("{m}-task7-seed0"))
                .join("metrics.csv"),
        )
        .unwrap();
        assert_eq!(rows.len(), 3, "{m}");
    }
    // PEARL's target stages need its meta-training first, or its artefact.
    let order = text.replace(
        r#"stages = ["pearl-meta", "pearl", "pearl-ft"]"#,
        r#"stages = ["pearl", "pearl-meta"]"#,
    );
    let e = Preset::parse(&order, Path::new("p.toml")).unwrap_err();
    assert!(e.to_string().contains("pearl-meta"), "{e}");
    let alone = text.replace(
        r#"stages = ["pearl-meta", "pearl", "pearl-ft"]"#,
        r#"stages = ["pearl-ft"]"#,
    );
    let preset = Preset::parse(&alone, Path::new("p.toml")).unwrap();
    let e = run_pipeline(&preset, &dir.path().join("other"), Device::Cpu).unwrap_err();
    assert!(e.to_string().contains(PEARL_ARTEFACT), "{e}");
}
