//! Figures written as both PNG (to look at) and SVG (to put in papers).
//!
//! Text needs a font: plotters' ab_glyph renderer is given DejaVu Sans (Debian's
//! `fonts-dejavu-core`, installed by `scripts/setup`) so no fontconfig is involved.
#![warn(missing_docs)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

mod maze;

pub use maze::{MazeMark, maze_paths, visitation_map};

const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];
const SIZE: (u32, u32) = (900, 560);

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// DejaVu Sans is not installed (or does not parse); the message says where it was looked for.
    #[error("no font for plot text: {0}; install Debian's fonts-dejavu-core")]
    Font(String),
    /// plotters failed drawing or writing the image.
    #[error("cannot draw {path}: {source}")]
    Draw {
        /// The image file (`.png` or `.svg`).
        path: PathBuf,
        /// plotters' error.
        #[source]
        source: DrawError,
    },
}

fn ensure_font() -> Result<(), PlotError> {
    // What went wrong registering the font, once per process.
    static PROBLEM: OnceLock<Option<String>> = OnceLock::new();
    let problem = PROBLEM.get_or_init(|| {
        let Some(bytes) = FONT_PATHS.iter().find_map(|p| std::fs::read(p).ok()) else {
            return Some(format!("looked for {}", FONT_PATHS.join(", ")));
        };
        // The renderer keeps the font for the life of the process.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .err()
            .map(|_| "DejaVuSans.ttf did not parse".to_string())
    });
    match problem {
        Some(p) => Err(PlotError::Font(p.clone())),
        None => Ok(()),
    }
}

/// A figure, or the table written beside it, that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The table could not be written.
    #[error(transparent)]
    Table(#[from] crate::table::TableError),
    /// The output folder or a file in it could not be created or written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// A named polyline.
pub struct Series {
    /// Its legend label.
    pub name: String,
    /// Its (x, y) vertices, in the chart's data coordinates.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// The series of `rows`, one vertex (x(row), y(row)) per row (a training log's column
    /// against its epoch or step).
    pub fn of<R>(name: &str, rows: &[R], x: impl Fn(&R) -> f64, y: impl Fn(&R) -> f64) -> Self {
        Series {
            name: name.to_string(),
            points: rows.iter().map(|r| (x(r), y(r))).collect(),
        }
    }
}

fn draw_err(path: &Path) -> impl FnOnce(DrawError) -> PlotError + '_ {
    move |source| PlotError::Draw {
        path: path.to_path_buf(),
        source,
    }
}

/// A backend's drawing error, its type erased: the PNG and SVG backends differ.
type DrawError = Box<dyn std::error::Error + Send + Sync>;

/// A plotters backend whose errors can be kept as a [`DrawError`].
trait Backend: DrawingBackend<ErrorType: 'static> {}
impl<DB: DrawingBackend<ErrorType: 'static>> Backend for DB {}

/// Something drawable on any plotters backend.
trait Figure {
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>;
}

/// Draws a figure on a PNG and an SVG canvas: `<stem>.png` and `<stem>.svg`.
fn both(stem: &Path, figure: &impl Figure) -> Result<(), PlotError> {
    ensure_font()?;
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    {
        let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
        figure.draw(&root).map_err(draw_err(&png))?;
        root.present().map_err(|e| draw_err(&png)(e.into()))?;
    }
    let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
    figure.draw(&root).map_err(draw_err(&svg))?;
    root.present().map_err(|e| draw_err(&svg)(e.into()))
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let pts = series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts {
        if x.is_finite() && y.is_finite() {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
    }
    if x0 > x1 {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |lo: f64, hi: f64| {
        if hi - lo < 1e-12 {
            (lo - 0.5, hi + 0.5)
        } else {
            (lo, hi + 0.05 * (hi - lo))
        }
    };
    (pad(x0, x1), pad(y0.min(0.0), y1))
}

struct LineChart<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    series: &'a [Series],
}

impl Figure for LineChart<'_> {
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let ((x0, x1), (y0, y1)) = bounds(self.series);
        let mut chart = axes(
            root,
            self.title,
            self.x_label,
            self.y_label,
            (x0, x1),
            (y0, y1),
        )?;
        draw_lines(&mut chart, self.series, 14)
    }
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A white canvas with a title and labelled axes over the given ranges.
fn axes<'a, DB: Backend + 'a>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<Chart<'a, DB>, DrawError> {
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()?;
    Ok(chart)
}

/// Each series as a coloured polyline, with a legend.
fn draw_lines<'a, DB: Backend + 'a>(
    chart: &mut Chart<'a, DB>,
    series: &[Series],
    font: u32,
) -> Result<(), DrawError> {
    for (i, s) in series.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                colour.stroke_width(2),
            ))?
            .label(s.name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", font))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// A mean curve with a shaded band around it (mean ± std).
pub struct Band {
    /// Its legend label.
    pub name: String,
    /// The (x, mean) points of the curve.
    pub mean: Vec<(f64, f64)>,
    /// The (x, y) points of the band's lower edge (e.g. mean − std).
    pub lower: Vec<(f64, f64)>,
    /// The (x, y) points of the band's upper edge (e.g. mean + std).
    pub upper: Vec<(f64, f64)>,
}

struct BandChart<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    bands: &'a [Band],
    y_range: (f64, f64),
    markers: &'a [(f64, String)],
}

impl Figure for BandChart<'_> {
    fn draw<DB: Backend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let x1 = self
            .bands
            .iter()
            .flat_map(|b| b.mean.iter().map(|p| p.0))
            .fold(1.0_f64, f64::max);
        let (y0, y1) = self.y_range;
        let mut chart = axes(
            root,
            self.title,
            self.x_label,
            self.y_label,
            (0.0, x1),
            (y0, y1),
        )?;
        let clamp = |(x, y): (f64, f64)| (x, y.clamp(y0, y1));
        for (i, b) in self.bands.iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            let outline: Vec<(f64, f64)> = b
                .upper
                .iter()
                .copied()
                .chain(b.lower.iter().rev().copied())
                .map(clamp)
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(
                outline,
                colour.mix(0.18).filled(),
            )))?;
            chart
                .draw_series(LineSeries::new(
                    b.mean.iter().copied().map(clamp),
                    colour.stroke_width(3),
                ))?
                .label(b.name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
                });
        }
        for (x, label) in self.markers {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(*x, y0), (*x, y1)],
                    6,
                    4,
                    BLACK.mix(0.6).stroke_width(2),
                ))?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.6).stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    }
}

/// Mean curves with shaded ± std bands on a fixed y range, and labelled vertical markers
/// (e.g. where SiMPL's conditioning episodes end): `<stem>.png` and `<stem>.svg`.
pub fn band_chart(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    bands: &[Band],
    y_range: (f64, f64),
    markers: &[(f64, String)],
) -> Result<(), PlotError> {
    both(
        stem,
        &BandChart {
            title,
            x_label,
            y_label,
            bands,
            y_range,
            markers,
        },
    )
}

/// A line chart of several series.
pub fn line_chart(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), PlotError> {
    let chart = LineChart {
        title,
        x_label,
        y_label,
        series,
    };
    both(stem, &chart)
}
