//! The ant maze: D4RL antmaze physics from the compiled model, layout placement, task
//! semantics, determinism and bad input.

use simpl::env::maze::{
    ANT_FRAME_SKIP, AntGoal, AntMazeEnv, AntMazeFrame, AntMazeTask, Layout, ant_maze_model,
};
use simpl::env::{Env, EnvError};
use simpl::mujoco::{GeomType, Integrator, JointType, ObjKind};

fn deg(d: f64) -> f64 {
    d.to_radians()
}

#[test]
fn compiled_ant_has_d4rl_physics() {
    let layout = Layout::named("ant-umaze").unwrap();
    let model = ant_maze_model(&layout).unwrap();
    assert_eq!(model.timestep(), 0.02);
    assert_eq!(model.integrator(), Integrator::Rk4);
    assert_eq!((model.nq(), model.nv(), model.nu()), (15, 14, 8));
    let torso = model.id(ObjKind::Body, "torso").unwrap();
    let expected = 5.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.25f64.powi(3);
    assert!((model.body_mass()[torso] - expected).abs() < 1e-9);
    assert!((model.body_mass()[torso] - 0.327).abs() < 1e-3);
    assert_eq!(model.body_pos()[torso], [0.0, 0.0, 0.75]);

    let root = model.id(ObjKind::Joint, "root").unwrap();
    assert_eq!(model.jnt_type(root), JointType::Free);
    for d in 0..6 {
        assert_eq!(
            (model.dof_armature()[d], model.dof_damping()[d]),
            (0.0, 0.0)
        );
    }
    for d in 6..14 {
        assert_eq!(
            (model.dof_armature()[d], model.dof_damping()[d]),
            (1.0, 1.0)
        );
    }
    let ranges = [
        ("hip_1", [-30.0, 30.0]),
        ("ankle_1", [30.0, 70.0]),
        ("ankle_2", [-70.0, -30.0]),
        ("ankle_3", [-70.0, -30.0]),
        ("ankle_4", [30.0, 70.0]),
    ];
    for (name, [lo, hi]) in ranges {
        let j = model.id(ObjKind::Joint, name).unwrap();
        let r = model.jnt_range()[j];
        assert!(
            (r[0] - deg(lo)).abs() < 1e-12 && (r[1] - deg(hi)).abs() < 1e-12,
            "{name} {r:?}"
        );
    }
    let order = [
        "hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3",
    ];
    for (i, joint) in order.iter().enumerate() {
        let j = model.id(ObjKind::Joint, joint).unwrap();
        assert_eq!(model.actuator_trnid()[i][0] as usize, j, "motor {i}");
        assert_eq!(model.actuator_gear()[i][0], 1.0);
        assert_eq!(model.actuator_ctrlrange()[i], [-30.0, 30.0]);
    }
}

#[test]
fn walls_are_four_metre_boxes_with_the_start_cell_at_the_origin() {
    let layout = Layout::named("ant-big").unwrap();
    let model = ant_maze_model(&layout).unwrap();
    let frame = AntMazeFrame::of(&layout);
    assert_eq!(frame.start, (1, 1));
    assert_eq!(frame.cell_centre(1, 1), [0.0, 0.0]);
    // Rows run along +y, columns along +x.
    assert_eq!(frame.cell_centre(3, 2), [4.0, 8.0]);
    assert_eq!(frame.cell_of([4.3, 7.6]), (3, 2));
    for (r, c) in layout.walls() {
        let g = model.id(ObjKind::Geom, &format!("wall_{r}_{c}")).unwrap();
        assert_eq!(model.geom_type(g), GeomType::Box);
        let [x, y] = frame.cell_centre(r, c);
        assert_eq!(model.geom_pos()[g], [x, y, 1.0]);
        assert_eq!(model.geom_size()[g], [2.0, 2.0, 1.0]);
    }
    // The D4RL base goal centres: umaze (0, 8), medium (20, 20), large (32, 24).
    let goal_centre = |name: &str| {
        let l = Layout::named(name).unwrap();
        let (r, c) = l.goal_cell().unwrap();
        AntMazeFrame::of(&l).cell_centre(r, c)
    };
    assert_eq!(goal_centre("ant-umaze"), [0.0, 8.0]);
    assert_eq!(goal_centre("ant-big-test"), [20.0, 20.0]);
    assert_eq!(goal_centre("ant-hardest-test"), [32.0, 24.0]);
}

#[test]
fn reset_noise_goal_noise_and_observation() {
    let layout = Layout::named("ant-umaze").unwrap();
    let task = AntMazeTask::d4rl(&layout).unwrap();
    assert_eq!((task.horizon, task.success_radius), (700, 0.5));
    let mut env = AntMazeEnv::new(&layout, task).unwrap();
    let (obs, info) = env.reset(Some(3)).unwrap();
    assert_eq!(obs.len(), 29);
    assert!(obs[0].abs() <= 0.1 && obs[1].abs() <= 0.1 && (obs[2] - 0.75).abs() <= 0.1);
    let g = env.goal();
    assert!(
        (0.0..=1.5).contains(&g[0]) && (8.0..=9.5).contains(&g[1]),
        "goal {g:?}"
    );
    assert!(!info.success);
}

#[test]
fn reaching_the_goal_terminates_with_reward_one() {
    let layout = Layout::named("ant-umaze").unwrap();
    let task = AntMazeTask {
        goal: AntGoal::Point([0.0, 0.0]),
        start_noise: 0.0,
        ..AntMazeTask::d4rl(&layout).unwrap()
    };
    let mut env = AntMazeEnv::new(&layout, task).unwrap();
    env.reset(Some(0)).unwrap();
    let s = env.step(&[0.0; 8]).unwrap();
    assert!(s.terminated && s.info.success);
    assert_eq!(s.reward, 1.0);
    assert!(matches!(env.step(&[0.0; 8]), Err(EnvError::EpisodeOver)));
}

#[test]
fn horizon_truncates_and_time_advances_by_frame_skip() {
    let layout = Layout::named("ant-umaze").unwrap();
    let task = AntMazeTask {
        horizon: 10,
        ..AntMazeTask::d4rl(&layout).unwrap()
    };
    let mut env = AntMazeEnv::new(&layout, task).unwrap();
    env.reset(Some(0)).unwrap();
    for i in 1..=10 {
        let s = env
            .step(&[0.5, -0.5, 0.5, -0.5, 0.5, -0.5, 0.5, -0.5])
            .unwrap();
        assert_eq!(s.truncated, i == 10);
        assert!(s.obs.iter().all(|v| v.is_finite()));
    }
    let expected = 10.0 * ANT_FRAME_SKIP as f64 * 0.02;
    assert!((env.data().time() - expected).abs() < 1e-9);
    assert!(matches!(env.step(&[0.0; 8]), Err(EnvError::EpisodeOver)));
}

#[test]
fn layouts_without_goals_are_refused_for_ant_tasks() {
    let err = AntMazeTask::d4rl(&Layout::named("small").unwrap()).unwrap_err();
    assert!(err.to_string().contains("small"), "{err}");
}
