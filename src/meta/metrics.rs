//! What meta-training records per epoch: [`MetaRow`], written as `metrics.csv` and drawn as
//! the returns, coefficient, success and diagnostics figures.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::env::EnvKind;
use crate::nn::checkpoint::nan_as_null;
use crate::plot::{OutputError, Series, line_chart};
use crate::table::write_csv;

/// Statistics of one update.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MetaUpdateStats {
    /// The critics' TD loss ½ Σ_j mean (Q_j − y)² (without the encoder's KL terms).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub critic_loss: f64,
    /// The policy loss −mean min_j Q_j + mean β·KL(π ‖ p).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub policy_loss: f64,
    /// KL(q(e | c) ‖ p(e)) averaged over the prior-sized contexts (NaN when there are none).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub enc_prior_kl: f64,
    /// KL(q(e | c) ‖ p(e)) averaged over the posterior-sized contexts.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub enc_post_kl: f64,
    /// KL(π ‖ p) averaged over the rows of prior-context tasks (NaN when there are none).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub policy_prior_kl: f64,
    /// KL(π ‖ p) averaged over the rows of posterior-context tasks.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub policy_post_kl: f64,
    /// Mean min(Q₁, Q₂) of the policy's skills on the batch.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub q: f64,
    /// Mean of |Q₁| and |Q₂| of the batch's stored skills.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub q_abs: f64,
    /// Share of the prior-sized contexts that hold no reward at all (the reference's
    /// `n_empty_batch` over the batch's contexts; NaN when there are none).
    #[serde(
        rename = "prior_empty_context",
        alias = "prior_empty",
        default = "nan_as_null::nan",
        with = "nan_as_null"
    )]
    pub prior_empty: f64,
    /// Share of the posterior-sized contexts that hold no reward at all.
    #[serde(
        rename = "post_empty_context",
        alias = "post_empty",
        default = "nan_as_null::nan",
        with = "nan_as_null"
    )]
    pub post_empty: f64,
    /// Spread of the posterior means across the update's posterior-sized contexts (standard
    /// deviation over contexts, averaged over e's dimensions): 0 once the encoder answers
    /// every context alike, as it does when its head's ReLUs have all died.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub enc_spread: f64,
}

impl MetaUpdateStats {
    /// The field-wise mean of several updates' statistics (an epoch's row); NaN fields (no
    /// prior-sized contexts) stay NaN.
    pub fn mean(all: &[MetaUpdateStats]) -> MetaUpdateStats {
        let n = all.len().max(1) as f64;
        let m = |f: fn(&MetaUpdateStats) -> f64| all.iter().map(f).sum::<f64>() / n;
        MetaUpdateStats {
            critic_loss: m(|s| s.critic_loss),
            policy_loss: m(|s| s.policy_loss),
            enc_prior_kl: m(|s| s.enc_prior_kl),
            enc_post_kl: m(|s| s.enc_post_kl),
            policy_prior_kl: m(|s| s.policy_prior_kl),
            policy_post_kl: m(|s| s.policy_post_kl),
            q: m(|s| s.q),
            q_abs: m(|s| s.q_abs),
            prior_empty: m(|s| s.prior_empty),
            post_empty: m(|s| s.post_empty),
            enc_spread: m(|s| s.enc_spread),
        }
    }
}

/// The four KL coefficients at the end of an epoch. (Rows of checkpoints written before
/// they had names hold them as an array in this order, which deserialises the same.)
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Coefficients {
    /// The encoder's, on prior-sized contexts.
    pub enc_prior_reg: f64,
    /// The encoder's on posterior-sized contexts, averaged over the per-task coefficients.
    pub enc_post_reg: f64,
    /// The policy's on the rows of prior-context tasks.
    pub policy_prior_reg: f64,
    /// The policy's on the rows of posterior-context tasks.
    pub policy_post_reg: f64,
}

impl From<[f64; 4]> for Coefficients {
    fn from(c: [f64; 4]) -> Self {
        Coefficients {
            enc_prior_reg: c[0],
            enc_post_reg: c[1],
            policy_prior_reg: c[2],
            policy_post_reg: c[3],
        }
    }
}

impl Coefficients {
    /// In the order encoder prior, encoder posterior, policy prior, policy posterior.
    pub fn to_array(self) -> [f64; 4] {
        [
            self.enc_prior_reg,
            self.enc_post_reg,
            self.policy_prior_reg,
            self.policy_post_reg,
        ]
    }
}

/// One epoch's metrics (a row of metrics.csv; `stats` and `coefficients` flatten into columns).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MetaRow {
    /// The epoch's index, from 0.
    pub epoch: usize,
    /// Mean return of the training tasks' episodes under e ~ p(e) (with `post_return`,
    /// SiMPL's `avg_tr_return`).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub prior_return: f64,
    /// Mean return of the training tasks' episodes under e ~ q(e | c).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub post_return: f64,
    /// Success share of the episodes under e ~ p(e).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub prior_success: f64,
    /// Success share of the episodes under e ~ q(e | c): its margin over `prior_success` is
    /// what the encoder contributes.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub post_success: f64,
    /// Share of the tasks whose posterior context held a reward. Tasks whose buffer holds
    /// rewards are the easier ones, so the posterior's margin over the prior is read on these
    /// tasks alone (`informed_success` against `informed_prior_success`).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub informed_share: f64,
    /// On the tasks whose posterior context held a reward, the success share of their
    /// posterior episodes (NaN when none held one).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub informed_success: f64,
    /// On the same tasks, the success share of this epoch's prior episodes (NaN when none
    /// held one).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub informed_prior_success: f64,
    /// On the tasks whose posterior context held a reward, the mean return of their posterior
    /// episodes (the kitchen's completed subtasks; NaN when none held one).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub informed_return: f64,
    /// On the same tasks, the mean return of this epoch's prior episodes (NaN when none held
    /// one).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub informed_prior_return: f64,
    /// High-level transitions collected this epoch (prior and posterior episodes, all tasks).
    pub transitions: usize,
    /// Gradient steps taken after this epoch's rollouts (from the reuse rate).
    pub gradient_steps: usize,
    /// Mean statistics of this epoch's updates.
    pub stats: MetaUpdateStats,
    /// The KL coefficients after this epoch's updates.
    pub coefficients: Coefficients,
    /// Wall-clock seconds of this epoch's rollouts.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub rollout_seconds: f64,
    /// Wall-clock seconds of this epoch's gradient steps.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub update_seconds: f64,
    /// Wall-clock seconds the run had spent by the end of this epoch, over all its sessions.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub seconds: f64,
}

/// A column of a row, as the plots read it.
type Field = fn(&MetaRow) -> f64;

/// metrics.csv, and plots of the returns and of the four coefficients.
pub fn write_outputs(dir: &Path, rows: &[MetaRow], env: EnvKind) -> Result<(), OutputError> {
    write_csv(&dir.join("metrics.csv"), rows)?;
    if rows.is_empty() {
        return Ok(());
    }
    let series =
        |name: &str, f: &dyn Fn(&MetaRow) -> f64| Series::of(name, rows, |r| r.epoch as f64, f);
    line_chart(
        &dir.join("returns"),
        "Meta-training returns (mean over training tasks)",
        "epoch",
        "return",
        &[
            series("e ~ q(e | c) (posterior)", &|r| r.post_return),
            series("e ~ p(e) (prior)", &|r| r.prior_return),
        ],
    )?;
    line_chart(
        &dir.join("coefficients"),
        "KL coefficients (log10; only increasing)",
        "epoch",
        "log10 coefficient",
        &[
            series("encoder, prior context", &|r| {
                r.coefficients.enc_prior_reg.log10()
            }),
            series("encoder, posterior context (mean)", &|r| {
                r.coefficients.enc_post_reg.log10()
            }),
            series("policy, prior context", &|r| {
                r.coefficients.policy_prior_reg.log10()
            }),
            series("policy, posterior context", &|r| {
                r.coefficients.policy_post_reg.log10()
            }),
        ],
    )?;
    // The maze scores success; the kitchen completed subtasks (the return), since an episode
    // rarely completes all four.
    let (title, axis, post, prior, informed, informed_prior): (_, _, Field, Field, Field, Field) =
        match env {
            EnvKind::Maze | EnvKind::Ant => (
                "Meta-training success (mean over training tasks)",
                "success",
                |r| r.post_success,
                |r| r.prior_success,
                |r| r.informed_success,
                |r| r.informed_prior_success,
            ),
            EnvKind::Kitchen => (
                "Meta-training completed subtasks (mean over training tasks)",
                "completed subtasks; reward-free share",
                |r| r.post_return,
                |r| r.prior_return,
                |r| r.informed_return,
                |r| r.informed_prior_return,
            ),
        };
    line_chart(
        &dir.join("success"),
        title,
        "epoch",
        axis,
        &[
            series("e ~ q(e | c) (posterior)", &post),
            series("e ~ p(e) (prior)", &prior),
            series("e ~ q(e | c) on tasks whose c holds a reward", &informed),
            series("e ~ p(e) on those tasks", &informed_prior),
            series("reward-free posterior contexts (share)", &|r| {
                r.stats.post_empty
            }),
        ],
    )?;
    line_chart(
        &dir.join("diagnostics"),
        "Critic and KL diagnostics (mean over each epoch's updates; log10)",
        "epoch",
        "log10 value",
        &[
            series("|Q|", &|r| r.stats.q_abs.max(1e-6).log10()),
            series("KL(π ‖ p), prior contexts", &|r| {
                r.stats.policy_prior_kl.max(1e-6).log10()
            }),
            series("KL(π ‖ p), posterior contexts", &|r| {
                r.stats.policy_post_kl.max(1e-6).log10()
            }),
            series("KL(q(e|c) ‖ p(e)), posterior contexts", &|r| {
                r.stats.enc_post_kl.max(1e-6).log10()
            }),
            series("spread of E[q(e|c)] across contexts", &|r| {
                r.stats.enc_spread.max(1e-6).log10()
            }),
        ],
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_with_unmeasured_fields_survive_the_checkpoint() {
        // JSON has no NaN: an epoch with no informed task (or no prior-sized context) is
        // written as null and must read back as NaN, or the run could not resume.
        let row = MetaRow {
            epoch: 3,
            prior_return: 0.25,
            post_return: 0.5,
            prior_success: 0.25,
            post_success: 0.5,
            informed_share: 0.0,
            informed_success: f64::NAN,
            informed_prior_success: f64::NAN,
            informed_return: f64::NAN,
            informed_prior_return: f64::NAN,
            transitions: 10,
            gradient_steps: 2,
            stats: MetaUpdateStats {
                enc_prior_kl: f64::NAN,
                enc_spread: 0.5,
                ..MetaUpdateStats::default()
            },
            coefficients: [1e-5, 3e-6, 3e-3, 1e-3].into(),
            rollout_seconds: 1.0,
            update_seconds: 2.0,
            seconds: 3.0,
        };
        let json = serde_json::to_string(std::slice::from_ref(&row)).unwrap();
        let back: Vec<MetaRow> = serde_json::from_str(&json).unwrap();
        assert!(back[0].informed_success.is_nan() && back[0].stats.enc_prior_kl.is_nan());
        assert_eq!(back[0].stats.enc_spread, 0.5);
        assert_eq!(back[0].epoch, row.epoch);
        // A row written before a field existed reads it as NaN (not measured then).
        let old = json.replace("\"informed_prior_success\":null,", "");
        let back: Vec<MetaRow> = serde_json::from_str(&old).unwrap();
        assert!(back[0].informed_prior_success.is_nan());
        // Rows of checkpoints from before the columns had their names: an array of
        // coefficients and the short names of the empty-context shares.
        let mut old: serde_json::Value = serde_json::from_str(&json).unwrap();
        let r = &mut old[0];
        r["coefficients"] = serde_json::json!([1e-5, 3e-6, 3e-3, 1e-3]);
        let stats = r["stats"].as_object_mut().unwrap();
        let share = stats.remove("prior_empty_context").unwrap();
        stats.insert("prior_empty".into(), share);
        let old = old.to_string();
        let back: Vec<MetaRow> = serde_json::from_str(&old).unwrap();
        assert_eq!(back[0].coefficients, row.coefficients);
        assert_eq!(back[0].stats.prior_empty, row.stats.prior_empty);
    }

    #[test]
    fn metrics_csv_keeps_its_columns() {
        let text = crate::table::to_csv::<MetaRow>(Path::new("metrics.csv"), &[]).unwrap();
        assert_eq!(
            text.trim_end(),
            "epoch,prior_return,post_return,prior_success,post_success,informed_share,informed_success,informed_prior_success,informed_return,informed_prior_return,transitions,gradient_steps,critic_loss,policy_loss,enc_prior_kl,enc_post_kl,policy_prior_kl,policy_post_kl,q,q_abs,prior_empty_context,post_empty_context,enc_spread,enc_prior_reg,enc_post_reg,policy_prior_reg,policy_post_reg,rollout_seconds,update_seconds,seconds"
        );
    }
}
