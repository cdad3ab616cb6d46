//! Phase 1's batches as tensors: windows of states, or of the images an image input draws
//! from them in each window's own maze.

use std::sync::Arc;

use tch::{Device, Tensor};

use super::image::{ImageInput, episode_layouts};
use super::model::SkillConfig;
use super::train::SkillError;
use crate::data::{Dataset, Episode, WindowBatch};
use crate::env::maze::Layout;

/// How a batch's observations reach the model: as states, or as the images of an image input
/// drawn in each window's maze.
pub(super) enum Observations {
    States,
    Images {
        input: ImageInput,
        /// The maze of each episode, in the order the windows were built from.
        layouts: Vec<Arc<Layout>>,
        /// The environment's step, for the older frames.
        dt: f64,
    },
}

impl Observations {
    pub(super) fn of(
        config: &SkillConfig,
        dataset: &Dataset,
        episodes: &[&Episode],
    ) -> Result<Self, SkillError> {
        let Some(input) = config.image else {
            return Ok(Observations::States);
        };
        let layouts = episode_layouts(dataset, episodes)?;
        let dt = match layouts.first() {
            Some(l) => crate::env::maze::point_maze_model(l)?.timestep(),
            None => 0.0,
        };
        Ok(Observations::Images { input, layouts, dt })
    }
}

pub(super) fn to_tensors(
    batch: &WindowBatch,
    observations: &Observations,
    state_dim: usize,
    action_dim: usize,
    device: Device,
) -> (Tensor, Tensor) {
    let (b, k) = (batch.batch as i64, batch.k as i64);
    let obs = match observations {
        Observations::States => Tensor::from_slice(&batch.obs)
            .reshape([b, k, state_dim as i64])
            .to_device(device),
        Observations::Images { input, layouts, dt } => {
            let layout_of = |row: usize| &*layouts[batch.episodes[row / batch.k]];
            let images = input.images(&batch.obs, state_dim, *dt, layout_of, device);
            let size = images.size();
            images.reshape([b, k, size[1], size[2], size[3]])
        }
    };
    let actions = Tensor::from_slice(&batch.actions)
        .reshape([b, k, action_dim as i64])
        .to_device(device);
    (obs, actions)
}
