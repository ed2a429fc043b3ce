//! PNG charts of colav's files (docs/design.md §6): a run's training (episode return and TD loss,
//! raw and smoothed: the paper's Fig. 3, top), its evaluation curve (reach and collision rate
//! against training episodes), several runs' curves with their mean and spread over seeds
//! (Fig. 4), and one episode of a trace (tip-target distance and clearance: Fig. 3 bottom,
//! Fig. 5), the scaling experiment's results, and an episode as an animated GIF of
//! the arm ([`episode`]). Text is drawn with a bundled font (DejaVu Sans), never one looked up
//! on the system.

pub mod bars;
pub mod chart;
pub mod data;
pub mod episode;

use std::path::{Path, PathBuf};

use plotters::prelude::*;

pub use data::{Curve, Table};

use chart::{PALETTE, Panel, Series, XScale, chart};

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

/// A file's or directory's name, for titles.
fn name_of(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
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
    let path = out.join(colav_run::EVAL_CURVE_PLOT);
    if reach.iter().all(|p| p.1.is_nan()) {
        // A task without a target or an obstacle (Pendulum): its curve is the return.
        let ret = c.column("mean_return")?;
        let panels = [Panel {
            title: format!("{name}: the greedy policy during training (learning curve)"),
            x_label: "training episode",
            y_label: "mean return of the evaluation episodes",
            y_range: None,
            log_y: false,
            x_scale: XScale::Linear,
            x_range: None,
            series: vec![Series::line("mean return", &ret, PALETTE[0])],
            marks: vec![],
            legend: SeriesLabelPosition::LowerRight,
        }];
        chart(&path, &panels)?;
        return Ok(path);
    }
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
