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

#[cfg(test)]
mod tests {
    use super::*;

    /// Two windows at the same states in two different mazes: each window's images are the
    /// ones its own maze gives, and the two differ.
    #[test]
    fn each_window_is_drawn_in_its_own_maze() {
        let mazes: Vec<Arc<Layout>> = [1, 2]
            .map(|seed| Arc::new(Layout::named(&format!("random20-s{seed}")).unwrap()))
            .to_vec();
        let (k, state_dim) = (2, 4);
        // A cell near the corner (free or not, the view shows the walls around it).
        let window = [2.0f32, 2.0, 0.5, -0.25, 2.05, 1.98, 0.5, -0.25];
        let batch = WindowBatch {
            batch: 2,
            k,
            obs: [window, window].concat(),
            actions: vec![0.0; 2 * k * 2],
            episodes: vec![1, 0],
        };
        let input = ImageInput::default();
        let dt = 0.1;
        let observations = Observations::Images {
            input,
            layouts: mazes.clone(),
            dt,
        };
        let (obs, actions) = to_tensors(&batch, &observations, state_dim, 2, Device::Cpu);
        assert_eq!(actions.size(), [2, k as i64, 2]);
        let alone = |maze: &Arc<Layout>| {
            input.images(&window, state_dim, dt, |_| maze.as_ref(), Device::Cpu)
        };
        let (in_second, in_first) = (alone(&mazes[1]), alone(&mazes[0]));
        assert_eq!(obs.size()[..2], [2, k as i64]);
        let flat = |t: &Tensor| t.flatten(0, -1);
        assert!(
            flat(&obs.get(0)).equal(&flat(&in_second)),
            "window 0 is episode 1's maze"
        );
        assert!(
            flat(&obs.get(1)).equal(&flat(&in_first)),
            "window 1 is episode 0's maze"
        );
        assert!(
            !in_first.equal(&in_second),
            "the two mazes look different here"
        );
    }
}
