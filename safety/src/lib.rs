//! The safety layer between any policy and the arm (docs/design.md §3.1-3.2), in three stages:
//!
//! 1. [`filter`]: a control barrier function on each capsule's clearance, the smallest change
//!    to the command that keeps the clearance from closing faster than the barrier allows;
//! 2. [`gate`]: the backup's gate, a runtime monitor that, near the obstacle, plays a backup
//!    where the filtered command would let a chasing obstacle corner the arm;
//! 3. [`shield`]: the reachability shield, the guarantee: a command goes through only where
//!    the arm can brake to rest from where it leads before the obstacle, within its speed
//!    bound, can reach it; otherwise the arm brakes.
//!
//! The first two keep the arm clear and at work; the last makes contact with a moving arm
//! impossible whatever the others do. [`decide`] runs them in order on the simulator's state;
//! [`SafetyLayer`] runs them on a state measured outside it, for any controller.

pub mod filter;
pub mod gate;
pub mod layer;
pub mod shield;

use colav_env::{ACT_DIM, ComauEnv, Intervention};

pub use layer::{LayerError, Measured, SafeCommand, SafetyLayer, Track};
pub use shield::{Actuators, Outcome, Sensed, Shielded};

/// What the safety layer made of a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The normalised command to send.
    pub command: [f64; ACT_DIM],
    /// The last stage that changed it.
    pub intervention: Intervention,
    /// The shield's margin over the obstacle's reachable set, metres: of the command sent
    /// where it went through or evaded, of the command refused where the arm brakes; infinite
    /// where the shield did not run (or the arm does not move).
    pub shield_margin: f64,
}

impl Decision {
    /// A stage's `command`: the decision, where it differs from the one so far.
    fn stage(&mut self, command: [f64; ACT_DIM], by: Intervention) {
        if command != self.command {
            *self = Decision { command, intervention: by, ..*self };
        }
    }
}

/// The safety layer on the normalised command `cmd` in `env`'s state, with its scene's
/// settings: `cmd` itself without `safety.enabled`; else filtered, gated, and (with
/// `shield.enabled`) shielded against the obstacle as the simulator's sensor saw it
/// ([`sensed`]).
pub fn decide(env: &ComauEnv, cmd: &[f64; ACT_DIM]) -> Decision {
    decide_sensed(env, cmd, || sensed(env))
}

/// [`decide`] with the shield checking against the obstacle as `sensed` gives it (asked only
/// where the shield runs).
pub fn decide_sensed(
    env: &ComauEnv,
    cmd: &[f64; ACT_DIM],
    sensed: impl FnOnce() -> Sensed,
) -> Decision {
    let scene = env.scene();
    let none = Intervention::None;
    let mut d = Decision { command: *cmd, intervention: none, shield_margin: f64::INFINITY };
    if !scene.safety.enabled {
        return d;
    }
    let filtered = filter::filter(env, &scene.safety, cmd);
    d.stage(filtered, Intervention::Filter);
    d.stage(gate::gated(env, filtered), Intervention::Gate);
    if scene.shield.enabled && scene.obstacle.enabled {
        let applied = colav_env::as_applied(&d.command);
        let act = Actuators::of(scene);
        let (q, qd, evade) = (env.q(), env.qd(), scene.shield.evade);
        let s = shield::shield(&act, &sensed(), scene.shield.mode, q, qd, &applied, evade);
        d.shield_margin = s.margin;
        match s.outcome {
            Outcome::Pass => {}
            Outcome::Limits => d.stage(s.command, Intervention::Limits),
            Outcome::Evade => d.stage(s.command, Intervention::Evade),
            Outcome::Brake => d.stage(s.command, Intervention::Brake),
        }
    }
    d
}

/// What the shield knows of `env`'s obstacle: its centre as a sensor with the shield's latency
/// saw it, that many whole control steps ago, and the scene's bounds.
pub fn sensed(env: &ComauEnv) -> Sensed {
    let scene = env.scene();
    let steps = scene.shield.latency_steps(scene.env.dt);
    Sensed {
        centre: env.sensed_obstacle(steps),
        age: steps as f64 * scene.env.dt,
        speed: scene.obstacle.speed,
        radius: scene.obstacle.radius,
        error: scene.shield.sensing_error,
    }
}
