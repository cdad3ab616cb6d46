//! The primitive kitchen's arm and kettle against the original mesh kitchen's (loaded from the
//! installed gymnasium-robotics package): collision shapes, which link pairs collide, inertias
//! and the kettle's contact settings.

use std::collections::BTreeSet;

use simpl::env::kitchen::{KitchenSceneKind, kitchen_scene_model};
use simpl::experiment::fidelity::kitchen::{TOUCH_DEPTH, arm_bodies, shape_gaps, touching_pairs};
use simpl::mujoco::{Model, ObjKind};

fn body(m: &Model, name: &str) -> usize {
    m.id(ObjKind::Body, name).unwrap()
}

#[test]
fn the_link7_and_hand_shapes_lie_within_about_a_centimetre_of_the_mesh_hulls() {
    let primitive = kitchen_scene_model(KitchenSceneKind::Primitive).unwrap();
    let mesh = kitchen_scene_model(KitchenSceneKind::Mesh).unwrap();
    let gaps = shape_gaps(&primitive, &mesh);
    // every link with a collision mesh is compared; the fingers are primitives in both scenes
    let names: Vec<&str> = gaps.iter().map(|g| g.body.as_str()).collect();
    assert_eq!(names, arm_bodies()[..8].to_vec());
    for g in &gaps {
        // every link's shapes are fitted; the base is the loosest
        assert!(
            g.mesh_outside_primitive < 0.025 && g.primitive_outside_mesh < 0.025,
            "{g:?}"
        );
    }
    let link7 = gaps.iter().find(|g| g.body == "panda0_link7").unwrap();
    assert!(
        link7.mesh_outside_primitive <= 0.012 && link7.primitive_outside_mesh <= 0.012,
        "{link7:?}"
    );
}

/// Whether any geom of body `a` may collide with one of body `b` by the bitmasks.
fn compatible(m: &Model, a: usize, b: usize) -> bool {
    let (owner, ct, ca) = (m.geom_bodyid(), m.geom_contype(), m.geom_conaffinity());
    let geoms = |x: usize| (0..m.ngeom()).filter(move |&g| owner[g] as usize == x);
    geoms(a).any(|g1| geoms(b).any(|g2| (ct[g1] & ca[g2]) != 0 || (ct[g2] & ca[g1]) != 0))
}

#[test]
fn arm_links_collide_with_each_other_exactly_where_they_can_touch_in_the_mesh_kitchen() {
    let primitive = kitchen_scene_model(KitchenSceneKind::Primitive).unwrap();
    let mesh = kitchen_scene_model(KitchenSceneKind::Mesh).unwrap();
    let touching: BTreeSet<(String, String)> =
        touching_pairs(&mesh, KitchenSceneKind::Mesh, 10_000, 0, TOUCH_DEPTH)
            .unwrap()
            .into_iter()
            .map(|p| p.bodies)
            .collect();
    // the folded wrist against the forearm and the hand against the base are among them
    for (a, b) in [
        ("link5", "link7"),
        ("link0", "link7"),
        ("link4", "leftfinger"),
    ] {
        let pair = (format!("panda0_{a}"), format!("panda0_{b}"));
        assert!(touching.contains(&pair), "{pair:?} in {touching:?}");
    }
    let excluded: BTreeSet<(usize, usize)> = primitive
        .excluded_pairs()
        .into_iter()
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect();
    let arm = arm_bodies();
    let mut wrong = Vec::new();
    for (i, a) in arm.iter().enumerate() {
        for b in &arm[i + 1..] {
            let (ia, ib) = (body(&primitive, a), body(&primitive, b));
            let collides =
                !excluded.contains(&(ia.min(ib), ia.max(ib))) && compatible(&primitive, ia, ib);
            let should = touching.contains(&(a.to_string(), b.to_string()));
            if collides != should {
                wrong.push(format!("{a} - {b}: collides {collides}, touches {should}"));
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
    // and in the primitive scene the same pairs do touch, none that should not
    let primitive_touching: BTreeSet<(String, String)> =
        touching_pairs(&primitive, KitchenSceneKind::Primitive, 2_000, 0, 0.0)
            .unwrap()
            .into_iter()
            .map(|p| p.bodies)
            .collect();
    assert!(
        primitive_touching.is_subset(&touching),
        "{primitive_touching:?}"
    );
    assert!(primitive_touching.contains(&("panda0_link5".into(), "panda0_link7".into())));
}

/// A body's inertia tensor in its own frame: R diag(I) Rᵀ.
fn inertia_tensor(m: &Model, b: usize) -> nalgebra::Matrix3<f64> {
    let q = m.body_iquat()[b];
    let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[0], q[1], q[2], q[3],
    ))
    .to_rotation_matrix();
    let d = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::from(m.body_inertia()[b]));
    r.matrix() * d * r.matrix().transpose()
}

#[test]
fn every_moving_body_has_the_mesh_kitchens_mass_centre_and_inertia_axes() {
    let primitive = kitchen_scene_model(KitchenSceneKind::Primitive).unwrap();
    let mesh = kitchen_scene_model(KitchenSceneKind::Mesh).unwrap();
    // the body each joint moves, in D4RL's joint order; the kettle (last) is one body here and
    // a body with a child in the mesh kitchen, compared through its mass matrix elsewhere
    let (ours, theirs) = (
        KitchenSceneKind::Primitive.joints(),
        KitchenSceneKind::Mesh.joints(),
    );
    let mut checked = BTreeSet::new();
    for (a, b) in ours.iter().zip(&theirs).take(ours.len() - 1) {
        let moved = |m: &Model, j: &str| m.jnt_bodyid()[m.id(ObjKind::Joint, j).unwrap()] as usize;
        let (p, m) = (moved(&primitive, a), moved(&mesh, b));
        let name = primitive.name(ObjKind::Body, p).unwrap();
        if !checked.insert(name.clone()) {
            continue;
        }
        let rel = (primitive.body_mass()[p] - mesh.body_mass()[m]).abs() / mesh.body_mass()[m];
        assert!(rel < 1e-6, "{name} mass");
        for k in 0..3 {
            let d = primitive.body_ipos()[p][k] - mesh.body_ipos()[m][k];
            assert!(d.abs() < 1e-6, "{name} centre of mass {k}: {d}");
        }
        let (tp, tm) = (inertia_tensor(&primitive, p), inertia_tensor(&mesh, m));
        let err = (tp - tm).abs().max() / tm.abs().max();
        // 6 significant digits in the XML; the axes matter: aligned ones were off by up to 50 %
        assert!(
            err < 1e-4,
            "{name} inertia tensor off by {err:.2e}:\n{tp}\n{tm}"
        );
        let (dp, dm) = (
            primitive.jnt_dofadr()[primitive.id(ObjKind::Joint, a).unwrap()] as usize,
            mesh.jnt_dofadr()[mesh.id(ObjKind::Joint, b).unwrap()] as usize,
        );
        assert_eq!(
            primitive.dof_damping()[dp],
            mesh.dof_damping()[dm],
            "{a} damping"
        );
        assert_eq!(
            primitive.dof_armature()[dp],
            mesh.dof_armature()[dm],
            "{a} armature"
        );
    }
    // links 1-7 and the fingers, and the 14 one-joint object bodies
    assert_eq!(checked.len(), 9 + 14, "{checked:?}");
}

#[test]
fn the_kettle_makes_contact_as_in_the_mesh_kitchen() {
    let primitive = kitchen_scene_model(KitchenSceneKind::Primitive).unwrap();
    let mesh = kitchen_scene_model(KitchenSceneKind::Mesh).unwrap();
    let settings = |m: &Model, body: usize| -> BTreeSet<(i32, u64)> {
        (0..m.ngeom())
            .filter(|&g| {
                m.geom_bodyid()[g] as usize == body
                    && (m.geom_contype()[g] != 0 || m.geom_conaffinity()[g] != 0)
            })
            .map(|g| {
                (
                    m.geom_condim()[g],
                    (m.geom_margin()[g] * 1e6).round() as u64,
                )
            })
            .collect()
    };
    // the mesh kitchen's kettle geoms sit on its child body `kettleroot`
    let ours = settings(&primitive, body(&primitive, "kettle"));
    let theirs = settings(&mesh, body(&mesh, "kettleroot"));
    assert_eq!(ours, theirs);
    assert_eq!(ours, BTreeSet::from([(4, 1000)]));
}

#[test]
fn the_fingers_are_the_mesh_kitchens_primitives() {
    let primitive = kitchen_scene_model(KitchenSceneKind::Primitive).unwrap();
    let mesh = kitchen_scene_model(KitchenSceneKind::Mesh).unwrap();
    // each collidable geom as (type, size, pos, quat), rounded to 1e-6, sorted
    let shapes = |m: &Model, finger: &str| -> Vec<String> {
        let b = body(m, finger);
        let mut v: Vec<String> = (0..m.ngeom())
            .filter(|&g| {
                m.geom_bodyid()[g] as usize == b
                    && (m.geom_contype()[g] != 0 || m.geom_conaffinity()[g] != 0)
            })
            .map(|g| {
                let r = |x: &[f64]| {
                    x.iter()
                        .map(|v| format!("{:.6}", v + 0.0))
                        .collect::<Vec<_>>()
                };
                // a capsule's quaternion is defined up to the sign and a turn about its axis;
                // compare its axis instead
                let q = m.geom_quat()[g];
                let axis = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    q[0], q[1], q[2], q[3],
                )) * nalgebra::Vector3::z();
                let axis = if axis.x < 0.0 { -axis } else { axis };
                format!(
                    "{:?} {:?} {:?} {:?}",
                    m.geom_type(g),
                    r(&m.geom_size()[g]),
                    r(&m.geom_pos()[g]),
                    r(axis.as_slice())
                )
            })
            .collect();
        v.sort();
        v
    };
    for finger in ["panda0_leftfinger", "panda0_rightfinger"] {
        let (ours, theirs) = (shapes(&primitive, finger), shapes(&mesh, finger));
        assert_eq!(ours.len(), 13, "{finger}");
        assert_eq!(ours, theirs, "{finger}");
    }
}
