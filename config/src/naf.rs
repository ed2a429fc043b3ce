//! The NAF agent: its network, optimiser and updates.

use serde::{Deserialize, Serialize};

use crate::Checker;
use crate::rules::*;

/// NAF network and learning constants (docs/design.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NafConfig {
    /// Widths of the hidden ReLU layers of the trunk.
    pub hidden: Vec<usize>,
    /// Minibatch size.
    pub batch_size: usize,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Soft target update rate: theta_T <- tau theta + (1 - tau) theta_T.
    pub tau: f64,
    /// Rate of the running (Polyak) average of the online weights that evaluation and
    /// `colav eval` act with: theta_A <- r theta + (1 - r) theta_A after every update;
    /// 1 makes the average the online weights themselves.
    pub average_rate: f64,
    /// Global gradient-norm clip (0 disables).
    pub grad_clip: f64,
    /// Bound on the log-diagonal of L, so P stays well conditioned.
    pub log_diag_clamp: f64,
    /// Use the Huber loss on the TD error instead of the squared error.
    pub huber_loss: bool,
    /// Replay buffer capacity, transitions.
    pub replay_capacity: usize,
    /// Transitions collected before the first update.
    pub warmup: usize,
    /// Updates per environment step in synchronous training.
    pub updates_per_step: usize,
    /// Threads of one update (data parallel: each a contiguous share of the minibatch, the
    /// gradients summed in a fixed order, so a run is bit-reproducible for a given count);
    /// 0 takes every core the machine has. 1, the default, is the serial update.
    pub threads: usize,
    /// Weight of a penalty on the greedy action's pre-tanh values beyond `mu_bound`,
    /// mu_penalty / 2 (|z| - mu_bound)^2 per entry and sample, added to the TD loss: keeps mu
    /// off tanh's flat tails, where its gradient vanishes (0, the default, is off).
    pub mu_penalty: f64,
    /// Where the penalty starts: |z| = 2 is |mu| = tanh 2 = 0.96.
    pub mu_bound: f64,
    /// Weight of a behaviour-cloning term, bc_weight / 2 |mu(s) - a|^2 per demonstrated
    /// transition (a controller's, from `--init-replay`), added to the TD loss as in DQfD and
    /// DDPGfD: the agent imitates the demonstrations while it learns their values (0, the
    /// default, is off).
    pub bc_weight: f64,
}

impl Default for NafConfig {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256],
            batch_size: 64,
            // Table I: lr 1e-3, tau 1e-3, the squared TD error; see RewardConfig's default.
            learning_rate: 2.5e-4,
            gamma: 0.99,
            tau: 0.005,
            // Not in the paper: the last update's greedy policy is one noisy sample; an
            // average over about the last 10,000 updates is a steadier one to evaluate
            // (docs/results/naf-comau.md has the comparison).
            average_rate: 1e-4,
            grad_clip: 1.0,
            log_diag_clamp: 5.0,
            huber_loss: true,
            replay_capacity: 1_000_000,
            warmup: 1_000,
            updates_per_step: 1,
            threads: 1,
            mu_penalty: 0.0,
            mu_bound: 2.0,
            bc_weight: 0.0,
        }
    }
}

impl NafConfig {
    /// The threads an update runs on: `threads`, or every core for 0.
    pub fn update_threads(&self) -> usize {
        match self.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        }
    }

    pub(crate) fn check(&self, c: &mut Checker) {
        let n = self;
        check!(c, n.hidden, hidden);
        check!(c, n.batch_size, batch_size);
        check!(c, n.learning_rate, learning_rate);
        check!(c, n.gamma, unit);
        check!(c, n.tau, rate);
        check!(c, n.average_rate, |x| rate(x).map(|m| m + " (1: evaluate the online weights)"));
        check!(c, n.grad_clip, |x| non_negative(x).map(|m| m + " (0 disables)"));
        check!(c, n.log_diag_clamp, positive);
        check!(c, n.mu_penalty, |x| non_negative(x).map(|m| m + " (0 disables)"));
        check!(c, n.mu_bound, positive);
        check!(c, n.bc_weight, |x| non_negative(x).map(|m| m + " (0 disables)"));
        check!(c, n.replay_capacity, replay_capacity);
        c.rule(
            "replay_capacity",
            n.replay_capacity,
            n.replay_capacity >= n.batch_size,
            "must be >= naf.batch_size".into(),
        );
        check!(c, n.updates_per_step, at_least_one);
    }
}
