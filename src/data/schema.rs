//! The on-disk encoding of a step message (documented in `datasets/README.md`).
//!
//! A step is a packed little-endian record, so arrays round-trip bit for bit:
//! `u64 episode, u32 t, f64 obs[obs_dim], f64 action[action_dim], f64 reward, u8 terminal,
//! u8 timeout, f64 qpos[nq], f64 qvel[nv]`. The schema record carries this description as
//! JSON together with the dimensions, so a reader in any language can decode it.

use serde::{Deserialize, Serialize};

use super::episode::StepLayout;

/// MCAP topic of the step messages.
pub const STEP_TOPIC: &str = "/step";
pub const EPISODE_TOPIC: &str = "/episode";
/// Schema name of the step messages.
pub const STEP_SCHEMA: &str = "simpl.Step";
pub const STEP_SCHEMA_ENCODING: &str = "simpl-step-layout+json";
/// Message encoding of the step messages: the packed little-endian record above.
pub const STEP_MESSAGE_ENCODING: &str = "simpl-step-f64le-v1";
pub const EPISODE_SCHEMA: &str = "simpl.Episode";
pub const DATASET_METADATA: &str = "simpl.dataset";

/// The JSON held in the step schema record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepSchema {
    /// (name, type) of each field of the record, in order (`("obs", "f64[4]")`).
    pub fields: Vec<(String, String)>,
    /// The dimensions the array fields have.
    pub layout: StepLayout,
}

impl StepSchema {
    /// The schema of steps of this layout.
    pub fn new(layout: StepLayout) -> Self {
        let f = |n: &str, t: String| (n.to_string(), t);
        StepSchema {
            fields: vec![
                f("episode", "u64".into()),
                f("t", "u32".into()),
                f("obs", format!("f64[{}]", layout.obs_dim)),
                f("action", format!("f64[{}]", layout.action_dim)),
                f("reward", "f64".into()),
                f("terminal", "u8".into()),
                f("timeout", "u8".into()),
                f("qpos", format!("f64[{}]", layout.nq)),
                f("qvel", format!("f64[{}]", layout.nv)),
            ],
            layout,
        }
    }
}

/// The largest array a step may declare: far above any env's (the kitchen's 60-d observation),
/// far below what would overflow a step's byte count, so a damaged schema is refused, not
/// allocated.
pub const MAX_STEP_DIM: usize = 1 << 16;

/// Bytes of one step message (`None` if the layout's sizes overflow).
pub fn step_size(l: &StepLayout) -> Option<usize> {
    let floats = [l.obs_dim, l.action_dim, 1, l.nq, l.nv]
        .into_iter()
        .try_fold(0usize, usize::checked_add)?;
    floats.checked_mul(8)?.checked_add(8 + 4 + 2)
}

/// Encodes one step into `out` (cleared first) as the packed record; the slices must have the
/// layout's lengths.
#[allow(clippy::too_many_arguments)]
pub fn encode_step(
    out: &mut Vec<u8>,
    episode: u64,
    t: u32,
    obs: &[f64],
    action: &[f64],
    reward: f64,
    terminal: bool,
    timeout: bool,
    qpos: &[f64],
    qvel: &[f64],
) {
    out.clear();
    out.extend_from_slice(&episode.to_le_bytes());
    out.extend_from_slice(&t.to_le_bytes());
    for v in obs.iter().chain(action).chain([reward].iter()) {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.push(u8::from(terminal));
    out.push(u8::from(timeout));
    for v in qpos.iter().chain(qvel) {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// A decoded step, borrowing nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedStep {
    pub episode: u64,
    pub t: u32,
    pub obs: Vec<f64>,
    pub action: Vec<f64>,
    pub reward: f64,
    pub terminal: bool,
    pub timeout: bool,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
}

struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let out: [u8; N] = self.bytes[self.at..self.at + N]
            .try_into()
            .expect("length checked");
        self.at += N;
        out
    }

    fn floats(&mut self, n: usize) -> Vec<f64> {
        (0..n)
            .map(|_| f64::from_le_bytes(self.take::<8>()))
            .collect()
    }
}

/// Decodes a step message; `None` if its length does not match the layout.
pub fn decode_step(bytes: &[u8], l: &StepLayout) -> Option<DecodedStep> {
    if Some(bytes.len()) != step_size(l) {
        return None;
    }
    let mut c = Cursor { bytes, at: 0 };
    let episode = u64::from_le_bytes(c.take::<8>());
    let t = u32::from_le_bytes(c.take::<4>());
    let obs = c.floats(l.obs_dim);
    let action = c.floats(l.action_dim);
    let reward = c.floats(1)[0];
    let [terminal, timeout] = c.take::<2>();
    let qpos = c.floats(l.nq);
    let qvel = c.floats(l.nv);
    Some(DecodedStep {
        episode,
        t,
        obs,
        action,
        reward,
        terminal: terminal != 0,
        timeout: timeout != 0,
        qpos,
        qvel,
    })
}
