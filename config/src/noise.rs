//! The exploration noise.

use serde::{Deserialize, Serialize};

use crate::Checker;
use crate::rules::*;

/// Kind of exploration noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NoiseKind {
    /// Ornstein-Uhlenbeck process.
    #[default]
    Ou,
    /// Brownian motion (a random walk).
    Brownian,
    /// No noise.
    None,
}

/// Exploration noise (docs/design.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Process kind.
    pub kind: NoiseKind,
    /// Initial scale (Table I: 1).
    pub scale: f64,
    /// Per-episode decay factor of the scale (Table I: 0.01).
    pub decay: f64,
    /// Floor under the decayed scale (Table I: none, 0): keeps some exploration in long runs.
    pub min_scale: f64,
    /// OU mean-reversion rate.
    pub theta: f64,
    /// OU / Brownian step standard deviation.
    pub sigma: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            kind: NoiseKind::Ou,
            scale: 1.0,
            decay: 0.01,
            // Not in Table I: a floor keeps some exploration once the decay (1 % per episode)
            // would have all but stopped it, from about episode 230 (docs/results/naf-comau.md,
            // has the seeds with and without it).
            min_scale: 0.1,
            theta: 0.15,
            sigma: 0.2,
        }
    }
}

impl NoiseConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let z = self;
        check!(c, z.scale, non_negative);
        check!(c, z.decay, decay);
        check!(c, z.min_scale, non_negative);
        check!(c, z.theta, non_negative);
        check!(c, z.sigma, non_negative);
    }
}
