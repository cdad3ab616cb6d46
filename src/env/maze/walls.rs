//! Generated wall geometry: one box per wall cell, or one box per maximal rectangle of wall
//! cells (the same wall surfaces with far fewer boxes for MuJoCo's collision to test).

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::layout::Layout;

/// The comment in each maze template that the wall boxes replace.
pub(crate) const WALL_MARKER: &str = "<!--WALLS-->";

/// How a layout's walls become boxes.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum WallGeometry {
    /// One box per wall cell, named `wall_<row>_<col>` (D4RL's construction; every committed
    /// result so far).
    #[default]
    Cells,
    /// One box per rectangle of [`Layout::wall_rectangles`], named
    /// `wall_<row>_<col>_<rows>x<cols>`: the same occupied space without the seams between
    /// neighbouring cells' boxes.
    Merged,
}

impl WallGeometry {
    /// One box per cell (the default); lets configs leave the field out when it holds.
    pub fn is_cells(&self) -> bool {
        *self == WallGeometry::Cells
    }

    /// Lower-case name, as the CLI and configs spell it.
    pub fn name(self) -> &'static str {
        match self {
            WallGeometry::Cells => "cells",
            WallGeometry::Merged => "merged",
        }
    }
}

impl std::fmt::Display for WallGeometry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A rectangle of wall cells: rows `row..row + rows`, columns `col..col + cols`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WallRect {
    /// Its first row.
    pub row: usize,
    /// Its first column.
    pub col: usize,
    /// Rows it spans.
    pub rows: usize,
    /// Columns it spans.
    pub cols: usize,
}

/// Disjoint rectangles covering exactly the wall cells of `layout`: row-major, each wall cell
/// not yet covered starts one, extended right as far as the row's walls go, then down while
/// every cell of that span is an uncovered wall.
pub fn wall_rectangles(layout: &Layout) -> Vec<WallRect> {
    let (rows, cols) = (layout.rows(), layout.cols());
    let mut covered = vec![false; rows * cols];
    let wall: std::collections::BTreeSet<(usize, usize)> = layout.walls().collect();
    let open =
        |r: usize, c: usize, covered: &[bool]| wall.contains(&(r, c)) && !covered[r * cols + c];
    let mut out = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            if !open(r, c, &covered) {
                continue;
            }
            let mut w = 1;
            while c + w < cols && open(r, c + w, &covered) {
                w += 1;
            }
            let mut h = 1;
            while r + h < rows && (c..c + w).all(|cc| open(r + h, cc, &covered)) {
                h += 1;
            }
            for rr in r..r + h {
                for cc in c..c + w {
                    covered[rr * cols + cc] = true;
                }
            }
            out.push(WallRect {
                row: r,
                col: c,
                rows: h,
                cols: w,
            });
        }
    }
    out
}

/// The wall boxes of `layout`: each wall cell a box of `half_size` centred at `centre(row,
/// col)` (cells must tile: neighbouring centres 2·half apart), with extra attributes (collision
/// bits) appended; merged, one box per rectangle spanning its cells' boxes.
pub(crate) fn wall_geoms(
    layout: &Layout,
    half_size: [f64; 3],
    centre: impl Fn(usize, usize) -> [f64; 3],
    attrs: &str,
    geometry: WallGeometry,
) -> String {
    let [hx, hy, hz] = half_size;
    let mut xml = String::new();
    match geometry {
        WallGeometry::Cells => {
            for (r, c) in layout.walls() {
                let [x, y, z] = centre(r, c);
                writeln!(
                    xml,
                    r#"<geom name="wall_{r}_{c}" type="box" pos="{x} {y} {z}" size="{hx} {hy} {hz}" {attrs}/>"#
                )
                .expect("writing to a String cannot fail");
            }
        }
        WallGeometry::Merged => {
            for w in wall_rectangles(layout) {
                let a = centre(w.row, w.col);
                let b = centre(w.row + w.rows - 1, w.col + w.cols - 1);
                let mid = |i: usize| (a[i] + b[i]) / 2.0;
                let half = |i: usize, h: f64| h + (a[i] - b[i]).abs() / 2.0;
                writeln!(
                    xml,
                    r#"<geom name="wall_{}_{}_{}x{}" type="box" pos="{} {} {}" size="{} {} {}" {attrs}/>"#,
                    w.row,
                    w.col,
                    w.rows,
                    w.cols,
                    mid(0),
                    mid(1),
                    mid(2),
                    half(0, hx),
                    half(1, hy),
                    hz
                )
                .expect("writing to a String cannot fail");
            }
        }
    }
    xml
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangles_cover_exactly_the_wall_cells_once() {
        for name in super::super::LAYOUT_NAMES {
            let layout = Layout::named(name).unwrap();
            let rects = wall_rectangles(&layout);
            let mut count = std::collections::BTreeMap::new();
            for w in &rects {
                for r in w.row..w.row + w.rows {
                    for c in w.col..w.col + w.cols {
                        *count.entry((r, c)).or_insert(0) += 1;
                    }
                }
            }
            let walls: Vec<(usize, usize)> = layout.walls().collect();
            assert_eq!(count.keys().copied().collect::<Vec<_>>(), walls, "{name}");
            assert!(
                count.values().all(|&n| n == 1),
                "{name}: a cell covered twice"
            );
            assert!(
                rects.len() < walls.len(),
                "{name}: {} boxes for {} cells",
                rects.len(),
                walls.len()
            );
        }
        let simpl = Layout::simpl();
        let (boxes, cells) = (wall_rectangles(&simpl).len(), simpl.walls().count());
        assert!(
            boxes * 3 < cells,
            "SiMPL's maze: {boxes} boxes for {cells} cells"
        );
    }
}
