//! The learner process of the actor-learner system.

use serde::{Deserialize, Serialize};

use crate::Checker;
use crate::rules::*;

/// The learner process (docs/design.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    /// Sampled transitions per inserted transition (Algorithm 1: batch_size); 0 runs free.
    pub replay_ratio: f64,
    /// How far, in sampled transitions, the ratio may drift before inserts or updates wait.
    pub ratio_tolerance: f64,
    /// Broadcast the weights every this many updates.
    pub publish_every: u64,
    /// Write checkpoint.safetensors (and model.safetensors) every this many seconds, and at the
    /// end; train-sync checkpoints between episodes at the same pace.
    pub checkpoint_seconds: f64,
    /// Write a learner row to metrics.csv every this many seconds.
    pub metrics_seconds: f64,
    /// End the run (non-zero) when no actor process has been alive for this many seconds
    /// while episodes remain.
    pub no_actor_seconds: f64,
}

impl Default for LearnerConfig {
    fn default() -> Self {
        Self {
            // One update per transition, as train-sync does (Algorithm 1); docs/results/actor-learner.md, "Actor-
            // learner against train-sync", says what half of that did.
            replay_ratio: 64.0,
            ratio_tolerance: 4096.0,
            publish_every: 10,
            checkpoint_seconds: 30.0,
            metrics_seconds: 1.0,
            no_actor_seconds: 30.0,
        }
    }
}

impl LearnerConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let l = self;
        check!(c, l.replay_ratio, replay_ratio);
        check!(c, l.ratio_tolerance, positive);
        check!(c, l.publish_every, at_least_one);
        check!(c, l.checkpoint_seconds, seconds);
        check!(c, l.metrics_seconds, seconds);
        check!(c, l.no_actor_seconds, seconds);
    }
}
