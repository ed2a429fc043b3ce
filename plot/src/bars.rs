//! Grouped horizontal bars: the behaviour suite's chart, one row per behaviour and one bar per
//! policy in each of two panels (collision rate, clean reach rate). A collision bar is solid for
//! the contacts while the arm moved and pale for those at rest (a suite that does not tell them
//! apart, written before they were counted, is drawn solid).

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::{FONT, PALETTE, PlotError, draw_err, register_font};

/// One policy's values in every row, in row order.
pub struct Bars {
    /// The policy, for the legend.
    pub label: String,
    /// Collision rate per row, in [0, 1].
    pub collision: Vec<f64>,
    /// Of those, the share of episodes with a contact while the arm moved, per row; `None`
    /// where the suite does not tell (all drawn as moving).
    pub moving: Option<Vec<f64>>,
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
        let moving = p.moving.as_deref().unwrap_or(&[]);
        let values = p.collision.iter().chain(&p.clean_reach).chain(moving);
        let lengths =
            [Some(p.collision.len()), Some(p.clean_reach.len()), p.moving.as_ref().map(Vec::len)];
        if let Some(n) = lengths.into_iter().flatten().find(|n| *n != rows.len()) {
            return Err(PlotError::Data {
                path: path.display().to_string(),
                message: format!("{}: {n} rows of values for {} behaviours", p.label, rows.len()),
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
    let collision = "collision rate: solid while the arm moves, pale at rest (lower is better)";
    panel(&left, collision, rows, policies, |p| (&p.collision, p.moving.as_ref()), true)
        .map_err(&e)?;
    let reach = "clean reach rate (higher is better)";
    panel(&right, reach, rows, policies, |p| (&p.clean_reach, None), false).map_err(&e)?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(path.to_path_buf())
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    rows: &[String],
    policies: &[Bars],
    // Each bar's length and, where the bar is split, the length of its solid part.
    values: impl Fn(&Bars) -> (&Vec<f64>, Option<&Vec<f64>>),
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
        let (whole, solid) = values(p);
        let bar = |r: usize, v: f64, style: ShapeStyle| {
            let top = (units - 2 * (r * n + k)) as f64;
            Rectangle::new([(0.0, top - 1.7), (v.max(0.004), top - 0.3)], style)
        };
        if solid.is_some() {
            let pale = whole.iter().enumerate().map(|(r, &v)| bar(r, v, colour.mix(0.3).filled()));
            chart.draw_series(pale).map_err(|x| x.to_string())?;
        }
        let bars =
            solid.unwrap_or(whole).iter().enumerate().map(|(r, &v)| bar(r, v, colour.filled()));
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

#[cfg(test)]
mod tests {
    use super::*;

    fn bars(moving: Option<Vec<f64>>) -> Bars {
        Bars { label: "p".into(), collision: vec![0.5, 0.2], moving, clean_reach: vec![0.1, 0.3] }
    }

    #[test]
    fn moving_contacts_must_be_rates_of_every_row() {
        let rows = ["a".to_string(), "b".to_string()];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.png");
        suite("t", &rows, &[bars(Some(vec![0.25, 0.0]))], &path).unwrap();
        suite("t", &rows, &[bars(None)], &path).unwrap();
        let err = suite("t", &rows, &[bars(Some(vec![0.25]))], &path).unwrap_err();
        assert!(err.to_string().contains("1 rows of values for 2 behaviours"), "{err}");
        let err = suite("t", &rows, &[bars(Some(vec![0.25, 1.5]))], &path).unwrap_err();
        assert!(err.to_string().contains("outside [0, 1]"), "{err}");
    }
}
