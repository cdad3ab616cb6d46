//! K-step windows of episodes: what phase 1 (skill training) samples its batches from.

use rand::Rng as _;

use super::episode::Episode;
use crate::rng;

/// All K-step windows of a set of episodes, for skill training.
pub struct Windows<'a> {
    episodes: Vec<&'a Episode>,
    /// (episode, first step) of every window.
    starts: Vec<(usize, usize)>,
    k: usize,
}

/// A batch of windows, flat row-major: `obs[b][t][d]`, `actions[b][t][d]`.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowBatch {
    /// Windows in the batch (B).
    pub batch: usize,
    /// Steps per window (K).
    pub k: usize,
    /// Observations, B × K × obs_dim.
    pub obs: Vec<f32>,
    /// Actions, B × K × action_dim.
    pub actions: Vec<f32>,
    /// Each window's episode, as its position in the list the windows were built from.
    pub episodes: Vec<usize>,
}

impl<'a> Windows<'a> {
    /// Every K-step window of `episodes` (an episode shorter than K has none).
    pub fn new(episodes: Vec<&'a Episode>, k: usize) -> Self {
        let starts = episodes
            .iter()
            .enumerate()
            .flat_map(|(e, ep)| (0..(ep.len() + 1).saturating_sub(k)).map(move |s| (e, s)))
            .collect();
        Windows {
            episodes,
            starts,
            k,
        }
    }

    /// How many windows there are.
    pub fn len(&self) -> usize {
        self.starts.len()
    }

    /// Whether there are no windows (every episode is shorter than K).
    pub fn is_empty(&self) -> bool {
        self.starts.is_empty()
    }

    /// The window `i` as (obs rows, action rows).
    pub fn window(&self, i: usize) -> (Vec<&'a [f64]>, Vec<&'a [f64]>) {
        let (e, s) = self.starts[i];
        let ep = self.episodes[e];
        (
            (s..s + self.k).map(|t| ep.obs_at(t)).collect(),
            (s..s + self.k).map(|t| ep.action_at(t)).collect(),
        )
    }

    /// Samples `batch` windows uniformly (with replacement).
    pub fn sample(&self, batch: usize, rng: &mut rng::Rng) -> WindowBatch {
        let mut out = WindowBatch {
            batch,
            k: self.k,
            obs: Vec::new(),
            actions: Vec::new(),
            episodes: Vec::with_capacity(batch),
        };
        for _ in 0..batch {
            let i = rng.random_range(0..self.starts.len());
            out.episodes.push(self.starts[i].0);
            let (obs, actions) = self.window(i);
            out.obs
                .extend(obs.iter().flat_map(|r| r.iter().map(|&v| v as f32)));
            out.actions
                .extend(actions.iter().flat_map(|r| r.iter().map(|&v| v as f32)));
        }
        out
    }
}
