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
    let png =
        chart(&[Charted::new(report.policy.clone(), report.clone())], &dir.join("suite.png"))?;
    if json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_text());
    }
    tracing::info!(json = %path.display(), png = %png.display(), "suite written");
    Ok(())
}

/// A suite on a chart.
struct Charted {
    label: String,
    report: SuiteReport,
    /// It counts contacts while the arm moves apart (suites written before that do not).
    tells_moving: bool,
}

impl Charted {
    fn new(label: String, report: SuiteReport) -> Self {
        Self { label, report, tells_moving: true }
    }
}

/// One chart of several suites over the first one's behaviours.
fn chart(suites: &[Charted], path: &Path) -> Result<PathBuf> {
    let rows: Vec<String> = suites[0].report.rows.iter().map(|r| r.behaviour.clone()).collect();
    let mut bars = Vec::new();
    for Charted { label, report: s, tells_moving } in suites {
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
        let moving = match tells_moving {
            true => Some(
                rows.iter().map(|b| value(b, |r| r.moving_contact_rate)).collect::<Result<_>>()?,
            ),
            false => None,
        };
        bars.push(Bars { label: label.clone(), collision, moving, clean_reach });
    }
    let s = &suites[0].report;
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
        let (report, tells_moving) =
            parse(&text).with_context(|| format!("{} is not a suite.json", f.display()))?;
        let label = f
            .parent()
            .and_then(|p| p.file_name())
            .map_or_else(|| report.policy.clone(), |n| n.to_string_lossy().into_owned());
        suites.push(Charted { label, report, tells_moving });
    }
    anyhow::ensure!(!suites.is_empty(), "--suite needs at least one suite.json");
    chart(&suites, out)
}

/// The rows of a suite.json (its reports are not needed for the chart), every figure finite,
/// and whether its rows count contacts while the arm moves apart.
fn parse(text: &str) -> Result<(SuiteReport, bool)> {
    let report: SuiteReport = serde_json::from_str(text)?;
    let value: serde_json::Value = serde_json::from_str(text)?;
    let tells_moving = value["rows"]
        .as_array()
        .is_some_and(|rows| rows.iter().all(|r| r.get("moving_contact_rate").is_some()));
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
    Ok((report, tells_moving))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROW: &str = r#"{"behaviour": "dart", "collision_rate": 0.5, "clean_reach_rate": 0.25,
        "reach_rate": 0.25, "time_on_target": 0.1, "min_clearance": {"min": 0.0, "p05": 0.0,
        "median": 0.1, "mean": 0.1, "max": 0.2}"#;

    fn suite(extra: &str) -> String {
        format!(r#"{{"policy": "p", "seed": 1, "episodes": 4, "rows": [{ROW}{extra}}}]}}"#)
    }

    #[test]
    fn a_suite_tells_moving_contacts_apart_only_when_its_rows_count_them() {
        let (old, tells) = parse(&suite("")).unwrap();
        assert!(!tells, "a suite written before moving contacts were counted");
        assert_eq!(old.rows[0].moving_contact_rate, 0.0);
        let (new, tells) = parse(&suite(r#", "moving_contact_rate": 0.25"#)).unwrap();
        assert!(tells);
        assert_eq!(new.rows[0].moving_contact_rate, 0.25);
        let dir = tempfile::tempdir().unwrap();
        for (report, tells_moving) in [(old, false), (new, true)] {
            let c = Charted { label: "p".into(), report, tells_moving };
            let png = chart(&[c], &dir.path().join(format!("{tells_moving}.png"))).unwrap();
            assert!(std::fs::metadata(png).unwrap().len() > 1000);
        }
    }
}
