//! The lightweight point maze against MuJoCo, and the fidelity report.

use std::sync::Arc;

use simpl::env::Env;
use simpl::env::light::{LightMazeEnv, LightParams};
use simpl::env::maze::{GoalSet, Layout, MazeTask, PointMassPhysics, PointMazeEnv, Start};
use simpl::experiment::fidelity::{FidelityConfig, run_fidelity, write_report};

fn open_task() -> MazeTask {
    MazeTask {
        start: Start::Point([3.0, 3.0]),
        start_noise: 0.0,
        velocity_noise: 0.0,
        goal: [-50.0, -50.0],
        terminate_on_success: false,
        ..MazeTask::simpl([0.0, 0.0])
    }
}

#[test]
fn both_simulators_agree_in_open_space() {
    // A 7 × 7 room: from its centre (qpos 2.8, 2.8) with small actions no wall is touched.
    let room = "#######\n#OOOOO#\n#OOOOO#\n#OOOOO#\n#OOOOO#\n#OOOOO#\n#######";
    let centre = [2.8, 2.8];
    for start_velocity in [[0.3, -0.2], [0.0, 0.0]] {
        let layout = Arc::new(Layout::parse("room", room).unwrap());
        let mut mj = PointMazeEnv::new(layout.clone(), open_task()).unwrap();
        let mut li = LightMazeEnv::light(layout, open_task(), LightParams::default()).unwrap();
        let (a, _) = mj.reset_to(centre, start_velocity).unwrap();
        let (b, _) = li.reset_to(centre, start_velocity).unwrap();
        assert_eq!(a, b);
        let mut max_err: f64 = 0.0;
        for t in 0..100 {
            let s = t as f64 * 0.07;
            let action = [0.4 * s.sin(), 0.3 * (1.7 * s).cos()];
            let x = mj.step(&action).unwrap().obs;
            let y = li.step(&action).unwrap().obs;
            for i in 0..4 {
                max_err = max_err.max((x[i] - y[i]).abs());
            }
            assert!(!mj.scene().touches_wall() && !li.scene().touches_wall());
        }
        assert!(max_err < 1e-3, "max state difference {max_err}");
    }
}

#[test]
fn light_walls_stop_the_ball_at_the_face() {
    let layout = Arc::new(Layout::simpl());
    let (r, c) = layout
        .free_cells()
        .into_iter()
        .find(|&(r, c)| !layout.is_free(r as i64 + 1, c as i64))
        .unwrap();
    let task = MazeTask {
        start: Start::Point([r as f64, c as f64]),
        start_noise: 0.0,
        velocity_noise: 0.0,
        ..MazeTask::simpl([1.0, 1.0])
    };
    let mut env = LightMazeEnv::light(layout, task, LightParams::default()).unwrap();
    env.reset(Some(0)).unwrap();
    let mut x = 0.0;
    for _ in 0..300 {
        x = env.step(&[1.0, 0.0]).unwrap().obs[0];
    }
    // Wall centre at qpos x = r + 2 − 1.2, face 0.5 nearer, ball radius 0.1.
    let stop = (r + 2) as f64 - 1.2 - 0.5 - 0.1;
    assert!((x - stop).abs() < 1e-9, "x {x} vs {stop}");
    assert!(env.scene().touches_wall());
    assert_eq!(env.scene().velocity()[0], 0.0);
}

#[test]
fn light_env_has_the_same_interface_and_rejects_bad_input() {
    let layout = Arc::new(Layout::simpl());
    let mut mj = PointMazeEnv::new(layout.clone(), MazeTask::simpl([12.0, 7.0])).unwrap();
    let mut li = LightMazeEnv::light(
        layout.clone(),
        MazeTask::simpl([12.0, 7.0]),
        LightParams::default(),
    )
    .unwrap();
    assert_eq!(mj.observation_space(), li.observation_space());
    assert_eq!(mj.action_space(), li.action_space());
    // Same seed, same reset distribution.
    assert_eq!(mj.reset(Some(9)).unwrap().0, li.reset(Some(9)).unwrap().0);
    let bad = LightParams {
        mass: 0.0,
        ..LightParams::default()
    };
    let err = LightMazeEnv::light(layout, MazeTask::simpl([1.0, 1.0]), bad)
        .err()
        .unwrap();
    assert!(err.to_string().contains("mass"), "{err}");
}

#[test]
fn fidelity_report_on_a_tiny_case_has_the_documented_fields() {
    let config = FidelityConfig {
        random_starts: 1,
        open_loop_steps: 60,
        random_sequences: 1,
        goal_sets: vec![GoalSet::Target],
        threads: 1,
        ..FidelityConfig::default()
    };
    let report = run_fidelity(&config).unwrap();
    // 2 starts × (1 random + 4 pushes + 1 sweep) open-loop cases + 10 expert cases.
    assert_eq!(report.cases.len(), 2 * 6 + 10);
    assert_eq!(report.agreement.len(), 1);
    assert_eq!(report.agreement[0].n, 10);
    let factors: Vec<_> = report.effects.iter().map(|e| e.factor.as_str()).collect();
    for f in [
        "contact margin",
        "soft contacts (and margin)",
        "damping treatment",
        "velocity clip",
        "integrator",
    ] {
        assert!(factors.contains(&f), "{factors:?}");
    }
    // Open space with implicit damping matches MuJoCo to rounding; explicit damping does not.
    let damping = report
        .effects
        .iter()
        .find(|e| e.factor == "damping treatment")
        .unwrap();
    assert!(
        damping.max_error_without < 1e-9 && damping.max_error_with > 1e-4,
        "{damping:?}"
    );

    let dir = tempfile::tempdir().unwrap();
    write_report(dir.path(), &report).unwrap();
    for f in [
        "fidelity.json",
        "cases.csv",
        "errors.csv",
        "report.md",
        "error_vs_time.png",
        "error_vs_time.svg",
        "trajectories.png",
        "trajectories.svg",
    ] {
        let meta = std::fs::metadata(dir.path().join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(meta.len() > 100, "{f} is nearly empty");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("fidelity.json")).unwrap())
            .unwrap();
    let case = &json["cases"][0];
    for field in [
        "name",
        "kind",
        "start",
        "steps_mujoco",
        "steps_light",
        "contact_steps_mujoco",
        "contact_steps_light",
        "contact_events_mujoco",
        "contact_events_light",
        "success_mujoco",
        "success_light",
    ] {
        assert!(!case[field].is_null(), "case field {field} missing");
    }
    for field in ["mean", "p95", "max", "first_above_0_1", "first_above_0_5"] {
        assert!(
            case["error"].get(field).is_some(),
            "error field {field} missing"
        );
    }
    let header = std::fs::read_to_string(dir.path().join("cases.csv")).unwrap();
    assert!(header.starts_with("name,kind,start_x,start_y,steps_mujoco"));
}

#[test]
fn a_light_site_runs_every_maze_consumer_in_the_light_simulator() {
    use simpl::env::any::{AnyEnv, TaskSpec, build_envs};
    use simpl::env::kitchen::KitchenSceneKind;
    use simpl::env::maze::{MazePhysics, MazeSite};

    let site = MazeSite {
        physics: MazePhysics::Light,
        ..MazeSite::default()
    };
    // Configs spell it in kebab case; MuJoCo, the default, is left out when written.
    let text = toml::to_string(&site).unwrap();
    assert!(text.contains("physics = \"light\""), "{text}");
    assert_eq!(toml::from_str::<MazeSite>(&text).unwrap(), site);
    let default = toml::to_string(&MazeSite::default()).unwrap();
    assert!(!default.contains("physics"), "{default}");
    let e = toml::from_str::<MazeSite>("physics = \"bullet\"").unwrap_err();
    assert!(e.to_string().contains("bullet"), "{e}");

    let goals = TaskSpec::maze_goals_in(&GoalSet::Target, &site).unwrap();
    let mut envs = build_envs(&goals[..2], 50, KitchenSceneKind::Primitive).unwrap();
    let AnyEnv::LightMaze(env) = &envs[0] else {
        panic!("a light site builds the light maze");
    };
    assert_eq!(env.task().horizon, 50, "the horizon override applies");
    assert!(envs[0].physics().is_none(), "no MuJoCo state to render");
    let (layout, dt) = envs[0].maze().unwrap();
    assert_eq!((layout.name(), dt), ("simpl-seed0", 0.01));
    // The same tasks in MuJoCo start from the same observation, and the first steps agree to
    // the open-space tolerance (the start cell is far from every wall).
    let mujoco = TaskSpec::maze_goals_in(&GoalSet::Target, &MazeSite::default()).unwrap();
    let mut mj = build_envs(&mujoco[..1], 50, KitchenSceneKind::Primitive).unwrap();
    assert!(matches!(mj[0], AnyEnv::Maze(_)));
    let (a, _) = envs[0].reset(Some(11)).unwrap();
    let (b, _) = mj[0].reset(Some(11)).unwrap();
    assert_eq!(a, b);
    for _ in 0..10 {
        let x = envs[0].step(&[0.5, -0.3]).unwrap().obs;
        let y = mj[0].step(&[0.5, -0.3]).unwrap().obs;
        assert!(
            (x[0] - y[0]).abs() < 1e-3 && (x[1] - y[1]).abs() < 1e-3,
            "{x:?} {y:?}"
        );
    }
    envs[1].reset(Some(12)).unwrap();
    let e = envs[1].step(&[f64::NAN, 0.0]).unwrap_err();
    assert!(e.to_string().to_lowercase().contains("nan"), "{e}");

    // The ant has no lightweight counterpart: asking for one is a configuration error.
    let ant_site = MazeSite {
        physics: MazePhysics::Light,
        ..simpl::env::maze::ant_maze_site(&Layout::named("ant-big").unwrap())
    };
    let ants = TaskSpec::ant_goals_in(&GoalSet::AntTarget, &ant_site).unwrap();
    let e = build_envs(&ants[..1], 0, KitchenSceneKind::Primitive)
        .err()
        .unwrap();
    assert!(e.to_string().contains("MuJoCo only"), "{e}");
}

#[test]
fn light_datasets_are_deterministic_and_record_their_physics() {
    use simpl::data::maze::{MazeDataConfig, MazeSource};
    use simpl::data::{Dataset, GenerateError, Manifest, Target, generate};
    use simpl::env::maze::MazePhysics;

    let config = |physics| MazeDataConfig {
        seed: 4,
        transitions: 3_000,
        max_steps: 400,
        physics,
        ..MazeDataConfig::default()
    };
    let target = Target {
        transitions: Some(3_000),
        episodes: None,
        shard_size: 16,
        max_indices: 100_000,
    };
    let run = |dir: &std::path::Path, physics, threads| {
        let source = MazeSource::new(config(physics)).unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| generate(dir, &source, target)).unwrap();
        Dataset::load(dir).unwrap()
    };
    let dirs: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    let light = run(dirs[0].path(), MazePhysics::Light, 1);
    let again = run(dirs[1].path(), MazePhysics::Light, 2);
    let mujoco = run(dirs[2].path(), MazePhysics::Mujoco, 2);
    assert_eq!(light.episodes, again.episodes, "whatever the threads");
    let manifest = Manifest::load(dirs[0].path()).unwrap();
    let digest = manifest.physics.clone().unwrap();
    assert!(
        digest.starts_with("light-") && digest.len() == 22,
        "{digest}"
    );
    assert_eq!(digest, LightParams::default().digest());
    assert_eq!(manifest.config["physics"], "light");
    let mj = Manifest::load(dirs[2].path()).unwrap();
    assert_ne!(mj.physics, manifest.physics);
    assert!(
        mj.config.get("physics").is_none(),
        "MuJoCo configs keep their old digest"
    );
    // The same starts, goals and expert: the first steps match, and the simulators part only
    // where the ball meets a wall.
    let (a, b) = (&light.episodes[0], &mujoco.episodes[0]);
    assert_eq!(a.meta.extra["goal_x"], b.meta.extra["goal_x"]);
    assert_eq!(a.obs_at(0), b.obs_at(0));
    assert_ne!(light.episodes, mujoco.episodes);
    // A light dataset's folder is refused as a MuJoCo one's (its config differs), and a light
    // dataset recorded by another version of the simulator (its digest differs) is refused too.
    let source = MazeSource::new(config(MazePhysics::Mujoco)).unwrap();
    let e = generate(dirs[0].path(), &source, target).unwrap_err();
    assert!(matches!(e, GenerateError::ConfigMismatch { .. }), "{e}");
    let path = dirs[1].path().join(simpl::data::MANIFEST);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace(&digest, "light-0000000000000000")).unwrap();
    let source = MazeSource::new(config(MazePhysics::Light)).unwrap();
    let e = generate(dirs[1].path(), &source, target).unwrap_err();
    assert!(matches!(e, GenerateError::PhysicsChanged { .. }), "{e}");
}
