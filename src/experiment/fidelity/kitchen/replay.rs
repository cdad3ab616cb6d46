//! One recorded kitchen trajectory replayed in a kitchen scene, open or closed loop.
//!
//! - **Open loop** applies the servo targets the recording applied: D4RL's velocity law on the
//!   *recorded* (noisy) observation, whatever state this scene is in.
//! - **Closed loop** applies the recorded actions through the law on *this scene's* state plus
//!   the recording's own observation noise (recorded observation − recorded qpos), so the only
//!   difference from the recording is the physics.
//!
//! In the scene the data was recorded in both replays reproduce the recording exactly.
//!
//! A recording ends on the step its last subtask is credited, often within millimetres of the
//! threshold, so a replay may hold the last servo targets for a few more steps (the same number
//! in both scenes) during which subtasks can still be credited.

use std::time::Instant;

use crate::data::Episode;
use crate::env::EnvError;
use crate::env::kitchen::{
    Crediting, FRAME_SKIP, KitchenScene, KitchenTask, OBS_DIM, Progress, QPOS_DIM, ROBOT_DOFS,
    servo_targets,
};

/// How a replay chooses its servo targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Loop {
    /// The recorded servo targets.
    Open,
    /// The recorded actions on this scene's state.
    Closed,
}

impl Loop {
    /// Both, open first.
    pub const ALL: [Loop; 2] = [Loop::Open, Loop::Closed];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Loop::Open => "open",
            Loop::Closed => "closed",
        }
    }
}

/// What a replay did.
#[derive(Debug, Clone)]
pub struct Replay {
    /// The qpos after each step (T × 30).
    pub qpos: Vec<[f64; QPOS_DIM]>,
    /// The task's subtasks credited (in the task's order), with the step each was credited at.
    pub completed: Vec<(&'static str, usize)>,
    /// Wall time of the physics, in seconds.
    pub seconds: f64,
}

/// One env step: D4RL's law on `observed`, then `FRAME_SKIP` physics steps.
pub(super) fn env_step(
    scene: &mut KitchenScene,
    observed: &[f64; ROBOT_DOFS],
    action: &[f64],
    ctrl_range: &[[f64; 2]],
    t: usize,
) -> Result<(), EnvError> {
    let targets = servo_targets(observed, action, ctrl_range);
    scene.data.ctrl_mut()[..ROBOT_DOFS].copy_from_slice(&targets);
    for _ in 0..FRAME_SKIP {
        scene
            .data
            .step()
            .map_err(|source| EnvError::Physics { step: t, source })?;
    }
    Ok(())
}

/// Replays `episode` (a trajectory of `task`) in `scene` from D4RL's init state, then holds the
/// last servo targets for `hold` more env steps, crediting subtasks but recording no qpos.
pub fn replay(
    scene: &mut KitchenScene,
    episode: &Episode,
    task: &KitchenTask,
    mode: Loop,
    hold: usize,
) -> Result<Replay, EnvError> {
    // x + (−0.0) is x for every x, −0.0 included.
    replay_offset(scene, episode, task, mode, hold, &[-0.0; ROBOT_DOFS])
}

/// [`replay`] with `offset` added to the observed robot state of the first step only: one
/// servo-target error of that size, which the rest of the replay carries or corrects.
pub fn replay_offset(
    scene: &mut KitchenScene,
    episode: &Episode,
    task: &KitchenTask,
    mode: Loop,
    hold: usize,
    offset: &[f64; ROBOT_DOFS],
) -> Result<Replay, EnvError> {
    let steps = episode.len();
    let ctrl_range: Vec<[f64; 2]> = scene.data.model().actuator_ctrlrange()[..ROBOT_DOFS].to_vec();
    scene.reset()?;
    let mut progress = Progress::new(task, Crediting::Ordered);
    let mut qpos = Vec::with_capacity(steps);
    let start = Instant::now();
    for t in 0..steps {
        let obs = &episode.obs[t * OBS_DIM..t * OBS_DIM + ROBOT_DOFS];
        let action = &episode.actions[t * ROBOT_DOFS..(t + 1) * ROBOT_DOFS];
        let mut observed: [f64; ROBOT_DOFS] = match mode {
            Loop::Open => std::array::from_fn(|i| obs[i]),
            Loop::Closed => {
                let recorded = &episode.qpos[t * QPOS_DIM..t * QPOS_DIM + ROBOT_DOFS];
                std::array::from_fn(|i| scene.qpos()[i] + (obs[i] - recorded[i]))
            }
        };
        if t == 0 {
            for (o, d) in observed.iter_mut().zip(offset) {
                *o += d;
            }
        }
        env_step(scene, &observed, action, &ctrl_range, t)?;
        progress.update(scene.qpos(), t);
        qpos.push(std::array::from_fn(|i| scene.qpos()[i]));
    }
    for t in steps..steps + hold {
        for _ in 0..FRAME_SKIP {
            scene
                .data
                .step()
                .map_err(|source| EnvError::Physics { step: t, source })?;
        }
        progress.update(scene.qpos(), t);
    }
    Ok(Replay {
        qpos,
        completed: progress.completed().to_vec(),
        seconds: start.elapsed().as_secs_f64(),
    })
}
