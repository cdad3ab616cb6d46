//! Random maze layouts, drawn the way SPiRL's and SiMPL's mazes were (D4RL's layout sampler):
//! straight walls of random orientation and length, each with one door framed by two wall
//! cells on either side, placed where the walls around them are sparsest, until a quarter of
//! the cells are wall; then a border. The sampler alone can wall off pockets; here every free
//! cell outside the largest connected region is filled, so each layout is connected.

use rand::Rng as _;

use super::layout::{Cell, Layout};
use crate::rng;

/// The sampler's settings (the reference's defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomLayout {
    /// Cells per side inside the border.
    pub size: usize,
    /// Shortest wall, as a fraction of the side (at least 3 cells).
    pub min_len_frac: f64,
    /// Longest wall, as a fraction of the side.
    pub max_len_frac: f64,
    /// Walls are placed until this fraction of the cells is wall.
    pub coverage_frac: f64,
    /// How strongly a wall avoids others: positions are drawn with probability ∝
    /// exp(−temp · the wall density of the 5-cell-wide strip it would occupy).
    pub temp: f64,
}

impl Default for RandomLayout {
    fn default() -> Self {
        RandomLayout {
            size: 20,
            min_len_frac: 0.3,
            max_len_frac: 0.5,
            coverage_frac: 0.25,
            temp: 20.0,
        }
    }
}

/// Why a layout could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RandomLayoutError {
    /// A setting is out of its range.
    #[error("random maze settings: {0}")]
    Settings(String),
}

/// Walls placed at most before the sampler gives up (a 40-cell maze needs about 60).
const MAX_WALLS: usize = 100_000;

impl RandomLayout {
    /// The layout drawn from `seed`, named `random<size>-s<seed>`, `size + 2` cells a side.
    pub fn sample(&self, seed: u64) -> Result<Layout, RandomLayoutError> {
        self.check()?;
        let n = self.size;
        let mut rng = rng::stream(seed, "random-maze-layout", n as u64);
        let mut wall = vec![false; n * n];
        let mut placed = 0;
        while (wall.iter().filter(|&&w| w).count() as f64) < self.coverage_frac * (n * n) as f64 {
            self.place_wall(&mut wall, &mut rng);
            placed += 1;
            if placed > MAX_WALLS {
                return Err(RandomLayoutError::Settings(format!(
                    "coverage {} not reached after {MAX_WALLS} walls",
                    self.coverage_frac
                )));
            }
        }
        keep_largest_region(&mut wall, n);
        let side = n + 2;
        let cells = (0..side * side)
            .map(|i| {
                let (r, c) = (i / side, i % side);
                let inside = (1..=n).contains(&r) && (1..=n).contains(&c);
                if inside && !wall[(r - 1) * n + (c - 1)] {
                    Cell::Free
                } else {
                    Cell::Wall
                }
            })
            .collect();
        Ok(Layout::from_cells(
            &format!("random{n}-s{seed}"),
            side,
            side,
            cells,
        ))
    }

    /// The layout a name `random<size>-s<seed>` stands for: the default sampler at that size
    /// drawn from that seed (what [`RandomLayout::sample`] names it). `None` for any other name.
    pub fn named(name: &str) -> Option<Result<Layout, super::layout::LayoutError>> {
        let (size, seed) = name.strip_prefix("random")?.split_once("-s")?;
        let digits = |t: &str| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit());
        if !(digits(size) && digits(seed)) {
            return None;
        }
        let (size, seed) = (size.parse().ok()?, seed.parse().ok()?);
        let sampler = RandomLayout {
            size,
            ..RandomLayout::default()
        };
        Some(
            sampler
                .sample(seed)
                .map_err(|source| super::layout::LayoutError::Random {
                    name: name.to_string(),
                    source,
                }),
        )
    }

    fn check(&self) -> Result<(), RandomLayoutError> {
        let bad = |m: String| Err(RandomLayoutError::Settings(m));
        if !(6..=200).contains(&self.size) {
            return bad(format!("size {} is outside 6..=200", self.size));
        }
        if !(0.0 < self.min_len_frac
            && self.min_len_frac <= self.max_len_frac
            && self.max_len_frac <= 1.0)
        {
            return bad(format!(
                "wall lengths {}..{} of the side: expected 0 < min <= max <= 1",
                self.min_len_frac, self.max_len_frac
            ));
        }
        if !(0.0..0.6).contains(&self.coverage_frac) {
            return bad(format!(
                "coverage {} is outside [0, 0.6)",
                self.coverage_frac
            ));
        }
        if !(self.temp.is_finite() && self.temp >= 0.0) {
            return bad(format!("temp {} must be finite and >= 0", self.temp));
        }
        Ok(())
    }

    /// One wall with its framed door, at a position drawn by the density of the strip.
    fn place_wall(&self, wall: &mut [bool], rng: &mut rng::Rng) {
        let n = self.size;
        let vertical = rng.random::<f64>() < 0.5;
        let span = (self.max_len_frac - self.min_len_frac) * n as f64 * rng.random::<f64>()
            + self.min_len_frac * n as f64;
        let len = (span as usize).clamp(3, n);
        let door = rng.random_range(1..len - 1);
        // Windows of len × 5 cells (along × across the wall), every position inside the grid.
        let (along, across) = (n - len + 1, n - 4);
        let density = |a: usize, b: usize| {
            let mut sum = 0;
            for i in a..a + len {
                for j in b..b + 5 {
                    let (r, c) = if vertical { (i, j) } else { (j, i) };
                    sum += usize::from(wall[r * n + c]);
                }
            }
            sum as f64 / (5 * len) as f64
        };
        let weights: Vec<f64> = (0..along * across)
            .map(|k| (-self.temp * density(k / across, k % across)).exp())
            .collect();
        let total: f64 = weights.iter().sum();
        let mut u = rng.random::<f64>() * total;
        let k = weights
            .iter()
            .position(|w| {
                u -= w;
                u < 0.0
            })
            .unwrap_or(weights.len() - 1);
        let (start, line) = (k / across, k % across + 2);
        let mut set = |i: usize, j: usize, v: bool| {
            let (r, c) = if vertical { (i, j) } else { (j, i) };
            wall[r * n + c] = v;
        };
        for i in start..start + len {
            set(i, line, true);
        }
        let d = start + door;
        set(d, line, false);
        for (i, j) in [
            (d - 1, line + 1),
            (d - 1, line - 1),
            (d + 1, line + 1),
            (d + 1, line - 1),
        ] {
            set(i, j, true);
        }
    }
}

/// Fills every free cell outside the largest 4-connected free region.
fn keep_largest_region(wall: &mut [bool], n: usize) {
    let mut region = vec![usize::MAX; n * n];
    let mut sizes = Vec::new();
    for seed in 0..n * n {
        if wall[seed] || region[seed] != usize::MAX {
            continue;
        }
        let id = sizes.len();
        let mut stack = vec![seed];
        region[seed] = id;
        let mut size = 0;
        while let Some(i) = stack.pop() {
            size += 1;
            let (r, c) = (i / n, i % n);
            let neighbours = [
                (r > 0).then(|| i - n),
                (r + 1 < n).then(|| i + n),
                (c > 0).then(|| i - 1),
                (c + 1 < n).then(|| i + 1),
            ];
            for j in neighbours.into_iter().flatten() {
                if !wall[j] && region[j] == usize::MAX {
                    region[j] = id;
                    stack.push(j);
                }
            }
        }
        sizes.push(size);
    }
    let Some(largest) = (0..sizes.len()).max_by_key(|&id| (sizes[id], std::cmp::Reverse(id)))
    else {
        return;
    };
    for (w, r) in wall.iter_mut().zip(&region) {
        if !*w && *r != largest {
            *w = true;
        }
    }
}
