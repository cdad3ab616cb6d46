//! The kitchen physics: our MJCF (`mjcf/kitchen/scene.xml`) with named access to the arm,
//! the objects and the sites a planner approaches.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::tasks::Subtask;
use crate::mujoco::{Data, Model, MujocoError, ObjKind};

/// 9 robot dofs (7 arm joints, 2 fingers) then 21 object dofs, as D4RL.
pub const ROBOT_DOFS: usize = 9;
/// Width of the kitchen qpos: 9 robot then 21 object coordinates (the kettle's free joint 7).
pub const QPOS_DIM: usize = 30;
/// The Panda's joints in qpos order: the 7 arm joints, then the 2 fingers.
pub const ROBOT_JOINTS: [&str; 9] = [
    "panda0_joint1",
    "panda0_joint2",
    "panda0_joint3",
    "panda0_joint4",
    "panda0_joint5",
    "panda0_joint6",
    "panda0_joint7",
    "panda0_finger_joint1",
    "panda0_finger_joint2",
];
/// Object joints in D4RL's qpos order (the kettle's free joint last).
pub const OBJECT_JOINTS: [&str; 15] = [
    "knob_Joint_1",
    "burner_Joint_1",
    "knob_Joint_2",
    "burner_Joint_2",
    "knob_Joint_3",
    "burner_Joint_3",
    "knob_Joint_4",
    "burner_Joint_4",
    "lightswitch_joint",
    "light_joint",
    "slidedoor_joint",
    "leftdoorhinge",
    "rightdoorhinge",
    "microjoint",
    "kettle_root",
];

/// Where the kitchen MJCF lives: `SIMPL_MJCF_DIR/kitchen/scene.xml` if set, else the crate's
/// `mjcf/kitchen/scene.xml`.
pub fn kitchen_xml_path() -> PathBuf {
    let base = std::env::var_os("SIMPL_MJCF_DIR").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("mjcf"),
        PathBuf::from,
    );
    base.join("kitchen").join("scene.xml")
}

/// Compiles the kitchen once; share the result across workers.
pub fn kitchen_model() -> Result<Arc<Model>, MujocoError> {
    Model::from_xml_path(kitchen_xml_path()).map(Arc::new)
}

/// Ids resolved once at load, with a check that the qpos layout is D4RL's.
#[derive(Debug, Clone)]
pub struct KitchenIds {
    /// Site id of the end effector (`end_effector`, on link 7 at the fingertips).
    pub end_effector: usize,
    /// Body id of the arm's base link (`panda0_link0`).
    pub arm_base: usize,
    /// Per subtask in `Subtask::ALL` order, the site id of its approach site.
    pub approach_sites: [(Subtask, usize); 7],
    /// Keyframe id of D4RL's init state (`init`).
    pub init_key: usize,
}

/// One kitchen simulation: its MuJoCo state and the ids the tasks and planners use.
pub struct KitchenScene {
    /// The simulation state.
    pub data: Data,
    /// Ids resolved when the scene was built.
    pub ids: KitchenIds,
}

impl KitchenScene {
    /// The scene of a compiled kitchen model at D4RL's init state; errors if the model's qpos
    /// layout is not D4RL's or a named element is missing.
    pub fn new(model: Arc<Model>) -> Result<Self, MujocoError> {
        for (what, expected, found) in [
            ("kitchen qpos (nq)", QPOS_DIM, model.nq()),
            ("kitchen actuators (nu)", ROBOT_DOFS, model.nu()),
        ] {
            if found != expected {
                return Err(MujocoError::Length {
                    what,
                    expected,
                    found,
                });
            }
        }
        // The D4RL layout is an invariant the tasks rely on: check it by name.
        let mut expected = 0;
        for name in ROBOT_JOINTS.iter().chain(OBJECT_JOINTS.iter()) {
            let adr = model.jnt_qposadr()[model.id(ObjKind::Joint, name)?] as usize;
            if adr != expected {
                return Err(MujocoError::Length {
                    what: "qpos address of a kitchen joint (D4RL layout)",
                    expected,
                    found: adr,
                });
            }
            expected += if *name == "kettle_root" { 7 } else { 1 };
        }
        let site = |n: &str| model.id(ObjKind::Site, n);
        let approach_sites = Subtask::ALL.map(|s| (s, 0));
        let mut ids = KitchenIds {
            end_effector: site("end_effector")?,
            arm_base: model.id(ObjKind::Body, "panda0_link0")?,
            approach_sites,
            init_key: model.id(ObjKind::Key, "init")?,
        };
        for entry in &mut ids.approach_sites {
            entry.1 = site(entry.0.approach_site())?;
        }
        let mut data = Data::new(model)?;
        data.reset_keyframe(ids.init_key)?;
        data.forward()?;
        Ok(KitchenScene { data, ids })
    }

    /// Back to D4RL's init state (keyframe `init`, zero velocity).
    pub fn reset(&mut self) -> Result<(), MujocoError> {
        self.data.reset_keyframe(self.ids.init_key)?;
        self.data.qvel_mut().fill(0.0);
        self.data.forward()
    }

    /// The 30-d qpos (robot, then objects).
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// The 9 robot coordinates: 7 arm joint angles in radians, then 2 finger positions in metres.
    pub fn robot_qpos(&self) -> &[f64] {
        &self.data.qpos()[..ROBOT_DOFS]
    }

    /// World position of the end effector, in metres.
    pub fn end_effector(&self) -> [f64; 3] {
        self.data.site_xpos()[self.ids.end_effector]
    }

    /// World position of a subtask's approach site.
    pub fn approach_site(&self, subtask: Subtask) -> [f64; 3] {
        let id = self.ids.approach_sites[subtask as usize].1;
        self.data.site_xpos()[id]
    }

    /// World position of a site by name (resolved on each call: not for hot loops).
    pub fn site(&self, name: &str) -> Result<[f64; 3], MujocoError> {
        Ok(self.data.site_xpos()[self.data.model().id(ObjKind::Site, name)?])
    }
}
