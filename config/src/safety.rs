//! The safety filter's settings (docs/design.md, "The safety filter").

use serde::{Deserialize, Serialize};

use crate::Checker;
use crate::rules::*;

/// A control-barrier-function filter between the agent and the arm: each step it changes the
/// commanded joint velocities as little as it can so that no capsule's clearance to the
/// obstacle can shrink faster than `rate` times its excess over `margin`, whatever way an
/// obstacle at the speed it moves (at least `obstacle.speed`) turns next.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Filter the commands of everything that acts through the task (training, evaluation,
    /// the viewer's network pilot; `colav baseline` turns it off unless asked, so that the
    /// classic controllers act as published).
    pub enabled: bool,
    /// The clearance the filter keeps from an obstacle that comes straight at the arm at full
    /// speed, metres (see `passing_fraction`).
    pub margin: f64,
    /// The clearance kept from an obstacle that does not come closer (it passes by, stands
    /// or moves away), as a fraction of `margin`; between the two in proportion to how fast
    /// it closes. A configuration written before this setting existed means 1 (`margin`).
    #[serde(default = "one")]
    pub passing_fraction: f64,
    /// The height above the floor the filter keeps every moving capsule at, metres: the floor
    /// is a barrier like the obstacle, so that the arm does not flee an obstacle into a corner.
    pub floor_margin: f64,
    /// How much the obstacle's velocity may change within a step, m/s: the filter assumes it
    /// moves as it did over the last step, give or take this. Twice `obstacle.speed` or more
    /// is the worst case (any way, at full speed, whatever it did before).
    pub turn: f64,
    /// How fast the clearance may close toward the margin, per second (the barrier's class-K
    /// gain): lower starts evading further out.
    pub rate: f64,
    /// A penalty per step on the filter's correction, penalty |u_filtered - u_agent|^2 in
    /// normalised units, added to the reward's obstacle term: without it an agent trained
    /// behind the filter learns to lean on it (docs/results/main-command.md).
    pub penalty: f64,
    /// The backup's gate after the filter, a runtime monitor (the simplex architecture's):
    /// while the arm is within `backup_distance` of the obstacle, the filtered command is let
    /// through only where, after it, the backup (a filtered move to the backup's pose, below)
    /// keeps the arm clear for this many steps of an obstacle that chases it from where it is
    /// (setting v's adversary); otherwise the backup's command where, taken now, it keeps the
    /// arm clear longer. The filter looks one step ahead and cannot see a corner of the joint
    /// limits coming; the rollout can (docs/results/main-command.md). 0: no gate, as in a
    /// configuration written before it existed. Training runs without it
    /// ([`crate::Config::as_trained`]).
    #[serde(default)]
    pub backup_steps: u32,
    /// The arm's clearance to the obstacle under which the gate looks ahead, metres.
    #[serde(default = "backup_distance")]
    pub backup_distance: f64,
    /// The backup's gain toward its pose, per second: each joint's velocity is this times its
    /// distance from the pose, within its bound, before the filter.
    #[serde(default = "one")]
    pub backup_gain: f64,
    /// Joint 1's angle in the backup's pose, radians from the front (to the side the arm is
    /// on); the other joints' are the home pose's, which points into the obstacle's box.
    #[serde(default = "backup_turn")]
    pub backup_turn: f64,
}

fn backup_turn() -> f64 {
    1.6
}

fn backup_distance() -> f64 {
    0.3
}

fn one() -> f64 {
    1.0
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            margin: 0.08,
            passing_fraction: 0.35,
            floor_margin: 0.2,
            turn: 0.1,
            rate: 12.0,
            penalty: 100.0,
            backup_steps: 40,
            backup_distance: backup_distance(),
            backup_gain: 1.0,
            backup_turn: backup_turn(),
        }
    }
}

impl SafetyConfig {
    /// What a configuration without a `[safety]` section means: every model, replay file and
    /// run made before the filter existed trained and was judged without one.
    pub fn absent() -> Self {
        Self { enabled: false, backup_steps: 0, ..Self::default() }
    }

    pub(crate) fn check(&self, c: &mut Checker) {
        let s = self;
        check!(c, s.margin, non_negative);
        check!(c, s.passing_fraction, unit);
        check!(c, s.floor_margin, non_negative);
        check!(c, s.turn, non_negative);
        check!(c, s.rate, positive);
        check!(c, s.penalty, non_negative);
        check!(c, s.backup_distance, non_negative);
        check!(c, s.backup_gain, positive);
        check!(c, s.backup_turn, non_negative);
        // Each gated step plays this many steps twice on a copy of the simulator.
        check!(c, s.backup_steps, |n| (*n > MAX_BACKUP_STEPS)
            .then(|| format!("must be at most {MAX_BACKUP_STEPS} (0: no gate)")));
    }
}

/// The longest rollout the backup's gate may play: 50 s at the default step, more than ten
/// times the default's.
pub const MAX_BACKUP_STEPS: u32 = 1000;
