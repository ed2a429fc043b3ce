//! The charts' primitives: panels of line, band and dot series with reference marks, drawn
//! alone or in a grid into a PNG. Every chart of this crate is made of them, and so are the
//! research experiments' own charts (`research/`).

use std::path::Path;

use plotters::prelude::*;
pub use plotters::prelude::{RGBColor, SeriesLabelPosition};

use crate::{FONT, PlotError, SIZE, draw_err, register_font};

/// Colours of the series, in order (Okabe-Ito: distinguishable with colour blindness).
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// One series of a panel.
pub struct Series<'a> {
    pub label: String,
    pub points: &'a [(f64, f64)],
    pub colour: RGBColor,
    pub width: u32,
    /// Transparency of the line (1 opaque).
    pub alpha: f64,
    /// A band around the line (low, high) per point.
    pub band: Option<&'a [(f64, f64, f64)]>,
    /// A dot at each point too (a series of one point shows nothing else).
    pub dots: bool,
    /// How those dots are drawn.
    pub dot: Dot,
}

/// A dot's radius in pixels and whether it is filled (a ring otherwise): the peers chart tells
/// the CPUs its trainings ran on apart by it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dot(pub i32, pub bool);

/// The dots of the first, second... CPU of the peers chart.
pub const DOTS: [Dot; 4] = [Dot(6, true), Dot(7, false), Dot(3, true), Dot(10, false)];

impl Dot {
    pub fn at<C>(self, centre: C, colour: RGBAColor) -> Circle<C, i32> {
        let style = if self.1 { colour.filled() } else { colour.stroke_width(2) };
        Circle::new(centre, self.0, style)
    }
}

impl<'a> Series<'a> {
    /// A line of `points` in `colour`.
    pub fn line(label: impl Into<String>, points: &'a [(f64, f64)], colour: RGBColor) -> Self {
        let (width, alpha, band, dots, dot) = (3, 1.0, None, false, DOTS[0]);
        Self { label: label.into(), points, colour, width, alpha, band, dots, dot }
    }

    /// The same, thin and faint: raw values under their smoothed line.
    pub fn faint(label: impl Into<String>, points: &'a [(f64, f64)], colour: RGBColor) -> Self {
        Self { width: 1, alpha: 0.35, ..Self::line(label, points, colour) }
    }
}

/// What a panel's x values are.
#[derive(Clone, Copy, PartialEq)]
pub enum XScale {
    /// The values themselves.
    Linear,
    /// log2 of what is shown (labelled 1, 2, 4, ...).
    Log2,
    /// log10 of what is shown (labelled with the values to two significant digits).
    Log10,
}

/// One chart panel.
pub struct Panel<'a> {
    pub title: String,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub y_range: Option<(f64, f64)>,
    /// The values are log10 of what is shown: the axis is labelled with the values themselves.
    pub log_y: bool,
    pub x_scale: XScale,
    /// The x axis's span [default: the points' own].
    pub x_range: Option<(f64, f64)>,
    pub series: Vec<Series<'a>>,
    /// Horizontal reference lines with their labels.
    pub marks: Vec<(f64, String)>,
    /// Where the legend goes: where the curves leave room.
    pub legend: SeriesLabelPosition,
}

/// Bounds of all points (and bands) of a panel, with a margin.
pub fn bounds(p: &Panel<'_>) -> ((f64, f64), (f64, f64)) {
    let pts = p.series.iter().flat_map(|s| {
        let band = s.band.unwrap_or(&[]).iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]);
        s.points.iter().copied().chain(band)
    });
    let pts: Vec<(f64, f64)> = pts.filter(|(x, y)| x.is_finite() && y.is_finite()).collect();
    let fold = |f: fn(&(f64, f64)) -> f64| {
        pts.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
    };
    let (mut x, mut y) = (fold(|p| p.0), fold(|p| p.1));
    for &(v, _) in &p.marks {
        (y.0, y.1) = (y.0.min(v), y.1.max(v));
    }
    if !x.0.is_finite() {
        (x, y) = ((0.0, 1.0), (0.0, 1.0));
    }
    if let Some(r) = p.x_range {
        x = r;
    }
    if x.1 <= x.0 {
        x.1 = x.0 + 1.0;
    }
    if let Some(r) = p.y_range {
        return (x, r);
    }
    if y.1 <= y.0 {
        (y.0, y.1) = (y.0 - 0.5 * y.0.abs().max(1e-3), y.1 + 0.5 * y.1.abs().max(1e-3));
    }
    let m = 0.05 * (y.1 - y.0);
    ((x.0, x.1), (y.0 - m, y.1 + m))
}

pub fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Panel<'_>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let ((x0, x1), (y0, y1)) = bounds(p);
    let mut b = ChartBuilder::on(area);
    b.caption(&p.title, (FONT, 26)).margin(16).x_label_area_size(52).y_label_area_size(96);
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    macro_rules! body {
        ($chart:ident) => {{
            let y_fmt = |v: &f64| tick(*v, y1 - y0, p.log_y);
            let x_fmt = |v: &f64| match p.x_scale {
                XScale::Linear => format!("{v:.0}"),
                XScale::Log2 => format!("{:.0}", 2f64.powf(*v)),
                XScale::Log10 => two_digits(10f64.powf(*v)),
            };
            let x_labels = match p.x_scale {
                XScale::Linear => 10,
                XScale::Log2 => (x1 - x0).round() as usize + 1,
                XScale::Log10 => 6,
            };
            $chart
                .configure_mesh()
                .x_desc(p.x_label)
                .y_desc(p.y_label)
                .x_label_formatter(&x_fmt)
                .x_labels(x_labels)
                .y_label_formatter(&y_fmt)
                .y_labels(10)
                .label_style((FONT, 18))
                .axis_desc_style((FONT, 20))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(e)?;
            for (v, label) in &p.marks {
                let style = ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(2);
                $chart
                    .draw_series(LineSeries::new([(x0, *v), (x1, *v)], style))
                    .map_err(e)?
                    .label(label.as_str())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], style));
            }
            for s in &p.series {
                let colour = s.colour.mix(s.alpha);
                if let Some(band) = s.band {
                    let upper = band.iter().map(|&(x, _, hi)| (x, hi));
                    let lower = band.iter().rev().map(|&(x, lo, _)| (x, lo));
                    let poly: Vec<(f64, f64)> = upper.chain(lower).collect();
                    $chart
                        .draw_series([Polygon::new(poly, s.colour.mix(0.18).filled())])
                        .map_err(e)?;
                }
                let style = ShapeStyle::from(&colour).stroke_width(s.width);
                // A line of width 0 is dots alone (plotters would still draw a hairline).
                if s.width > 0 {
                    let ann = $chart
                        .draw_series(LineSeries::new(s.points.iter().copied(), style))
                        .map_err(e)?;
                    if !s.label.is_empty() {
                        ann.label(s.label.as_str())
                            .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], style));
                    }
                }
                if s.dots {
                    let dot = s.dot;
                    let ann = $chart
                        .draw_series(s.points.iter().map(|&p| dot.at(p, colour)))
                        .map_err(e)?;
                    if s.width == 0 && !s.label.is_empty() {
                        ann.label(s.label.as_str())
                            .legend(move |(x, y)| dot.at((x + 12, y), colour));
                    }
                }
            }
            let labelled = !p.marks.is_empty() || p.series.iter().any(|s| !s.label.is_empty());
            if labelled {
                $chart
                    .configure_series_labels()
                    .position(p.legend.clone())
                    .label_font((FONT, 18))
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(180, 180, 180))
                    .draw()
                    .map_err(e)?;
            }
        }};
    }
    let mut chart = b.build_cartesian_2d(x0..x1, y0..y1).map_err(e)?;
    body!(chart);
    Ok(())
}

/// A tick label with as many decimals as the axis's span needs; on a log axis (values are
/// log10) the value itself, with at least two significant digits and no decimals from 10 up
/// (0.25, 2.5, 158): the scaling chart's ticks fall between round numbers.
pub fn tick(v: f64, span: f64, log: bool) -> String {
    if log {
        let x = 10f64.powf(v);
        let d = (1.0 - x.log10().floor()).max(0.0) as usize;
        return format!("{x:.d$}");
    }
    let decimals =
        if span >= 50.0 { 0 } else { (2.0 - span.log10().floor()).clamp(1.0, 6.0) as usize };
    format!("{v:.decimals$}")
}

/// `x` rounded to two significant digits (158 as 160, 0.0123 as 0.012).
pub fn two_digits(x: f64) -> String {
    let e = x.abs().log10().floor() as i32 - 1;
    let r = (x / 10f64.powi(e)).round() * 10f64.powi(e);
    format!("{r:.0$}", (-e).max(0) as usize)
}

/// Draws panels stacked top to bottom into `path`.
pub fn chart(path: &Path, panels: &[Panel<'_>]) -> Result<(), PlotError> {
    grid(path, panels, 1)
}

/// Draws panels into `path` in rows of `columns`, left to right, then top to bottom.
pub fn grid(path: &Path, panels: &[Panel<'_>], columns: usize) -> Result<(), PlotError> {
    register_font();
    let err = draw_err(path);
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let rows = panels.len().div_ceil(columns.max(1));
    for (area, p) in root.split_evenly((rows, columns.max(1))).iter().zip(panels) {
        draw_panel(area, p).map_err(&err)?;
    }
    root.present().map_err(|e| err(e.to_string()))
}
