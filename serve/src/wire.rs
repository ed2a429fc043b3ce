//! The node's messages, JSON on Zenoh key expressions under `colav/serve/<node>/`
//! (docs/design.md §5.4):
//!
//! - `state`, from the robot: [`State`], each control step;
//! - `command`, to the robot: [`Command`], one per state, and one per `dt` while no state
//!   comes (a brake);
//! - `alive`, the node's liveliness token while it serves.
//!
//! Numbers that are not finite (a margin without an obstacle) are `null`.

use serde::{Deserialize, Serialize};

/// The arm's measured state, the task's target and the obstacle's track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct State {
    /// The robot's step counter; the command that answers carries it back.
    pub seq: u64,
    /// Joint angles (DH), radians.
    pub q: [f64; 6],
    /// Joint velocities, rad/s.
    pub qd: [f64; 6],
    /// The target the tool tip should reach, metres, base frame.
    pub target: [f64; 3],
    /// The obstacle's track; `null` when it is lost (the arm brakes).
    pub obstacle: Option<Track>,
}

impl State {
    /// The state of colav's simulator as a robot standing in for an arm reports it: its
    /// obstacle's centre and velocity now, with age `age`.
    pub fn of_sim(env: &colav_env::ComauEnv, seq: u64, age: f64) -> Self {
        let (p, v) = env.obstacle_state();
        let obstacle = env.scene().obstacle.enabled.then(|| Track {
            position: p.into(),
            velocity: Some(v.into()),
            age,
        });
        Self { seq, q: *env.q(), qd: *env.qd(), target: env.target().into(), obstacle }
    }
}

/// The obstacle as the robot's perception tracks it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Track {
    /// Its centre when sensed, metres, base frame.
    pub position: [f64; 3],
    /// Its velocity, m/s, if known.
    pub velocity: Option<[f64; 3]>,
    /// Seconds from the sensing to when the command this state gets takes effect.
    pub age: f64,
}

/// The node's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// The `seq` of the state answered (of the last one, for a brake while none comes).
    pub seq: u64,
    /// The command to send, normalised (x `env.velocity_bound` is rad/s).
    pub command: [f64; 6],
    /// The same, rad/s.
    pub joint_velocity: [f64; 6],
    /// What the policy asked for, normalised, before the safety layer.
    pub asked: [f64; 6],
    /// The last stage that changed it: none, filter, gate, limits, evade or brake.
    pub intervention: String,
    /// The shield's margin over the obstacle's reachable set, metres.
    pub shield_margin: Option<f64>,
    /// The separation over ISO 10218-2's S_p, metres.
    pub separation_margin: Option<f64>,
    /// Why the node braked on its own (a stale state, a lost or bad input); `null` otherwise.
    pub reason: Option<String>,
}

/// The key expressions of node `node`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    /// Where the robot publishes [`State`]s.
    pub state: String,
    /// Where the node publishes [`Command`]s.
    pub command: String,
    /// The node's liveliness token.
    pub alive: String,
}

impl Keys {
    /// The keys of node `node`.
    pub fn of(node: &str) -> Self {
        let k = |s: &str| format!("colav/serve/{node}/{s}");
        Self { state: k("state"), command: k("command"), alive: k("alive") }
    }
}

/// A finite number, or `None`.
pub(crate) fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}
