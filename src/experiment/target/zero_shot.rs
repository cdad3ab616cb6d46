//! SiMPL on a target task without fine-tuning: the conditioning episodes under e ~ p(e),
//! e* = E[q(e | all their transitions)], then episodes of the meta-trained policy with e*
//! frozen, nothing stored and nothing updated. The streams are the fine-tuning run's, episode
//! by episode, so the first evaluation episode is that run's episode `conditioning_episodes`
//! (the paper's episode-20 point) exactly; the later ones are further samples of it.

use tch::Device;

use super::config::{Method, TargetConfig};
use super::env::make_env;
use super::run::TargetRun;
use super::{Artefacts, EpisodeRow, TargetError};
use crate::nn::one_torch_thread;

/// A zero-shot evaluation of one target task.
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroShot {
    /// The conditioning episodes (e ~ p(e) each).
    pub conditioning: Vec<EpisodeRow>,
    /// The episodes with e* frozen, indexed from `conditioning.len()`.
    pub evaluation: Vec<EpisodeRow>,
    /// The posterior mean the evaluation episodes ran with.
    pub e_star: Vec<f32>,
    /// The high-level states each evaluation episode visited (each skill segment's first
    /// state, then the last one's end state).
    pub visited: Vec<Vec<Vec<f32>>>,
}

/// Runs `config`'s conditioning episodes, then `episodes` evaluation episodes with e*, on one
/// libtorch thread (as a target run does).
pub fn zero_shot(
    config: &TargetConfig,
    artefacts: Artefacts<'_>,
    device: Device,
    episodes: usize,
) -> Result<ZeroShot, TargetError> {
    if config.method != Method::Simpl {
        return Err(TargetError::Config(format!(
            "zero-shot evaluation is SiMPL's (the meta-trained agent), not {:?}'s",
            config.method
        )));
    }
    if config.conditioning_episodes == 0 {
        return Err(TargetError::Config(
            "zero-shot evaluation needs at least one conditioning episode".into(),
        ));
    }
    one_torch_thread();
    let mut env = make_env(config)?;
    let mut run = TargetRun::new(config, &env, artefacts, device)?;
    for episode in 0..config.conditioning_episodes {
        run.episode(&mut env, episode)?;
    }
    let start = config.conditioning_episodes;
    let (evaluation, visited) = (start..start + episodes)
        .map(|episode| run.evaluate_visiting(&mut env, episode))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .unzip();
    let e_star = run.e_star().expect("conditioning is done").to_vec();
    Ok(ZeroShot {
        conditioning: std::mem::take(&mut run.rows),
        evaluation,
        e_star,
        visited,
    })
}
