//! The simulator: the task, the state layout, the residual policy, the control step.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::rules::*;
use crate::{Checker, Setting};

/// The task to train on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum EnvKind {
    /// The COMAU SMART3-S2 reaching task with a moving obstacle.
    #[default]
    Comau,
    /// Gymnasium's Pendulum-v1, a known benchmark to validate NAF on.
    Pendulum,
}

impl FromStr for EnvKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "comau" => Ok(Self::Comau),
            "pendulum" => Ok(Self::Pendulum),
            other => Err(format!("unknown env `{other}`: expected comau or pendulum")),
        }
    }
}

impl fmt::Display for EnvKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Comau => "comau",
            Self::Pendulum => "pendulum",
        })
    }
}

/// What the COMAU task's state vector holds (docs/design.md §3), stored with every model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum StateLayout {
    /// The paper's state with the target as its offset from the tip: q, qdot, tip, target
    /// offset, obstacle centre, obstacle velocity.
    #[default]
    #[serde(rename = "comau-2")]
    Comau2,
    /// As comau-2, with the tip's position (a function of q) replaced by where the obstacle
    /// is from the arm's nearest point: the direction, weighted by nearness. Against an
    /// obstacle that can come from anywhere (setting v) the network need not learn the
    /// arm's geometry to know which way is out.
    #[serde(rename = "comau-3")]
    Comau3,
    /// As comau-3, with the obstacle's velocity replaced by the time left, so that a policy
    /// can time what it does to the episode's end: against an attacker (setting v) a way onto
    /// the target is a manoeuvre of a few seconds that must end with the episode. The time
    /// limit is then part of the task, and its last step is terminal (Pardo et al. 2018).
    #[serde(rename = "comau-3t")]
    Comau3t,
}

impl StateLayout {
    /// Whether the state holds the time left, which makes the time limit terminal.
    pub fn holds_time(self) -> bool {
        self == Self::Comau3t
    }

    /// Whether the state sees the obstacle from the arm's nearest point (comau-3's nearness).
    pub fn holds_nearness(self) -> bool {
        matches!(self, Self::Comau3 | Self::Comau3t)
    }
}

impl fmt::Display for StateLayout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Comau2 => "comau-2",
            Self::Comau3 => "comau-3",
            Self::Comau3t => "comau-3t",
        })
    }
}

/// What the COMAU task's action is: the joint velocities themselves, or corrections added to a
/// classic controller's (residual reinforcement learning, after Johannink et al. 2019 and
/// Silver et al. 2018: the agent starts from the controller's behaviour and learns what it
/// lacks).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Residual {
    /// The action is the normalised joint velocity (the paper's).
    #[default]
    None,
    /// The action is added to the potential field's (clipped to [-1, 1] after the sum).
    Apf,
    /// The action is added to the straight reacher's.
    Straight,
}

impl fmt::Display for Residual {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::None => "none",
            Self::Apf => "apf",
            Self::Straight => "straight",
        })
    }
}

/// Simulation and episode settings (docs/design.md §1–2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Which task: the COMAU arm, or Pendulum-v1 to validate the learner.
    pub kind: EnvKind,
    /// Scenario setting, i..v.
    pub setting: Setting,
    /// Control step in seconds (the paper: 50 ms).
    pub dt: f64,
    /// Actuator integration sub-steps per control step (5 ms each by default).
    pub substeps: u32,
    /// Steps per episode (the paper: 360).
    pub episode_steps: u32,
    /// Per-joint bound that scales a normalised action to a target velocity, rad/s.
    pub velocity_bound: [f64; 6],
    /// Per-joint acceleration limit of the actuator model, rad/s^2.
    pub accel_max: [f64; 6],
    /// End the episode (as terminal) on the first collision.
    pub end_on_collision: bool,
    /// A simulated simulator's cost per control step, milliseconds, that actors of the
    /// actor-learner system pay by sleeping (V-REP near real time: 50; MuJoCo-like: 1), so that
    /// the scaling experiment can show what actors are for. train-sync and evaluation ignore it.
    pub step_cost_ms: f64,
    /// What the state vector holds (comau-2, the default, close to the paper's; comau-3 sees
    /// the obstacle from the arm's nearest point; comau-3t also holds the time left).
    pub state: StateLayout,
    /// What an action is: `none` (the joint velocities, the paper's) or a correction added to
    /// a classic controller's, `apf` or `straight`; the environment adds the controller's
    /// action before it steps, so the reward's action term sees the sum.
    pub residual: Residual,
    /// In a residual task, what a correction of 1 adds to the controller's normalised
    /// command: below 1 the agent can only nudge the controller (in (0, 1]).
    pub residual_scale: f64,
    /// In a residual task, a correction whose largest entry (in magnitude) is at most this
    /// counts as none, so the controller acts alone (in [0, 1]; 0, the default, passes every
    /// correction). A student cloned from a teacher that mostly is the controller learns
    /// small corrections everywhere; the gate keeps only the ones it meant.
    pub residual_gate: f64,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            kind: EnvKind::Comau,
            setting: Setting::IV,
            dt: 0.05,
            substeps: 10,
            episode_steps: 360,
            velocity_bound: [1.0; 6],
            accel_max: [8.0, 8.0, 8.0, 20.0, 20.0, 20.0],
            end_on_collision: false,
            step_cost_ms: 0.0,
            state: StateLayout::Comau2,
            residual: Residual::None,
            residual_scale: 1.0,
            residual_gate: 0.0,
        }
    }
}

impl EnvConfig {
    /// `seconds` as whole control steps, rounded to the nearest (a `reward.target_window`, say).
    pub fn whole_steps(&self, seconds: f64) -> u32 {
        (seconds / self.dt).round() as u32
    }

    pub(crate) fn check(&self, c: &mut Checker) {
        let e = self;
        check!(c, e.dt, dt);
        check!(c, e.substeps, at_least_one);
        check!(c, e.episode_steps, at_least_one);
        c.each("velocity_bound", &e.velocity_bound, positive);
        c.each("accel_max", &e.accel_max, positive);
        check!(c, e.residual_scale, rate);
        check!(c, e.residual_gate, |x| non_negative(x).or_else(
            || (*x > 1.0).then(|| "must be at most 1 (a correction's largest entry)".into())
        ));
        check!(c, e.step_cost_ms, |x| non_negative(x)
            .or_else(|| (*x > 10_000.0).then(|| "must be at most 10000 (10 s a step)".into())));
    }
}
