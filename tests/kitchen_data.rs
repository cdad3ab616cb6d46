//! Kitchen dataset generation: the IK-planned operator completes its subtasks in the MuJoCo
//! kitchen, the QP's plan stays within the limits, and the data is thread-count independent.

use simpl::data::Dataset;
use simpl::data::kitchen::{KitchenDataConfig, KitchenSource, TELEOP_ORDERS, generate_kitchen};
use simpl::env::kitchen::{KitchenTask, Subtask};
use simpl::planner::kitchen::TeleopStyle;

fn small(episodes: usize) -> KitchenDataConfig {
    KitchenDataConfig {
        seed: 3,
        episodes,
        shard_size: 2,
        ..KitchenDataConfig::default()
    }
}

#[test]
fn three_trajectories_complete_their_four_subtasks() {
    let dir = tempfile::tempdir().unwrap();
    let summary = generate_kitchen(dir.path(), small(3), None).unwrap();
    assert_eq!(summary.generate.episodes, 3);
    let data = Dataset::load(dir.path()).unwrap();
    for ep in &data.episodes {
        assert_eq!(ep.meta.subtask_completions.len(), 4, "{}", ep.meta.task);
        let labels: Vec<&str> = ep.meta.task.split(" → ").collect();
        let done: Vec<&str> = ep
            .meta
            .subtask_completions
            .iter()
            .map(|(n, _)| n.as_str())
            .collect();
        assert_eq!(labels, done, "completed in the recorded order");
        assert!(*ep.terminals.last().unwrap());
        assert!(ep.actions.iter().all(|a| (-1.0..=1.0).contains(a)));
        assert_eq!(ep.rewards.iter().sum::<f64>(), 4.0);
    }
    assert!(dir.path().join("stats.json").exists());
    // Every index is kept (retried until it succeeds), and every attempt is counted.
    assert_eq!(summary.generate.indices, 3);
    assert_eq!(summary.trajectory.successes, 3);
    assert!(summary.trajectory.attempts >= 3);
    assert!(summary.mean_steps.values().all(|m| m["total"] > 0.0));
}

#[test]
fn the_operator_lets_go_of_a_stroke_once_its_subtask_is_done() {
    let config = small(1);
    let most = config.teleop.follow_through[1];
    let source = KitchenSource::new(config).unwrap();
    let (mut checked, mut cut) = (0, 0);
    'index: for index in 0..6 {
        for attempt in 0..6 {
            let r = source.rollout(index, attempt).unwrap();
            if !r.outcome.success {
                continue;
            }
            let completions = &r.episode.meta.subtask_completions;
            // The last subtask ends the episode when credited; the kettle is set down whole.
            for (name, step) in &completions[..completions.len() - 1] {
                if name == Subtask::Kettle.name() {
                    continue;
                }
                // Stroke steps after the credit, up to the next subtask's first stroke.
                let after = r.strokes[*step..]
                    .iter()
                    .take_while(|(stroke, _)| *stroke)
                    .count();
                assert!(
                    after <= most + 2,
                    "{name} credited at {step}, stroke went on {after} steps"
                );
                cut += r.strokes[*step..*step + after]
                    .iter()
                    .filter(|(_, l)| *l)
                    .count();
                checked += 1;
            }
            continue 'index;
        }
    }
    assert!(
        checked >= 3 && cut >= 1,
        "{checked} strokes checked, {cut} cut"
    );
}

#[test]
fn a_bad_config_file_is_named_with_its_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("kitchen.toml");
    std::fs::write(&path, "[teleop]\nspeed = [1.2, 0.9]\n").unwrap();
    let err = KitchenDataConfig::from_toml_file(&path)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("kitchen.toml") && err.contains("teleop.speed"),
        "{err}"
    );
    std::fs::write(&path, "[teleop]\nfree_sped = 2.0\n").unwrap();
    let err = KitchenDataConfig::from_toml_file(&path)
        .unwrap_err()
        .to_string();
    assert!(err.contains("free_sped"), "{err}");
    std::fs::write(&path, "episodes = 12\n[teleop]\nfree_speed = 2.0\n").unwrap();
    let c = KitchenDataConfig::from_toml_file(&path).unwrap();
    assert_eq!((c.episodes, c.teleop.free_speed), (12, 2.0));
    assert_eq!(c.teleop.speed, TeleopStyle::default().speed);
}

#[test]
fn every_block_of_24_indices_holds_each_order_once() {
    let source = KitchenSource::new(small(1)).unwrap();
    let n = TELEOP_ORDERS.len() as u64;
    for block in 0..3 {
        let mut rows: Vec<usize> = (block * n..(block + 1) * n)
            .map(|i| source.order_row(i))
            .collect();
        rows.sort();
        assert_eq!(rows, (0..TELEOP_ORDERS.len()).collect::<Vec<_>>());
    }
    // Shuffled per block, not one fixed cycle.
    let first: Vec<usize> = (0..n).map(|i| source.order_row(i)).collect();
    let second: Vec<usize> = (n..2 * n).map(|i| source.order_row(i)).collect();
    assert_ne!(first, second);
}

#[test]
fn an_index_that_never_succeeds_is_an_error_naming_its_order() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = small(1);
    config.max_attempts = 2;
    config.env.horizon = 5;
    let label = KitchenTask(
        TELEOP_ORDERS[KitchenSource::new(config.clone()).unwrap().order_row(0)]
            .0
            .to_vec(),
    )
    .label();
    let err = generate_kitchen(dir.path(), config, Some(1))
        .expect_err("no attempt can finish four subtasks in 5 steps")
        .to_string();
    assert!(err.contains(&label), "{err}");
    assert!(err.contains("failed all 2 attempts"), "{err}");
    assert!(err.contains("horizon reached"), "{err}");
}

#[test]
fn qp_respects_velocity_and_joint_limits_on_every_step() {
    let source = KitchenSource::new(small(1)).unwrap();
    let ik = source.ik();
    let fraction = small(1).teleop.velocity_fraction;
    let mut steps = 0;
    for index in 0..3 {
        let rollout = source.rollout(index, 0).unwrap();
        assert_eq!(rollout.ik_steps.len(), rollout.episode.len());
        for s in &rollout.ik_steps {
            let next = s.q_next();
            for (j, b) in ik.bounds.iter().enumerate() {
                assert!(
                    s.qdot[j].abs() <= b.velocity * fraction + 1e-9,
                    "joint {j}: {}",
                    s.qdot[j]
                );
                assert!(s.qdot[j] >= s.qdot_lower[j] && s.qdot[j] <= s.qdot_upper[j]);
                assert!(
                    next[j] >= b.lower && next[j] <= b.upper,
                    "joint {j} at {}",
                    next[j]
                );
            }
            steps += 1;
        }
    }
    assert!(steps > 30);
    // The Panda limits themselves (2.175 / 2.61 rad/s) bound what the QP may use.
    let v: Vec<f64> = ik.bounds.iter().map(|b| b.velocity).collect();
    assert_eq!(v, vec![2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]);
}

#[test]
fn same_seed_gives_identical_data_with_one_and_two_threads() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    generate_kitchen(a.path(), small(2), Some(1)).unwrap();
    generate_kitchen(b.path(), small(2), Some(2)).unwrap();
    let (da, db) = (
        Dataset::load(a.path()).unwrap(),
        Dataset::load(b.path()).unwrap(),
    );
    assert_eq!(da.episodes, db.episodes);
    let stats = |d: &std::path::Path| std::fs::read_to_string(d.join("stats.json")).unwrap();
    assert_eq!(stats(a.path()), stats(b.path()));
}
