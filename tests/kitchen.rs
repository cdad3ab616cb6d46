//! The Franka kitchen: compiled-model facts, task semantics on the physics, stability,
//! determinism, bad input, and URDF kinematics against MuJoCo.

use std::sync::Arc;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use simpl::env::Env;
use simpl::env::kitchen::{
    KitchenConfig, KitchenEnv, KitchenScene, KitchenSceneKind, KitchenTask, ROBOT_JOINTS, Subtask,
    TaskList, kitchen_model, kitchen_xml_path,
};
use simpl::mujoco::{Data, Integrator, JointType, Model, ObjKind};
use simpl::planner::kinematics::Chain;

fn model() -> Arc<Model> {
    kitchen_model().unwrap()
}

// The reference ctrl range of joint 4 is written -3.1416, not π.
#[allow(clippy::approx_constant)]
#[test]
fn compiled_kitchen_has_the_reference_arm_and_layout() {
    let m = model();
    assert_eq!((m.nq(), m.nv(), m.nu(), m.neq()), (30, 29, 9, 5));
    assert_eq!(m.timestep(), 0.002);
    assert_eq!(m.integrator(), Integrator::Euler);
    let kp = [
        870.0, 870.0, 870.0, 870.0, 120.0, 120.0, 120.0, 500.0, 500.0,
    ];
    let force = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0, 70.0, 70.0];
    let ctrl = [
        [-2.9671, 2.9671],
        [-1.8326, 1.8326],
        [-2.9671, 2.9671],
        [-3.1416, 0.0],
        [-2.9671, 2.9671],
        [-3.7525, 2.1817],
        [-2.9671, 2.9671],
        [0.0, 0.04],
        [0.0, 0.04],
    ];
    let damping = [100.0, 100.0, 100.0, 100.0, 10.0, 10.0, 10.0, 100.0, 100.0];
    for i in 0..9 {
        assert_eq!(m.actuator_gainprm()[i][0], kp[i], "kp {i}");
        assert_eq!(
            m.actuator_forcerange()[i],
            [-force[i], force[i]],
            "force {i}"
        );
        assert_eq!(m.actuator_ctrlrange()[i], ctrl[i], "ctrl {i}");
        let j = m.id(ObjKind::Joint, ROBOT_JOINTS[i]).unwrap();
        assert_eq!(m.actuator_trnid()[i][0] as usize, j);
        assert_eq!(
            m.dof_damping()[m.jnt_dofadr()[j] as usize],
            damping[i],
            "damping {i}"
        );
        let expected = if i >= 7 {
            JointType::Slide
        } else {
            JointType::Hinge
        };
        assert_eq!(m.jnt_type(j), expected);
    }
    assert_eq!(m.dof_armature()[7], 5.0);
    let base = m.id(ObjKind::Body, "panda0_link0").unwrap();
    let mut data = Data::new(m.clone()).unwrap();
    data.forward().unwrap();
    let p = data.xpos()[base];
    assert!(
        (p[0]).abs() < 1e-9 && (p[1]).abs() < 1e-9 && (p[2] - 1.8).abs() < 1e-9,
        "{p:?}"
    );
    // Arm and hand: 18.0 kg (reference §1.3).
    let arm: f64 = (0..m.nbody())
        .filter(|&b| {
            m.name(ObjKind::Body, b)
                .is_some_and(|n| n.starts_with("panda0_"))
        })
        .map(|b| m.body_mass()[b])
        .sum();
    assert!((arm - 18.0).abs() < 0.01, "arm mass {arm}");
    let kettle = m.id(ObjKind::Body, "kettle").unwrap();
    assert!(
        (m.body_mass()[kettle] - 0.88).abs() < 0.01,
        "kettle {}",
        m.body_mass()[kettle]
    );
}

#[test]
fn init_state_completes_nothing_and_each_goal_completes_its_subtask() {
    let scene = KitchenScene::new(model(), KitchenSceneKind::Primitive).unwrap();
    let init = scene.qpos().to_vec();
    for s in Subtask::ALL {
        assert!(!s.is_done(&init), "{s:?} is done at init");
        let mut q = init.clone();
        for (&i, &g) in s.qpos_indices().iter().zip(s.goal()) {
            q[i] = g;
        }
        assert!(s.is_done(&q), "{s:?}");
        for other in Subtask::ALL.into_iter().filter(|&o| o != s) {
            assert!(!other.is_done(&q), "{s:?} goal also completes {other:?}");
        }
    }
    // The end effector starts where D4RL's does.
    let ee = scene.end_effector();
    let reference = [-0.432, 0.119, 2.025];
    assert!(
        (0..3).all(|k| (ee[k] - reference[k]).abs() < 0.01),
        "{ee:?}"
    );
    for s in Subtask::ALL {
        let p = scene.approach_site(s);
        assert!(p.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn the_env_credits_subtasks_from_the_physics_state_in_order() {
    let config = KitchenConfig {
        observation_noise: false,
        ..Default::default()
    };
    let task = KitchenTask(vec![Subtask::Microwave, Subtask::SlideCabinet]);
    let mut env = KitchenEnv::new(task, config).unwrap();
    let (_, info) = env.reset(Some(0)).unwrap();
    let mut q = info
        .completed
        .is_empty()
        .then(|| env.scene().qpos().to_vec())
        .unwrap();
    // The slide cabinet open but not the microwave: ordered crediting gives nothing.
    q[19] = 0.37;
    env.reset_to(&q).unwrap();
    let s = env.step(&[0.0; 9]).unwrap();
    assert_eq!((s.reward, s.terminated), (0.0, false));
    // Both open: both are credited at once and the episode terminates.
    q[22] = -0.75;
    env.reset_to(&q).unwrap();
    let s = env.step(&[0.0; 9]).unwrap();
    assert_eq!((s.reward, s.terminated), (2.0, true));
    assert_eq!(
        s.info.completed,
        vec![("microwave", 0), ("slide cabinet", 0)]
    );
    assert!(s.info.success);
    // With D4RL's any-order crediting the slide cabinet alone counts.
    let any = KitchenConfig {
        crediting: simpl::env::kitchen::Crediting::AnyOrder,
        observation_noise: false,
        ..Default::default()
    };
    let mut env = KitchenEnv::new(
        KitchenTask(vec![Subtask::Microwave, Subtask::SlideCabinet]),
        any,
    )
    .unwrap();
    q[22] = env.scene().qpos()[22];
    env.reset_to(&q).unwrap();
    let s = env.step(&[0.0; 9]).unwrap();
    assert_eq!((s.reward, s.terminated), (1.0, false));
    assert!(env.reset_to(&q[..10]).is_err());
}

#[test]
fn equality_couplings_hold_after_stepping() {
    let m = model();
    let mut data = Data::new(m).unwrap();
    data.reset_keyframe(0).unwrap();
    // Knob 2 turned without its burner, the switch without its light: the equalities pull the
    // pairs back onto knob = 174 · burner and switch = 14 · light.
    data.qpos_mut()[11] = -1.0;
    data.qpos_mut()[17] = -0.5;
    for _ in 0..1000 {
        data.step().unwrap();
    }
    let q = data.qpos();
    assert!(
        (q[11] - 174.0 * q[12]).abs() < 0.02,
        "knob {} burner {}",
        q[11],
        q[12]
    );
    assert!(
        (q[17] - 14.0 * q[18]).abs() < 0.02,
        "switch {} light {}",
        q[17],
        q[18]
    );
}

#[test]
fn holding_the_init_pose_two_seconds_drifts_less_than_three_hundredths_rad() {
    let m = model();
    let mut data = Data::new(m).unwrap();
    data.reset_keyframe(0).unwrap();
    let init: Vec<f64> = data.qpos()[..7].to_vec();
    data.ctrl_mut()[..7].copy_from_slice(&init);
    for _ in 0..1000 {
        data.step().unwrap();
    }
    for (j, (&q, &q0)) in data.qpos()[..7].iter().zip(&init).enumerate() {
        assert!((q - q0).abs() < 0.03, "joint {j} drifted {}", q - q0);
    }
}

#[test]
fn random_actions_never_warn_or_go_non_finite() {
    let mut env = KitchenEnv::new(KitchenTask::mixed(), KitchenConfig::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    env.reset(Some(0)).unwrap();
    for t in 0..500 {
        let a: Vec<f64> = (0..9).map(|_| rng.random_range(-1.0..1.0)).collect();
        let s = env.step(&a).unwrap_or_else(|e| panic!("step {t}: {e}"));
        assert!(
            s.info
                .truncation
                .as_ref()
                .is_none_or(|r| *r == simpl::env::Truncation::TimeLimit),
            "step {t}: {:?}",
            s.info.truncation
        );
        assert!(s.obs.iter().all(|v| v.is_finite()));
        if s.done() {
            env.reset(None).unwrap();
        }
    }
}

#[test]
fn the_observation_is_sixty_wide_with_kitchen_mixed_goals() {
    // (Bad actions, seeding and truncation: tests/env_contract.rs.)
    let mut env = KitchenEnv::new(KitchenTask::mixed(), KitchenConfig::default()).unwrap();
    assert_eq!(env.reset(Some(3)).unwrap().0.len(), 60);
    // The goal half shows kitchen-mixed's goals whatever the task (SiMPL's choice).
    let env = KitchenEnv::new(
        TaskList::Target.tasks()[5].clone(),
        KitchenConfig::default(),
    );
    let (obs, _) = env.unwrap().reset(Some(0)).unwrap();
    assert_eq!(obs[30 + 22], -0.75);
    assert_eq!(
        obs[30 + 19],
        0.0,
        "slide cabinet is not a kitchen-mixed subtask"
    );
}

#[test]
fn urdf_forward_kinematics_matches_mujoco_within_a_millimetre() {
    let urdf = kitchen_xml_path().with_file_name("panda.urdf");
    let chain = Chain::from_urdf(&urdf, "panda0_link0", "end_effector").unwrap();
    let m = model();
    let mut data = Data::new(m.clone()).unwrap();
    data.reset_keyframe(0).unwrap();
    let base = m.id(ObjKind::Body, "panda0_link0").unwrap();
    let site = m.id(ObjKind::Site, "end_effector").unwrap();
    let limits: Vec<[f64; 2]> = (0..7)
        .map(|i| m.jnt_range()[m.id(ObjKind::Joint, ROBOT_JOINTS[i]).unwrap()])
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (mut worst_pos, mut worst_rot) = (0.0f64, 0.0f64);
    for _ in 0..100 {
        let q: Vec<f64> = limits
            .iter()
            .map(|[lo, hi]| rng.random_range(*lo..*hi))
            .collect();
        data.qpos_mut()[..7].copy_from_slice(&q);
        // kinematics only: a random configuration may put the arm deep into itself
        data.kinematics().unwrap();
        let b = data.xpos()[base];
        let bq = data.xquat()[base];
        let world_base = Isometry3::from_parts(
            Translation3::new(b[0], b[1], b[2]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(bq[0], bq[1], bq[2], bq[3])),
        );
        let p = data.site_xpos()[site];
        let r = data.site_xmat()[site];
        let site_world = Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                Matrix3::from_row_slice(&r),
            )),
        );
        let mujoco = world_base.inverse() * site_world;
        let urdf = chain.fk(&q);
        worst_pos = worst_pos.max((mujoco.translation.vector - urdf.translation.vector).norm());
        worst_rot = worst_rot.max(mujoco.rotation.angle_to(&urdf.rotation));
    }
    assert!(worst_pos < 1e-3, "position error {worst_pos} m");
    assert!(worst_rot < 1e-3, "orientation error {worst_rot} rad");
}

#[test]
fn a_model_of_another_shape_is_refused_naming_what_differs() {
    // 30 hinges (the kitchen's nq) but no actuators: the error must name nu, not nq.
    // (MuJoCo allows at most 6 dofs a body: 5 bodies of 6 hinges.)
    let bodies: String = (0..5)
        .map(|b| {
            let joints: String = (0..6)
                .map(|j| format!("<joint name=\"j{b}_{j}\" type=\"hinge\" axis=\"0 0 1\"/>"))
                .collect();
            format!("<body pos=\"{b} 0 0\">{joints}<geom type=\"sphere\" size=\"0.1\"/></body>")
        })
        .collect();
    let xml = format!("<mujoco><worldbody>{bodies}</worldbody></mujoco>");
    let model = Arc::new(Model::from_xml_str(&xml).unwrap());
    assert_eq!((model.nq(), model.nu()), (30, 0));
    let e = KitchenScene::new(model, KitchenSceneKind::Primitive)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("nu") && !e.contains("(nq)"), "{e}");
    let one = Arc::new(
        Model::from_xml_str(
            "<mujoco><worldbody><body><joint type=\"hinge\"/><geom type=\"sphere\" size=\"0.1\"/></body></worldbody></mujoco>",
        )
        .unwrap(),
    );
    let e = KitchenScene::new(one, KitchenSceneKind::Primitive)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("(nq)"), "{e}");
}

/// The body pairs `mjcf/kitchen/excludes.xml` must hold (the rule in `mjcf/kitchen/README.md`):
/// both own collidable geoms, are not both welded to the world, and have no geom pair the
/// contype/conaffinity classes let collide.
fn pairs_that_can_never_collide(m: &Model) -> std::collections::BTreeSet<(usize, usize)> {
    let (body, ct, ca) = (m.geom_bodyid(), m.geom_contype(), m.geom_conaffinity());
    let weld = m.body_weldid();
    let collidable: Vec<usize> = (0..m.ngeom())
        .filter(|&g| ct[g] != 0 || ca[g] != 0)
        .collect();
    let mut owners: Vec<usize> = collidable.iter().map(|&g| body[g] as usize).collect();
    owners.sort_unstable();
    owners.dedup();
    let mut pairs = std::collections::BTreeSet::new();
    for (i, &b1) in owners.iter().enumerate() {
        for &b2 in &owners[i + 1..] {
            if weld[b1] == 0 && weld[b2] == 0 {
                continue;
            }
            let compatible = collidable.iter().any(|&g1| {
                body[g1] as usize == b1
                    && collidable.iter().any(|&g2| {
                        body[g2] as usize == b2
                            && ((ct[g1] & ca[g2]) != 0 || (ct[g2] & ca[g1]) != 0)
                    })
            });
            if !compatible {
                pairs.insert((b1, b2));
            }
        }
    }
    pairs
}

#[test]
fn the_contact_exclusions_are_exactly_the_pairs_that_can_never_collide() {
    let m = kitchen_model().unwrap();
    let name = |b: usize| m.name(ObjKind::Body, b).unwrap_or_default();
    // Arm-arm pairs follow their own rule (excluded where the links cannot touch), checked
    // against the mesh kitchen in tests/kitchen_geometry.rs.
    let arm_pair =
        |&(a, b): &(usize, usize)| name(a).starts_with("panda0_") && name(b).starts_with("panda0_");
    let excluded: std::collections::BTreeSet<(usize, usize)> = m
        .excluded_pairs()
        .into_iter()
        .map(|(a, b)| (a.min(b), a.max(b)))
        .filter(|p| !arm_pair(p))
        .collect();
    assert!(!excluded.is_empty());
    let expected: std::collections::BTreeSet<(usize, usize)> = pairs_that_can_never_collide(&m)
        .into_iter()
        .filter(|p| !arm_pair(p))
        .collect();
    let missing: Vec<String> = expected
        .difference(&excluded)
        .map(|&(a, b)| format!("{} - {}", name(a), name(b)))
        .collect();
    let wrong: Vec<String> = excluded
        .difference(&expected)
        .map(|&(a, b)| format!("{} - {}", name(a), name(b)))
        .collect();
    assert!(
        missing.is_empty() && wrong.is_empty(),
        "excludes.xml lacks {missing:?} and lists pairs that could collide or need no entry {wrong:?}"
    );
}
