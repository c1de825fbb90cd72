//! Line charts of benchmark results as PNG and SVG (through `plotters`), for
//! the figures of [`crate::distortion`] ([`distortion_figures`]).
//!
//! Text needs a TrueType font, registered once per process with
//! [`use_font`] (the CLI reads `KFM_PLOT_FONT` or DejaVu Sans).

use crate::HoldoutError;
use crate::distortion::{Cell, DistortionReport, Setting};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::OnceLock;

/// Colours of the lines, by [`Line::colour`] (wrapping).
const PALETTE: [RGBColor; 6] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// One error of a [`Cell`], as plotted.
type Metric = fn(&Cell) -> f64;

/// Pixel size of every figure.
pub const SIZE: (u32, u32) = (900, 600);

/// One line of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// The legend entry.
    pub label: String,
    /// Index into the palette.
    pub colour: usize,
    /// Dashed instead of solid.
    pub dashed: bool,
    /// The points `(x, y)`, drawn in order, each with a marker.
    pub points: Vec<(f64, f64)>,
}

/// A line chart: title, axis labels, lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The lines.
    pub lines: Vec<Line>,
    /// A logarithmic x axis (all x must be positive).
    pub log_x: bool,
    /// Where the legend goes (where the lines are not).
    pub legend: Corner,
}

/// A corner of the plot area.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    /// Upper left.
    UpperLeft,
    /// Upper right.
    UpperRight,
    /// Lower left.
    LowerLeft,
    /// Lower right.
    LowerRight,
}

impl Corner {
    fn position(self) -> SeriesLabelPosition {
        match self {
            Self::UpperLeft => SeriesLabelPosition::UpperLeft,
            Self::UpperRight => SeriesLabelPosition::UpperRight,
            Self::LowerLeft => SeriesLabelPosition::LowerLeft,
            Self::LowerRight => SeriesLabelPosition::LowerRight,
        }
    }
}

static FONT: OnceLock<()> = OnceLock::new();

/// Registers `bytes` (a TrueType font) as the charts' font, once per process
/// (later calls keep the first font).
///
/// # Errors
/// [`HoldoutError::Plot`] when the bytes are not a font.
pub fn use_font(bytes: Vec<u8>) -> Result<(), HoldoutError> {
    if FONT.get().is_some() {
        return Ok(());
    }
    let leaked: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font("sans-serif", FontStyle::Normal, leaked)
        .map_err(|_| HoldoutError::Plot("the font is not a TrueType font".into()))?;
    let _ = FONT.set(());
    Ok(())
}

/// The bounds of the data, padded (y from 0 when all values are positive).
fn bounds(chart: &Chart) -> ((f64, f64), (f64, f64)) {
    let pts = chart.lines.iter().flat_map(|l| l.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if x0 > x1 {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    if y0 >= 0.0 {
        y0 = 0.0;
    }
    let (dx, dy) = ((x1 - x0).max(1e-9), (y1 - y0).max(1e-9));
    (
        (x0 - 0.03 * dx, x1 + 0.03 * dx),
        (
            y0 - 0.02 * dy * f64::from(u8::from(y0 < 0.0)),
            y1 + 0.08 * dy,
        ),
    )
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let ((x0, x1), (y0, y1)) = bounds(chart);
    let builder = |root| {
        let mut b = ChartBuilder::on(root);
        b.caption(&chart.title, ("sans-serif", 26))
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(80);
        b
    };
    // The same axes on either x scale.
    macro_rules! axes {
        ($c:expr) => {
            $c.configure_mesh()
                .x_desc(chart.x_label.as_str())
                .y_desc(chart.y_label.as_str())
                .axis_desc_style(("sans-serif", 22))
                .label_style(("sans-serif", 18))
                .x_label_formatter(&|v| format!("{}", (v * 1e3).round() / 1e3))
                .y_label_formatter(&|v| format!("{}", (v * 1e3).round() / 1e3))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()?
        };
    }
    if chart.log_x {
        // From the smallest positive x (the padded bounds may be ≤ 0).
        let positive = chart
            .lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.0));
        let lo = positive
            .filter(|x| *x > 0.0 && x.is_finite())
            .fold(f64::INFINITY, f64::min);
        let (lo, hi) = if lo <= x1 {
            (lo / 1.1, x1 * 1.1)
        } else {
            (1.0, 10.0)
        };
        let mut c = builder(root).build_cartesian_2d((lo..hi).log_scale(), y0..y1)?;
        axes!(c);
        lines(&mut c, chart)?;
    } else {
        let mut c = builder(root).build_cartesian_2d(x0..x1, y0..y1)?;
        axes!(c);
        lines(&mut c, chart)?;
    }
    root.present()
}

/// The lines, their markers (up to 25 points) and the legend.
fn lines<'a, DB, X, Y>(
    c: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    chart: &Chart,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    for line in &chart.lines {
        let colour = PALETTE[line.colour % PALETTE.len()];
        let style = colour.stroke_width(3);
        let pts = line.points.clone();
        let series = if line.dashed {
            c.draw_series(DashedLineSeries::new(pts.clone(), 12, 8, style))?
        } else {
            c.draw_series(LineSeries::new(pts.clone(), style))?
        };
        let dashed = line.dashed;
        series.label(line.label.as_str()).legend(move |(x, y)| {
            if dashed {
                PathElement::new(vec![(x, y), (x + 12, y)], colour.stroke_width(3))
            } else {
                PathElement::new(vec![(x, y), (x + 28, y)], colour.stroke_width(3))
            }
        });
        if pts.len() <= 25 {
            c.draw_series(
                pts.iter()
                    .map(|&(x, y)| Circle::new((x, y), 4, colour.filled())),
            )?;
        }
    }
    c.configure_series_labels()
        .position(chart.legend.position())
        .label_font(("sans-serif", 18))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
}

/// The chart as a PNG image ([`SIZE`]).
///
/// # Errors
/// [`HoldoutError::Plot`] (no font registered, drawing or encoding failed).
pub fn png(chart: &Chart) -> Result<Vec<u8>, HoldoutError> {
    let failed = |e: String| HoldoutError::Plot(format!("{}: {e}", chart.title));
    let (w, h) = SIZE;
    let mut rgb = vec![0u8; 3 * w as usize * h as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        draw(&root, chart).map_err(|e| failed(e.to_string()))?;
    }
    let image = image::RgbImage::from_raw(w, h, rgb)
        .ok_or_else(|| failed("the pixel buffer has the wrong size".into()))?;
    let mut out = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| failed(e.to_string()))?;
    Ok(out.into_inner())
}

/// The chart as an SVG document ([`SIZE`]).
///
/// # Errors
/// [`HoldoutError::Plot`] (no font registered, drawing failed).
pub fn svg(chart: &Chart) -> Result<String, HoldoutError> {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, SIZE).into_drawing_area();
        draw(&root, chart).map_err(|e| HoldoutError::Plot(format!("{}: {e}", chart.title)))?;
    }
    Ok(s)
}

/// The figures of a distortion report, by file stem (one figure per panel of
/// the paper's Fig. 7): `fig7a_energy` (each method's energy over its
/// iterations, normalised to the first, with the most landmarks displaced at
/// the count sweep's size, dashed without displacement), and for each error
/// (`pose`, `3d`, `nme`) `fig7b_<error>_vs_count` (over the number displaced
/// at that size) and `fig7b_<error>_vs_size` (over the size, one line per
/// count, the fewer dashed). Mean errors.
#[must_use]
pub fn distortion_figures(report: &DistortionReport) -> Vec<(String, Chart)> {
    let cfg = &report.config;
    let most = cfg.counts.iter().copied().max().unwrap_or(0);
    let at = |count: usize, size_mm: f64| Setting { count, size_mm };
    let mut figures = Vec::new();
    // (a) energy
    let mut lines = Vec::new();
    for (i, m) in report.methods.iter().enumerate() {
        for (setting, dashed, what) in [
            (at(most, cfg.size_mm), false, format!("{most} displaced")),
            (Setting::NONE, true, "none displaced".to_owned()),
        ] {
            if let Some(c) = m.energy.iter().find(|c| c.setting == setting) {
                if !c.normalised.is_empty() {
                    lines.push(Line {
                        label: format!("{} ({what})", m.method),
                        colour: i,
                        dashed,
                        points: c
                            .normalised
                            .iter()
                            .enumerate()
                            .map(|(k, &e)| ((k + 1) as f64, e))
                            .collect(),
                    });
                }
            }
        }
    }
    figures.push((
        "fig7a_energy".to_owned(),
        Chart {
            title: format!(
                "Energy over iterations ({most} landmarks displaced by {} mm)",
                cfg.size_mm
            ),
            x_label: "iteration + 1 (log scale; 1 = the method's start)".into(),
            y_label: "energy / energy at the start (mean over faces)".into(),
            lines,
            log_x: true,
            legend: Corner::LowerRight,
        },
    ));
    // (b) errors
    let errors: [(&str, &str, Metric); 3] = [
        ("pose", "pose error, degrees (mean)", |c| c.pose_deg.mean),
        ("3d", "3D landmark error, % of 3D IOD (mean)", |c| {
            100.0 * c.landmark_3d.mean
        }),
        ("nme", "2D NME, % of IOD (mean)", |c| 100.0 * c.nme.mean),
    ];
    for (stem, y_label, value) in errors {
        let mut counts = vec![0];
        counts.extend(cfg.counts.iter().copied());
        counts.sort_unstable();
        counts.dedup();
        let mut by_count = Vec::new();
        let mut by_size = Vec::new();
        for (i, m) in report.methods.iter().enumerate() {
            let get = |s: Setting| {
                let s = if s.is_none() { Setting::NONE } else { s };
                report.cell(&m.method, s).map(value)
            };
            by_count.push(Line {
                label: m.method.clone(),
                colour: i,
                dashed: false,
                points: counts
                    .iter()
                    .filter_map(|&n| Some((n as f64, get(at(n, cfg.size_mm))?)))
                    .collect(),
            });
            for &n in &cfg.counts {
                let mut sizes = vec![0.0];
                sizes.extend(cfg.sizes_mm.iter().copied());
                sizes.sort_by(f64::total_cmp);
                by_size.push(Line {
                    label: format!("{} ({n} displaced)", m.method),
                    colour: i,
                    dashed: n < most,
                    points: sizes
                        .iter()
                        .filter_map(|&d| Some((d, get(at(n, d))?)))
                        .collect(),
                });
            }
        }
        let what = y_label.split(',').next().unwrap_or(y_label);
        figures.push((
            format!("fig7b_{stem}_vs_count"),
            Chart {
                title: format!("{what} vs displaced landmarks ({} mm)", cfg.size_mm),
                x_label: "landmarks displaced".into(),
                y_label: y_label.into(),
                lines: by_count,
                log_x: false,
                legend: Corner::LowerRight,
            },
        ));
        figures.push((
            format!("fig7b_{stem}_vs_size"),
            Chart {
                title: format!("{what} vs displacement size"),
                x_label: "displacement, mm on the face".into(),
                y_label: y_label.into(),
                lines: by_size,
                log_x: false,
                legend: Corner::LowerRight,
            },
        ));
    }
    figures
}
