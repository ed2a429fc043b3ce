//! The obstacle-behaviour suite (docs/design.md, "Obstacle behaviours"): one evaluation per
//! behaviour, on the same seeded episodes, as one report.

use colav_config::{Behaviour, Config};
use serde::{Deserialize, Serialize};

use crate::{Distribution, EvalError, Report};

/// The behaviours a suite runs by default: every one but the mixtures (the training's, and
/// the person's, whose moves it runs one by one).
pub fn behaviours() -> Vec<Behaviour> {
    let mixtures = [Behaviour::Mixture, Behaviour::Person];
    Behaviour::ALL.into_iter().filter(|b| !mixtures.contains(b)).collect()
}

/// One behaviour's row of a suite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The behaviour.
    pub behaviour: String,
    /// Share of episodes with any collision.
    pub collision_rate: f64,
    /// Share of episodes ending on target with no collision in them.
    pub clean_reach_rate: f64,
    /// Share ending on target, collisions or not.
    pub reach_rate: f64,
    /// Mean share of steps on target.
    pub time_on_target: f64,
    /// Per-episode minimum clearance, metres.
    pub min_clearance: Distribution,
    /// Share of episodes with a contact while the arm moved (suites written before it: 0).
    #[serde(default)]
    pub moving_contact_rate: f64,
    /// Mean share of steps the shield braked.
    #[serde(default)]
    pub braking_share: f64,
}

/// A suite: who acted, and one row per behaviour, each with its full report (`suite.json`;
/// read back, as `colav plot --suite` does, without the reports).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuiteReport {
    /// Who acted.
    pub policy: String,
    /// Seed of the episode set (the same episodes for every behaviour).
    pub seed: u64,
    /// Episodes per behaviour.
    pub episodes: u32,
    /// The rows, in the order run.
    pub rows: Vec<Row>,
    /// Each behaviour's evaluation, as `colav eval --set obstacle.behaviour=NAME` reports it.
    #[serde(skip_deserializing)]
    pub reports: Vec<Report>,
}

/// Runs `evaluate` once per behaviour, each on `cfg` with `obstacle.behaviour` set to it.
pub fn run(
    cfg: &Config,
    behaviours: &[Behaviour],
    mut evaluate: impl FnMut(&Config) -> Result<Report, EvalError>,
) -> Result<SuiteReport, EvalError> {
    let mut reports = Vec::with_capacity(behaviours.len());
    for &b in behaviours {
        let mut c = cfg.clone();
        c.obstacle.behaviour = b;
        reports.push(evaluate(&c)?);
    }
    let rows = behaviours.iter().zip(&reports).map(|(b, r)| Row::of(*b, r)).collect();
    let first = reports.first();
    Ok(SuiteReport {
        policy: first.map_or_else(String::new, |r| r.policy.clone()),
        seed: first.map_or(cfg.run.eval_seed, |r| r.seed),
        episodes: first.map_or(0, |r| r.episodes),
        rows,
        reports,
    })
}

impl Row {
    fn of(b: Behaviour, r: &Report) -> Self {
        Self {
            behaviour: b.name().to_string(),
            collision_rate: r.collision_rate,
            clean_reach_rate: r.clean_reach_rate,
            reach_rate: r.reach_rate,
            time_on_target: r.time_on_target,
            min_clearance: r.min_clearance,
            moving_contact_rate: r.moving_contact_rate,
            braking_share: r.braking_share,
        }
    }
}

impl SuiteReport {
    /// A table, one line per behaviour.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "policy {} | {} episodes per behaviour (seed {})\n{:<16} {:>9} {:>7} {:>11} {:>6} {:>9} {:>7} {:>18}\n",
            self.policy,
            self.episodes,
            self.seed,
            "behaviour",
            "collision",
            "moving",
            "clean reach",
            "reach",
            "on target",
            "braked",
            "clearance p05/med"
        );
        for r in &self.rows {
            s += &format!(
                "{:<16} {:>9.2} {:>7.2} {:>11.2} {:>6.2} {:>9.3} {:>7.3} {:>8.3} / {:<7.3}\n",
                r.behaviour,
                r.collision_rate,
                r.moving_contact_rate,
                r.clean_reach_rate,
                r.reach_rate,
                r.time_on_target,
                r.braking_share,
                r.min_clearance.p05,
                r.min_clearance.median
            );
        }
        s
    }

    /// One JSON object.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a suite report always serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{StateFeedback, evaluate, evaluate_parallel};
    use colav_baselines::Controller;
    use colav_env::ComauEnv;

    #[test]
    fn a_suite_reports_what_each_behaviours_own_evaluation_does() {
        let mut cfg = Config::default();
        cfg.env.episode_steps = 80;
        let make = || StateFeedback(|e: &ComauEnv| Controller::PotentialField.act(e));
        let list = behaviours();
        assert_eq!(list.len(), Behaviour::ALL.len() - 2);
        let suite = run(&cfg, &list, |c| evaluate_parallel(c, "apf", 6, 3, make)).unwrap();
        assert_eq!(suite.rows.len(), list.len());
        for (b, (row, report)) in list.iter().zip(suite.rows.iter().zip(&suite.reports)) {
            let mut c = cfg.clone();
            c.obstacle.behaviour = *b;
            let alone = evaluate(&c, "apf", 6, 3, &mut make(), None).unwrap();
            assert_eq!(report, &alone, "{b}");
            assert_eq!(row.behaviour, b.name());
            assert_eq!(
                (row.collision_rate, row.clean_reach_rate),
                (alone.collision_rate, alone.clean_reach_rate)
            );
            assert_eq!(row.min_clearance, alone.min_clearance);
        }
        let text = suite.to_text();
        assert!(list.iter().all(|b| text.contains(b.name())), "{text}");
        // The behaviours differ from one another: a suite of one behaviour would not.
        let clearances: std::collections::BTreeSet<u64> =
            suite.rows.iter().map(|r| r.min_clearance.median.to_bits()).collect();
        assert!(clearances.len() > list.len() / 2, "{clearances:?}");
    }
}
