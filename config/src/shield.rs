//! The reachability shield's settings (docs/design.md §3.2, "The shield").

use serde::{Deserialize, Serialize};

use crate::Checker;

/// The last stage before the arm: a command goes through only where, from the state it leads
/// to, the arm can brake to rest without touching any place the obstacle can have reached by
/// then (a ball around where it was last sensed that grows at `obstacle.speed`); otherwise
/// the arm brakes. The arm is then at rest before the obstacle can touch it, whatever the
/// obstacle does within its speed bound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShieldConfig {
    /// Shield every command (with `safety.enabled`).
    pub enabled: bool,
    /// Train behind the shield too; without it training runs without the shield
    /// ([`crate::Config::as_trained`]), as it does without the gate, and it guards only
    /// evaluations, the viewer and deployment.
    pub train: bool,
    /// Where the command cannot be verified, try fleeing along the clearance's gradient
    /// before braking (`verified` mode; the evasion is sent only where it is verified).
    pub evade: bool,
    /// What the shield checks: `verified`, the braking trajectory against the reachable set;
    /// or `separation`, the plain speed and separation monitoring of ISO 10218-2 it is
    /// compared with (brake while the separation is under S_p, go on once it is restored).
    pub mode: ShieldMode,
    /// How old the obstacle's position is when the shield decides, seconds: the sensing and
    /// processing latency. The simulator hands the shield the position of the control step
    /// ceil(latency / env.dt) steps back. One control step by default.
    pub latency: f64,
    /// How far the sensed position may be from the true one, metres.
    pub sensing_error: f64,
}

/// What the shield checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ShieldMode {
    /// The braking trajectory after the command, against the obstacle's reachable set.
    #[default]
    Verified,
    /// ISO 10218-2's speed and separation monitoring: brake while the separation is under the
    /// protective separation distance S_p.
    Separation,
}

impl Default for ShieldConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            train: false,
            evade: true,
            mode: ShieldMode::Verified,
            latency: 0.05,
            sensing_error: 0.0,
        }
    }
}

/// The most control steps of latency the simulator keeps obstacle positions for.
pub const MAX_LATENCY_STEPS: u32 = 15;

impl ShieldConfig {
    /// Control steps back the sensed position is, for a control step of `dt` seconds.
    pub fn latency_steps(&self, dt: f64) -> u32 {
        // A latency a rounding error over a whole number of steps is that number of steps.
        (self.latency / dt - 1e-9).ceil().max(0.0) as u32
    }

    pub(crate) fn check(&self, c: &mut Checker, dt: f64) {
        c.field("latency", &self.latency, crate::rules::non_negative);
        c.field("sensing_error", &self.sensing_error, crate::rules::non_negative);
        if self.latency.is_finite() && dt.is_finite() && dt > 0.0 {
            c.rule(
                "latency",
                self.latency,
                self.latency_steps(dt) <= MAX_LATENCY_STEPS,
                format!(
                    "must be at most {MAX_LATENCY_STEPS} control steps ({} s)",
                    MAX_LATENCY_STEPS as f64 * dt
                ),
            );
        }
    }
}
