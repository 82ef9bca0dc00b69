//! PNG plots drawn with `plotters` (bitmap backend, no Python, no system fonts).
//!
//! The text is rendered with the vendored DejaVu Sans (`assets/fonts/DejaVuSans.ttf`, license
//! next to it) through plotters' `ab_glyph` feature, so the binary builds on a machine without
//! fontconfig/freetype. A [`Figure`] is a grid of [`Panel`]s, each a set of line [`Series`]
//! plus horizontal/vertical [`Marker`]s (bounds, predicted times). Long series are decimated by
//! min/max buckets before drawing so that peaks (the quantities the report talks about) survive.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The vendored font, embedded at compile time.
static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// Errors while drawing a plot.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded font could not be parsed (a corrupted `assets/fonts/DejaVuSans.ttf`).
    #[error("the embedded font assets/fonts/DejaVuSans.ttf is not a valid TrueType font")]
    Font,
    /// A panel has nothing finite to draw.
    #[error("{file}: panel '{panel}' has no finite data to plot")]
    NoData { file: PathBuf, panel: String },
    /// plotters failed (I/O, encoding).
    #[error("{file}: drawing failed: {message}")]
    Draw { file: PathBuf, message: String },
}

fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
            && register_font("sans-serif", FontStyle::Bold, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// Colours used consistently across all figures.
pub mod palette {
    use plotters::style::RGBColor;
    /// TSM runs.
    pub const TSM: RGBColor = RGBColor(31, 119, 180);
    /// PD runs.
    pub const PD: RGBColor = RGBColor(230, 110, 10);
    /// References / desired trajectories.
    pub const REFERENCE: RGBColor = RGBColor(40, 40, 40);
    /// Predictions and bounds.
    pub const BOUND: RGBColor = RGBColor(200, 30, 40);
    /// Secondary marks (paper values).
    pub const PAPER: RGBColor = RGBColor(40, 150, 60);
    /// Grey for auxiliary lines.
    pub const GREY: RGBColor = RGBColor(130, 130, 130);
}

/// One line.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub dashed: bool,
    pub width: u32,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A solid line of width 2.
    pub fn line(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            color,
            dashed: false,
            width: 2,
            points,
        }
    }
    /// A dashed line of width 2.
    pub fn dashed(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Series {
            dashed: true,
            ..Series::line(label, color, points)
        }
    }
    /// Unconnected points (a scatter plot, drawn as small dots): width 0 marks them.
    pub fn dots(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Series {
            width: 0,
            ..Series::line(label, color, points)
        }
    }
    /// Builds the points from two equally long slices.
    pub fn xy(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
        x.iter().copied().zip(y.iter().copied()).collect()
    }
}

/// A straight reference line across the panel.
#[derive(Debug, Clone)]
pub enum Marker {
    /// y = value.
    HLine {
        y: f64,
        label: String,
        color: RGBColor,
    },
    /// x = value.
    VLine {
        x: f64,
        label: String,
        color: RGBColor,
    },
}

/// One chart of a figure.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub markers: Vec<Marker>,
    /// Fixed ranges; computed from the data (with 5 % padding) when `None`.
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// Same scale on both axes (for paths in a plane).
    pub equal_aspect: bool,
    /// Where the legend goes.
    pub legend: LegendPos,
}

/// Legend placement (all four corners are part of the plotting API, not all are used yet).
#[allow(dead_code)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum LegendPos {
    #[default]
    UpperRight,
    UpperLeft,
    LowerRight,
    LowerLeft,
}

/// A grid of panels written to one PNG.
#[derive(Debug, Clone)]
pub struct Figure {
    pub title: String,
    pub width: u32,
    pub height: u32,
    pub rows: usize,
    pub cols: usize,
    pub panels: Vec<Panel>,
}

/// Keeps at most about `max_points` points: the series is cut into buckets and each bucket
/// contributes its minimum and maximum (in their original order). Non-finite points are dropped.
pub fn decimate(points: &[(f64, f64)], max_points: usize) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if finite.len() <= max_points || max_points < 4 {
        return finite;
    }
    let buckets = max_points / 2;
    let per = finite.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for chunk in finite.chunks(per) {
        let (mut imin, mut imax) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[imin].1 {
                imin = i;
            }
            if p.1 > chunk[imax].1 {
                imax = i;
            }
        }
        let (a, b) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

/// The maximal runs of consecutive points inside the ranges (a small margin included).
fn inside_runs(pts: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let (mx, my) = (1e-9 * (x.1 - x.0).abs(), 1e-9 * (y.1 - y.0).abs());
    let inside =
        |p: &(f64, f64)| p.0 >= x.0 - mx && p.0 <= x.1 + mx && p.1 >= y.0 - my && p.1 <= y.1 + my;
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for p in pts {
        if inside(p) {
            cur.push(*p);
        } else if !cur.is_empty() {
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 && span.is_finite() {
        (lo - 0.05 * span, hi + 0.05 * span)
    } else {
        let m = lo.abs().max(1e-9);
        (lo - 0.5 * m, hi + 0.5 * m)
    }
}

fn data_ranges(panel: &Panel) -> Option<((f64, f64), (f64, f64))> {
    let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
    let mut yr = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                xr = (xr.0.min(x), xr.1.max(x));
                yr = (yr.0.min(y), yr.1.max(y));
            }
        }
    }
    if !(xr.0.is_finite() && yr.0.is_finite()) {
        return None;
    }
    for m in &panel.markers {
        match m {
            Marker::HLine { y, .. } if y.is_finite() => yr = (yr.0.min(*y), yr.1.max(*y)),
            Marker::VLine { x, .. } if x.is_finite() => xr = (xr.0.min(*x), xr.1.max(*x)),
            _ => {}
        }
    }
    Some((padded(xr.0, xr.1), padded(yr.0, yr.1)))
}

/// Widens one of the ranges so that one data unit has the same length on both axes, given the
/// plotting area in pixels.
fn equalize(x: (f64, f64), y: (f64, f64), w_px: f64, h_px: f64) -> ((f64, f64), (f64, f64)) {
    let (sx, sy) = ((x.1 - x.0) / w_px, (y.1 - y.0) / h_px);
    if sx > sy {
        let c = 0.5 * (y.0 + y.1);
        let half = 0.5 * sx * h_px;
        (x, (c - half, c + half))
    } else {
        let c = 0.5 * (x.0 + x.1);
        let half = 0.5 * sy * w_px;
        ((c - half, c + half), y)
    }
}

/// Tick label formatter for an axis spanning `span`: as many decimals as the tick spacing
/// (about span/10) needs, so no "0.30000000000000004" and no "-2.2e-16" for a tick at zero;
/// scientific notation only for very small or very large axes.
fn tick(v: f64, span: f64) -> String {
    let step = (span / 10.0).abs();
    if !(step.is_finite() && step > 0.0) {
        return format!("{v}");
    }
    if v.abs() < 1e-6 * step {
        return "0".into();
    }
    let big = v.abs().max(span.abs());
    if step < 1e-5 || big >= 1e5 {
        return format!("{v:.2e}");
    }
    let decimals = (-step.log10().floor()).clamp(0.0, 8.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The x and y range of a panel.
type Ranges = ((f64, f64), (f64, f64));

/// The axis ranges of every panel: fixed, or from the data with room for the legend; a panel
/// with nothing finite to draw is an error.
fn panel_ranges(fig: &Figure, path: &Path) -> Result<Vec<Ranges>, PlotError> {
    let mut ranges = Vec::with_capacity(fig.panels.len());
    for p in &fig.panels {
        let data = data_ranges(p);
        let (x, y) = match (p.x_range, p.y_range, data) {
            (Some(x), Some(y), _) => (x, y),
            (xo, yo, Some((dx, dy))) => {
                // Room for the legend inside the chart, on the side it is drawn.
                let has_legend = p.series.iter().any(|s| !s.label.is_empty());
                let room = if has_legend { 0.3 * (dy.1 - dy.0) } else { 0.0 };
                let dy = match p.legend {
                    LegendPos::UpperRight | LegendPos::UpperLeft => (dy.0, dy.1 + room),
                    LegendPos::LowerRight | LegendPos::LowerLeft => (dy.0 - room, dy.1),
                };
                (xo.unwrap_or(dx), yo.unwrap_or(dy))
            }
            _ => {
                return Err(PlotError::NoData {
                    file: path.to_path_buf(),
                    panel: p.title.clone(),
                })
            }
        };
        ranges.push((x, y));
    }
    Ok(ranges)
}

/// Draws the figure to `path` (PNG).
pub fn render(fig: &Figure, path: &Path) -> Result<(), PlotError> {
    ensure_font()?;
    let derr = |e: &dyn std::fmt::Display| PlotError::Draw {
        file: path.to_path_buf(),
        message: e.to_string(),
    };
    // Resolve ranges before drawing anything so that an empty panel is an error, not a PNG
    // with a blank hole.
    let ranges = panel_ranges(fig, path)?;

    let full = BitMapBackend::new(path, (fig.width, fig.height)).into_drawing_area();
    full.fill(&WHITE).map_err(|e| derr(&e))?;
    let root = if fig.title.is_empty() {
        full.clone()
    } else {
        full.titled(&fig.title, ("sans-serif", 30))
            .map_err(|e| derr(&e))?
    };
    let areas = root.split_evenly((fig.rows.max(1), fig.cols.max(1)));
    for ((panel, area), (xr, yr)) in fig.panels.iter().zip(areas.iter()).zip(ranges) {
        let (w, h) = area.dim_in_pixel();
        let (left, bottom, top, right) = (95u32, 60u32, 40u32, 25u32);
        let (xr, yr) = if panel.equal_aspect {
            equalize(
                xr,
                yr,
                f64::from(w.saturating_sub(left + right).max(1)),
                f64::from(h.saturating_sub(bottom + top).max(1)),
            )
        } else {
            (xr, yr)
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 22))
            .margin(10)
            .margin_right(right)
            .x_label_area_size(bottom)
            .y_label_area_size(left)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| derr(&e))?;
        chart
            .configure_mesh()
            .x_desc(&panel.x_label)
            .axis_desc_style(("sans-serif", 18))
            .label_style(("sans-serif", 15))
            .x_label_formatter(&|v| tick(*v, xr.1 - xr.0))
            .y_label_formatter(&|v| tick(*v, yr.1 - yr.0))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()
            .map_err(|e| derr(&e))?;

        // The y-axis description is drawn here rather than by `configure_mesh().y_desc()`,
        // which with the ab_glyph font backend comes out unrotated and overlaps the tick labels.
        if !panel.y_label.is_empty() {
            let (ys, _) = (chart.plotting_area().get_pixel_range().1, ());
            let base = area.get_base_pixel();
            let style = TextStyle::from(("sans-serif", 18).into_font())
                .transform(FontTransform::Rotate270)
                .pos(Pos::new(HPos::Center, VPos::Top));
            full.draw_text(
                &panel.y_label,
                &style,
                (base.0 + 6, (ys.start + ys.end) / 2),
            )
            .map_err(|e| derr(&e))?;
        }

        let mut labelled = false;
        for m in &panel.markers {
            let (pts, label, color) = match m {
                Marker::HLine { y, label, color } => (vec![(xr.0, *y), (xr.1, *y)], label, color),
                Marker::VLine { x, label, color } => (vec![(*x, yr.0), (*x, yr.1)], label, color),
            };
            let style = ShapeStyle::from(*color).stroke_width(2);
            let ann = chart
                .draw_series(DashedLineSeries::new(pts, 8, 6, style))
                .map_err(|e| derr(&e))?;
            if !label.is_empty() {
                let c = *color;
                ann.label(label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(2))
                });
                labelled = true;
            }
        }
        for s in &panel.series {
            if s.width == 0 {
                let style = ShapeStyle::from(s.color).filled();
                let pts: Vec<(f64, f64)> = inside_runs(&s.points, xr, yr).concat();
                let ann = chart
                    .draw_series(pts.into_iter().map(|p| Circle::new(p, 2, style)))
                    .map_err(|e| derr(&e))?;
                if !s.label.is_empty() {
                    let c = s.color;
                    ann.label(s.label.as_str())
                        .legend(move |(x, y)| Circle::new((x + 12, y), 4, c.filled()));
                    labelled = true;
                }
                continue;
            }
            let pts = decimate(&s.points, 6000);
            let style = ShapeStyle::from(s.color).stroke_width(s.width);
            // plotters clamps points outside the axis ranges onto the border, which draws
            // false flat lines there: cut the line into the runs of points inside instead.
            for run in inside_runs(&pts, xr, yr) {
                if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(run, 10, 6, style))
                        .map_err(|e| derr(&e))?;
                } else {
                    chart
                        .draw_series(LineSeries::new(run, style))
                        .map_err(|e| derr(&e))?;
                }
            }
            // The legend entry: an empty series carrying the label.
            let ann = chart
                .draw_series(LineSeries::new(std::iter::empty::<(f64, f64)>(), style))
                .map_err(|e| derr(&e))?;
            if !s.label.is_empty() {
                let (c, wdt) = (s.color, s.width);
                ann.label(s.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(wdt + 1))
                });
                labelled = true;
            }
        }
        if labelled {
            let pos = match panel.legend {
                LegendPos::UpperRight => SeriesLabelPosition::UpperRight,
                LegendPos::UpperLeft => SeriesLabelPosition::UpperLeft,
                LegendPos::LowerRight => SeriesLabelPosition::LowerRight,
                LegendPos::LowerLeft => SeriesLabelPosition::LowerLeft,
            };
            chart
                .configure_series_labels()
                .position(pos)
                .label_font(("sans-serif", 15))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .draw()
                .map_err(|e| derr(&e))?;
        }
    }
    root.present().map_err(|e| derr(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimate_keeps_extremes_and_order() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| {
                let x = i as f64 * 1e-3;
                (x, (x * 7.0).sin() + if i == 4321 { 5.0 } else { 0.0 })
            })
            .collect();
        let d = decimate(&pts, 500);
        assert!(d.len() <= 502, "{} points", d.len());
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "x not increasing");
        let max = |v: &[(f64, f64)]| v.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let min = |v: &[(f64, f64)]| v.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        assert_eq!(max(&d), max(&pts), "the spike was lost");
        assert_eq!(min(&d), min(&pts), "the minimum was lost");
    }

    #[test]
    fn decimate_drops_non_finite() {
        let d = decimate(&[(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)], 100);
        assert_eq!(d, vec![(0.0, 1.0), (2.0, 3.0)]);
    }

    #[test]
    fn runs_outside_the_range_are_cut() {
        let pts = [(0.0, 0.0), (1.0, 5.0), (2.0, 0.5), (3.0, 0.2), (4.0, -9.0)];
        let r = inside_runs(&pts, (0.0, 4.0), (-1.0, 1.0));
        assert_eq!(r, vec![vec![(0.0, 0.0)], vec![(2.0, 0.5), (3.0, 0.2)]]);
    }

    #[test]
    fn equal_aspect_gives_equal_scale() {
        let (x, y) = equalize((0.0, 1.0), (0.0, 0.1), 400.0, 200.0);
        let sx = (x.1 - x.0) / 400.0;
        let sy = (y.1 - y.0) / 200.0;
        assert!((sx - sy).abs() < 1e-12);
        assert!(x.1 - x.0 >= 1.0 && y.1 - y.0 >= 0.1);
    }

    #[test]
    fn ticks_are_short_and_exact_at_zero() {
        assert_eq!(tick(-2.2e-16, 1.0), "0");
        assert_eq!(tick(0.30000000000000004, 1.0), "0.3");
        assert_eq!(tick(0.0005, 0.005), "0.0005");
        assert_eq!(tick(12.0, 12.0), "12");
        assert_eq!(tick(-0.0015, 0.005), "-0.0015");
    }

    #[test]
    fn empty_panel_is_an_error() {
        let dir = tempfile::tempdir().expect("tempdir");
        let fig = Figure {
            title: String::new(),
            width: 200,
            height: 200,
            rows: 1,
            cols: 1,
            panels: vec![Panel {
                title: "nothing".into(),
                ..Default::default()
            }],
        };
        let err = render(&fig, &dir.path().join("x.png")).expect_err("empty panel drawn");
        assert!(err.to_string().contains("nothing"));
    }

    #[test]
    fn renders_a_png() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("p.png");
        let t: Vec<f64> = (0..2000).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|t| t.sin()).collect();
        let fig = Figure {
            title: "t".into(),
            width: 400,
            height: 300,
            rows: 1,
            cols: 1,
            panels: vec![Panel {
                title: "sine".into(),
                x_label: "t [s]".into(),
                y_label: "y [rad]".into(),
                series: vec![Series::line("y", palette::TSM, Series::xy(&t, &y))],
                markers: vec![Marker::HLine {
                    y: 0.5,
                    label: "bound".into(),
                    color: palette::BOUND,
                }],
                ..Default::default()
            }],
        };
        render(&fig, &path).expect("render");
        let bytes = std::fs::read(&path).expect("read png");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert!(bytes.len() > 2000);
    }
}
