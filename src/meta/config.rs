//! Phase 2's settings: [`SimplConfig`] for the agent's networks, batches and coefficients,
//! [`MetaConfig`] for the training tasks, buffers, reuse rate and checkpointing around it.

use serde::{Deserialize, Serialize};

use crate::config::InvalidField;
use crate::env::EnvKind;
use crate::env::kitchen::{KitchenSceneKind, KitchenTaskSet};
use crate::env::maze::{ANT_MAZE_LAYOUT, GoalSet, Layout, MazeSite, ant_maze_site};

/// Phase 2's settings: the training tasks, buffers, reuse rate and checkpointing, and the
/// agent's [`SimplConfig`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetaConfig {
    /// The environment family to meta-train in (maze or kitchen).
    pub env: EnvKind,
    /// The maze's training goals.
    pub goals: GoalSet,
    /// The maze the goals are in and the start (SiMPL's, left out of the written config then).
    #[serde(skip_serializing_if = "MazeSite::is_simpl")]
    pub maze: MazeSite,
    /// The kitchen's training tasks: `train` (SiMPL's 23), `target` or a task CSV file. Left
    /// out of the written config at its default, so earlier checkpoints' fingerprints hold.
    #[serde(skip_serializing_if = "is_simpl_train")]
    pub tasks: KitchenTaskSet,
    /// Low-level time limit per episode; 0 keeps the task's (maze 2000, kitchen 280).
    pub horizon: usize,
    /// The kitchen model the episodes run in (left out of the written config when primitive).
    #[serde(skip_serializing_if = "KitchenSceneKind::is_primitive")]
    pub kitchen_scene: KitchenSceneKind,
    /// Meta-training epochs (SiMPL: 1000 maze, 500 kitchen).
    pub epochs: usize,
    /// Per-task capacity of the encoder buffer (the contexts' source), in high-level
    /// transitions (SiMPL: 20000 maze, 3000 kitchen).
    pub enc_buffer: usize,
    /// Per-task capacity of the RL buffer (the updates' rows), in high-level transitions
    /// (SiMPL: 20000 maze, 3000 kitchen).
    pub buffer: usize,
    /// Each collected transition is used this many times by the updates (on average).
    pub reuse_rate: f64,
    /// Checkpoint (and write the metrics and plots) every this many epochs.
    pub checkpoint_every: usize,
    /// Threads stepping the environments; 0 uses every core.
    pub threads: usize,
    /// The agent's networks, batches, contexts and KL coefficients.
    pub simpl: SimplConfig,
}

fn is_simpl_train(tasks: &KitchenTaskSet) -> bool {
    *tasks == KitchenTaskSet::TRAIN
}

impl crate::resumable::RunConfig for MetaConfig {
    const KIND: &'static str = "simpl-meta-training/1";

    /// Everything but `epochs` (a run can be extended or stopped early without losing it) and
    /// `threads` (results do not depend on them).
    fn fingerprint(&self) -> String {
        serde_json::to_string(&MetaConfig {
            epochs: 0,
            threads: 0,
            ..self.clone()
        })
        .expect("config serialises")
    }
}

impl Default for MetaConfig {
    fn default() -> Self {
        MetaConfig::paper(EnvKind::Maze)
    }
}

impl MetaConfig {
    /// SiMPL's settings (docs/reference.md §B.2).
    pub fn paper(env: EnvKind) -> Self {
        match env {
            EnvKind::Maze => MetaConfig {
                env,
                goals: GoalSet::Train40,
                maze: MazeSite::default(),
                tasks: KitchenTaskSet::TRAIN,
                horizon: 0,
                kitchen_scene: KitchenSceneKind::Primitive,
                epochs: 1000,
                enc_buffer: 20_000,
                buffer: 20_000,
                reuse_rate: 256.0,
                checkpoint_every: 10,
                threads: 0,
                simpl: SimplConfig::maze(),
            },
            // The paper has no ant maze: the point maze's settings, on the ant's lists.
            EnvKind::Ant => MetaConfig {
                env,
                goals: GoalSet::AntTrain,
                maze: ant_maze_site(&Layout::named(ANT_MAZE_LAYOUT).expect("a bundled layout")),
                ..MetaConfig::paper(EnvKind::Maze)
            },
            EnvKind::Kitchen => MetaConfig {
                env,
                goals: GoalSet::Train40,
                maze: MazeSite::default(),
                tasks: KitchenTaskSet::TRAIN,
                horizon: 0,
                kitchen_scene: KitchenSceneKind::Primitive,
                epochs: 500,
                enc_buffer: 3000,
                buffer: 3000,
                reuse_rate: 256.0,
                checkpoint_every: 10,
                threads: 0,
                simpl: SimplConfig::kitchen(),
            },
        }
    }

    /// Rejects values meta-training cannot run with (the agent's too), naming the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        self.simpl.validate().map_err(|e| e.within("simpl"))?;
        if self.epochs == 0 {
            return Err(InvalidField::new("epochs", "must be at least 1"));
        }
        // A goal or task file is read and checked here, before any stage runs; each list
        // belongs to one family.
        match self.env {
            EnvKind::Maze | EnvKind::Ant => {
                // In the site's maze, from its start (a file's goals in another maze than
                // SiMPL's, an ant list in its own layout).
                let layout = Layout::named(&self.maze.layout)
                    .map_err(|e| InvalidField::new("maze.layout", e.to_string()))?;
                if let Err(e) = self.goals.goals_in(&layout, self.maze.start) {
                    return Err(InvalidField::new("goals", e.to_string()));
                }
                if !is_simpl_train(&self.tasks) {
                    return Err(InvalidField::new(
                        "tasks",
                        format!(
                            "`tasks` ({}) lists kitchen tasks; the maze's training tasks are its `goals`",
                            self.tasks
                        ),
                    ));
                }
            }
            EnvKind::Kitchen => {
                if let Err(e) = self.tasks.tasks() {
                    return Err(InvalidField::new("tasks", e.to_string()));
                }
                if self.goals != GoalSet::Train40 {
                    return Err(InvalidField::new(
                        "goals",
                        format!(
                            "`goals` ({}) applies to the maze; the kitchen's training tasks are its `tasks`",
                            self.goals
                        ),
                    ));
                }
            }
        }
        // The warm-up fills the buffers until they hold a context and a batch.
        if self.enc_buffer < self.simpl.post_context {
            return Err(InvalidField::new(
                "enc_buffer",
                format!(
                    "({}) must hold a posterior context (`post_context` = {})",
                    self.enc_buffer, self.simpl.post_context
                ),
            ));
        }
        if self.buffer < self.simpl.batch {
            return Err(InvalidField::new(
                "buffer",
                format!(
                    "({}) must hold a batch (`batch` = {})",
                    self.buffer, self.simpl.batch
                ),
            ));
        }
        if !(self.reuse_rate > 0.0 && self.reuse_rate.is_finite()) {
            return Err(InvalidField::new(
                "reuse_rate",
                format!("must be positive, got {}", self.reuse_rate),
            ));
        }
        if self.checkpoint_every == 0 {
            return Err(InvalidField::new("checkpoint_every", "must be at least 1"));
        }
        Ok(())
    }

    /// Gradient steps after an epoch that collected `transitions` high-level transitions
    /// (SiMPL's formula: the reuse rate spread over the transitions one update consumes).
    pub fn gradient_steps(&self, transitions: usize) -> usize {
        let per_update = (self.simpl.n_prior_batch + self.simpl.n_post_batch) * self.simpl.batch;
        ((self.reuse_rate * transitions as f64 / per_update as f64) as usize).max(1)
    }
}

/// An auto-tuned coefficient's start and target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoefSpec {
    /// The coefficient's initial value (must be positive).
    pub init: f64,
    /// The target KL it is tuned toward (it only ever increases).
    pub target: f64,
}

/// The SiMPL agent's settings: network sizes, discounting, learning rates, batches and
/// contexts of an update, and the four auto-tuned KL coefficients.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimplConfig {
    /// Task-embedding width E.
    pub e_dim: usize,
    /// Hidden widths of the policy's residual MLP and of each critic.
    pub hidden: Vec<i64>,
    /// Width of the Set Transformer encoder (SiMPL: 128); its cost per context element
    /// grows with the square of it.
    pub encoder_hidden: i64,
    /// Negative slope of the encoder head's activation (SiMPL: 0, a ReLU, which can die:
    /// docs/maze-reproduction.md).
    pub encoder_head_slope: f64,
    /// Discount γ of the high-level (per-skill) TD target.
    pub gamma: f64,
    /// Polyak rate τ of the target critics.
    pub tau: f64,
    /// Adam learning rate of the policy and the critics.
    pub lr: f64,
    /// Adam learning rate of the task encoder (SiMPL: the same 3e-4). Adam moves a weight by
    /// at most about this much a step, and the encoder must grow its weight on the reward
    /// feature against raw positions up to 20 before it can find the rewarding transition.
    pub encoder_lr: f64,
    /// Adam learning rate of the four KL coefficients.
    pub coef_lr: f64,
    /// Clip of the policy-prior KL inside the TD target.
    pub kl_clip: f64,
    /// RL transitions per sampled task in one update.
    pub batch: usize,
    /// Tasks per update with a prior-sized context (SiMPL: 4 maze, 3 kitchen).
    pub n_prior_batch: usize,
    /// Tasks per update with a posterior-sized context (SiMPL: 26 maze, 27 kitchen).
    pub n_post_batch: usize,
    /// High-level transitions in a prior-sized context (SiMPL: 4 maze, 2 kitchen).
    pub prior_context: usize,
    /// High-level transitions in a posterior-sized context (SiMPL: 8192 maze, 1024 kitchen).
    pub post_context: usize,
    /// Encoder KL coefficient λ of KL(q(e | c) ‖ p(e)) for prior-sized contexts.
    pub enc_prior_reg: CoefSpec,
    /// Encoder KL coefficient λ for posterior-sized contexts (one per training task).
    pub enc_post_reg: CoefSpec,
    /// Policy KL coefficient β of KL(π ‖ p) for rows whose e came from a prior-sized context.
    pub policy_prior_reg: CoefSpec,
    /// Policy KL coefficient β for rows from posterior-sized contexts (phase 3's initial α).
    pub policy_post_reg: CoefSpec,
}

impl Default for SimplConfig {
    fn default() -> Self {
        SimplConfig::maze()
    }
}

impl SimplConfig {
    /// SiMPL's maze values (docs/reference.md §B.2).
    pub fn maze() -> Self {
        SimplConfig {
            e_dim: 5,
            hidden: vec![256; 3],
            encoder_hidden: 128,
            encoder_head_slope: 0.0,
            gamma: 0.99,
            tau: 0.005,
            lr: 3e-4,
            encoder_lr: 3e-4,
            coef_lr: 3e-4,
            kl_clip: 5.0,
            batch: 1024,
            n_prior_batch: 4,
            n_post_batch: 26,
            prior_context: 4,
            post_context: 8192,
            enc_prior_reg: CoefSpec {
                init: 1e-5,
                target: 1.0,
            },
            enc_post_reg: CoefSpec {
                init: 3e-6,
                target: 10.0,
            },
            policy_prior_reg: CoefSpec {
                init: 3e-3,
                target: 0.5,
            },
            policy_post_reg: CoefSpec {
                init: 1e-3,
                target: 1.0,
            },
        }
    }

    /// SiMPL's kitchen values (docs/reference.md §B.2).
    pub fn kitchen() -> Self {
        SimplConfig {
            e_dim: 6,
            hidden: vec![128; 5],
            kl_clip: 6.0,
            batch: 256,
            n_prior_batch: 3,
            n_post_batch: 27,
            prior_context: 2,
            post_context: 1024,
            enc_prior_reg: CoefSpec {
                init: 1e-3,
                target: 2.0,
            },
            enc_post_reg: CoefSpec {
                init: 1e-4,
                target: 10.0,
            },
            policy_prior_reg: CoefSpec {
                init: 0.05,
                target: 0.1,
            },
            policy_post_reg: CoefSpec {
                init: 0.03,
                target: 4.0,
            },
            ..SimplConfig::maze()
        }
    }

    /// Rejects values the update cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        let positive = [
            ("e_dim", self.e_dim),
            ("batch", self.batch),
            ("n_post_batch", self.n_post_batch),
            ("prior_context", self.prior_context),
            ("post_context", self.post_context),
        ];
        for (field, v) in positive {
            if v == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        for (field, c) in [
            ("enc_prior_reg", self.enc_prior_reg),
            ("enc_post_reg", self.enc_post_reg),
            ("policy_prior_reg", self.policy_prior_reg),
            ("policy_post_reg", self.policy_post_reg),
        ] {
            if !(c.init > 0.0 && c.init.is_finite() && c.target.is_finite()) {
                return Err(InvalidField::new(
                    field,
                    format!("needs a positive finite init, got {}", c.init),
                ));
            }
        }
        if !(0.0..1.0).contains(&self.encoder_head_slope) {
            return Err(InvalidField::new(
                "encoder_head_slope",
                format!("must be in [0, 1), got {}", self.encoder_head_slope),
            ));
        }
        if self.encoder_hidden < 4 || self.encoder_hidden % 4 != 0 {
            return Err(InvalidField::new(
                "encoder_hidden",
                format!(
                    "must split into the encoder's 4 attention heads, got {}",
                    self.encoder_hidden
                ),
            ));
        }
        if self.hidden.is_empty() || self.hidden.iter().any(|&h| h < 1) {
            return Err(InvalidField::new(
                "hidden",
                format!("must list positive widths, got {:?}", self.hidden),
            ));
        }
        Ok(())
    }
}
