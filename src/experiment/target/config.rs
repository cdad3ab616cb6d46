//! A target-task run's settings: the method, the task, and the paper's setups of each method.

use serde::{Deserialize, Serialize};

use crate::env::EnvKind;
use crate::env::kitchen::{KitchenSceneKind, KitchenTask};
use crate::env::maze::{ANT_MAZE_LAYOUT, Layout, MazeSite, ant_maze_site};
use crate::rl::{PriorSacConfig, SacConfig};
use crate::rng;

/// The learner of a target-task run: the SAC and SPiRL baselines, or SiMPL.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Flat SAC on raw actions.
    Sac,
    /// SPiRL: prior-regularised SAC over the learned skills.
    Spirl,
    /// SiMPL phase 3: conditioning episodes with the meta-trained agent under e ~ p(e), then
    /// prior-regularised SAC from the meta-trained networks with e* frozen.
    Simpl,
    /// PEARL meta-test: conditioning episodes under z ~ N(0, I), then the meta-trained policy
    /// with z* = E[q(z | their transitions)] frozen, without updates.
    Pearl,
    /// PEARL-ft: PEARL's conditioning, then flat SAC (the SAC baseline's settings) from
    /// PEARL's policy, critics and α with z* frozen.
    PearlFt,
    /// BC+PEARL: SiMPL's phase 3 over raw actions, from SiMPL's meta-training over the
    /// behaviour-cloning policy's flat artefact (its prior is the BC policy).
    BcPearl,
    /// MTRL: SPiRL's learner starting from the policy distilled from the training tasks'
    /// experts, conditioned on the mean task vector (critics and α fresh).
    Mtrl,
    /// BC+MAML: the policy MAML meta-trained over the BC policy, a REINFORCE step after every
    /// `fast_batch` episodes (its meta-training's adaptation).
    BcMaml,
}

impl Method {
    /// Whether the method starts from PEARL's meta-trained artefact.
    pub fn is_pearl(self) -> bool {
        matches!(self, Method::Pearl | Method::PearlFt)
    }

    /// Whether the method acts through a skill artefact (phase 1's, or the BC policy's flat one
    /// of BC+PEARL and BC+MAML).
    pub fn uses_skills(self) -> bool {
        matches!(
            self,
            Method::Spirl | Method::Simpl | Method::BcPearl | Method::Mtrl | Method::BcMaml
        )
    }

    /// Whether the method is SiMPL's phase 3 (on skills, or BC+PEARL's flat artefact).
    pub fn is_simpl_like(self) -> bool {
        matches!(self, Method::Simpl | Method::BcPearl)
    }
}

/// A target-task run's settings: the method, the task, the episode budget, replay and
/// checkpointing, and the learners' own settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetConfig {
    /// The learner.
    pub method: Method,
    /// The environment family of the target task.
    pub env: EnvKind,
    /// Index into the SiMPL target list (maze goals or kitchen tasks), or into the goal list
    /// `goal` came from.
    pub task: usize,
    /// A maze goal other than SiMPL's target `task` (from a goals file); absent for SiMPL's own
    /// list, so the fingerprints of runs on it stay what they were.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal: Option<[f64; 2]>,
    /// The maze and start of the task (SiMPL's, left out of the written config then).
    #[serde(skip_serializing_if = "MazeSite::is_simpl")]
    pub maze: MazeSite,
    /// A kitchen task other than SiMPL's target `task` (from a task file); absent for SiMPL's
    /// own list, as `goal` is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kitchen_task: Option<KitchenTask>,
    /// The run's seed; every stream derives from it and the task ([`TargetConfig::run_seed`]).
    pub seed: u64,
    /// Target-task episodes, SiMPL's conditioning episodes included.
    pub episodes: usize,
    /// Replay capacity in transitions (high-level for SPiRL).
    pub buffer: usize,
    /// Gradient steps per collected transition (SiMPL: reuse 256 / batch 256 = 1).
    pub updates_per_transition: f64,
    /// Checkpoint (and write the metrics) every this many episodes.
    pub checkpoint_every: usize,
    /// Low-level horizon; 0 keeps the task's (maze 2000, kitchen 280).
    pub horizon: usize,
    /// The kitchen model the episodes run in (left out of the written config when primitive).
    #[serde(skip_serializing_if = "KitchenSceneKind::is_primitive")]
    pub kitchen_scene: KitchenSceneKind,
    /// SiMPL's conditioning episodes (counted in `episodes`, never in the replay buffer).
    pub conditioning_episodes: usize,
    /// Prior-regularised SAC over skills: SPiRL's learner and SiMPL's fine-tuning.
    pub prior_sac: PriorSacConfig,
    /// Flat SAC on raw actions (the SAC baseline).
    pub sac: SacConfig,
}

impl Default for TargetConfig {
    fn default() -> Self {
        TargetConfig {
            method: Method::Spirl,
            env: EnvKind::Maze,
            task: 0,
            goal: None,
            maze: MazeSite::default(),
            kitchen_task: None,
            seed: 0,
            episodes: 500,
            buffer: 20_000,
            updates_per_transition: 1.0,
            checkpoint_every: 10,
            horizon: 0,
            kitchen_scene: KitchenSceneKind::Primitive,
            conditioning_episodes: 20,
            prior_sac: PriorSacConfig::default(),
            sac: SacConfig::default(),
        }
    }
}

impl TargetConfig {
    /// The paper's setups (docs/reference.md §B.4): SPiRL maze 3×256, target KL 1, KL clip 10,
    /// α₀ 0.05; kitchen 5×128, target KL 5, KL clip 10, α₀ 1, α lr 3e-3.
    /// SiMPL fine-tuning (§B.3): target KL 1 and KL clip 5 on the maze, 5 and 20 on the
    /// kitchen, α only increasing (its start comes from meta-training).
    pub fn paper(method: Method, env: EnvKind) -> Self {
        let prior_sac = match (method, env) {
            (Method::Simpl | Method::BcPearl, EnvKind::Maze | EnvKind::Ant) => PriorSacConfig {
                kl_clip: 5.0,
                only_increase: true,
                ..PriorSacConfig::default()
            },
            (Method::Simpl | Method::BcPearl, EnvKind::Kitchen) => PriorSacConfig {
                target_kl: 5.0,
                kl_clip: 20.0,
                only_increase: true,
                hidden: vec![128; 5],
                ..PriorSacConfig::default()
            },
            (_, EnvKind::Maze | EnvKind::Ant) => PriorSacConfig::default(),
            (_, EnvKind::Kitchen) => PriorSacConfig {
                alpha_init: 1.0,
                alpha_lr: 3e-3,
                target_kl: 5.0,
                kl_clip: 10.0,
                hidden: vec![128; 5],
                ..PriorSacConfig::default()
            },
        };
        // The paper's SAC baseline (and PEARL-ft's fine-tuning) samples 4096 maze and 1024
        // kitchen transitions per gradient step.
        let sac = SacConfig {
            hidden: if env == EnvKind::Kitchen {
                vec![128; 5]
            } else {
                vec![256; 3]
            },
            batch: if env == EnvKind::Kitchen { 1024 } else { 4096 },
            ..SacConfig::default()
        };
        TargetConfig {
            method,
            env,
            episodes: if env.is_maze_like() && method == Method::Spirl {
                500
            } else {
                1000
            },
            prior_sac,
            sac,
            maze: if env == EnvKind::Ant {
                let layout = Layout::named(ANT_MAZE_LAYOUT).expect("a bundled layout");
                ant_maze_site(&layout)
            } else {
                MazeSite::default()
            },
            ..Default::default()
        }
    }
}

impl crate::resumable::RunConfig for TargetConfig {
    const KIND: &'static str = "simpl-target-run/1";

    /// Everything but the episode count (so a finished run can be extended) and the learner
    /// settings its method never reads, left at their defaults (so a SPiRL run resumes under
    /// a preset that changes only the SAC baseline's batch).
    fn fingerprint(&self) -> String {
        let uses_sac = matches!(self.method, Method::Sac | Method::Pearl | Method::PearlFt);
        let uses_prior_sac = matches!(
            self.method,
            Method::Spirl | Method::Simpl | Method::BcPearl | Method::Mtrl
        );
        let defaults = TargetConfig::default();
        serde_json::to_string(&TargetConfig {
            episodes: 0,
            sac: if uses_sac {
                self.sac.clone()
            } else {
                defaults.sac
            },
            prior_sac: if uses_prior_sac {
                self.prior_sac.clone()
            } else {
                defaults.prior_sac
            },
            ..self.clone()
        })
        .expect("config serialises")
    }

    fn canonical(stored: &str) -> Option<String> {
        serde_json::from_str::<TargetConfig>(stored)
            .ok()
            .map(|c| crate::resumable::RunConfig::fingerprint(&c))
    }
}

impl TargetConfig {
    /// The seed every random stream and network initialisation of this run derives from:
    /// keyed by the task as well as the seed (`rng::task_seed`).
    pub fn run_seed(&self) -> u64 {
        rng::task_seed(self.seed, self.task as u64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::resumable::RunConfig;

    #[test]
    fn a_run_is_fingerprinted_by_the_settings_its_method_reads() {
        let spirl = TargetConfig::paper(Method::Spirl, EnvKind::Maze);
        let other_sac = TargetConfig {
            sac: SacConfig {
                batch: 1024,
                ..spirl.sac.clone()
            },
            ..spirl.clone()
        };
        assert_eq!(spirl.fingerprint(), other_sac.fingerprint());
        // A checkpoint's fingerprint from before unread settings were left out still matches.
        let legacy = serde_json::to_string(&TargetConfig {
            episodes: 0,
            ..other_sac.clone()
        })
        .unwrap();
        assert_ne!(legacy, spirl.fingerprint());
        assert_eq!(TargetConfig::canonical(&legacy), Some(spirl.fingerprint()));
        // SAC reads its own settings, and SPiRL its prior-regularised ones.
        let sac = TargetConfig::paper(Method::Sac, EnvKind::Maze);
        let sac_1024 = TargetConfig {
            method: Method::Sac,
            ..other_sac.clone()
        };
        assert_ne!(sac.fingerprint(), sac_1024.fingerprint());
        let tighter = TargetConfig {
            prior_sac: PriorSacConfig {
                target_kl: 2.0,
                ..spirl.prior_sac.clone()
            },
            ..spirl.clone()
        };
        assert_ne!(spirl.fingerprint(), tighter.fingerprint());
        // SiMPL's maze is left out, so runs from before sites existed resume; another is in.
        assert!(!spirl.fingerprint().contains("\"maze\":"));
        let elsewhere = TargetConfig {
            maze: MazeSite {
                layout: "random40-s0".into(),
                start: [1.0, 1.0],
                ..MazeSite::default()
            },
            ..spirl.clone()
        };
        assert!(elsewhere.fingerprint().contains("random40-s0"));
    }
}
