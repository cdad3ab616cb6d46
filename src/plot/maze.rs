//! Maze figures: trajectories over the walls with the task's start and goal, and visit counts
//! per cell.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Backend, Chart, DrawError, Figure, PlotError, Series, both, draw_lines};
use crate::env::maze::Layout;

/// A labelled point on a maze figure: a task's start or its goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MazeMark {
    /// Where the episodes start (qpos coordinates, as the paths): a black disk.
    Start(f64, f64),
    /// The goal: a green disk of the success radius, ringed.
    Goal {
        /// qpos coordinates, as the paths.
        at: (f64, f64),
        /// Success radius, in qpos units.
        radius: f64,
    },
}

/// A white canvas with the layout's cells as the axes' range, cell centres shifted by `offset`.
fn maze_axes<'a, DB: Backend + 'a>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    layout: &Layout,
    offset: f64,
    (x_desc, y_desc): (&str, &str),
) -> Result<Chart<'a, DB>, DrawError> {
    let (rows, cols) = (layout.rows() as f64, layout.cols() as f64);
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(
            (offset - 0.5)..(rows + offset - 0.5),
            (offset - 0.5)..(cols + offset - 0.5),
        )?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 13))
        .draw()?;
    Ok(chart)
}

struct MazeChart<'a> {
    title: &'a str,
    layout: &'a Layout,
    /// Shift from layout indices to plot coordinates of wall centres (qpos: −0.2).
    wall_offset: f64,
    paths: &'a [Series],
    marks: &'a [MazeMark],
}

impl Figure for MazeChart<'_> {
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let o = self.wall_offset;
        let mut chart = maze_axes(root, self.title, self.layout, o, ("x (row)", "y (column)"))?;
        let walls = self.layout.walls().map(|(r, c)| {
            let (x, y) = (r as f64 + o, c as f64 + o);
            Rectangle::new(
                [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                RGBColor(90, 90, 100).filled(),
            )
        });
        chart.draw_series(walls)?;
        for m in self.marks {
            match *m {
                MazeMark::Start(x, y) => {
                    chart
                        .draw_series([Circle::new((x, y), 6, BLACK.filled())])?
                        .label("start")
                        .legend(|(x, y)| Circle::new((x + 9, y), 5, BLACK.filled()));
                }
                MazeMark::Goal { at: (x, y), radius } => {
                    // A polygon in data coordinates, so the disk is the success region whatever
                    // the axes' pixel scales.
                    let ring: Vec<(f64, f64)> = (0..48)
                        .map(|i| {
                            let a = f64::from(i) * std::f64::consts::TAU / 48.0;
                            (x + radius * a.cos(), y + radius * a.sin())
                        })
                        .collect();
                    let green = RGBColor(30, 160, 60);
                    let mut closed = ring.clone();
                    closed.push(ring[0]);
                    chart.draw_series([Polygon::new(ring, green.mix(0.45).filled())])?;
                    chart
                        .draw_series([PathElement::new(closed, green.stroke_width(2))])?
                        .label("goal")
                        .legend(move |(x, y)| Circle::new((x + 9, y), 5, green.filled()));
                }
            }
        }
        draw_lines(&mut chart, self.paths, 13)
    }
}

/// Trajectories (in qpos coordinates) drawn over the maze's walls, with the task's start and
/// goal if given.
pub fn maze_paths(
    stem: &Path,
    title: &str,
    layout: &Layout,
    wall_offset: f64,
    paths: &[Series],
    marks: &[MazeMark],
) -> Result<(), PlotError> {
    let chart = MazeChart {
        title,
        layout,
        wall_offset,
        paths,
        marks,
    };
    both(stem, &chart)
}

struct Heatmap<'a> {
    title: &'a str,
    layout: &'a Layout,
    /// Visits per cell, `[row * cols + col]`.
    counts: &'a [u64],
}

impl Figure for Heatmap<'_> {
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let (rows, cols) = (self.layout.rows(), self.layout.cols());
        let mut chart = maze_axes(
            root,
            self.title,
            self.layout,
            0.0,
            ("row (x)", "column (y)"),
        )?;
        let max = self.counts.iter().copied().max().unwrap_or(0).max(1) as f64;
        let cells = (0..rows)
            .flat_map(|r| (0..cols).map(move |c| (r, c)))
            .map(|(r, c)| {
                let colour = if !self.layout.is_free(r as i64, c as i64) {
                    RGBColor(90, 90, 100)
                } else {
                    let n = self.counts[r * cols + c] as f64;
                    if n == 0.0 {
                        RGBColor(245, 245, 245)
                    } else {
                        // Log scale from pale yellow to dark red.
                        let f = (n.ln_1p() / max.ln_1p()).clamp(0.0, 1.0);
                        RGBColor(
                            255 - (80.0 * f) as u8,
                            230 - (210.0 * f) as u8,
                            150 - (130.0 * f) as u8,
                        )
                    }
                };
                let (x, y) = (r as f64, c as f64);
                Rectangle::new([(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)], colour.filled())
            });
        chart.draw_series(cells)?;
        Ok(())
    }
}

/// Visit counts per maze cell (log colour scale), walls grey.
pub fn visitation_map(
    stem: &Path,
    title: &str,
    layout: &Layout,
    counts: &[u64],
) -> Result<(), PlotError> {
    both(
        stem,
        &Heatmap {
            title,
            layout,
            counts,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `<circle …/>` elements of an SVG whose attributes contain `colour`, as (cx, cy, r).
    fn circles(svg: &str, colour: &str) -> Vec<(f64, f64, f64)> {
        svg.split("<circle")
            .skip(1)
            .map(|c| &c[..c.find("/>").expect("closed circle")])
            .filter(|c| c.contains(colour))
            .map(|c| {
                let attr = |name: &str| -> f64 {
                    let at = c.find(&format!(" {name}=\"")).expect(name) + name.len() + 3;
                    c[at..at + c[at..].find('"').expect("quoted")]
                        .parse()
                        .expect("number")
                };
                (attr("cx"), attr("cy"), attr("r"))
            })
            .collect()
    }

    /// The SVG's `<text>` contents, trimmed.
    fn texts(svg: &str) -> Vec<&str> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                let body = &t[t.find('>')? + 1..];
                Some(body[..body.find("</text>")?].trim())
            })
            .collect()
    }

    /// The points of every `<tag … points="x,y x,y …"/>` element containing `filter`, in pixels.
    fn point_lists(svg: &str, tag: &str, filter: &str) -> Vec<Vec<(f64, f64)>> {
        svg.split(&format!("<{tag}"))
            .skip(1)
            .map(|c| &c[..c.find("/>").expect("closed element")])
            .filter(|c| c.contains(filter))
            .map(|c| {
                let at = c.find(" points=\"").expect("points") + 9;
                c[at..at + c[at..].find('"').expect("quoted")]
                    .split_whitespace()
                    .map(|p| {
                        let (x, y) = p.split_once(',').expect("x,y");
                        (x.parse().expect("x"), y.parse().expect("y"))
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn the_start_and_the_goal_disk_land_where_the_paths_put_them() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::simpl();
        let path = Series {
            name: "episode 0".into(),
            points: vec![(10.0, 10.0), (11.0, 7.0), (12.0, 4.0)],
        };
        let marks = [
            MazeMark::Start(10.0, 10.0),
            MazeMark::Goal {
                at: (12.0, 4.0),
                radius: 1.0,
            },
        ];
        let stem = dir.path().join("paths");
        maze_paths(&stem, "t", &layout, -0.2, &[path], &marks).unwrap();
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert!(stem.with_extension("png").is_file());
        // The plot's start disk (the legend swatch has radius 5) and the goal's polygon.
        let start: Vec<_> = circles(&svg, "#000000")
            .into_iter()
            .filter(|c| c.2 == 6.0)
            .collect();
        let goal = point_lists(&svg, "polygon", "#1EA03C");
        assert_eq!((start.len(), goal.len()), (1, 1), "{svg}");
        let (sx, sy) = (start[0].0, start[0].1);
        let xs = goal[0].iter().map(|p| p.0);
        let ys = goal[0].iter().map(|p| p.1);
        let (x0, x1) = (
            xs.clone().fold(f64::MAX, f64::min),
            xs.fold(f64::MIN, f64::max),
        );
        let (y0, y1) = (
            ys.clone().fold(f64::MAX, f64::min),
            ys.fold(f64::MIN, f64::max),
        );
        let (gx, gy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        // The path runs from the start disk to the goal disk's centre.
        let near =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() <= 1.5 && (a.1 - b.1).abs() <= 1.5;
        assert!(
            point_lists(&svg, "polyline", "points")
                .iter()
                .any(|l| near(l[0], (sx, sy)) && near(*l.last().unwrap(), (gx, gy))),
            "start ({sx}, {sy}), goal ({gx}, {gy})"
        );
        // The goal is 2 units right of the start and 6 down (SVG y grows downwards), and the
        // disk's radius is 1 unit on both axes, whatever their pixel scales.
        let (dx, dy) = (gx - sx, gy - sy);
        assert!(dx > 0.0 && dy > 0.0, "{dx} {dy}");
        assert!(
            ((x1 - x0) / 2.0 - dx / 2.0).abs() <= 1.5,
            "{x0}..{x1} against {dx}"
        );
        assert!(
            ((y1 - y0) / 2.0 - dy / 6.0).abs() <= 1.5,
            "{y0}..{y1} against {dy}"
        );
        let legend = texts(&svg);
        assert!(
            legend.contains(&"start") && legend.contains(&"goal"),
            "{legend:?}"
        );

        // Without marks there are none.
        maze_paths(&stem, "t", &layout, -0.2, &[], &[]).unwrap();
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert!(point_lists(&svg, "polygon", "#1EA03C").is_empty());
        assert!(!texts(&svg).contains(&"goal"));
    }
}
