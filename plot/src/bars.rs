//! Grouped horizontal bars: the behaviour suite's chart, one row per behaviour and one bar per
//! policy in each of two panels (collision rate, clean reach rate).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::{FONT, PALETTE, PlotError, draw_err, register_font};

/// One policy's values in every row, in row order.
pub struct Bars {
    /// The policy, for the legend.
    pub label: String,
    /// Collision rate per row, in [0, 1].
    pub collision: Vec<f64>,
    /// Clean reach rate per row, in [0, 1].
    pub clean_reach: Vec<f64>,
}

/// Draws `policies` over `rows` (the behaviours) into `path`.
pub fn suite(
    title: &str,
    rows: &[String],
    policies: &[Bars],
    path: &Path,
) -> Result<PathBuf, PlotError> {
    for p in policies {
        let values = p.collision.iter().chain(&p.clean_reach);
        if p.collision.len() != rows.len() || p.clean_reach.len() != rows.len() {
            return Err(PlotError::Data {
                path: path.display().to_string(),
                message: format!(
                    "{}: {} rows of values for {} behaviours",
                    p.label,
                    p.collision.len(),
                    rows.len()
                ),
            });
        }
        if let Some(v) = values.into_iter().find(|v| !(0.0..=1.0).contains(*v)) {
            return Err(PlotError::Data {
                path: path.display().to_string(),
                message: format!("{}: a rate of {v}, outside [0, 1]", p.label),
            });
        }
    }
    register_font();
    let height = 160 + 34 * (rows.len() * policies.len().max(1)) as u32;
    let root = BitMapBackend::new(path, (1400, height.max(500))).into_drawing_area();
    let e = draw_err(path);
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let root = root.titled(title, (FONT, 28)).map_err(|x| e(x.to_string()))?;
    let (left, right) = root.split_horizontally(760);
    panel(&left, "collision rate (lower is better)", rows, policies, |p| &p.collision, true)
        .map_err(&e)?;
    panel(&right, "clean reach rate (higher is better)", rows, policies, |p| &p.clean_reach, false)
        .map_err(&e)?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(path.to_path_buf())
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    rows: &[String],
    policies: &[Bars],
    values: impl Fn(&Bars) -> &Vec<f64>,
    names: bool,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let n = policies.len().max(1);
    // Two y units a bar, counted from the top: a behaviour's name stands at its group's
    // middle, an integer whether the group holds an odd or an even number of bars.
    let units = 2 * rows.len() * n;
    // Below the last group, a band of its own for the legend, which would otherwise cover
    // the last bars (one legend line, about 1.6 bar units, per policy).
    let band = (1.6 * n as f64 + 1.0).ceil();
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 22))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(if names { 170 } else { 10 })
        .build_cartesian_2d(0.0..1.0f64, -band..units as f64)
        .map_err(|x| x.to_string())?;
    let label = |y: &f64| {
        let from_top = units as i64 - y.round() as i64;
        let group = 2 * n as i64;
        let named = names && *y >= 0.0 && (y - y.round()).abs() < 1e-6 && from_top >= n as i64;
        if named && (from_top - n as i64) % group == 0 {
            rows.get(((from_top - n as i64) / group) as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_y_mesh()
        .light_line_style(WHITE)
        .y_labels(units + 1 + band as usize)
        .y_label_formatter(&label)
        .x_label_formatter(&|x| format!("{x:.1}"))
        .label_style((FONT, 17))
        .draw()
        .map_err(|x| x.to_string())?;
    for (k, p) in policies.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        let bars = values(p).iter().enumerate().map(|(r, &v)| {
            let top = (units - 2 * (r * n + k)) as f64;
            Rectangle::new([(0.0, top - 1.7), (v.max(0.004), top - 0.3)], colour.filled())
        });
        chart
            .draw_series(bars)
            .map_err(|x| x.to_string())?
            .label(p.label.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], colour.filled()));
    }
    for r in 1..rows.len() {
        let y = (units - 2 * r * n) as f64;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, y), (1.0, y)],
                BLACK.mix(0.25),
            )))
            .map_err(|x| x.to_string())?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, 17))
        .draw()
        .map_err(|x| x.to_string())?;
    Ok(())
}
