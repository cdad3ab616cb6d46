//! The ant maze's SiMPL tasks: one start (the layout's `R` cell, D4RL's), goals in
//! cell-centred grid coordinates ([row, col]; `AntMazeTask::at_cells` maps them to metres).
//!
//! The lists are drawn as SiMPL's maze lists were, uniformly over free cells, with one fixed
//! stream per list. Each goal gets D4RL antmaze's positive-only noise,
//! U(0, 1 m) + U(0, 0.5 m) per axis, which in cells is U(0, 0.25) + U(0, 0.125). The 40
//! meta-training goals are drawn over every reachable cell except the start's. The 10 target
//! goals are drawn over the cells at least `TARGET_MIN_CELLS` BFS steps from the start, so that
//! every target task needs a turn through the maze. Both are drawn for the start they are
//! asked for (the layout's `R` cell in the presets).

use rand::Rng as _;

use super::ant::AntMazeFrame;
use super::layout::Layout;
use super::task::MazeSite;
use crate::rng;

/// The ant maze SiMPL runs on by default: D4RL's antmaze-medium (`BIG_MAZE`).
pub const ANT_MAZE_LAYOUT: &str = "ant-big";
/// Target goals lie at least this many cells (BFS) from the start.
pub const TARGET_MIN_CELLS: u32 = 4;

/// The site of the ant tasks in `layout`: started at its `R` cell.
pub fn ant_maze_site(layout: &Layout) -> MazeSite {
    let (r, c) = AntMazeFrame::of(layout).start;
    MazeSite {
        layout: layout.name().to_string(),
        start: [r as f64, c as f64],
        ..MazeSite::default()
    }
}

/// The 10 target goals and the 40 meta-training goals of the ant tasks in `layout` that start
/// at cell `start` (whole-number [row, col]); a list with no cell to draw from is empty.
pub fn ant_maze_goals(layout: &Layout, start: [f64; 2]) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let start = (
        start[0].round().max(0.0) as usize,
        start[1].round().max(0.0) as usize,
    );
    let dist = layout.bfs_distances(start);
    let reachable = |min: u32| -> Vec<(usize, usize)> {
        (0..layout.rows())
            .flat_map(|r| (0..layout.cols()).map(move |c| (r, c)))
            .filter(|&(r, c)| dist[r * layout.cols() + c].is_some_and(|d| d >= min))
            .collect()
    };
    let draw = |cells: &[(usize, usize)], n: usize, purpose: &str| -> Vec<[f64; 2]> {
        let mut rng = rng::stream(0, purpose, 0);
        if cells.is_empty() {
            return Vec::new();
        }
        (0..n)
            .map(|_| {
                let (r, c) = cells[rng.random_range(0..cells.len())];
                let mut noise = || rng.random_range(0.0..0.25) + rng.random_range(0.0..0.125);
                [r as f64 + noise(), c as f64 + noise()]
            })
            .collect()
    };
    let far = reachable(TARGET_MIN_CELLS);
    let any = reachable(1);
    // A layout too small for far targets draws them over every reachable cell.
    let target = draw(
        if far.is_empty() { &any } else { &far },
        10,
        "ant-target-goals",
    );
    let train = draw(&any, 40, "ant-train-goals");
    (target, train)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goals_sit_in_free_cells_away_from_the_start() {
        let layout = Layout::named(ANT_MAZE_LAYOUT).unwrap();
        let site = ant_maze_site(&layout);
        assert_eq!(site.start, [1.0, 1.0]);
        let (target, train) = ant_maze_goals(&layout, site.start);
        assert_eq!((target.len(), train.len()), (10, 40));
        let dist = layout.bfs_distances((1, 1));
        for (goals, min) in [(&target, TARGET_MIN_CELLS), (&train, 1)] {
            for g in goals {
                let (r, c) = (g[0].round() as usize, g[1].round() as usize);
                let d = dist[r * layout.cols() + c].expect("reachable");
                assert!(d >= min, "{g:?} at {d}");
                // Positive-only noise below 0.375 cells keeps each goal in its cell.
                assert!(g[0] - r as f64 >= 0.0 && g[0] - (r as f64) < 0.375, "{g:?}");
            }
        }
        // The draws are fixed: the lists are the same every time.
        assert_eq!(ant_maze_goals(&layout, site.start), (target, train));
        // From a start with no other cell in reach the lists are empty, not a panic.
        let closed = Layout::parse("closed", "#####\\#R#O#\\#####").unwrap();
        assert_eq!(
            ant_maze_goals(&closed, [1.0, 1.0]),
            (Vec::new(), Vec::new())
        );
    }
}
