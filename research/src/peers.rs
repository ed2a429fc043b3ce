//! The peers experiment's chart (`research/scripts/peers.sh`): colav's NAF beside
//! Stable-Baselines3's SAC and TD3, reach and collision rate against training time.

use std::path::{Path, PathBuf};

use colav_plot::PlotError;
use colav_plot::Table;
use colav_plot::chart::{
    DOTS, PALETTE, Panel, RGBColor, Series, SeriesLabelPosition, XScale, grid,
};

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
    use colav_plot::chart::Dot;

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
