//! `run.until_solved`'s stop check, which train-sync and the learner process share: every
//! `run.eval_every` episodes the averaged policy plays `run.stop_episodes` episodes of the
//! check's own stream (never the evaluation or held-out ones) with the setting's own obstacle,
//! and where it keeps clear of that one and nearly solves it (`run.stop_behaviours_reach`),
//! the same episodes under each of `run.stop_behaviours` (each costs about twice the
//! setting's time, so a policy far from solving does not play them); the run stops at the
//! first check that solves them all. A run that never does keeps
//! the best policy the checks saw: a training can pass its peak before its last episode, and
//! its last policy is then not what it learned best.

use colav_config::{Config, EnvKind};
use colav_naf::Naf;
use colav_naf::model::Model;
use colav_naf::network::Policy;

use crate::TrainError;

/// What one check found.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Checked {
    /// Episodes done when it ran.
    pub episode: u64,
    /// Collision rate on the stop episodes, the setting's own obstacle.
    pub collision_rate: f64,
    /// Reach rate on them.
    pub reach_rate: f64,
    /// The highest collision rate under `run.stop_behaviours` on the same episodes (0 where
    /// it names none); `None` where they were not played: a collision or reach under
    /// `run.stop_behaviours_reach` on the setting's own (and in a file written before they
    /// existed).
    #[serde(default)]
    pub behaviour_collision_rate: Option<f64>,
}

impl Checked {
    /// Whether it earns a look at the stop behaviours: no collision on the setting's own
    /// episodes and reach >= `run.stop_behaviours_reach` there.
    fn plays_behaviours(&self, cfg: &Config) -> bool {
        self.collision_rate == 0.0 && self.reach_rate >= cfg.run.stop_behaviours_reach
    }

    /// Whether it meets the goal: the setting's episodes solved and at most
    /// `run.stop_collision` under each of the stop behaviours.
    pub fn solved(&self, cfg: &Config) -> bool {
        self.collision_rate == 0.0
            && self.reach_rate >= cfg.run.solved_reach
            && self.behaviour_collision_rate.is_some_and(|r| r <= cfg.run.stop_collision)
    }

    /// Whether it is at least as good as `other` under the bound `stop_collision`: fewer
    /// collisions; or as few, and the stop behaviours played (the setting solved) with less
    /// excess over the bound; or as little, and as much reach (a later check wins a tie: it
    /// has trained longer).
    fn at_least(&self, other: &Checked, stop_collision: f64) -> bool {
        let excess = |c: &Checked| {
            c.behaviour_collision_rate.map_or(f64::INFINITY, |r| (r - stop_collision).max(0.0))
        };
        let key = |c: &Checked| (c.collision_rate, excess(c), -c.reach_rate);
        key(self) <= key(other)
    }
}

/// The checks of one training process, and the averaged weights of the best of them.
#[derive(Debug, Default)]
pub struct StopCheck {
    best: Option<(Checked, Vec<f32>)>,
    last: Option<Checked>,
}

/// Plays `policy` (a run's averaged weights after `episode` episodes; as it trains, without
/// the backup's gate) on the stop episodes, and under `run.stop_behaviours` where it reaches
/// `run.stop_behaviours_reach` there without a collision; what it found. The pendulum has no
/// such goal: nothing is checked.
pub fn play(cfg: &Config, policy: &Policy, episode: u64) -> Result<Option<Checked>, TrainError> {
    if cfg.env.kind != EnvKind::Comau {
        return Ok(None);
    }
    let cfg = &cfg.as_trained();
    let seed = colav_env::derive_seed(cfg.run.seed, colav_agent::seeds::STOP);
    let n = cfg.run.stop_episodes;
    let play =
        |cfg: &Config| colav_eval::evaluate_policy(cfg, &mut policy.clone(), "stop", n, seed, None);
    let r = play(cfg)?;
    let mut c = Checked {
        episode,
        collision_rate: r.collision_rate,
        reach_rate: r.reach_rate,
        behaviour_collision_rate: None,
    };
    if c.plays_behaviours(cfg) {
        let under = colav_eval::suite::run(cfg, &cfg.run.stop_behaviours, play)?;
        let worst = under.rows.iter().map(|r| r.collision_rate).fold(0.0, f64::max);
        c.behaviour_collision_rate = Some(worst);
    }
    tracing::debug!(
        episode,
        collision_rate = c.collision_rate,
        reach_rate = c.reach_rate,
        behaviour_collision_rate = c.behaviour_collision_rate,
        "stop check"
    );
    Ok(Some(c))
}

impl StopCheck {
    /// Checks `agent`'s averaged policy after `episode` episodes ([`play`]) and records it.
    pub fn check(
        &mut self,
        cfg: &Config,
        agent: &Naf<f32>,
        episode: u64,
    ) -> Result<Option<Checked>, TrainError> {
        let c = play(cfg, &agent.average_policy(), episode)?;
        if let Some(c) = c {
            self.record(cfg, c, &agent.average);
        }
        Ok(c)
    }

    /// Records check `c` of the averaged weights `average` (played elsewhere, as the learner
    /// does on a thread of its own); they are kept if it is the best so far.
    pub fn record(&mut self, cfg: &Config, c: Checked, average: &[f32]) {
        if self.best.as_ref().is_none_or(|(b, _)| c.at_least(b, cfg.run.stop_collision)) {
            self.best = Some((c, average.to_vec()));
        }
        self.last = Some(c);
    }

    /// The best check.
    pub fn best(&self) -> Option<Checked> {
        self.best.as_ref().map(|(c, _)| *c)
    }

    /// The averaged weights of the best check: those of the check that solved, in a run that
    /// stops solved (none after it can rank above it, and none runs after it).
    pub fn best_average(&self) -> Option<&[f32]> {
        self.best.as_ref().map(|(_, w)| w.as_slice())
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
            if let Some(r) = c.behaviour_collision_rate {
                model.extra.insert("policy_stop_behaviour_collisions".into(), r.to_string());
            }
        }
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::Checked;

    fn c(episode: u64, collision_rate: f64, reach_rate: f64, behaviour: Option<f64>) -> Checked {
        Checked { episode, collision_rate, reach_rate, behaviour_collision_rate: behaviour }
    }

    #[test]
    fn fewer_collisions_come_first_then_more_reach_and_a_later_check_wins_a_tie() {
        let (b, none) = (0.03, None);
        assert!(c(4, 0.0, 0.5, none).at_least(&c(2, 0.01, 0.99, none), b));
        assert!(!c(4, 0.01, 0.99, none).at_least(&c(2, 0.0, 0.5, none), b));
        assert!(c(4, 0.0, 0.96, none).at_least(&c(2, 0.0, 0.95, none), b));
        assert!(!c(4, 0.0, 0.95, none).at_least(&c(2, 0.0, 0.96, none), b));
        assert!(c(4, 0.0, 0.95, none).at_least(&c(2, 0.0, 0.95, none), b));
    }

    #[test]
    fn the_stop_behaviours_count_only_beyond_their_bound_and_only_where_played() {
        let b = 0.03;
        // Within the bound, reach decides.
        assert!(c(4, 0.0, 0.98, Some(0.03)).at_least(&c(2, 0.0, 0.97, Some(0.0)), b));
        assert!(!c(4, 0.0, 0.97, Some(0.0)).at_least(&c(2, 0.0, 0.98, Some(0.02)), b));
        // Beyond it, less excess wins over more reach; the setting's collisions come first.
        assert!(c(4, 0.0, 0.98, Some(0.03)).at_least(&c(2, 0.0, 0.99, Some(0.05)), b));
        assert!(c(4, 0.0, 0.98, Some(0.04)).at_least(&c(2, 0.0, 0.99, Some(0.05)), b));
        assert!(!c(4, 0.01, 0.99, None).at_least(&c(2, 0.0, 0.98, Some(0.20)), b));
        // A check whose setting was not solved did not play them: any that did comes first.
        assert!(c(4, 0.0, 0.98, Some(0.5)).at_least(&c(2, 0.0, 0.979, None), b));
        assert!(!c(4, 0.0, 0.979, None).at_least(&c(2, 0.0, 0.98, Some(0.5)), b));
    }

    #[test]
    fn the_behaviours_are_played_a_little_under_the_pass_and_never_after_a_collision() {
        let cfg = colav_config::Config::default();
        let from = cfg.run.stop_behaviours_reach;
        assert!(from < cfg.run.solved_reach);
        assert!(c(1, 0.0, from, None).plays_behaviours(&cfg));
        assert!(c(1, 0.0, cfg.run.solved_reach, None).plays_behaviours(&cfg));
        assert!(!c(1, 0.0, from - 0.001, None).plays_behaviours(&cfg));
        assert!(!c(1, 0.001, 1.0, None).plays_behaviours(&cfg));
        // Played and within the bound, but short of the pass: not solved.
        assert!(!c(1, 0.0, from, Some(0.0)).solved(&cfg));
    }

    #[test]
    fn solved_needs_the_stop_behaviours_played_and_within_their_bound() {
        let cfg = colav_config::Config::default();
        let (reach, bound) = (cfg.run.solved_reach, cfg.run.stop_collision);
        assert!(c(1, 0.0, reach, Some(bound)).solved(&cfg));
        assert!(!c(1, 0.0, reach, Some(bound + 0.001)).solved(&cfg));
        assert!(!c(1, 0.0, reach, None).solved(&cfg));
        assert!(!c(1, 0.001, reach, Some(0.0)).solved(&cfg));
        assert!(!c(1, 0.0, reach - 0.001, Some(0.0)).solved(&cfg));
    }
}
