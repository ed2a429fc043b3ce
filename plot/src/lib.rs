//! PNG charts of colav's files (docs/design.md §6): a run's training (episode return and TD loss,
//! raw and smoothed: the paper's Fig. 3, top), its evaluation curve (reach and collision rate
//! against training episodes), several runs' curves with their mean and spread over seeds
//! (Fig. 4), and one episode of a trace (tip-target distance and clearance: Fig. 3 bottom,
//! Fig. 5), the scaling and peers experiments' results, and an episode as an animated GIF of
//! the arm ([`episode`]). Text is drawn with a bundled font (DejaVu Sans), never one looked up
//! on the system.

pub mod bars;
pub mod data;
pub mod episode;

use std::path::{Path, PathBuf};

use plotters::prelude::*;

pub use data::{Curve, Table};

/// Why a chart could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// A file could not be read.
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A file does not hold what the chart needs.
    #[error("{path}: {message}")]
    Data {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// Drawing or writing the PNG failed.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The PNG.
        path: String,
        /// What failed.
        message: String,
    },
}

/// Width and height of every chart, pixels.
pub const SIZE: (u32, u32) = (1200, 900);
const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let bytes = include_bytes!("../fonts/DejaVuSans.ttf");
        plotters::style::register_font(FONT, FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("the bundled font loads"));
    });
}

fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |message| PlotError::Draw { path: path.display().to_string(), message }
}

/// Colours of the series, in order (Okabe-Ito: distinguishable with colour blindness).
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// One series of a panel.
struct Series<'a> {
    label: String,
    points: &'a [(f64, f64)],
    colour: RGBColor,
    width: u32,
    /// Transparency of the line (1 opaque).
    alpha: f64,
    /// A band around the line (low, high) per point.
    band: Option<&'a [(f64, f64, f64)]>,
    /// A dot at each point too (a series of one point shows nothing else).
    dots: bool,
    /// How those dots are drawn.
    dot: Dot,
}

/// A dot's radius in pixels and whether it is filled (a ring otherwise): the peers chart tells
/// the CPUs its trainings ran on apart by it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Dot(i32, bool);

/// The dots of the first, second... CPU of the peers chart.
const DOTS: [Dot; 4] = [Dot(6, true), Dot(7, false), Dot(3, true), Dot(10, false)];

impl Dot {
    fn at<C>(self, centre: C, colour: RGBAColor) -> Circle<C, i32> {
        let style = if self.1 { colour.filled() } else { colour.stroke_width(2) };
        Circle::new(centre, self.0, style)
    }
}

impl<'a> Series<'a> {
    /// A line of `points` in `colour`.
    fn line(label: impl Into<String>, points: &'a [(f64, f64)], colour: RGBColor) -> Self {
        let (width, alpha, band, dots, dot) = (3, 1.0, None, false, DOTS[0]);
        Self { label: label.into(), points, colour, width, alpha, band, dots, dot }
    }

    /// The same, thin and faint: raw values under their smoothed line.
    fn faint(label: impl Into<String>, points: &'a [(f64, f64)], colour: RGBColor) -> Self {
        Self { width: 1, alpha: 0.35, ..Self::line(label, points, colour) }
    }
}

/// A file's or directory's name, for titles.
fn name_of(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// What a panel's x values are.
#[derive(Clone, Copy, PartialEq)]
enum XScale {
    /// The values themselves.
    Linear,
    /// log2 of what is shown (labelled 1, 2, 4, ...).
    Log2,
    /// log10 of what is shown (labelled with the values to two significant digits).
    Log10,
}

/// One chart panel.
struct Panel<'a> {
    title: String,
    x_label: &'a str,
    y_label: &'a str,
    y_range: Option<(f64, f64)>,
    /// The values are log10 of what is shown: the axis is labelled with the values themselves.
    log_y: bool,
    x_scale: XScale,
    /// The x axis's span [default: the points' own].
    x_range: Option<(f64, f64)>,
    series: Vec<Series<'a>>,
    /// Horizontal reference lines with their labels.
    marks: Vec<(f64, String)>,
    /// Where the legend goes: where the curves leave room.
    legend: SeriesLabelPosition,
}

/// Bounds of all points (and bands) of a panel, with a margin.
fn bounds(p: &Panel<'_>) -> ((f64, f64), (f64, f64)) {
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

fn draw_panel<DB: DrawingBackend>(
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
fn tick(v: f64, span: f64, log: bool) -> String {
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
fn two_digits(x: f64) -> String {
    let e = x.abs().log10().floor() as i32 - 1;
    let r = (x / 10f64.powi(e)).round() * 10f64.powi(e);
    format!("{r:.0$}", (-e).max(0) as usize)
}

/// Draws panels stacked top to bottom into `path`.
fn chart(path: &Path, panels: &[Panel<'_>]) -> Result<(), PlotError> {
    grid(path, panels, 1)
}

/// Draws panels into `path` in rows of `columns`, left to right, then top to bottom.
fn grid(path: &Path, panels: &[Panel<'_>], columns: usize) -> Result<(), PlotError> {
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

/// A moving average over `window` points, centred where it can be.
pub fn smooth(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let (n, h) = (points.len(), window.max(1) / 2);
    (0..n)
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(h), (i + h + 1).min(n));
            let mean = points[lo..hi].iter().map(|p| p.1).sum::<f64>() / (hi - lo) as f64;
            (points[i].0, mean)
        })
        .collect()
}

fn window_for(n: usize) -> usize {
    (n / 25).clamp(5, 51)
}

/// `training.png` of a run: episode return and mean loss per episode, raw and smoothed.
pub fn training(run: &Path, out: &Path) -> Result<PathBuf, PlotError> {
    let m = data::Metrics::read(&run.join(colav_run::METRICS))?;
    let returns = m.returns();
    let loss = m.loss_by_episode();
    let name = name_of(run);
    let log_loss = !loss.is_empty() && loss.iter().all(|p| p.1 > 0.0);
    let loss: Vec<(f64, f64)> =
        if log_loss { loss.iter().map(|&(x, y)| (x, y.log10())).collect() } else { loss };
    let w = window_for(returns.len());
    let (ret_s, loss_s) = (smooth(&returns, w), smooth(&loss, window_for(loss.len())));
    let panels = [
        Panel {
            title: format!("{name}: episode return"),
            x_label: "training episode (in the order finished)",
            y_label: "return (sum of unscaled rewards)",
            y_range: None,
            log_y: false,
            x_scale: XScale::Linear,
            x_range: None,
            series: vec![
                Series::faint("per episode", &returns, PALETTE[0]),
                Series::line(format!("moving mean of {w}"), &ret_s, PALETTE[0]),
            ],
            marks: vec![],
            legend: SeriesLabelPosition::LowerRight,
        },
        Panel {
            title: format!("{name}: loss"),
            x_label: "training episode",
            // The learner's loss is the TD loss plus the mu penalty and the cloning term when
            // those are on (naf.mu_penalty, naf.bc_weight).
            y_label: if log_loss {
                "mean loss: TD + penalties (log scale)"
            } else {
                "mean loss: TD + penalties"
            },
            y_range: None,
            log_y: log_loss,
            x_scale: XScale::Linear,
            x_range: None,
            series: vec![
                Series::faint("per episode", &loss, PALETTE[1]),
                Series::line("moving mean", &loss_s, PALETTE[1]),
            ],
            marks: vec![],
            legend: SeriesLabelPosition::UpperRight,
        },
    ];
    let path = out.join(colav_run::TRAINING_PLOT);
    chart(&path, &panels)?;
    Ok(path)
}

/// `eval_curve.png` of a run that has an evaluation curve: reach and collision rate of the
/// greedy policy against training episodes.
pub fn eval_curve(run: &Path, out: &Path) -> Result<PathBuf, PlotError> {
    let c = Curve::read(&run.join(colav_run::EVAL_CURVE))?;
    let name = name_of(run);
    let (reach, coll) = (c.column("reach_rate")?, c.column("collision_rate")?);
    let panels = [Panel {
        title: format!("{name}: the greedy policy during training (learning curve)"),
        x_label: "training episode",
        y_label: "share of evaluation episodes",
        y_range: Some((-0.02, 1.02)),
        log_y: false,
        x_scale: XScale::Linear,
        x_range: None,
        series: vec![
            Series::line("reach rate (tip within the radius at the end)", &reach, PALETTE[2]),
            Series::line("collision rate", &coll, PALETTE[1]),
        ],
        marks: vec![],
        legend: SeriesLabelPosition::MiddleRight,
    }];
    let path = out.join(colav_run::EVAL_CURVE_PLOT);
    chart(&path, &panels)?;
    Ok(path)
}

/// The plots a run gets at the end of training: `training.png`, and `eval_curve.png` when it
/// has an evaluation curve.
pub fn run_plots(run: &Path, out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let mut made = vec![training(run, out)?];
    if run.join(colav_run::EVAL_CURVE).exists() {
        made.push(eval_curve(run, out)?);
    }
    Ok(made)
}

/// The condition a run belongs to: its directory name without a trailing seed (`-s<digits>`).
pub fn label_of(run: &Path) -> String {
    let name = name_of(run);
    match name.rsplit_once("-s") {
        Some((head, seed)) if !seed.is_empty() && seed.bytes().all(|b| b.is_ascii_digit()) => {
            head.to_string()
        }
        _ => name,
    }
}

/// Runs grouped by [`label_of`], in the order first seen.
pub fn group(runs: &[PathBuf]) -> Vec<(String, Vec<PathBuf>)> {
    let mut groups: Vec<(String, Vec<PathBuf>)> = Vec::new();
    for r in runs {
        let l = label_of(r);
        match groups.iter_mut().find(|g| g.0 == l) {
            Some(g) => g.1.push(r.clone()),
            None => groups.push((l, vec![r.clone()])),
        }
    }
    groups
}

/// Mean and (min, max) over runs of a column at the episodes all runs share.
fn spread(curves: &[Curve], column: &str) -> Result<MeanAndBand, PlotError> {
    let cols: Vec<Vec<(f64, f64)>> =
        curves.iter().map(|c| c.column(column)).collect::<Result<_, _>>()?;
    let xs: Vec<f64> = cols[0]
        .iter()
        .map(|p| p.0)
        .filter(|x| cols.iter().all(|c| c.iter().any(|p| p.0 == *x)))
        .collect();
    let at =
        |c: &[(f64, f64)], x: f64| c.iter().find(|p| p.0 == x).map(|p| p.1).unwrap_or(f64::NAN);
    let (mut mean, mut band) = (Vec::new(), Vec::new());
    for x in xs {
        let v: Vec<f64> = cols.iter().map(|c| at(c, x)).collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let (lo, hi) =
            v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| (a.min(y), b.max(y)));
        mean.push((x, m));
        band.push((x, lo, hi));
    }
    Ok((mean, band))
}

/// A mean per episode and the (low, high) band around it.
type MeanAndBand = (Vec<(f64, f64)>, Vec<(f64, f64, f64)>);
/// A group's name with its mean over seeds and their spread.
type Spread = (String, MeanAndBand);

fn band_series(v: &[Spread], labelled: bool) -> Vec<Series<'_>> {
    v.iter()
        .enumerate()
        .map(|(i, (name, (mean, band)))| Series {
            band: Some(band),
            ..Series::line(
                if labelled { name.as_str() } else { "" },
                mean,
                PALETTE[i % PALETTE.len()],
            )
        })
        .collect()
}

/// `path`: the evaluation curves of groups of runs, each group's mean over its seeds as a line
/// and its range (min to max) as a band; reach rate above, collision rate below.
pub fn compare(groups: &[(String, Vec<PathBuf>)], path: &Path) -> Result<PathBuf, PlotError> {
    let mut reach = Vec::new();
    let mut coll = Vec::new();
    for (label, runs) in groups {
        let curves: Vec<Curve> = runs
            .iter()
            .map(|r| Curve::read(&r.join(colav_run::EVAL_CURVE)))
            .collect::<Result<_, _>>()?;
        let name =
            format!("{label} ({} seed{})", runs.len(), if runs.len() == 1 { "" } else { "s" });
        reach.push((name.clone(), spread(&curves, "reach_rate")?));
        coll.push((name, spread(&curves, "collision_rate")?));
    }
    let panels = [
        Panel {
            title: if groups.iter().all(|g| g.1.len() == 1) {
                "reach rate of the greedy policy during training (colours: see below)".into()
            } else {
                "reach rate: mean over seeds, band from lowest to highest (colours: see below)"
                    .into()
            },
            x_label: "training episode",
            y_label: "reach rate",
            y_range: Some((-0.02, 1.02)),
            log_y: false,
            x_scale: XScale::Linear,
            x_range: None,
            series: band_series(&reach, false),
            marks: vec![],
            legend: SeriesLabelPosition::UpperRight,
        },
        Panel {
            title: "collision rate".into(),
            x_label: "training episode",
            y_label: "collision rate",
            y_range: Some((-0.02, 1.02)),
            log_y: false,
            x_scale: XScale::Linear,
            x_range: None,
            series: band_series(&coll, true),
            marks: vec![],
            legend: SeriesLabelPosition::UpperRight,
        },
    ];
    chart(path, &panels)?;
    Ok(path.to_path_buf())
}

/// `path`: one episode of a trace: the tip-target distance and the arm's clearance from the
/// obstacle's surface over its steps, with the reach radius and contact marked.
pub fn trace(
    file: &Path,
    episode: Option<u64>,
    reach_radius: f64,
    path: &Path,
) -> Result<PathBuf, PlotError> {
    let t = Table::read_numbers(file, &[])?;
    let (k, rows) = t.episode_rows(episode)?;
    let (step, d_t, d_o) = (t.column("step")?, t.column("d_target")?, t.column("d_obstacle")?);
    let pts = |v: &[f64]| -> Vec<(f64, f64)> {
        rows.iter().map(|&i| (step[i], v[i])).filter(|p| p.1.is_finite()).collect()
    };
    let (dist, clear) = (pts(&d_t), pts(&d_o));
    let name = name_of(file);
    let panels = [
        Panel {
            title: format!("{name}, episode {k}: tip-target distance"),
            x_label: "control step",
            y_label: "distance (m)",
            y_range: None,
            log_y: false,
            x_scale: XScale::Linear,
            x_range: None,
            series: vec![Series::line("|tip - target|", &dist, PALETTE[0])],
            marks: vec![(reach_radius, format!("reach radius {:.0} mm", reach_radius * 1000.0))],
            legend: SeriesLabelPosition::UpperRight,
        },
        Panel {
            title: "clearance between the arm and the obstacle's surface".into(),
            x_label: "control step",
            y_label: "clearance (m)",
            y_range: None,
            log_y: false,
            x_scale: XScale::Linear,
            x_range: None,
            series: vec![Series::line("min over the arm's links", &clear, PALETTE[1])],
            marks: vec![(0.0, "contact".into())],
            legend: SeriesLabelPosition::UpperRight,
        },
    ];
    chart(path, &panels)?;
    Ok(path.to_path_buf())
}

/// One line of the scaling chart: its label, points, colour index, and whether it is the
/// remote actors' row.
type Line = (String, Vec<(f64, f64)>, usize, bool);

/// `path`: the scaling experiment (`scripts/scaling.sh`'s CSV) in three panels against the
/// number of actors: environment steps/s, learner updates/s, and the hours the paper's 234,000
/// transitions take; one line per step cost over shared memory, a dot per row of remote actors.
pub fn scaling(csv: &Path, path: &Path) -> Result<PathBuf, PlotError> {
    let t = Table::read(csv)?;
    let (cost, actors) = (t.column("step_cost_ms")?, t.column("actors")?);
    let columns = ["env_steps_per_s", "updates_per_s", "hours_to_234k"];
    let values = columns.iter().map(|c| t.column(c)).collect::<Result<Vec<_>, _>>()?;
    let mut costs: Vec<f64> = cost.clone();
    costs.sort_by(|a, b| b.total_cmp(a));
    costs.dedup();
    let kinds = t.kinds();
    // Per panel, per (step cost, transport): the points, x as log2 of the actors.
    let series_of = |v: &[f64], transport: &str, c: f64| -> Vec<(f64, f64)> {
        (0..t.len())
            .filter(|&i| kinds[i] == transport && cost[i] == c && v[i] > 0.0 && v[i].is_finite())
            .map(|i| (actors[i].log2(), v[i].log10()))
            .collect()
    };
    let points: Vec<Vec<Line>> = values
        .iter()
        .map(|v| {
            let mut all = Vec::new();
            for (k, &c) in costs.iter().enumerate() {
                all.push((format!("{c} ms a step"), series_of(v, "shm", c), k, false));
                let remote = series_of(v, "zenoh", c);
                if !remote.is_empty() {
                    all.push((format!("{c} ms, remote actors (Zenoh)"), remote, k, true));
                }
            }
            all
        })
        .collect();
    let titles = [
        "environment steps per second",
        "learner updates per second",
        "hours to the paper's 234,000 transitions",
    ];
    let y_labels = ["steps/s", "updates/s", "hours"];
    let legends = [
        SeriesLabelPosition::MiddleLeft,
        SeriesLabelPosition::MiddleLeft,
        SeriesLabelPosition::UpperRight,
    ];
    let panels: Vec<Panel<'_>> = points
        .iter()
        .enumerate()
        .map(|(p, list)| Panel {
            title: titles[p].into(),
            x_label: "actors",
            y_label: y_labels[p],
            y_range: None,
            log_y: true,
            x_scale: XScale::Log2,
            x_range: None,
            series: list
                .iter()
                .map(|(label, pts, k, remote)| {
                    let line = Series::line(label.as_str(), pts, PALETTE[k % PALETTE.len()]);
                    if *remote {
                        Series { width: 0, dots: true, colour: PALETTE[6], ..line }
                    } else {
                        Series { dots: true, ..line }
                    }
                })
                .collect(),
            marks: Vec::new(),
            legend: legends[p].clone(),
        })
        .collect();
    chart(path, &panels)?;
    Ok(path.to_path_buf())
}

/// `path`: the peers experiment (`research/scripts/peers.sh`'s peers.csv), one column per setting: the
/// reach rate (above) and the collision rate (below) on the 100 evaluation episodes of every
/// training, one dot per seed, against its wall-clock training time on a log scale, one colour
/// per agent, with the goal of settings i-iv (reach 0.95, no collision) marked.
pub fn peers(csv: &Path, path: &Path) -> Result<PathBuf, PlotError> {
    let t = Table::read(csv)?;
    if t.is_empty() {
        let message = "no training in it yet".into();
        return Err(PlotError::Data { path: csv.display().to_string(), message });
    }
    let setting = t.text("setting")?;
    // Seconds from different CPUs do not compare: each CPU has its own dots (a CSV from before
    // peers.sh recorded the CPU is one CPU).
    let cpu = t.text("cpu").unwrap_or_else(|_| vec![String::new(); t.len()]);
    let x: Vec<f64> = t.column("train_seconds")?.iter().map(|s| s.log10()).collect();
    let rates = [t.column("reach_rate")?, t.column("collision_rate")?];
    let (agents, settings, cpus) = (first_seen(t.kinds()), first_seen(&setting), first_seen(&cpu));
    let points = |v: &[f64], s: &str, a: &str, c: &str| -> Vec<(f64, f64)> {
        (0..t.len())
            .filter(|&i| setting[i] == s && t.kinds()[i] == a && cpu[i] == c)
            .map(|i| (x[i], v[i]))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect()
    };
    // points[row * settings + column][agent][cpu]: the reach row, then the collision row.
    let points: Vec<PanelDots> = rates
        .iter()
        .flat_map(|v| {
            settings.iter().map(|s| {
                agents.iter().map(|a| cpus.iter().map(|c| points(v, s, a, c)).collect()).collect()
            })
        })
        .collect();
    let (lo, hi) = x
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
    // Whole decades, so that 100 and 10,000 s are labelled where the points come near them.
    let x_range = Some((lo.floor().min(lo - 0.15), hi.ceil().max(hi + 0.15)));
    let top = rates[1].iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max);
    let panels: Vec<Panel<'_>> = points
        .iter()
        .enumerate()
        .map(|(k, by_agent)| {
            let (reach, s) = (k < settings.len(), &settings[k % settings.len()]);
            Panel {
                title: if reach {
                    format!("setting {s}: reach rate (100 evaluation episodes)")
                } else {
                    format!("setting {s}: collision rate")
                },
                x_label: "training wall clock, s (log scale)",
                y_label: if reach { "reach rate" } else { "collision rate" },
                y_range: Some(if reach { (-0.02, 1.05) } else { (-0.01, (top * 1.2).max(0.05)) }),
                log_y: false,
                x_scale: XScale::Log10,
                x_range,
                series: peers_series(by_agent, &agents, &cpus, reach),
                marks: vec![if reach {
                    (0.95, "goal: reach 0.95".into())
                } else {
                    (0.0, "goal: no collision".into())
                }],
                legend: if reach {
                    SeriesLabelPosition::LowerLeft
                } else {
                    SeriesLabelPosition::UpperLeft
                },
            }
        })
        .collect();
    grid(path, &panels, settings.len())?;
    Ok(path.to_path_buf())
}

/// One panel's dots of the peers chart, `[agent][cpu]`.
type PanelDots = Vec<Vec<Vec<(f64, f64)>>>;

/// One panel's dots of the peers chart, `points[agent][cpu]`: a colour per agent, a dot per CPU.
/// The legend, from points-less series, names the agents in the collision row (where they
/// have trained) and, where the chart has several CPUs, this panel's CPUs in the reach row.
fn peers_series<'a>(
    points: &'a [Vec<Vec<(f64, f64)>>],
    agents: &[String],
    cpus: &[String],
    reach: bool,
) -> Vec<Series<'a>> {
    let colour = |a: usize| PALETTE[a % PALETTE.len()];
    let dots = |label: &str, pts: &'a [(f64, f64)], colour, c: usize| Series {
        width: 0,
        dots: true,
        dot: DOTS[c % DOTS.len()],
        ..Series::line(label, pts, colour)
    };
    let mut series = Vec::new();
    for (a, by_cpu) in points.iter().enumerate() {
        series.extend(by_cpu.iter().enumerate().map(|(c, pts)| dots("", pts, colour(a), c)));
        if !reach && by_cpu.iter().any(|p| !p.is_empty()) {
            series.push(dots(&agents[a], &[], colour(a), 0));
        }
    }
    if reach && cpus.len() > 1 {
        let grey = RGBColor(110, 110, 110);
        let here = |c: usize| points.iter().any(|by_cpu| !by_cpu[c].is_empty());
        let named = cpus.iter().enumerate().filter(|&(c, _)| here(c));
        series.extend(named.map(|(c, name)| dots(name, &[], grey, c)));
    }
    series
}

/// The distinct values of `v`, in the order they first appear.
fn first_seen(v: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for s in v {
        if !out.contains(s) {
            out.push(s.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peers_dots_tell_cpus_apart_and_the_legend_names_them() {
        let p = |x: f64| vec![(x, 0.5)];
        // Two agents, two CPUs: the second agent has run on the second CPU alone.
        let points = vec![vec![p(2.0), p(2.1)], vec![vec![], p(3.5)]];
        let (agents, cpus) = (["NAF".to_string(), "SAC".into()], ["A".to_string(), "B".into()]);
        let collision = peers_series(&points, &agents, &cpus, false);
        let drawn: Vec<(Dot, usize)> = collision
            .iter()
            .filter(|s| s.label.is_empty())
            .map(|s| (s.dot, s.points.len()))
            .collect();
        assert_eq!(drawn, [(DOTS[0], 1), (DOTS[1], 1), (DOTS[0], 0), (DOTS[1], 1)]);
        assert_ne!(DOTS[0], DOTS[1]);
        let labels = |v: &[Series<'_>]| -> Vec<String> {
            v.iter().filter(|s| !s.label.is_empty()).map(|s| s.label.clone()).collect()
        };
        assert_eq!(labels(&collision), ["NAF", "SAC"]);
        assert_eq!(labels(&peers_series(&points, &agents, &cpus, true)), ["A", "B"]);
        // A panel where only the second CPU's trainings are names that CPU alone, and a chart
        // of one CPU names none.
        let second_only = vec![vec![vec![], p(2.0)], vec![vec![], vec![]]];
        assert_eq!(labels(&peers_series(&second_only, &agents, &cpus, true)), ["B"]);
        let one_cpu = vec![vec![p(2.0)], vec![p(3.0)]];
        assert!(labels(&peers_series(&one_cpu, &agents, &cpus[..1], true)).is_empty());
    }
}
