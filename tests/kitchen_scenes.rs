//! The two kitchen scenes side by side: our primitive-collision MJCF and the original mesh
//! kitchen loaded from the installed gymnasium-robotics package, driven by the same
//! `KitchenEnv` code.

use std::path::PathBuf;
use std::sync::OnceLock;

use simpl::env::Env;
use simpl::env::kitchen::{
    D4RL_INIT_QPOS, KitchenConfig, KitchenEnv, KitchenSceneKind, KitchenTask, MESH_XML_VAR,
    MeshSearch, QPOS_DIM, ROBOT_DOFS, SceneError, kitchen_scene_model,
};
use simpl::experiment::fidelity::kitchen::{
    KitchenFidelityConfig, KitchenFidelityReport, Loop, run_kitchen_fidelity, write_kitchen_report,
};
use simpl::mujoco::{GeomType, ObjKind};

fn env(scene: KitchenSceneKind) -> KitchenEnv {
    let config = KitchenConfig {
        observation_noise: false,
        horizon: 1000,
        scene,
        ..KitchenConfig::default()
    };
    KitchenEnv::new(KitchenTask::mixed(), config).unwrap()
}

#[test]
fn the_mesh_scene_loads_from_the_installed_package_in_the_d4rl_layout() {
    let model = kitchen_scene_model(KitchenSceneKind::Mesh).unwrap();
    assert_eq!((model.nq(), model.nu()), (QPOS_DIM, ROBOT_DOFS));
    // The mesh model really is the mesh one: it carries mesh geoms, ours none.
    let meshes = |m: &simpl::mujoco::Model| {
        (0..m.ngeom())
            .filter(|&g| m.geom_type(g) == GeomType::Mesh)
            .count()
    };
    assert!(meshes(&model) > 20, "{} mesh geoms", meshes(&model));
    let primitive = kitchen_scene_model(KitchenSceneKind::Primitive).unwrap();
    assert_eq!(meshes(&primitive), 0);
    // Both scenes start from D4RL's init state, which is our keyframe's (its kettle quaternion
    // normalised by the compiler).
    let key = primitive.key_qpos(0).unwrap();
    assert_eq!(key[..QPOS_DIM - 4], D4RL_INIT_QPOS[..QPOS_DIM - 4]);
    let q = &D4RL_INIT_QPOS[QPOS_DIM - 4..];
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    for (k, v) in key[QPOS_DIM - 4..].iter().zip(q) {
        assert!((k - v / norm).abs() < 1e-15, "{k} vs {}", v / norm);
    }
    let (mut p, mut m) = (
        env(KitchenSceneKind::Primitive),
        env(KitchenSceneKind::Mesh),
    );
    let (op, _) = p.reset(Some(0)).unwrap();
    let (om, _) = m.reset(Some(0)).unwrap();
    assert_eq!(op, om);
    assert_eq!(m.scene().kind, KitchenSceneKind::Mesh);
}

#[test]
fn a_missing_mesh_package_is_an_error_naming_the_package_and_the_places_searched() {
    let nowhere = PathBuf::from("/nonexistent/simpl-test");
    let search = MeshSearch {
        explicit: None,
        venv: nowhere.join("venv"),
        python: nowhere.join("python3"),
    };
    let e = search.locate().unwrap_err();
    assert!(matches!(e, SceneError::MeshPackageMissing { .. }));
    let text = e.to_string();
    for needle in [
        "gymnasium-robotics",
        "pip install",
        "/nonexistent/simpl-test/venv/lib",
        MESH_XML_VAR,
    ] {
        assert!(text.contains(needle), "{needle:?} not in {text}");
    }
    let explicit = MeshSearch {
        explicit: Some(nowhere.join("kitchen.xml")),
        ..search
    };
    let text = explicit.locate().unwrap_err().to_string();
    assert!(
        text.contains("/nonexistent/simpl-test/kitchen.xml is not a file"),
        "{text}"
    );
}

/// Joint-velocity actions that sweep the arm through free space above the counter (no contact
/// in either scene).
fn free_space_action(t: usize) -> Vec<f64> {
    let phase = t as f64 * 0.15;
    let mut a = vec![0.0; ROBOT_DOFS];
    a[0] = 0.3 * phase.sin();
    a[1] = -0.2 * (0.7 * phase).sin();
    a[3] = 0.25 * (1.3 * phase).cos();
    a[4] = 0.4 * phase.cos();
    a[5] = 0.3 * (0.5 * phase).sin();
    a[6] = 0.5 * phase.sin();
    a[7] = -0.5;
    a[8] = -0.5;
    a
}

#[test]
fn both_scenes_move_the_arm_alike_in_free_space() {
    let (mut p, mut m) = (
        env(KitchenSceneKind::Primitive),
        env(KitchenSceneKind::Mesh),
    );
    p.reset(Some(0)).unwrap();
    m.reset(Some(0)).unwrap();
    let mut worst = [0.0f64; ROBOT_DOFS];
    for t in 0..40 {
        let a = free_space_action(t);
        p.step(&a).unwrap();
        m.step(&a).unwrap();
        let touching: Vec<String> = m
            .scene()
            .data
            .contacts()
            .map(|c| {
                let body = |g: usize| {
                    let model = m.scene().data.model();
                    model
                        .name(ObjKind::Body, model.geom_bodyid()[g] as usize)
                        .unwrap_or_default()
                };
                [body(c.geom1), body(c.geom2)]
            })
            // The kettle resting on the stove is not the arm.
            .filter(|pair| pair.iter().any(|b| b.starts_with("panda0_")))
            .map(|[a, b]| format!("{a}–{b}"))
            .collect();
        assert!(
            touching.is_empty(),
            "step {t}: the mesh arm touches {touching:?}"
        );
        for (j, w) in worst.iter_mut().enumerate().take(7) {
            *w = w.max((p.scene().robot_qpos()[j] - m.scene().robot_qpos()[j]).abs());
        }
    }
    let max = worst.iter().cloned().fold(0.0, f64::max);
    assert!(max < 1e-3, "arm joints differ by up to {worst:?} rad");
}

fn samples(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("datasets/samples")
        .join(name)
}

/// The sample's comparison, computed once for the tests that read it.
fn sample_fidelity() -> &'static KitchenFidelityReport {
    static REPORT: OnceLock<KitchenFidelityReport> = OnceLock::new();
    REPORT.get_or_init(|| {
        let config = KitchenFidelityConfig {
            dataset: samples("kitchen-4"),
            threads: 2,
            pair_samples: 1000,
            random_sequences: 2,
            random_steps: 50,
            self_perturbations: vec![0.0, 1e-3],
            ..KitchenFidelityConfig::default()
        };
        run_kitchen_fidelity(&config).unwrap()
    })
}

#[test]
fn the_fidelity_replay_reproduces_the_recording_in_its_own_scene_and_reports_both_loops() {
    let r = sample_fidelity();
    assert_eq!(r.config.other_scene(), KitchenSceneKind::Mesh);
    assert_eq!(r.pairs.len(), 8);
    // the sample records the physics it was made with, which is today's primitive scene
    assert_eq!(r.physics.0.as_ref(), Some(&r.physics.1));
    for p in &r.pairs {
        // Open and closed loop both replay the primitive recording bit for bit.
        assert_eq!(p.replay_error, 0.0, "{} {:?}", p.index, p.mode);
        // Kept trajectories complete their four subtasks where they were recorded.
        assert_eq!(p.recorded_scene.len(), 4, "{p:?}");
        assert_eq!(p.divergence.len(), p.steps);
        assert!(p.seconds.0 > 0.0 && p.seconds.1 > 0.0);
    }
    // The random sequences start alike in both scenes and then part.
    assert_eq!(r.random.len(), 2);
    for run in &r.random {
        assert_eq!(run.divergence.len(), 50);
        assert!(run.divergence[0][0] < 1e-3, "{:?}", run.divergence[0]);
        assert!(run.divergence.iter().any(|d| d[0] > 0.0));
    }
    let dir = tempfile::tempdir().unwrap();
    let md = write_kitchen_report(dir.path(), r).unwrap();
    assert!(
        md.contains("| open | 16 |")
            && md.contains("| closed | 16 |")
            && md.contains("| random | 50 |")
            && md.contains("| link7 |"),
        "{md}"
    );
    for file in [
        "report.md",
        "pairs.json",
        "divergence.csv",
        "divergence.png",
        "divergence.svg",
        "geometry.json",
    ] {
        assert!(dir.path().join(file).is_file(), "{file}");
    }
}

/// The knobs' base disks: for the same servo targets (open loop), a burner knob turns as far
/// in the primitive scene as in the mesh scene, within 10 % over the sample's twists (a twist is
/// two fingers working a tab, and single twists scatter by up to half either way).
#[test]
fn a_knob_turns_as_far_in_both_scenes_for_the_same_servo_targets() {
    let r = sample_fidelity();
    let twists: Vec<(f64, f64)> = r
        .pairs
        .iter()
        .filter(|p| p.mode == Loop::Open)
        .flat_map(|p| p.excursion.iter())
        .filter(|e| e.0.ends_with("burner"))
        .map(|e| (e.1, e.2))
        .collect();
    assert!(
        twists.len() >= 3,
        "the sample twists {} knobs",
        twists.len()
    );
    for &(primitive, mesh) in &twists {
        assert!(
            primitive < -0.7,
            "the twist turned the knob only {primitive} rad"
        );
        assert!(
            mesh < -0.7,
            "the twist turned the mesh knob only {mesh} rad"
        );
    }
    let (p, m) = twists
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    assert!(
        (p / m - 1.0).abs() < 0.1,
        "mean knob angle per twist: primitive {:.3} rad, mesh {:.3} rad",
        p / twists.len() as f64,
        m / twists.len() as f64
    );
}

#[test]
fn replays_can_hold_the_last_targets_past_the_recording_in_both_scenes() {
    let config = KitchenFidelityConfig {
        dataset: samples("kitchen-4"),
        episodes: 1,
        threads: 2,
        pair_samples: 100,
        random_sequences: 1,
        random_steps: 10,
        hold_steps: 15,
        ..KitchenFidelityConfig::default()
    };
    let held = run_kitchen_fidelity(&config).unwrap();
    let plain = sample_fidelity();
    for p in &held.pairs {
        let q = plain
            .pairs
            .iter()
            .find(|q| (q.index, q.mode) == (p.index, p.mode))
            .unwrap();
        // The recorded steps replay as before; the held ones add credits, never remove one.
        assert_eq!(
            (p.replay_error, p.steps, p.divergence.len()),
            (0.0, q.steps, q.steps)
        );
        assert_eq!(p.divergence, q.divergence);
        assert_eq!(p.recorded_scene.len(), 4);
        assert!(p.other_scene.starts_with(&q.other_scene), "{p:?} {q:?}");
    }
    let dir = tempfile::tempdir().unwrap();
    let md = write_kitchen_report(dir.path(), &held).unwrap();
    assert!(
        md.contains("hold its servo targets for 15 more env steps"),
        "{md}"
    );
}

/// The recording scene against itself: a zero offset is the recording (every subtask kept, no
/// divergence); a 1e-3 rad one parts the arm from it, closed loop at least as far as open loop.
#[test]
fn a_perturbed_replay_in_the_recording_scene_measures_the_ceiling_of_agreement() {
    let r = sample_fidelity();
    let rows: Vec<_> = r
        .self_agreement
        .iter()
        .map(|a| (a.epsilon, a.mode, a.credited))
        .collect();
    assert_eq!(
        rows,
        vec![
            (0.0, Loop::Open, 16),
            (0.0, Loop::Closed, 16),
            (1e-3, Loop::Open, 16),
            (1e-3, Loop::Closed, 16)
        ]
    );
    for a in &r.self_agreement[..2] {
        assert_eq!(a.kept, 16);
        assert!(a.arm_divergence.iter().all(|&d| d == 0.0), "{a:?}");
    }
    let [open, closed] = [&r.self_agreement[2], &r.self_agreement[3]];
    let largest = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    assert!(open.arm_divergence[0] > 1e-5, "{open:?}");
    assert!(largest(&open.arm_divergence) < 0.1, "{open:?}");
    assert!(largest(&closed.arm_divergence) >= largest(&open.arm_divergence));
    assert!(open.kept <= 16 && closed.kept <= 16);
    let dir = tempfile::tempdir().unwrap();
    let md = write_kitchen_report(dir.path(), r).unwrap();
    assert!(
        md.contains("## The recording scene against itself")
            && md.contains("| 1e-3 | closed | 16 |"),
        "{md}"
    );
    let bad = KitchenFidelityConfig {
        dataset: samples("kitchen-4"),
        self_perturbations: vec![1e-3, f64::NAN],
        ..KitchenFidelityConfig::default()
    };
    let e = run_kitchen_fidelity(&bad).unwrap_err().to_string();
    assert!(e.contains("self_perturbations") && e.contains("NaN"), "{e}");
}

#[test]
fn a_maze_dataset_is_refused_by_the_kitchen_fidelity_naming_it() {
    let config = KitchenFidelityConfig {
        dataset: samples("maze-20k"),
        ..KitchenFidelityConfig::default()
    };
    let e = run_kitchen_fidelity(&config).unwrap_err().to_string();
    assert!(
        e.contains("maze-20k") && e.contains("not the kitchen"),
        "{e}"
    );
}

#[test]
fn the_primitive_scene_is_left_out_of_written_configs_so_earlier_fingerprints_hold() {
    let text = toml::to_string(&KitchenConfig::default()).unwrap();
    assert!(!text.contains("scene"), "{text}");
    let mesh = KitchenConfig {
        scene: KitchenSceneKind::Mesh,
        ..KitchenConfig::default()
    };
    let text = toml::to_string(&mesh).unwrap();
    assert!(text.contains("scene = \"mesh\""), "{text}");
    assert_eq!(toml::from_str::<KitchenConfig>(&text).unwrap(), mesh);
    let e = toml::from_str::<KitchenConfig>("scene = \"meshes\"").unwrap_err();
    assert!(e.to_string().contains("meshes"), "{e}");
}
