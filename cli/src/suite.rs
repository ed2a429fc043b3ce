//! `--suite`: the obstacle-behaviour suite of `colav eval` and `colav baseline`, and its chart
//! in `colav plot --suite`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use colav_config::{Behaviour, Config};
use colav_eval::{EvalError, Report, SuiteReport};
use colav_plot::bars::Bars;

/// Runs `evaluate` on every behaviour of `behaviours` (all but the mixture when empty), prints
/// the table (or the JSON), and writes `dir/suite.json` and `dir/suite.png`.
pub fn run(
    cfg: &Config,
    dir: &Path,
    behaviours: &[Behaviour],
    json: bool,
    mut evaluate: impl FnMut(&Config) -> Result<Report, EvalError>,
) -> Result<()> {
    let list =
        if behaviours.is_empty() { colav_eval::suite::behaviours() } else { behaviours.to_vec() };
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // Each row as it is done: a suite of long episodes takes a while.
    let logged = |c: &Config| {
        let r = evaluate(c)?;
        let (b, collision_rate, clean_reach_rate) =
            (c.obstacle.behaviour, r.collision_rate, r.clean_reach_rate);
        tracing::info!(behaviour = %b, collision_rate, clean_reach_rate, "suite row");
        Ok(r)
    };
    let mut report = colav_eval::suite::run(cfg, &list, logged)?;
    for r in &mut report.reports {
        r.per_episode.clear();
    }
    let path = dir.join("suite.json");
    std::fs::write(&path, report.to_json() + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    let png = chart(&[(report.policy.clone(), report.clone())], &dir.join("suite.png"))?;
    if json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_text());
    }
    tracing::info!(json = %path.display(), png = %png.display(), "suite written");
    Ok(())
}

/// One chart of several suites (each a label and its report) over the first one's behaviours.
fn chart(suites: &[(String, SuiteReport)], path: &Path) -> Result<PathBuf> {
    let rows: Vec<String> = suites[0].1.rows.iter().map(|r| r.behaviour.clone()).collect();
    let mut bars = Vec::new();
    for (label, s) in suites {
        let value = |name: &str, f: fn(&colav_eval::suite::Row) -> f64| {
            s.rows
                .iter()
                .find(|r| r.behaviour == name)
                .map(f)
                .with_context(|| format!("{label} has no row for behaviour {name}"))
        };
        let collision =
            rows.iter().map(|b| value(b, |r| r.collision_rate)).collect::<Result<_>>()?;
        let clean_reach =
            rows.iter().map(|b| value(b, |r| r.clean_reach_rate)).collect::<Result<_>>()?;
        bars.push(Bars { label: label.clone(), collision, clean_reach });
    }
    let s = &suites[0].1;
    let title = format!("obstacle behaviours: {} episodes each (seed {})", s.episodes, s.seed);
    Ok(colav_plot::bars::suite(&title, &rows, &bars, path)?)
}

/// `colav plot --suite`: the suites of `files` (each a suite.json) on one chart, each labelled
/// with its directory's name, into `out`.
pub fn plot(files: &[PathBuf], out: &Path) -> Result<PathBuf> {
    let mut suites = Vec::new();
    for f in files {
        let text =
            std::fs::read_to_string(f).with_context(|| format!("cannot read {}", f.display()))?;
        let report =
            parse(&text).with_context(|| format!("{} is not a suite.json", f.display()))?;
        let label = f
            .parent()
            .and_then(|p| p.file_name())
            .map_or_else(|| report.policy.clone(), |n| n.to_string_lossy().into_owned());
        suites.push((label, report));
    }
    anyhow::ensure!(!suites.is_empty(), "--suite needs at least one suite.json");
    chart(&suites, out)
}

/// The rows of a suite.json (its reports are not needed for the chart), every figure finite.
fn parse(text: &str) -> Result<SuiteReport> {
    let report: SuiteReport = serde_json::from_str(text)?;
    for r in &report.rows {
        let c = &r.min_clearance;
        let figures = [r.collision_rate, r.clean_reach_rate, r.reach_rate, r.time_on_target];
        let clearances = [c.min, c.p05, c.median, c.mean, c.max];
        anyhow::ensure!(
            figures.iter().chain(&clearances).all(|x| x.is_finite()),
            "the row of {} holds a number that is not finite",
            r.behaviour
        );
    }
    Ok(report)
}
