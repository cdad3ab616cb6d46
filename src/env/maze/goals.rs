//! SiMPL's maze goal lists (`simpl/env/maze/asset/*.csv`), embedded in the crate.

use serde::{Deserialize, Serialize};

/// The goal lists of the SiMPL maze experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum GoalSet {
    /// The 40 meta-training goals.
    Train40,
    /// 20 meta-training goals (its first 10 are `Train10`).
    Train20,
    Train10,
    /// The 10 target (test) goals.
    Target,
    /// The narrow distribution's 10 training goals (top edge).
    NarrowTrain,
    NarrowTopTarget,
    NarrowBottomTarget,
}

impl GoalSet {
    fn csv(self) -> &'static str {
        match self {
            GoalSet::Train40 => include_str!("data/maze_flat_40t_train_goals.csv"),
            GoalSet::Train20 => include_str!("data/maze_flat_20t_train_goals.csv"),
            GoalSet::Train10 => include_str!("data/maze_flat_10t_train_goals.csv"),
            GoalSet::Target => include_str!("data/maze_flat_target_goals.csv"),
            GoalSet::NarrowTrain => include_str!("data/maze_narrow_train_goals.csv"),
            GoalSet::NarrowTopTarget => include_str!("data/maze_narrow_top_target_goals.csv"),
            GoalSet::NarrowBottomTarget => {
                include_str!("data/maze_narrow_bottom_target_goals.csv")
            }
        }
    }

    /// The goals in file order, as (x, y) in qpos/grid coordinates.
    pub fn goals(self) -> Vec<[f64; 2]> {
        self.csv()
            .lines()
            .skip(1)
            .filter(|l| !l.trim().is_empty())
            .map(|line| {
                let mut it = line.split(',').map(|v| {
                    v.trim()
                        .parse::<f64>()
                        .expect("embedded goal CSVs hold numbers")
                });
                [it.next().expect("x"), it.next().expect("y")]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goal_lists_match_reference() {
        assert_eq!(GoalSet::Train40.goals().len(), 40);
        assert_eq!(GoalSet::Train20.goals()[..10], GoalSet::Train10.goals()[..]);
        let target = GoalSet::Target.goals();
        assert_eq!(target.len(), 10);
        assert_eq!(target[0], [12.0, 7.0]);
        assert_eq!(target[9], [20.0, 16.0]);
        assert_eq!(GoalSet::NarrowBottomTarget.goals()[5], [1.0, 1.0]);
    }
}
