//! Maze layouts and grid utilities.
//!
//! A layout is a grid of cells; row index = x, column index = y, as in D4RL's maze2d, so a
//! point-maze qpos is (approximately) a grid index.

use std::collections::VecDeque;
use std::fmt;

/// One grid cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    /// A wall cell (`#`).
    Wall,
    /// A free cell (`O`).
    Free,
    /// A free cell marked `G`: a goal cell (maze2d's fixed goal, antmaze's goal candidates).
    Goal,
    /// A free cell marked `R`: the start (reset) cell, placed at the origin in the ant maze.
    Start,
}

impl Cell {
    /// Whether the cell can be occupied (free, goal or start).
    pub fn is_free(self) -> bool {
        !matches!(self, Cell::Wall)
    }
}

/// Why a layout could not be parsed or found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutError {
    /// The layout text has no rows.
    #[error("layout {name}: is empty")]
    Empty {
        /// The layout's name.
        name: String,
    },
    #[error(
        "layout {name}: row {row} has {found} cells, row 0 has {expected} (rows must be equal)"
    )]
    /// A row's length differs from the first row's.
    Ragged {
        /// The layout's name.
        name: String,
        /// The offending row, from 0.
        row: usize,
        /// Cells in row 0.
        expected: usize,
        /// Cells in the offending row.
        found: usize,
    },
    #[error(
        "layout {name}: unknown character {ch:?} at row {row}, column {col} (expected '#', 'O', 'G' or 'R')"
    )]
    /// A character other than `#`, `O`, `G` or `R`.
    UnknownChar {
        /// The layout's name.
        name: String,
        /// Its row, from 0.
        row: usize,
        /// Its column, from 0.
        col: usize,
        /// The character found.
        ch: char,
    },
    /// No built-in layout has this name (see `LAYOUT_NAMES`).
    #[error("unknown layout {0:?}; known: {known}, or random<size>-s<seed> (a random maze)", known = LAYOUT_NAMES.join(", "))]
    UnknownName(String),
    /// A random maze's name whose size the sampler refuses.
    #[error("layout {name}: {source}")]
    Random {
        /// The layout's name.
        name: String,
        /// Why the sampler refused it.
        #[source]
        source: super::random_layout::RandomLayoutError,
    },
}

/// A rectangular maze.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    name: String,
    rows: usize,
    cols: usize,
    cells: Vec<Cell>,
}

/// The SiMPL 20×20 seed-0 maze (22×22 with its border), as SiMPL's generator produced it.
const SIMPL_SEED0: &str = include_str!("data/maze20_seed0.txt");

/// D4RL maze2d layouts (`d4rl/pointmaze/maze_model.py`).
const D4RL_LAYOUTS: [(&str, &str); 8] = [
    ("umaze", "#####\\#GOO#\\###O#\\#OOO#\\#####"),
    ("umaze-eval", "#####\\#OOG#\\#O###\\#OOO#\\#####"),
    (
        "medium",
        "########\\#OO##OO#\\#OO#OOO#\\##OOO###\\#OO#OOO#\\#O#OO#O#\\#OOO#OG#\\########",
    ),
    (
        "medium-eval",
        "########\\#OOOOOG#\\#O#O##O#\\#OOOO#O#\\###OO###\\#OOOOOO#\\#OO##OO#\\########",
    ),
    (
        "large",
        "############\\#OOOO#OOOOO#\\#O##O#O#O#O#\\#OOOOOO#OOO#\\#O####O###O#\\#OO#O#OOOOO#\\##O#O#O#O###\\#OO#OOO#OGO#\\############",
    ),
    (
        "large-eval",
        "############\\#OO#OOO#OGO#\\##O###O#O#O#\\#OO#O#OOOOO#\\#O##O#OO##O#\\#OOOOOO#OOO#\\#O##O#O#O###\\#OOOO#OOOOO#\\############",
    ),
    ("small", "######\\#OOOO#\\#O##O#\\#OOOO#\\######"),
    ("open", "#######\\#OOOOO#\\#OOGOO#\\#OOOOO#\\#######"),
];

/// D4RL antmaze layouts (`d4rl/locomotion/maze_env.py`): `R` start, `G` goal cells.
const ANT_LAYOUTS: [(&str, &str); 10] = [
    ("ant-umaze", "#####\\#ROO#\\###O#\\#GOO#\\#####"),
    ("ant-umaze-eval", "#####\\#OOR#\\#O###\\#OOG#\\#####"),
    (
        "ant-big",
        "########\\#RO##OO#\\#OO#OOG#\\##OOO###\\#OO#OOO#\\#G#OO#O#\\#OOO#GO#\\########",
    ),
    (
        "ant-big-test",
        "########\\#RO##OO#\\#OO#OOO#\\##OOO###\\#OO#OOO#\\#O#OO#O#\\#OOO#OG#\\########",
    ),
    (
        "ant-big-eval",
        "########\\#ROOOOG#\\#O#O##O#\\#OOOO#O#\\###OO###\\#GOOOOO#\\#OO##GO#\\########",
    ),
    (
        "ant-big-eval-test",
        "########\\#ROOOOG#\\#O#O##O#\\#OOOO#O#\\###OO###\\#OOOOOO#\\#OO##OO#\\########",
    ),
    (
        "ant-hardest",
        "############\\#ROOO#GOOOO#\\#O##O#O#O#O#\\#OOOOGO#OOG#\\#O####O###O#\\#OG#O#OOOOO#\\##O#O#O#O###\\#OO#GOG#OGO#\\############",
    ),
    (
        "ant-hardest-test",
        "############\\#ROOO#OOOOO#\\#O##O#O#O#O#\\#OOOOOO#OOO#\\#O####O###O#\\#OO#O#OOOOO#\\##O#O#O#O###\\#OO#OOO#OGO#\\############",
    ),
    (
        "ant-hardest-eval",
        "############\\#RO#GOO#OGO#\\##O###O#O#O#\\#OO#O#GOOOO#\\#O##O#OO##O#\\#GOOOOO#OOO#\\#O##O#O#O###\\#OOOG#GOOOG#\\############",
    ),
    (
        "ant-hardest-eval-test",
        "############\\#RO#OOO#OGO#\\##O###O#O#O#\\#OO#O#OOOOO#\\#O##O#OO##O#\\#OOOOOO#OOO#\\#O##O#O#O###\\#OOOO#OOOOO#\\############",
    ),
];

/// Names accepted by `Layout::named`.
pub const LAYOUT_NAMES: [&str; 19] = [
    "simpl-seed0",
    "umaze",
    "umaze-eval",
    "medium",
    "medium-eval",
    "large",
    "large-eval",
    "small",
    "open",
    "ant-umaze",
    "ant-umaze-eval",
    "ant-big",
    "ant-big-test",
    "ant-big-eval",
    "ant-big-eval-test",
    "ant-hardest",
    "ant-hardest-test",
    "ant-hardest-eval",
    "ant-hardest-eval-test",
];

impl Layout {
    /// Parses rows of `#` (wall), `O` (free), `G` (goal) and `R` (start), separated by newlines or
    /// by D4RL's backslash. Blank lines and surrounding whitespace are ignored.
    pub fn parse(name: &str, text: &str) -> Result<Self, LayoutError> {
        let rows: Vec<&str> = text
            .split(['\n', '\\'])
            .map(str::trim)
            .filter(|r| !r.is_empty())
            .collect();
        let Some(first) = rows.first() else {
            return Err(LayoutError::Empty { name: name.into() });
        };
        let cols = first.chars().count();
        let mut cells = Vec::with_capacity(rows.len() * cols);
        for (row, line) in rows.iter().enumerate() {
            let found = line.chars().count();
            if found != cols {
                return Err(LayoutError::Ragged {
                    name: name.into(),
                    row,
                    expected: cols,
                    found,
                });
            }
            for (col, ch) in line.chars().enumerate() {
                cells.push(match ch {
                    '#' => Cell::Wall,
                    'O' => Cell::Free,
                    'G' => Cell::Goal,
                    'R' => Cell::Start,
                    _ => {
                        return Err(LayoutError::UnknownChar {
                            name: name.into(),
                            row,
                            col,
                            ch,
                        });
                    }
                });
            }
        }
        Ok(Layout {
            name: name.into(),
            rows: rows.len(),
            cols,
            cells,
        })
    }

    /// A layout of `rows × cols` cells given row-major (generated layouts).
    pub(crate) fn from_cells(name: &str, rows: usize, cols: usize, cells: Vec<Cell>) -> Self {
        assert_eq!(cells.len(), rows * cols, "a {rows}x{cols} layout");
        Layout {
            name: name.into(),
            rows,
            cols,
            cells,
        }
    }

    /// A built-in layout by name (see `LAYOUT_NAMES`).
    pub fn named(name: &str) -> Result<Self, LayoutError> {
        if name == "simpl-seed0" {
            return Self::parse(name, SIMPL_SEED0);
        }
        D4RL_LAYOUTS
            .iter()
            .chain(ANT_LAYOUTS.iter())
            .find(|(n, _)| *n == name)
            .map(|(n, text)| Self::parse(n, text))
            .or_else(|| super::random_layout::RandomLayout::named(name))
            .unwrap_or_else(|| Err(LayoutError::UnknownName(name.into())))
    }

    /// The maze of the SiMPL paper.
    pub fn simpl() -> Self {
        Self::named("simpl-seed0").expect("the embedded SiMPL layout parses")
    }

    /// The layout's name (`simpl-seed0`, `umaze`, …).
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Rows of the grid (the x extent).
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// Columns of the grid (the y extent).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The cell at (row, col); outside the grid counts as wall.
    pub fn cell(&self, row: i64, col: i64) -> Cell {
        if row < 0 || col < 0 || row as usize >= self.rows || col as usize >= self.cols {
            return Cell::Wall;
        }
        self.cells[row as usize * self.cols + col as usize]
    }

    /// Whether (row, col) can be occupied; outside the grid is wall.
    pub fn is_free(&self, row: i64, col: i64) -> bool {
        self.cell(row, col).is_free()
    }

    /// Every wall cell, row-major.
    pub fn walls(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.cells_where(|c| c == Cell::Wall)
    }

    /// Every free (or goal) cell, row-major.
    pub fn free_cells(&self) -> Vec<(usize, usize)> {
        self.cells_where(Cell::is_free).collect()
    }

    /// The first `G` cell, if the layout has one.
    pub fn goal_cell(&self) -> Option<(usize, usize)> {
        self.goal_cells().first().copied()
    }

    /// Every `G` cell, row-major.
    pub fn goal_cells(&self) -> Vec<(usize, usize)> {
        self.cells_where(|c| c == Cell::Goal).collect()
    }

    /// The `R` cell, or else the first free cell.
    pub fn start_cell(&self) -> Option<(usize, usize)> {
        self.cells_where(|c| c == Cell::Start)
            .next()
            .or_else(|| self.cells_where(Cell::is_free).next())
    }

    fn cells_where(&self, pred: fn(Cell) -> bool) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.cells
            .iter()
            .enumerate()
            .filter(move |(_, c)| pred(**c))
            .map(|(i, _)| (i / self.cols, i % self.cols))
    }

    /// 4-connected BFS distances (in cells) from `from`; `None` for walls and unreachable
    /// cells. Indexed `[row * cols + col]`.
    pub fn bfs_distances(&self, from: (usize, usize)) -> Vec<Option<u32>> {
        let mut dist = vec![None; self.cells.len()];
        if !self.is_free(from.0 as i64, from.1 as i64) {
            return dist;
        }
        let mut queue = VecDeque::from([from]);
        dist[from.0 * self.cols + from.1] = Some(0);
        while let Some((r, c)) = queue.pop_front() {
            let d = dist[r * self.cols + c].expect("queued cells have a distance");
            for (nr, nc) in self.neighbours(r, c) {
                let slot = &mut dist[nr * self.cols + nc];
                if slot.is_none() {
                    *slot = Some(d + 1);
                    queue.push_back((nr, nc));
                }
            }
        }
        dist
    }

    /// The BFS distance between two cells, if connected.
    pub fn distance(&self, from: (usize, usize), to: (usize, usize)) -> Option<u32> {
        self.bfs_distances(from)
            .get(to.0 * self.cols + to.1)
            .copied()
            .flatten()
    }

    /// Free cells reachable from `from` (including it), row-major.
    pub fn reachable_from(&self, from: (usize, usize)) -> Vec<(usize, usize)> {
        let dist = self.bfs_distances(from);
        (0..self.cells.len())
            .filter(|&i| dist[i].is_some())
            .map(|i| (i / self.cols, i % self.cols))
            .collect()
    }

    /// Free neighbours in the fixed order up, down, left, right (−row, +row, −col, +col):
    /// the planner breaks ties in this order.
    pub fn neighbours(&self, r: usize, c: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        const STEPS: [(i64, i64); 4] = [(-1, 0), (1, 0), (0, -1), (0, 1)];
        STEPS.iter().filter_map(move |(dr, dc)| {
            let (nr, nc) = (r as i64 + dr, c as i64 + dc);
            self.is_free(nr, nc).then_some((nr as usize, nc as usize))
        })
    }
}

impl fmt::Display for Layout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for r in 0..self.rows {
            let row: String = (0..self.cols)
                .map(|c| match self.cells[r * self.cols + c] {
                    Cell::Wall => '#',
                    Cell::Free => 'O',
                    Cell::Goal => 'G',
                    Cell::Start => 'R',
                })
                .collect();
            writeln!(f, "{row}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simpl_maze_matches_reference_counts() {
        let maze = Layout::simpl();
        assert_eq!((maze.rows(), maze.cols()), (22, 22));
        let interior_free = maze.free_cells().len();
        assert_eq!(interior_free, 292);
        let reachable = maze.reachable_from((10, 10));
        assert_eq!(reachable.len(), 289);
        let unreachable: Vec<_> = maze
            .free_cells()
            .into_iter()
            .filter(|c| !reachable.contains(c))
            .collect();
        assert_eq!(unreachable, vec![(13, 16), (13, 17), (15, 17)]);
    }

    #[test]
    fn target_goal_distances_match_reference() {
        let maze = Layout::simpl();
        let goals = [
            (12, 7),
            (1, 19),
            (5, 12),
            (2, 8),
            (5, 19),
            (19, 11),
            (11, 20),
            (7, 8),
            (15, 19),
            (20, 16),
        ];
        let expected = [5, 18, 7, 12, 14, 12, 19, 5, 22, 18];
        let dist = maze.bfs_distances((10, 10));
        for (g, e) in goals.iter().zip(expected) {
            assert_eq!(dist[g.0 * maze.cols() + g.1], Some(e), "goal {g:?}");
        }
    }

    #[test]
    fn parser_rejects_ragged_rows_and_unknown_chars() {
        let ragged = Layout::parse("bad", "###\n#O\n###").unwrap_err();
        assert_eq!(
            ragged,
            LayoutError::Ragged {
                name: "bad".into(),
                row: 1,
                expected: 3,
                found: 2
            }
        );
        assert!(ragged.to_string().contains("row 1"));
        let unknown = Layout::parse("bad", "###\\#x#\\###").unwrap_err();
        assert_eq!(
            unknown,
            LayoutError::UnknownChar {
                name: "bad".into(),
                row: 1,
                col: 1,
                ch: 'x'
            }
        );
        assert!(matches!(
            Layout::parse("e", " \n"),
            Err(LayoutError::Empty { .. })
        ));
        assert!(matches!(
            Layout::named("nope"),
            Err(LayoutError::UnknownName(_))
        ));
    }

    #[test]
    fn d4rl_layouts_have_their_goal_cells() {
        let expect = [
            ("umaze", (1, 1)),
            ("medium", (6, 6)),
            ("large", (7, 9)),
            ("umaze-eval", (1, 3)),
            ("medium-eval", (1, 6)),
            ("large-eval", (1, 9)),
            ("open", (2, 3)),
        ];
        for (name, goal) in expect {
            assert_eq!(
                Layout::named(name).unwrap().goal_cell(),
                Some(goal),
                "{name}"
            );
        }
        for name in LAYOUT_NAMES {
            let layout = Layout::named(name).unwrap();
            let round_trip = Layout::parse(name, &layout.to_string()).unwrap();
            assert_eq!(round_trip, layout);
        }
    }
}
