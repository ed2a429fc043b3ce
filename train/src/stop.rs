//! `run.until_solved`'s stop check, which train-sync and the learner process share: every
//! `run.eval_every` episodes the averaged policy plays `run.stop_episodes` episodes of the
//! check's own stream (never the evaluation or held-out ones); the run stops at the first that
//! solves them. A run that never does keeps the best policy the checks saw: a training can pass
//! its peak before its last episode, and its last policy is then not what it learned best.

use colav_config::{Config, EnvKind};
use colav_naf::Naf;
use colav_naf::model::Model;

use crate::TrainError;

/// What one check found.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checked {
    /// Episodes done when it ran.
    pub episode: u64,
    /// Collision rate on the stop episodes.
    pub collision_rate: f64,
    /// Reach rate on them.
    pub reach_rate: f64,
}

impl Checked {
    /// Whether it meets the goal: no collision, reach >= `run.solved_reach`.
    pub fn solved(&self, cfg: &Config) -> bool {
        self.collision_rate == 0.0 && self.reach_rate >= cfg.run.solved_reach
    }

    /// Whether it is at least as good as `other`: fewer collisions, or as few and as much
    /// reach (a later check wins a tie: it has trained longer).
    fn at_least(&self, other: &Checked) -> bool {
        self.collision_rate < other.collision_rate
            || (self.collision_rate == other.collision_rate && self.reach_rate >= other.reach_rate)
    }
}

/// The checks of one training process, and the averaged weights of the best of them.
#[derive(Debug, Default)]
pub struct StopCheck {
    best: Option<(Checked, Vec<f32>)>,
    last: Option<Checked>,
}

impl StopCheck {
    /// Checks `agent`'s averaged policy after `episode` episodes; returns what it found. The
    /// pendulum has no such goal: nothing is checked.
    pub fn check(
        &mut self,
        cfg: &Config,
        agent: &Naf<f32>,
        episode: u64,
    ) -> Result<Option<Checked>, TrainError> {
        if cfg.env.kind != EnvKind::Comau {
            return Ok(None);
        }
        let seed = colav_env::derive_seed(cfg.run.seed, colav_agent::seeds::STOP);
        let n = cfg.run.stop_episodes;
        let r =
            colav_eval::evaluate_policy(cfg, &mut agent.average_policy(), "stop", n, seed, None)?;
        let c = Checked { episode, collision_rate: r.collision_rate, reach_rate: r.reach_rate };
        if self.best.as_ref().is_none_or(|(b, _)| c.at_least(b)) {
            self.best = Some((c, agent.average.clone()));
        }
        self.last = Some(c);
        Ok(Some(c))
    }

    /// The best check.
    pub fn best(&self) -> Option<Checked> {
        self.best.as_ref().map(|(c, _)| *c)
    }

    /// The model file of a run that ends after `episode` episodes without having solved:
    /// `model` (of `agent`, the last weights), once those are checked too, with the best
    /// check's averaged weights as its policy and that check in its metadata. The online and
    /// target weights, and the checkpoint a resume goes on from, stay the last. Without
    /// `run.until_solved`, `model` as it is.
    pub fn unsolved_model(
        &mut self,
        cfg: &Config,
        agent: &Naf<f32>,
        episode: u64,
        mut model: Model,
    ) -> Result<Model, TrainError> {
        if !cfg.run.until_solved {
            return Ok(model);
        }
        if self.last.map(|c| c.episode) != Some(episode) {
            self.check(cfg, agent, episode)?;
        }
        if let Some((c, average)) = &self.best {
            model.average.copy_from_slice(average);
            model.extra.insert("policy_from_episode".into(), c.episode.to_string());
            model.extra.insert("policy_stop_reach".into(), c.reach_rate.to_string());
        }
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::Checked;

    #[test]
    fn fewer_collisions_come_first_then_more_reach_and_a_later_check_wins_a_tie() {
        let c =
            |episode, collision_rate, reach_rate| Checked { episode, collision_rate, reach_rate };
        assert!(c(4, 0.0, 0.5).at_least(&c(2, 0.01, 0.99)));
        assert!(!c(4, 0.01, 0.99).at_least(&c(2, 0.0, 0.5)));
        assert!(c(4, 0.0, 0.96).at_least(&c(2, 0.0, 0.95)));
        assert!(!c(4, 0.0, 0.95).at_least(&c(2, 0.0, 0.96)));
        assert!(c(4, 0.0, 0.95).at_least(&c(2, 0.0, 0.95)));
    }
}
