//! The kitchen physics: our MJCF (`mjcf/kitchen/scene.xml`) with named access to the arm,
//! the objects and the sites a planner approaches.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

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

/// D4RL's `init_qpos` (kitchen_multitask_v0): the arm's start pose, then every object's. The
/// kettle quaternion is unnormalised (w = 1.00618764) as D4RL gives it; MuJoCo normalises on use.
pub const D4RL_INIT_QPOS: [f64; QPOS_DIM] = [
    0.148388023,
    -1.76848573,
    1.84390296,
    -2.4768576,
    0.260252026,
    0.712533105,
    1.59515394,
    0.0479267505,
    0.0371350919,
    -2.66279850e-04,
    -5.18043486e-05,
    3.12877220e-05,
    -4.51199853e-05,
    -3.90842156e-06,
    -4.22629655e-05,
    6.28065475e-05,
    4.04984708e-05,
    4.62730939e-04,
    -2.26906415e-04,
    -4.65501369e-04,
    -6.44129196e-03,
    -1.77048263e-03,
    1.08009684e-03,
    -0.26939744,
    0.350383255,
    1.61944683,
    1.00618764,
    0.0040639512,
    -0.00662095997,
    -0.000268278933,
];

/// The Python package whose `kitchen_franka` assets the mesh scene loads, and the version the
/// project was measured against.
pub const MESH_PACKAGE: &str = "gymnasium-robotics==1.4.2";
/// Overrides where the mesh scene's top-level MJCF is looked for.
pub const MESH_XML_VAR: &str = "SIMPL_KITCHEN_MESH_XML";
const MESH_XML_IN_PACKAGE: &str =
    "gymnasium_robotics/envs/assets/kitchen_franka/kitchen_assets/kitchen_env_model.xml";

/// Which kitchen model is simulated.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum KitchenSceneKind {
    /// Our MJCF (`mjcf/kitchen/`): primitive collision shapes, fast.
    #[default]
    Primitive,
    /// The original D4RL / gymnasium-robotics kitchen with its convex link and object meshes,
    /// loaded at run time from the installed gymnasium-robotics package.
    Mesh,
}

impl KitchenSceneKind {
    /// The primitive scene (the default); lets configs leave the field out when it holds.
    pub fn is_primitive(&self) -> bool {
        *self == KitchenSceneKind::Primitive
    }

    /// Lower-case name, as the CLI and configs spell it.
    pub fn name(self) -> &'static str {
        match self {
            KitchenSceneKind::Primitive => "primitive",
            KitchenSceneKind::Mesh => "mesh",
        }
    }

    /// The joints in D4RL's qpos order: 9 robot joints, then the object joints (kettle's last).
    pub fn joints(self) -> [&'static str; 24] {
        let (robot, objects) = match self {
            KitchenSceneKind::Primitive => (ROBOT_JOINTS, OBJECT_JOINTS),
            KitchenSceneKind::Mesh => (MESH_ROBOT_JOINTS, MESH_OBJECT_JOINTS),
        };
        std::array::from_fn(|i| if i < 9 { robot[i] } else { objects[i - 9] })
    }

    /// The scene's top-level MJCF file.
    pub fn xml_path(self) -> Result<PathBuf, SceneError> {
        match self {
            KitchenSceneKind::Primitive => Ok(kitchen_xml_path()),
            KitchenSceneKind::Mesh => kitchen_mesh_xml_path(),
        }
    }
}

impl std::fmt::Display for KitchenSceneKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The robot joints as gymnasium-robotics names them.
const MESH_ROBOT_JOINTS: [&str; 9] = [
    "robot:panda0_joint1",
    "robot:panda0_joint2",
    "robot:panda0_joint3",
    "robot:panda0_joint4",
    "robot:panda0_joint5",
    "robot:panda0_joint6",
    "robot:panda0_joint7",
    "robot:panda0_finger_joint1",
    "robot:panda0_finger_joint2",
];
/// `OBJECT_JOINTS`' joints as gymnasium-robotics names them, in the same order.
const MESH_OBJECT_JOINTS: [&str; 15] = [
    "knob_Joint_1",
    "bottom_right_burner",
    "knob_Joint_2",
    "bottom_left_burner",
    "knob_Joint_3",
    "top_right_burner",
    "knob_Joint_4",
    "top_left_burner",
    "light_switch",
    "light_joint",
    "slide_cabinet",
    "left_hinge_cabinet",
    "right_hinge_cabinet",
    "microwave",
    "kettle",
];

/// A kitchen scene that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The mesh scene's package is not installed where it was looked for.
    #[error(
        "the mesh kitchen loads gymnasium-robotics' kitchen_franka model at run time, but the Python package gymnasium-robotics was not found ({searched}); install it with `.venv/bin/pip install --no-deps {MESH_PACKAGE}` (scripts/setup does) or set {MESH_XML_VAR} to its kitchen_env_model.xml"
    )]
    MeshPackageMissing {
        /// Where it was looked for.
        searched: String,
    },
    /// Compiling the model or building its state failed.
    #[error(transparent)]
    Mujoco(#[from] MujocoError),
}

/// Where the primitive kitchen MJCF lives: `SIMPL_MJCF_DIR/kitchen/scene.xml` if set, else the
/// crate's `mjcf/kitchen/scene.xml`.
pub fn kitchen_xml_path() -> PathBuf {
    let base = std::env::var_os("SIMPL_MJCF_DIR").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("mjcf"),
        PathBuf::from,
    );
    base.join("kitchen").join("scene.xml")
}

/// The Panda URDF the IK planner uses (beside the primitive MJCF), whichever scene is simulated.
pub fn kitchen_urdf_path() -> PathBuf {
    kitchen_xml_path().with_file_name("panda.urdf")
}

/// Where the mesh scene's MJCF is looked for.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSearch {
    /// An explicit path (`SIMPL_KITCHEN_MESH_XML`), which must exist.
    pub explicit: Option<PathBuf>,
    /// A virtualenv whose `lib/python*/site-packages` may hold the package.
    pub venv: PathBuf,
    /// An interpreter asked where it would import the package from (`find_spec`, no import).
    pub python: PathBuf,
}

impl MeshSearch {
    /// `SIMPL_KITCHEN_MESH_XML` if set, the project's `.venv`, then `python3` on the PATH.
    pub fn from_env() -> Self {
        MeshSearch {
            explicit: std::env::var_os(MESH_XML_VAR).map(PathBuf::from),
            venv: Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv"),
            python: PathBuf::from("python3"),
        }
    }

    /// gymnasium-robotics' `kitchen_env_model.xml`, or an error naming the package and where it
    /// was looked for.
    pub fn locate(&self) -> Result<PathBuf, SceneError> {
        if let Some(path) = &self.explicit {
            return if path.is_file() {
                Ok(path.clone())
            } else {
                Err(SceneError::MeshPackageMissing {
                    searched: format!("{MESH_XML_VAR}={} is not a file", path.display()),
                })
            };
        }
        let lib = self.venv.join("lib");
        let in_package = |dir: PathBuf| Some(dir.join(MESH_XML_IN_PACKAGE)).filter(|p| p.is_file());
        let mut venv_sites: Vec<PathBuf> = std::fs::read_dir(&lib)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path().join("site-packages"))
            .collect();
        venv_sites.sort();
        if let Some(path) = venv_sites.into_iter().find_map(in_package) {
            return Ok(path);
        }
        // Only then ask the interpreter where it would import the package from.
        let asked = std::process::Command::new(&self.python)
            .args([
                "-c",
                "import importlib.util as u, os; s = u.find_spec('gymnasium_robotics'); print(os.path.dirname(os.path.dirname(s.origin)) if s else '')",
            ])
            .output();
        let site = asked
            .as_ref()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()))
            .filter(|dir| !dir.as_os_str().is_empty());
        site.and_then(in_package)
            .ok_or_else(|| SceneError::MeshPackageMissing {
                searched: format!(
                    "looked in {}/python*/site-packages and where {} imports from{}",
                    lib.display(),
                    self.python.display(),
                    if asked.is_err() {
                        " (not runnable)"
                    } else {
                        ""
                    }
                ),
            })
    }
}

/// The mesh scene's MJCF, found as `MeshSearch::from_env` says.
pub fn kitchen_mesh_xml_path() -> Result<PathBuf, SceneError> {
    MeshSearch::from_env().locate()
}

/// Compiles the primitive kitchen once; share the result across workers.
pub fn kitchen_model() -> Result<Arc<Model>, MujocoError> {
    Model::from_xml_path(kitchen_xml_path()).map(Arc::new)
}

/// Compiles a kitchen scene once; share the result across workers.
pub fn kitchen_scene_model(kind: KitchenSceneKind) -> Result<Arc<Model>, SceneError> {
    Ok(Arc::new(Model::from_xml_path(kind.xml_path()?)?))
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
    /// Keyframe id of D4RL's init state (`init`, in the primitive scene); `None` where the
    /// model has no such keyframe and the scene starts from `D4RL_INIT_QPOS`.
    pub init_key: Option<usize>,
}

/// One kitchen simulation: its MuJoCo state and the ids the tasks and planners use.
pub struct KitchenScene {
    /// The simulation state.
    pub data: Data,
    /// Ids resolved when the scene was built.
    pub ids: KitchenIds,
    /// Which kitchen model it simulates.
    pub kind: KitchenSceneKind,
}

impl KitchenScene {
    /// The scene of a compiled kitchen model of `kind` at D4RL's init state; errors if the
    /// model's qpos layout is not D4RL's or a named element is missing.
    pub fn new(model: Arc<Model>, kind: KitchenSceneKind) -> Result<Self, MujocoError> {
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
        let joints = kind.joints();
        for name in &joints {
            let adr = model.jnt_qposadr()[model.id(ObjKind::Joint, name)?] as usize;
            if adr != expected {
                return Err(MujocoError::Length {
                    what: "qpos address of a kitchen joint (D4RL layout)",
                    expected,
                    found: adr,
                });
            }
            expected += if *name == joints[23] { 7 } else { 1 };
        }
        let site = |n: &str| model.id(ObjKind::Site, n);
        let approach_sites = Subtask::ALL.map(|s| (s, 0));
        let mut ids = KitchenIds {
            end_effector: site("end_effector")?,
            arm_base: model.id(ObjKind::Body, "panda0_link0")?,
            approach_sites,
            init_key: match kind {
                KitchenSceneKind::Primitive => Some(model.id(ObjKind::Key, "init")?),
                KitchenSceneKind::Mesh => None,
            },
        };
        for entry in &mut ids.approach_sites {
            entry.1 = site(entry.0.approach_site())?;
        }
        let mut scene = KitchenScene {
            data: Data::new(model)?,
            ids,
            kind,
        };
        scene.reset()?;
        Ok(scene)
    }

    /// Back to D4RL's init state (zero velocity, the servos holding the start pose): keyframe
    /// `init` where the model has it, else `D4RL_INIT_QPOS`.
    pub fn reset(&mut self) -> Result<(), MujocoError> {
        match self.ids.init_key {
            Some(key) => self.data.reset_keyframe(key)?,
            None => {
                self.data.reset();
                let qpos = self.data.qpos_mut();
                qpos.copy_from_slice(&D4RL_INIT_QPOS);
                // As MuJoCo's compiler normalises a keyframe's quaternion (mju_normalize4).
                let kettle = &mut qpos[QPOS_DIM - 4..];
                let norm = kettle.iter().map(|v| v * v).sum::<f64>().sqrt();
                kettle.iter_mut().for_each(|v| *v /= norm);
                self.data.ctrl_mut()[..ROBOT_DOFS].copy_from_slice(&D4RL_INIT_QPOS[..ROBOT_DOFS]);
            }
        }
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
