//! The trained controller as a file: the policy's weights, its widths and the task it learnt.

use std::collections::BTreeMap;
use std::path::Path;

use tch::Device;

use super::ControllerError;
use crate::data::ant::AntGait;
use crate::env::maze::{ANT_ACTION_DIM, AntReachTask, CONTROLLER_INPUT_DIM, controller_input};
use crate::nn::HostMlp;
use crate::nn::checkpoint::{load_into_var_store, load_tensors, save_var_store};
use crate::rl::TanhGaussianPolicy;

/// The artefact's file name in a controller run directory.
pub const CONTROLLER_FILE: &str = "controller.safetensors";
/// The artefact's `kind` tag.
pub const CONTROLLER_KIND: &str = "simpl-ant-controller-policy/1";

/// A goal-reaching ant policy: tanh(μ(s, direction)) drives the ant toward a target.
pub struct AntController {
    /// The policy network (input: `controller_input`, 29-d; output: 8 torques in [−1, 1]).
    pub policy: TanhGaussianPolicy,
    /// The task it was trained on.
    pub task: AntReachTask,
    /// Hidden widths of the policy.
    pub hidden: Vec<i64>,
}

impl AntController {
    /// Writes the policy and its description to `path`.
    pub fn save(&self, path: &Path) -> Result<(), ControllerError> {
        let meta = BTreeMap::from([
            ("kind".to_string(), CONTROLLER_KIND.to_string()),
            (
                "hidden".to_string(),
                serde_json::to_string(&self.hidden).expect("widths serialise"),
            ),
            (
                "task".to_string(),
                serde_json::to_string(&self.task).expect("task serialises"),
            ),
        ]);
        save_var_store(&self.policy.vs, path, &meta)?;
        Ok(())
    }

    /// Reads a controller written by [`AntController::save`]; a file of another kind, or one
    /// whose description does not parse, is an error naming the file.
    pub fn load(path: &Path, device: Device) -> Result<Self, ControllerError> {
        let (tensors, meta) = load_tensors(path)?;
        let not = |message: String| ControllerError::NotAController {
            path: path.to_path_buf(),
            message,
        };
        match meta.get("kind") {
            Some(k) if k == CONTROLLER_KIND => {}
            other => return Err(not(format!("kind {other:?}, not {CONTROLLER_KIND:?}"))),
        }
        let field = |key: &str| {
            meta.get(key)
                .ok_or_else(|| not(format!("metadata has no {key:?}")))
        };
        let hidden: Vec<i64> =
            serde_json::from_str(field("hidden")?).map_err(|e| not(format!("hidden: {e}")))?;
        let task: AntReachTask =
            serde_json::from_str(field("task")?).map_err(|e| not(format!("task: {e}")))?;
        let policy = TanhGaussianPolicy::new(CONTROLLER_INPUT_DIM, ANT_ACTION_DIM, &hidden, device);
        load_into_var_store(&policy.vs, &tensors, path)?;
        Ok(AntController {
            policy,
            task,
            hidden,
        })
    }

    /// The policy's mean action on the host, shareable across threads.
    pub fn gait(&self) -> ControllerGait {
        ControllerGait {
            mlp: HostMlp::from_layers(&self.policy.layer_tensors()),
        }
    }
}

/// The controller's mean action tanh(μ) computed on the host (`Sync`, for data generation
/// on many threads); it agrees with the network to f32 rounding.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerGait {
    mlp: HostMlp,
}

impl ControllerGait {
    /// The mean action for an input that is already [`controller_input`]'s (the reach env's
    /// observation).
    pub fn act_on_input(&self, input: &[f64]) -> Vec<f64> {
        let x: Vec<f32> = input.iter().map(|&v| v as f32).collect();
        let out = self.mlp.forward(&x);
        out[..ANT_ACTION_DIM]
            .iter()
            .map(|&m| f64::from(m.tanh()))
            .collect()
    }
}

impl AntGait for ControllerGait {
    fn act(&self, obs: &[f64], waypoint: [f64; 2]) -> Vec<f64> {
        self.act_on_input(&controller_input(obs, waypoint))
    }

    fn identity(&self) -> String {
        self.mlp.digest()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::seeding::seeded;

    #[test]
    fn the_artefact_round_trips_and_refuses_other_files() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(CONTROLLER_FILE);
        let hidden = vec![16, 16];
        let c = AntController {
            policy: seeded(3, || {
                TanhGaussianPolicy::new(CONTROLLER_INPUT_DIM, ANT_ACTION_DIM, &hidden, Device::Cpu)
            }),
            task: AntReachTask {
                goal_radius: 7.0,
                ..AntReachTask::default()
            },
            hidden: hidden.clone(),
        };
        c.save(&path).unwrap();
        let back = AntController::load(&path, Device::Cpu).unwrap();
        assert_eq!(back.task, c.task);
        assert_eq!(back.hidden, hidden);
        let obs: Vec<f64> = (0..29).map(|i| (i as f64 * 0.37).sin()).collect();
        let a = c.gait().act(&obs, [3.0, -2.0]);
        assert_eq!(a.len(), ANT_ACTION_DIM);
        assert!(a.iter().all(|v| v.abs() <= 1.0));
        assert_eq!(back.gait().act(&obs, [3.0, -2.0]), a);
        // The direction is part of the input: another target gives another action.
        assert_ne!(back.gait().act(&obs, [-3.0, 2.0]), a);
        // The host copy computes the network's mean action.
        let s = tch::Tensor::from_slice(
            &controller_input(&obs, [3.0, -2.0])
                .iter()
                .map(|&v| v as f32)
                .collect::<Vec<_>>(),
        )
        .reshape([1, -1]);
        let net = Vec::<f32>::try_from(c.policy.dist(&s).mode().flatten(0, -1)).unwrap();
        for (h, n) in a.iter().zip(&net) {
            assert!((h - f64::from(*n)).abs() < 1e-5, "{a:?} vs {net:?}");
        }

        let other = dir.path().join("other.safetensors");
        save_var_store(&c.policy.vs, &other, &BTreeMap::new()).unwrap();
        let err = AntController::load(&other, Device::Cpu)
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains("other.safetensors") && err.contains("kind"),
            "{err}"
        );
    }
}
