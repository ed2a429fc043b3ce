//! A run: its budget, seeds, stop checks and evaluation.

use serde::{Deserialize, Serialize};

use crate::rules::*;
use crate::{Behaviour, Checker};

/// Seeds, episode counts and output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Master seed of the run.
    pub seed: u64,
    /// Training episodes, the most a run trains: the paper's 650 times 1.5 by default, the time
    /// a run that `until_solved` has not stopped by the paper's budget may go on for
    /// (docs/results/main-command.md).
    pub episodes: u32,
    /// Episodes of an evaluation (docs/design.md §7).
    pub eval_episodes: u32,
    /// Seed of the fixed evaluation episodes, shared by every evaluation and baseline.
    pub eval_seed: u64,
    /// Evaluate the greedy policy every this many training episodes into `eval_curve.csv`
    /// (0: only at the end).
    pub eval_every: u32,
    /// Episodes of each of those evaluations.
    pub eval_curve_episodes: u32,
    /// train-sync and the learner stop early once the averaged policy solves the task on
    /// episodes of its own (checked every `eval_every` episodes): no collision and reach >=
    /// `solved_reach`. On by default: the policy a run ends with has passed a check of its
    /// own, or has had every episode of the budget (comau only; a pendulum run never stops).
    pub until_solved: bool,
    /// Episodes of that check: their own seed stream, never the evaluation or held-out ones.
    /// 1,000, so that a policy short of `solved_reach` seldom passes by luck (at 200, a
    /// policy that then reached 0.94 on the held-out episodes had passed at 0.98:
    /// docs/results/main-command.md); a check costs about a third of a second.
    pub stop_episodes: u32,
    /// Reach rate on the stop episodes that counts as solved: above setting iv's goal (0.95),
    /// since the 100 evaluation episodes that judge the stop measure reach only to about
    /// +-0.02 (at 0.95 on 100 stop episodes, 2 of 3 stops were wrong: docs/results/until-solved.md).
    pub solved_reach: f64,
    /// Obstacle behaviours the stop check plays besides the setting's own motion, each on the
    /// same `stop_episodes` (by a check that nearly solved the setting's own,
    /// `stop_behaviours_reach`): solved also needs a collision rate of at most `stop_collision`
    /// under every one of them. By default setting v's adversary, which catches the policies
    /// that keep clear of setting iv's paths but not of an obstacle that comes at the arm
    /// (docs/results/main-command.md). Empty: the setting alone.
    pub stop_behaviours: Vec<Behaviour>,
    /// The collision rate allowed under each of `stop_behaviours` on the stop episodes (the
    /// potential field's under the adversary: 0.05-0.06).
    pub stop_collision: f64,
    /// Reach rate on the stop episodes (with no collision) from which a check plays
    /// `stop_behaviours`, at most `solved_reach`: below it, so that a run that never solves
    /// still has checks to choose its policy from by how it keeps clear of them
    /// (docs/results/main-command.md).
    pub stop_behaviours_reach: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            episodes: 975,
            eval_episodes: 100,
            eval_seed: 1_000_000,
            eval_every: 50,
            eval_curve_episodes: 20,
            until_solved: true,
            stop_episodes: 1000,
            solved_reach: 0.98,
            stop_behaviours: vec![Behaviour::Adversary, Behaviour::PursueElbow],
            stop_collision: 0.03,
            stop_behaviours_reach: 0.975,
        }
    }
}

impl RunConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let u = self;
        check!(c, u.episodes, at_least_one);
        check!(c, u.eval_episodes, at_least_one);
        check!(c, u.stop_episodes, at_least_one);
        check!(c, u.solved_reach, rate);
        check!(c, u.stop_collision, unit);
        check!(c, u.stop_behaviours_reach, rate);
        c.rule(
            "stop_behaviours_reach",
            u.stop_behaviours_reach,
            u.stop_behaviours_reach <= u.solved_reach,
            format!(
                "must be at most run.solved_reach ({}): a check that passes plays them",
                u.solved_reach
            ),
        );
        c.rule(
            "stop_behaviours",
            &u.stop_behaviours,
            !u.stop_behaviours.contains(&Behaviour::Mixture),
            "must not name mixture (name the behaviours to check)".into(),
        );
        let checked = !u.until_solved || u.eval_every >= 1;
        c.rule("until_solved", u.until_solved, checked, "needs run.eval_every >= 1".into());
    }
}
