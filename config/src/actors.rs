//! The actor processes of the actor-learner system.

use serde::{Deserialize, Serialize};

use crate::Checker;
use crate::rules::*;

/// The actor processes (docs/design.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActorsConfig {
    /// Number of actor processes.
    pub count: u32,
    /// Noise scale of each actor (actor i takes entry i mod len); empty: all use noise.scale.
    pub noise_scales: Vec<f64>,
    /// Longest wait for room in the learner's buffer before a send is retried, milliseconds.
    pub send_wait_ms: u64,
    /// Transition batches (of 64) the learner's queue holds per actor. Small keeps the data
    /// fresh when the replay ratio holds inserts back (docs/results/actor-learner.md has the policy lag at 2 and 8
    /// updates old); large lets a free-running learner (ratio 0) take more steps per second.
    pub queue_batches: u32,
    /// How long an actor waits for a learner that is alive but silent (stopped, or stalled by
    /// a long checkpoint or a busy machine) before it leaves, seconds. A learner whose process
    /// is gone is left within 2 s whatever this says.
    pub learner_patience_seconds: f64,
}

impl Default for ActorsConfig {
    fn default() -> Self {
        Self {
            count: 2,
            noise_scales: Vec::new(),
            send_wait_ms: 200,
            queue_batches: 2,
            learner_patience_seconds: 120.0,
        }
    }
}

impl ActorsConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let a = self;
        check!(c, a.count, |n| (!(1..=64).contains(n)).then(|| "must be in 1..=64".into()));
        check!(c, a.noise_scales, |v| v
            .iter()
            .any(|x| non_negative(x).is_some())
            .then(|| "must all be finite and >= 0".into()));
        check!(c, a.send_wait_ms, |n| (!(1..=60_000).contains(n))
            .then(|| "must be in 1..=60000".into()));
        check!(c, a.queue_batches, |n| (!(1..=1024).contains(n))
            .then(|| "must be in 1..=1024".into()));
        check!(c, a.learner_patience_seconds, seconds);
    }
}
