//! The reward's terms and their scale.

use serde::{Deserialize, Serialize};

use crate::Checker;
use crate::rules::*;

/// Reward weights: r = -(c1 Huber_delta(d_T) + c2 |a|^2 + c3 (d_ref / (d_O + d_ref))^p), plus,
/// off by default, a contact penalty and a penetration penalty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Weight of the tip-target Huber term.
    pub c1: f64,
    /// Weight of the squared normalised action.
    pub c2: f64,
    /// Weight of the obstacle proximity term.
    pub c3: f64,
    /// Huber threshold, metres.
    pub delta: f64,
    /// Exponent of the obstacle term.
    pub p: f64,
    /// Reference distance of the obstacle term, metres.
    pub d_ref: f64,
    /// Factor the learner multiplies rewards by before training.
    pub scale: f64,
    /// Beyond the paper: a penalty per step with the arm touching the obstacle (d_O <= 0),
    /// added to the obstacle term, so that contact costs more than being far from the target.
    /// 0 is the paper's reward.
    pub contact: f64,
    /// Beyond the paper: a penalty per metre of overlap with the obstacle, per step, so that
    /// inside contact the reward points the way out. 0 is the paper's reward.
    pub penetration: f64,
    /// Beyond the paper: c_path (d_ref / (d_P + d_ref))^p per step, added to the obstacle
    /// term, with d_P the arm's clearance to the obstacle's whole path (the segment it moves
    /// on, swept by its radius) while it moves on one (settings i-iv): the arm is charged for
    /// standing where the obstacle will pass, not only where it is. 0 is the paper's reward.
    pub path: f64,
    /// Beyond the paper: the tip-target term counts only in the episode's last this many
    /// seconds (0, the paper's, counts it at every step). Reach is judged at the episode's
    /// end; before the window the arm is free to keep clear wherever it likes. Needs a state
    /// that holds the time left (`env.state = "comau-3t"`), or the reward is not a function of
    /// the state.
    pub target_window: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        // Table I but for c2 (100), d_ref (0.2) and scale (1e-3): with those the agent stalls
        // off the target (docs/results/naf-comau.md); and for delta (0.1) and c1 (1000): the
        // Huber's quadratic bowl ends at 3 cm, not 10, with Table I's slope beyond it (c1 delta
        // = 100 per metre), so that the tip is pulled onto the target and not only within 5 cm
        // of it (docs/results/main-command.md). config/table1.toml restores them all.
        Self {
            c1: 3333.0,
            c2: 50.0,
            c3: 60.0,
            delta: 0.03,
            p: 8.0,
            d_ref: 0.1,
            scale: 0.02,
            contact: 0.0,
            penetration: 0.0,
            path: 0.0,
            target_window: 0.0,
        }
    }
}

impl RewardConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let r = self;
        check!(c, r.c1, non_negative);
        check!(c, r.c2, non_negative);
        check!(c, r.c3, non_negative);
        check!(c, r.delta, positive);
        check!(c, r.p, positive);
        check!(c, r.d_ref, positive);
        check!(c, r.scale, reward_scale);
        check!(c, r.contact, non_negative);
        check!(c, r.penetration, non_negative);
        check!(c, r.path, non_negative);
        check!(c, r.target_window, non_negative);
    }
}
