//! The image input of SPiRL's image skill model (`ImageClSPiRLMdl`, its image-maze setting):
//! the skill encoder, decoder and prior see stacked agent-centred views of the point maze
//! instead of its state, each through a convolutional encoder (`nn::SpirlConvEncoder`).
//!
//! The views are drawn from the state by the layout's rasteriser ([`AgentView`]); the frame
//! before the current one is where the particle was a step earlier. So batches, replay buffers
//! and artefacts keep states, and the same state gives the same image in phase 1 (each
//! window's own random maze) and in RL (the target maze).

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::config::InvalidField;
use crate::data::{Dataset, Episode};
use crate::env::maze::{AgentView, Layout, LayoutError};

/// Sizes of the image input; the defaults are SPiRL's maze (`maze/hierarchical_cl`): two
/// stacked 32 × 32 frames, 8 maps in the first convolution, 32 features (its `nz_enc`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImageInput {
    /// Pixels a side (a power of two, at least 8).
    pub pixels: usize,
    /// Metres a side of the view, centred on the agent.
    pub span: f64,
    /// Views stacked, oldest first (SPiRL's `n_input_frames`).
    pub frames: usize,
    /// Feature maps of the first convolution (SPiRL's `encoder_ngf`).
    pub filters: usize,
    /// Features an image is encoded to (SPiRL's `nz_enc`).
    pub features: usize,
}

impl Default for ImageInput {
    fn default() -> Self {
        let view = AgentView::default();
        ImageInput {
            pixels: view.pixels,
            span: view.span,
            frames: 2,
            filters: 8,
            features: 32,
        }
    }
}

/// The most frames an image input stacks.
pub const MAX_FRAMES: usize = 16;
/// The widest image (pixels a side).
pub const MAX_PIXELS: usize = 256;

impl ImageInput {
    /// Checks the sizes; an error names the field (under `image.`).
    pub fn validate(&self) -> Result<(), InvalidField> {
        if !(self.pixels >= 8 && self.pixels <= MAX_PIXELS && self.pixels.is_power_of_two()) {
            return Err(InvalidField::new(
                "image.pixels",
                format!(
                    "must be a power of two in 8..={MAX_PIXELS}, got {}",
                    self.pixels
                ),
            ));
        }
        if !(self.span.is_finite() && self.span > 0.0) {
            return Err(InvalidField::new(
                "image.span",
                format!("must be positive, got {}", self.span),
            ));
        }
        for (field, v, most) in [
            ("image.frames", self.frames, MAX_FRAMES),
            ("image.filters", self.filters, 1 << 10),
            ("image.features", self.features, 1 << 14),
        ] {
            if v == 0 || v > most {
                return Err(InvalidField::new(
                    field,
                    format!("must be in 1..={most}, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// Channels of one stacked observation (3 per frame).
    pub fn channels(&self) -> i64 {
        3 * self.frames as i64
    }

    /// The view it draws.
    pub fn view(&self) -> AgentView {
        AgentView {
            pixels: self.pixels,
            span: self.span,
        }
    }

    /// The stacked views of `states` ([N × S] row-major, S ≥ 4, point-maze states), each in
    /// the layout `layout_of(i)` gives for row i, as a tensor [N, 3·frames, pixels, pixels] on
    /// `device`; `dt` is the environment's step.
    pub fn images<'a>(
        &self,
        states: &[f32],
        state_dim: usize,
        dt: f64,
        layout_of: impl Fn(usize) -> &'a Layout,
        device: Device,
    ) -> Tensor {
        assert!(
            state_dim >= 4 && states.len().is_multiple_of(state_dim),
            "image inputs are drawn from point-maze states [x, y, vx, vy, ..]"
        );
        let view = self.view();
        let n = states.len() / state_dim;
        let mut out = Vec::with_capacity(n * self.channels() as usize * self.pixels * self.pixels);
        for (i, s) in states.chunks_exact(state_dim).enumerate() {
            view.stacked_frames_into(layout_of(i), s, self.frames, dt, &mut out);
        }
        let p = self.pixels as i64;
        Tensor::from_slice(&out)
            .reshape([n as i64, self.channels(), p, p])
            .to_device(device)
    }
}

/// Why an episode's maze could not be found.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeLayoutError {
    /// The dataset is not a maze dataset, or names no layout for the episode.
    #[error("episode {episode} of {dataset}: {reason}")]
    Missing {
        /// The dataset's folder.
        dataset: String,
        /// The episode's index.
        episode: u64,
        /// What is missing.
        reason: String,
    },
    /// The named layout does not exist.
    #[error("episode {episode} of {dataset}: {source}")]
    Layout {
        /// The dataset's folder.
        dataset: String,
        /// The episode's index.
        episode: u64,
        /// Why the layout could not be drawn.
        #[source]
        source: LayoutError,
    },
}

/// The maze each of `episodes` ran in: its own (`extra.layout`, random-maze data) or the
/// dataset's (its generator's `layout`). Episodes sharing a maze share one `Arc`.
pub fn episode_layouts(
    dataset: &Dataset,
    episodes: &[&Episode],
) -> Result<Vec<Arc<Layout>>, EpisodeLayoutError> {
    let folder = dataset.dir.display().to_string();
    let fixed = dataset
        .manifest
        .config
        .get("layout")
        .and_then(|v| v.as_str());
    let mut drawn: BTreeMap<String, Arc<Layout>> = BTreeMap::new();
    episodes
        .iter()
        .map(|e| {
            let episode = e.meta.index;
            let name = match e.meta.extra.get("layout") {
                Some(n) => n.as_str(),
                None if dataset.manifest.env == "maze" => {
                    fixed.ok_or_else(|| EpisodeLayoutError::Missing {
                        dataset: folder.clone(),
                        episode,
                        reason: "neither the episode nor the dataset's config names a layout"
                            .into(),
                    })?
                }
                None => {
                    return Err(EpisodeLayoutError::Missing {
                        dataset: folder.clone(),
                        episode,
                        reason: format!(
                            "image inputs need maze episodes, this dataset is {:?}",
                            dataset.manifest.env
                        ),
                    });
                }
            };
            if let Some(l) = drawn.get(name) {
                return Ok(l.clone());
            }
            let layout =
                Arc::new(
                    Layout::named(name).map_err(|source| EpisodeLayoutError::Layout {
                        dataset: folder.clone(),
                        episode,
                        source,
                    })?,
                );
            drawn.insert(name.to_string(), layout.clone());
            Ok(layout)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_spirls_maze_and_validate() {
        let i = ImageInput::default();
        assert_eq!((i.pixels, i.frames, i.filters, i.features), (32, 2, 8, 32));
        assert_eq!(i.channels(), 6);
        i.validate().unwrap();
        for (bad, field) in [
            (ImageInput { pixels: 24, ..i }, "image.pixels"),
            (ImageInput { pixels: 4, ..i }, "image.pixels"),
            (ImageInput { span: 0.0, ..i }, "image.span"),
            (ImageInput { frames: 0, ..i }, "image.frames"),
            (ImageInput { features: 0, ..i }, "image.features"),
        ] {
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
    }

    #[test]
    fn the_older_frame_is_a_step_back_along_the_velocity() {
        let layout = Layout::simpl();
        let i = ImageInput::default();
        let dt = 0.01;
        // Moving at 5 m/s along +x next to a wall edge: the frames differ, and the older one
        // is the view from 5 cm back.
        let state = [3.3f32, 5.0, 5.0, 0.0];
        let t = i.images(&state, 4, dt, |_| &layout, Device::Cpu);
        assert_eq!(t.size(), [1, 6, 32, 32]);
        let v: Vec<f32> = t.flatten(0, -1).try_into().unwrap();
        let plane = 32 * 32 * 3;
        let mut older = Vec::new();
        i.view()
            .stacked_frames_into(&layout, &[3.25, 5.0, 0.0, 0.0], 1, dt, &mut older);
        let mut now = Vec::new();
        i.view()
            .stacked_frames_into(&layout, &[3.3, 5.0, 0.0, 0.0], 1, dt, &mut now);
        assert!(
            v[..plane]
                .iter()
                .zip(&older)
                .all(|(a, b)| (a - b).abs() < 1e-6)
        );
        assert_eq!(&v[plane..], &now[..]);
        assert_ne!(
            &v[..plane],
            &v[plane..],
            "a wall edge lies within the 5 cm moved"
        );
        assert!(v.iter().all(|x| (-1.0..=1.0).contains(x)));
        // The current frame is the rasteriser's view at the world point qpos + offset (which
        // `tests/agent_view.rs` ties to MuJoCo's rendering), channel-major and scaled.
        let offset = crate::env::maze::PARTICLE_OFFSET;
        let rgb = i
            .view()
            .rasterise(&layout, [3.3f32 as f64 + offset[0], 5.0 + offset[1]]);
        for (p, px) in rgb.chunks_exact(3).enumerate() {
            for (c, &v8) in px.iter().enumerate() {
                assert_eq!(now[c * 32 * 32 + p], f32::from(v8) / 127.5 - 1.0);
            }
        }
        // Wall, floor: the two colours of the rasteriser, scaled to [−1, 1].
        let wall = f32::from(crate::env::maze::WALL_RGB[2]) / 127.5 - 1.0;
        assert!(v[2 * 32 * 32..3 * 32 * 32].contains(&wall));
    }
}
