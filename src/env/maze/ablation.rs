//! The meta-RL ablation's training distributions (the paper's Train-Easy and Train-Medium) as
//! a rule over the SiMPL maze; `goals.rs` bundles the rule's output as `train-easy` and
//! `train-medium`.

use super::layout::Layout;
use super::task::SIMPL_START;

/// The paper's meta-RL ablation trains on three distributions of increasing difficulty:
/// short-range goals with small variance (easy), short-range goals with larger variance
/// (medium), and the 40 long-range goals of the main experiments (hard, `train40`). Its figure
/// of the first two is not in the text we have, so they are defined here by one rule: the
/// reachable cells whose 4-connected BFS distance from the start (10, 10) lies in
/// `[min, max]`, sorted by (distance, row, column), `n` of them taken at evenly spaced ranks
/// (rank ⌊i·len/n⌋). Easy: distance 2–4 (position spread ≈1.8 cells); medium: distance 3–8
/// (≈3.2); `train40` spans distances 2–22 (≈5.9). The bundled `train-easy` and `train-medium`
/// lists are this rule's output (tested).
pub fn ablation_goals(layout: &Layout, min: u32, max: u32, n: usize) -> Vec<[f64; 2]> {
    let start = (SIMPL_START[0] as usize, SIMPL_START[1] as usize);
    goals_by_distance(layout, start, (min, max), n, &[])
}

/// `n` goals of `layout` whose 4-connected BFS distance from `start` lies in `min..=max`, at
/// evenly spaced ranks (⌊i·len/n⌋) of (distance, row, column), leaving out `except`: the rule
/// of the ablation's lists and of the image maze's.
pub fn goals_by_distance(
    layout: &Layout,
    start: (usize, usize),
    (min, max): (u32, u32),
    n: usize,
    except: &[[f64; 2]],
) -> Vec<[f64; 2]> {
    let dist = layout.bfs_distances(start);
    let mut cells: Vec<(u32, usize, usize)> = (0..layout.rows())
        .flat_map(|r| (0..layout.cols()).map(move |c| (r, c)))
        .filter(|&(r, c)| !except.contains(&[r as f64, c as f64]))
        .filter_map(|(r, c)| {
            dist[r * layout.cols() + c]
                .filter(|d| (min..=max).contains(d))
                .map(|d| (d, r, c))
        })
        .collect();
    cells.sort_unstable();
    (0..n.min(cells.len()))
        .map(|i| {
            let (_, r, c) = cells[i * cells.len() / n];
            [r as f64, c as f64]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::maze::GoalSet;

    #[test]
    fn the_ablations_easy_and_medium_lists_are_the_rules_output_and_nest_in_difficulty() {
        let layout = Layout::simpl();
        for (set, min, max) in [(GoalSet::TrainEasy, 2, 4), (GoalSet::TrainMedium, 3, 8)] {
            assert_eq!(
                set.goals().unwrap(),
                ablation_goals(&layout, min, max, 20),
                "{set}"
            );
        }
        // Mean BFS distance from the start and spread of the positions grow easy → hard.
        let stats = |set: &GoalSet| {
            let g = set.goals().unwrap();
            let d: Vec<f64> = g
                .iter()
                .map(|p| {
                    f64::from(
                        layout
                            .distance((10, 10), (p[0] as usize, p[1] as usize))
                            .unwrap(),
                    )
                })
                .collect();
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let xs: Vec<f64> = g.iter().map(|p| p[0]).collect();
            let mx = mean(&xs);
            let spread =
                (xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
            (mean(&d), spread)
        };
        let (easy, medium, hard) = (
            stats(&GoalSet::TrainEasy),
            stats(&GoalSet::TrainMedium),
            stats(&GoalSet::Train40),
        );
        assert!(
            easy.0 < medium.0 && medium.0 < hard.0,
            "{easy:?} {medium:?} {hard:?}"
        );
        assert!(
            easy.1 < medium.1 && medium.1 < hard.1,
            "{easy:?} {medium:?} {hard:?}"
        );
        assert_eq!("train-easy".parse::<GoalSet>().unwrap(), GoalSet::TrainEasy);
        assert_eq!(GoalSet::TrainMedium.to_string(), "train-medium");
    }
}
