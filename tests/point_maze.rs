//! The SiMPL point maze: physics facts from the compiled model, task semantics, determinism,
//! and the waypoint expert.

use std::sync::Arc;

use simpl::env::maze::{
    GoalSet, Layout, MazeTask, PARTICLE_OFFSET, PointMassPhysics, PointMazeEnv, Start,
    point_maze_model, point_maze_xml,
};
use simpl::env::{Env, EnvError, Truncation};
use simpl::mujoco::{GeomType, Integrator, JointType, Model, ObjKind};
use simpl::planner::waypoint::{WaypointConfig, WaypointExpert};

fn simpl_env(goal: [f64; 2]) -> PointMazeEnv {
    PointMazeEnv::new(Arc::new(Layout::simpl()), MazeTask::simpl(goal)).unwrap()
}

#[test]
fn compiled_model_has_d4rl_physics() {
    let layout = Layout::simpl();
    let model = point_maze_model(&layout).unwrap();
    assert_eq!(model.timestep(), 0.01);
    assert_eq!(model.gravity(), [0.0, 0.0, 0.0]);
    assert_eq!(model.integrator(), Integrator::Euler);
    assert_eq!((model.nq(), model.nv(), model.nu()), (2, 2, 2));

    let particle = model.id(ObjKind::Body, "particle").unwrap();
    let mass = model.body_mass()[particle];
    let expected = 1000.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.1f64.powi(3);
    assert!(
        (mass - expected).abs() < 1e-9 && (mass - 4.18879).abs() < 1e-5,
        "{mass}"
    );
    assert_eq!(model.body_pos()[particle], [1.2, 1.2, 0.0]);

    for j in ["ball_x", "ball_y"] {
        let id = model.id(ObjKind::Joint, j).unwrap();
        assert_eq!(model.jnt_type(id), JointType::Slide);
        assert_eq!(model.jnt_limited()[id], 0);
        assert_eq!(model.dof_damping()[model.jnt_dofadr()[id] as usize], 1.0);
    }
    for a in ["motor_x", "motor_y"] {
        let id = model.id(ObjKind::Actuator, a).unwrap();
        assert_eq!(model.actuator_gear()[id][0], 100.0);
        assert_eq!(model.actuator_ctrlrange()[id], [-1.0, 1.0]);
        assert_eq!(model.actuator_ctrllimited()[id], 1);
    }
    let ball = model.id(ObjKind::Geom, "particle_geom").unwrap();
    assert_eq!(model.geom_type(ball), GeomType::Sphere);
    assert_eq!(model.geom_size()[ball][0], 0.1);
    assert_eq!(model.geom_condim()[ball], 1);
    assert_eq!(model.geom_margin()[ball], 0.002);
    assert_eq!(
        (model.geom_contype()[ball], model.geom_conaffinity()[ball]),
        (1, 1)
    );
}

#[test]
fn walls_sit_at_row_plus_one_col_plus_one() {
    let layout = Layout::simpl();
    let model = point_maze_model(&layout).unwrap();
    let walls: Vec<_> = layout.walls().collect();
    let n_boxes = (0..model.ngeom())
        .filter(|&g| model.geom_type(g) == GeomType::Box)
        .count();
    assert_eq!(n_boxes, walls.len());
    for &(r, c) in &walls {
        let g = model.id(ObjKind::Geom, &format!("wall_{r}_{c}")).unwrap();
        assert_eq!(model.geom_pos()[g], [r as f64 + 1.0, c as f64 + 1.0, 0.0]);
        assert_eq!(model.geom_size()[g], [0.5, 0.5, 0.2]);
        assert_eq!(
            (model.geom_contype()[g], model.geom_conaffinity()[g]),
            (2, 1)
        );
    }
}

#[test]
fn walls_block_the_particle_in_qpos_space() {
    // A free cell (r, c) whose +x neighbour is a wall: that wall's centre is at world
    // x = (r + 1) + 1, i.e. qpos x = r + 2 − 1.2; its face is 0.5 nearer, and the ball centre
    // stops one radius (0.1) short of the face.
    let layout = Layout::simpl();
    let (r, c) = layout
        .free_cells()
        .into_iter()
        .find(|&(r, c)| !layout.is_free(r as i64 + 1, c as i64))
        .unwrap();
    let mut env = PointMazeEnv::new(
        Arc::new(layout),
        MazeTask {
            start: Start::Point([r as f64, c as f64]),
            start_noise: 0.0,
            velocity_noise: 0.0,
            ..MazeTask::simpl([1.0, 1.0])
        },
    )
    .unwrap();
    env.reset(Some(0)).unwrap();
    let mut x = 0.0;
    for _ in 0..300 {
        x = env.step(&[1.0, 0.0]).unwrap().obs[0];
    }
    let wall_centre = (r + 2) as f64 - PARTICLE_OFFSET[0];
    let stop = wall_centre - 0.5 - 0.1;
    assert!((x - stop).abs() < 0.02, "x {x}, expected about {stop}");
    assert!(env.scene().touches_wall());
}

#[test]
fn force_bound_and_velocity_clip() {
    let mut env = PointMazeEnv::new(
        Arc::new(Layout::named("open").unwrap()),
        MazeTask {
            start: Start::Point([1.0, 1.0]),
            start_noise: 0.0,
            velocity_noise: 0.0,
            ..MazeTask::simpl([3.0, 5.0])
        },
    )
    .unwrap();
    env.reset(Some(0)).unwrap();
    // Actions beyond ±1 are clipped: a = 50 accelerates exactly like a = 1.
    let a1 = env.step(&[50.0, 0.0]).unwrap().obs[2];
    env.reset(Some(0)).unwrap();
    let a2 = env.step(&[1.0, 0.0]).unwrap().obs[2];
    assert_eq!(a1, a2);
    // One Euler step from rest under 100 N with implicit damping 1: v = F dt / (m + b dt).
    let m = 1000.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-3;
    let expected = 100.0 * 0.01 / (m + 0.01);
    assert!((a2 - expected).abs() < 1e-9, "v {a2} vs {expected}");
    // Pushed for long, the velocity entering each step is clipped to 5, so it never exceeds
    // 5 + one step's gain.
    let mut vmax: f64 = 0.0;
    for _ in 0..200 {
        let s = env.step(&[0.0, 1.0]).unwrap();
        vmax = vmax.max(s.obs[3]);
    }
    assert!(vmax > 5.0 && vmax <= 5.0 + expected + 1e-9, "{vmax}");
}

#[test]
fn sparse_reward_and_termination_at_the_goal() {
    let mut env = simpl_env([10.0, 10.5]);
    let (obs, info) = env.reset(Some(1)).unwrap();
    assert!(info.success, "start is within 1.0 of the goal");
    assert_eq!(obs.len(), 4);
    let step = env.step(&[0.0, 0.0]).unwrap();
    assert_eq!(step.reward, 1.0);
    assert!(step.terminated && !step.truncated);
    assert!(matches!(env.step(&[0.0, 0.0]), Err(EnvError::EpisodeOver)));

    let mut far = simpl_env([1.0, 19.0]);
    far.reset(Some(1)).unwrap();
    let step = far.step(&[0.0, 0.0]).unwrap();
    assert_eq!(step.reward, 0.0);
    assert!(!step.done());
}

#[test]
fn horizon_truncates() {
    let mut env = PointMazeEnv::new(
        Arc::new(Layout::simpl()),
        MazeTask {
            horizon: 25,
            ..MazeTask::simpl([1.0, 19.0])
        },
    )
    .unwrap();
    env.reset(Some(2)).unwrap();
    for i in 1..=25 {
        let s = env.step(&[0.3, -0.2]).unwrap();
        assert_eq!(s.truncated, i == 25, "step {i}");
        assert!(!s.terminated);
        if i == 25 {
            assert_eq!(s.info.truncation, Some(Truncation::TimeLimit));
        }
    }
}

#[test]
fn d4rl_task_never_terminates_and_uses_radius_half() {
    let layout = Arc::new(Layout::named("umaze").unwrap());
    let task = MazeTask::d4rl(&layout).unwrap();
    assert_eq!(
        (task.goal, task.success_radius, task.horizon),
        ([1.0, 1.0], 0.5, 300)
    );
    let mut env = PointMazeEnv::new(layout.clone(), task).unwrap();
    let mut starts = Vec::new();
    for seed in 0..20 {
        let (obs, _) = env.reset(Some(seed)).unwrap();
        let cell = (obs[0].round() as i64, obs[1].round() as i64);
        assert!(layout.is_free(cell.0, cell.1), "start {obs:?}");
        starts.push(cell);
    }
    starts.sort();
    starts.dedup();
    assert!(
        starts.len() > 2,
        "starts spread over free cells: {starts:?}"
    );
}

#[test]
fn contact_buffer_overflow_truncates_with_the_reason() {
    // Two contacts (ground + wall) do not fit a buffer of one.
    let layout = Arc::new(Layout::simpl());
    let xml = point_maze_xml(&layout).replace("<option", "<size nconmax=\"1\"/>\n  <option");
    let model = Arc::new(Model::from_xml_str(&xml).unwrap());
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
    let mut env = PointMazeEnv::with_model(model, layout, task).unwrap();
    env.reset(Some(0)).unwrap();
    let reason = (0..300).find_map(|_| {
        let s = env.step(&[1.0, 0.0]).unwrap();
        s.truncated.then_some(s.info.truncation)
    });
    match reason {
        Some(Some(Truncation::Physics(why))) => assert!(why.contains("contact"), "{why}"),
        other => panic!("expected a physics truncation, got {other:?}"),
    }
}

#[test]
fn waypoint_expert_reaches_every_target_goal() {
    let layout = Layout::simpl();
    for (i, goal) in GoalSet::Target.goals().unwrap().into_iter().enumerate() {
        let mut env = simpl_env(goal);
        let mut expert = WaypointExpert::new(layout.clone(), WaypointConfig::default(), i as u64);
        let (mut obs, _) = env.reset(Some(i as u64)).unwrap();
        let mut steps = 0;
        let success = loop {
            let (a, _) = expert.act(&obs, goal);
            let s = env.step(&a).unwrap();
            steps += 1;
            if s.done() {
                break s.terminated && s.info.success;
            }
            obs = s.obs;
        };
        assert!(success, "goal {goal:?} not reached in {steps} steps");
        assert!(steps < 2000);
    }
}

/// Merged wall boxes (one per maximal rectangle of wall cells) keep the maze: far fewer geoms,
/// every bare cell centre still free and every wall cell centre still inside a box, and the
/// waypoint expert reaches every goal of every goal list on both, as on the cell boxes.
#[test]
fn merged_walls_keep_the_maze_and_the_experts_success_on_every_goal_list() {
    use simpl::env::maze::{GOAL_SET_NAMES, WallGeometry, point_maze_model_with};
    let layout = Arc::new(Layout::simpl());
    let cells = point_maze_model(&layout).unwrap();
    let merged = point_maze_model_with(&layout, WallGeometry::Merged).unwrap();
    let walls = layout.walls().count();
    let boxes = simpl::env::maze::wall_rectangles(&layout).len();
    assert_eq!(cells.ngeom() - merged.ngeom(), walls - boxes);
    println!("SiMPL maze: {walls} wall cells, {boxes} merged boxes");
    // A particle placed in a wall cell overlaps a wall in both; in a free cell, in neither.
    for model in [&cells, &merged] {
        let mut env =
            PointMazeEnv::with_model(model.clone(), layout.clone(), MazeTask::simpl([1.0, 1.0]))
                .unwrap();
        for r in 0..layout.rows() {
            for c in 0..layout.cols() {
                // qpos (r, c) is where the task's start puts cell (r, c), 0.2 off its centre.
                env.reset_to([r as f64, c as f64], [0.0, 0.0]).unwrap();
                let free = layout.is_free(r as i64, c as i64);
                assert_eq!(env.scene().touches_wall(), !free, "cell ({r}, {c})");
            }
        }
    }
    let mut episodes = 0;
    // The image maze's lists are in their own maze, from its start.
    let image_site = simpl::env::maze::image_maze_site();
    let image_layout = Arc::new(simpl::env::maze::image_maze_layout());
    let image_models = [
        point_maze_model(&image_layout).unwrap(),
        point_maze_model_with(&image_layout, WallGeometry::Merged).unwrap(),
    ];
    for name in GOAL_SET_NAMES {
        // The ant's lists are goals of the ant maze, not of a point maze.
        if name.starts_with("ant-") {
            continue;
        }
        let goals = name.parse::<GoalSet>().unwrap().goals().unwrap();
        let image = name.starts_with("image-");
        let (layout, models, site) = if image {
            (
                &image_layout,
                [&image_models[0], &image_models[1]],
                image_site.clone(),
            )
        } else {
            (
                &layout,
                [&cells, &merged],
                simpl::env::maze::MazeSite::default(),
            )
        };
        for (i, &goal) in goals.iter().enumerate() {
            let mut outcome = Vec::new();
            for model in models {
                let mut env =
                    PointMazeEnv::with_model(model.clone(), layout.clone(), site.task(goal))
                        .unwrap();
                let mut expert =
                    WaypointExpert::new((**layout).clone(), WaypointConfig::default(), i as u64);
                let (mut obs, _) = env.reset(Some(i as u64)).unwrap();
                let success = loop {
                    let (a, _) = expert.act(&obs, goal);
                    let s = env.step(&a).unwrap();
                    if s.done() {
                        break s.terminated && s.info.success;
                    }
                    obs = s.obs;
                };
                outcome.push(success);
            }
            assert_eq!(
                outcome,
                vec![true, true],
                "{name} goal {goal:?}: cells, merged"
            );
            episodes += 1;
        }
    }
    assert!(episodes > 100);
}
