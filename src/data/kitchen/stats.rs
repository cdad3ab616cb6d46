//! The kitchen dataset's statistics (`stats.json`), rebuilt from the kept episodes'
//! metadata alone: every attempt at every index rides in its kept episode, so the numbers do
//! not depend on the thread count or on whether the run was resumed.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{AttemptOutcome, KitchenDataError, TELEOP_ORDERS, TimeBudget, order_label};
use crate::data::{Dataset, Episode, GenerateSummary};
use crate::env::kitchen::KitchenSceneKind;

/// Success counts for one group (a subtask or an order).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    /// Attempts counted.
    pub attempts: usize,
    /// Of those, attempts that succeeded.
    pub successes: usize,
    /// `successes / attempts` (0 before any attempt).
    pub rate: f64,
}

impl Rate {
    fn add(&mut self, success: bool) {
        self.attempts += 1;
        self.successes += success as usize;
        self.rate = self.successes as f64 / self.attempts as f64;
    }
}

/// What a kitchen generation produced and how reliable the planner was.
#[derive(Debug, Clone, Serialize)]
pub struct KitchenSummary {
    /// The kitchen model the trajectories were recorded in.
    pub scene: KitchenSceneKind,
    /// The generic generator's summary (episodes, transitions, shards).
    pub generate: GenerateSummary,
    /// Over all attempts: whole trajectories (four subtasks in order).
    pub trajectory: Rate,
    /// Per subtask: attempts that reached it, and how many of those completed it.
    pub per_subtask: BTreeMap<String, Rate>,
    /// Per order (label): attempts and successes, and trajectories kept.
    pub per_order: BTreeMap<String, Rate>,
    /// Per order (label): trajectories kept.
    pub kept_per_order: BTreeMap<String, usize>,
    /// Mean steps per kept trajectory.
    pub mean_length: f64,
    /// Most attempts any kept index needed.
    pub max_attempts_used: usize,
    /// Mean steps per kept trajectory, per subtask (over the trajectories that contain it)
    /// and kind of move: where the time goes.
    pub mean_steps: BTreeMap<String, BTreeMap<String, f64>>,
    /// Wall time of this call (not written to stats.json, which must not depend on it).
    #[serde(skip)]
    pub seconds: f64,
}

/// Every attempt at a kept episode's index (the failed ones from its metadata, then itself)
/// and its time budget. The statistics are rebuilt from these, so a missing or damaged entry
/// is an error naming the episode, never a silent default.
fn recorded_attempts(
    dir: &Path,
    ep: &Episode,
) -> Result<(Vec<AttemptOutcome>, TimeBudget), KitchenDataError> {
    let bad = |key: &'static str, problem: String| KitchenDataError::Metadata {
        dir: dir.to_path_buf(),
        index: ep.meta.index,
        key,
        problem,
    };
    let extra = &ep.meta.extra;
    let json = |key: &'static str| -> Result<Option<serde_json::Value>, KitchenDataError> {
        extra
            .get(key)
            .map(|s| serde_json::from_str(s).map_err(|e| bad(key, e.to_string())))
            .transpose()
    };
    let row: usize = extra
        .get("order_row")
        .ok_or_else(|| bad("order_row", "missing".into()))?
        .parse()
        .map_err(|e| bad("order_row", format!("{e}")))?;
    let mut attempts: Vec<AttemptOutcome> = match json("failed_attempts")? {
        // An index that succeeded at its first attempt has no failures to record.
        None => Vec::new(),
        Some(v) => serde_json::from_value(v).map_err(|e| bad("failed_attempts", e.to_string()))?,
    };
    let unknown = |order: usize| {
        format!(
            "order {order} is not one of the {} recorded orders",
            TELEOP_ORDERS.len()
        )
    };
    if let Some(a) = attempts.iter().find(|a| a.order >= TELEOP_ORDERS.len()) {
        return Err(bad("failed_attempts", unknown(a.order)));
    }
    if row >= TELEOP_ORDERS.len() {
        return Err(bad("order_row", unknown(row)));
    }
    attempts.push(AttemptOutcome {
        order: row,
        completed: 4,
        steps: ep.len(),
        success: true,
        reason: String::new(),
    });
    let budget: TimeBudget = match json("time_budget")? {
        None => return Err(bad("time_budget", "missing".into())),
        Some(v) => serde_json::from_value(v).map_err(|e| bad("time_budget", e.to_string()))?,
    };
    Ok((attempts, budget))
}

/// The statistics of `dataset`, which `summary` produced; `start` is when the call began.
pub(super) fn summarise(
    dir: &Path,
    dataset: &Dataset,
    summary: GenerateSummary,
    scene: KitchenSceneKind,
    start: Instant,
) -> Result<KitchenSummary, KitchenDataError> {
    // Every attempt at every index, from the kept episodes' metadata.
    let mut by_index: BTreeMap<u64, Vec<AttemptOutcome>> = BTreeMap::new();
    let mut budgets: BTreeMap<String, (usize, BTreeMap<String, usize>)> = BTreeMap::new();
    for ep in &dataset.episodes {
        let (attempts, budget) = recorded_attempts(dir, ep)?;
        by_index.insert(ep.meta.index, attempts);
        for (subtask, kinds) in budget {
            let entry = budgets.entry(subtask).or_default();
            entry.0 += 1;
            for (kind, n) in kinds {
                *entry.1.entry(kind).or_default() += n;
            }
        }
    }
    let mean_steps = budgets
        .into_iter()
        .map(|(subtask, (count, kinds))| {
            let total: usize = kinds.values().sum();
            let mut means: BTreeMap<String, f64> = kinds
                .into_iter()
                .map(|(k, n)| (k, n as f64 / count as f64))
                .collect();
            means.insert("total".into(), total as f64 / count as f64);
            (subtask, means)
        })
        .collect();
    let max_attempts_used = by_index.values().map(Vec::len).max().unwrap_or(0);

    let mut trajectory = Rate::default();
    let mut per_subtask: BTreeMap<String, Rate> = BTreeMap::new();
    let mut per_order: BTreeMap<String, Rate> = BTreeMap::new();
    for o in by_index.values().flatten() {
        trajectory.add(o.success);
        per_order
            .entry(order_label(o.order))
            .or_default()
            .add(o.success);
        for (k, s) in TELEOP_ORDERS[o.order]
            .0
            .iter()
            .enumerate()
            .take(o.completed + 1)
        {
            per_subtask
                .entry(s.name().to_string())
                .or_default()
                .add(k < o.completed);
        }
    }
    let mut kept_per_order = BTreeMap::new();
    for ep in &dataset.episodes {
        *kept_per_order.entry(ep.meta.task.clone()).or_insert(0) += 1;
    }
    let result = KitchenSummary {
        scene,
        mean_length: summary.transitions as f64 / summary.episodes.max(1) as f64,
        generate: summary,
        trajectory,
        per_subtask,
        per_order,
        kept_per_order,
        max_attempts_used,
        mean_steps,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::EpisodeMeta;
    use crate::data::kitchen::LAYOUT;

    fn kept(extra: &[(&str, &str)]) -> Episode {
        let meta = EpisodeMeta {
            index: 7,
            env: "kitchen".into(),
            task: "microwave kettle light slide".into(),
            seed: 0,
            generator: "ik-teleop".into(),
            steps: 0,
            subtask_completions: Vec::new(),
            extra: extra
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
            final_obs: Vec::new(),
        };
        Episode::new(meta, LAYOUT)
    }

    const BUDGET: &str = r#"{"microwave":{"reach":40}}"#;

    #[test]
    fn a_kept_episode_gives_its_failed_attempts_then_itself() {
        let failed =
            r#"[{"order":3,"completed":1,"steps":90,"success":false,"reason":"horizon reached"}]"#;
        let (attempts, budget) = recorded_attempts(
            Path::new("d"),
            &kept(&[
                ("order_row", "3"),
                ("failed_attempts", failed),
                ("time_budget", BUDGET),
            ]),
        )
        .unwrap();
        assert_eq!(attempts.len(), 2);
        assert!(!attempts[0].success && attempts[1].success);
        assert_eq!((attempts[1].order, attempts[1].completed), (3, 4));
        assert_eq!(budget["microwave"]["reach"], 40);
        // No failures recorded: the first attempt succeeded.
        let (first_try, _) = recorded_attempts(
            Path::new("d"),
            &kept(&[("order_row", "3"), ("time_budget", BUDGET)]),
        )
        .unwrap();
        assert_eq!(first_try.len(), 1);
    }

    #[test]
    fn missing_or_damaged_metadata_is_an_error_naming_episode_and_key() {
        let bad_failed = r#"[{"order":30,"completed":0,"steps":9,"success":false,"reason":"x"}]"#;
        let cases: [(&[(&str, &str)], &str); 6] = [
            (
                &[
                    ("order_row", "3"),
                    ("failed_attempts", bad_failed),
                    ("time_budget", BUDGET),
                ],
                "failed_attempts",
            ),
            (&[("time_budget", BUDGET)], "order_row"),
            (
                &[("order_row", "three"), ("time_budget", BUDGET)],
                "order_row",
            ),
            (&[("order_row", "24"), ("time_budget", BUDGET)], "order_row"),
            (&[("order_row", "3")], "time_budget"),
            (
                &[
                    ("order_row", "3"),
                    ("failed_attempts", "[{"),
                    ("time_budget", BUDGET),
                ],
                "failed_attempts",
            ),
        ];
        for (extra, key) in cases {
            match recorded_attempts(Path::new("d"), &kept(extra)) {
                Err(KitchenDataError::Metadata {
                    index: 7, key: k, ..
                }) => {
                    assert_eq!(k, key, "{extra:?}")
                }
                other => panic!("{extra:?}: expected an error on {key}, got {other:?}"),
            }
        }
    }
}
