//! Evaluation on a fixed set of seeded episodes (docs/design.md §7).
//!
//! Episode k of an evaluation with seed S is reset with `derive_seed(S, k)`, so every policy,
//! learned or classic, is scored on identical targets and obstacle motions.

pub mod suite;
pub mod trace;

use colav_config::Config;
use colav_env::{ACT_DIM, ComauEnv, derive_seed};
use colav_episode::{Actor, EpisodeStats, Observer, run_episode};
use colav_naf::Policy;
use serde::Serialize;

pub use suite::SuiteReport;
pub use trace::Trace;

/// One evaluation episode: which it was and what it measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeResult {
    /// Index within the evaluation.
    pub index: u32,
    /// Seed the environment was reset with.
    pub seed: u64,
    /// What it measured.
    #[serde(flatten)]
    pub stats: EpisodeStats,
}

/// A distribution summarised by its order statistics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Distribution {
    /// Smallest value.
    pub min: f64,
    /// 5th percentile.
    pub p05: f64,
    /// Median.
    pub median: f64,
    /// Mean.
    pub mean: f64,
    /// Largest value.
    pub max: f64,
}

impl Distribution {
    /// Summarises `values` (empty gives NaN everywhere).
    pub fn of(values: &[f64]) -> Self {
        let mut v: Vec<f64> = values.to_vec();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            if v.is_empty() {
                return f64::NAN;
            }
            let pos = p * (v.len() - 1) as f64;
            let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
            // Equal neighbours (infinite ones too: no obstacle) need no interpolation.
            if v[lo] == v[hi] { v[lo] } else { v[lo] + (v[hi] - v[lo]) * (pos - lo as f64) }
        };
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        Self { min: q(0.0), p05: q(0.05), median: q(0.5), mean, max: q(1.0) }
    }
}

/// The metrics of an evaluation (docs/design.md §7).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Who acted (controller name or model file).
    pub policy: String,
    /// Scenario setting.
    pub setting: String,
    /// Seed of the episode set.
    pub seed: u64,
    /// Number of episodes.
    pub episodes: u32,
    /// Share of episodes with any collision (obstacle or floor).
    pub collision_rate: f64,
    /// Share of episodes in which the arm touched the obstacle.
    pub obstacle_collision_rate: f64,
    /// Share of episodes in which the arm touched the floor.
    pub floor_collision_rate: f64,
    /// Share of episodes ending with the tip within `reach_radius` of the target.
    pub reach_rate: f64,
    /// Share of episodes ending within `reach_radius` with no collision in them: the reach
    /// that counts where the obstacle can be touched on the way (an adversary's catch).
    pub clean_reach_rate: f64,
    /// Mean share of steps with the tip within `reach_radius`.
    pub time_on_target: f64,
    /// Share of episodes in which the arm touched the obstacle while it moved (ISO 10218-2's
    /// promise is none: an arm at rest before anyone touches it).
    pub moving_contact_rate: f64,
    /// Share of episodes in which the obstacle touched the arm at rest.
    pub rest_contact_rate: f64,
    /// The arm's largest joint speed at any contact, rad/s.
    pub max_contact_speed: f64,
    /// Per-episode smallest margin of the separation over ISO's S_p, metres.
    pub min_separation_margin: Distribution,
    /// Mean share of steps in which the shield braked.
    pub braking_share: f64,
    /// Mean tip-target distance at the end, metres.
    pub mean_final_distance: f64,
    /// Per-episode minimum clearance, metres.
    pub min_clearance: Distribution,
    /// Mean episode return (unscaled reward).
    pub mean_return: f64,
    /// The reach radius used, metres.
    pub reach_radius: f64,
    /// Each episode.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub per_episode: Vec<EpisodeResult>,
}

impl Report {
    /// Collision rate, reach rate, time on target and mean final distance as CSV fields (the
    /// columns of the controller grids in `colav-baselines`' examples).
    pub fn headline_csv(&self) -> String {
        format!(
            "{:.2},{:.2},{:.3},{:.4}",
            self.collision_rate, self.reach_rate, self.time_on_target, self.mean_final_distance
        )
    }

    /// Aggregates episode results.
    pub fn from_episodes(
        policy: &str,
        cfg: &Config,
        seed: u64,
        results: Vec<EpisodeResult>,
    ) -> Self {
        let n = results.len().max(1) as f64;
        let share = |f: &dyn Fn(&EpisodeStats) -> bool| {
            results.iter().filter(|r| f(&r.stats)).count() as f64 / n
        };
        let mean =
            |f: &dyn Fn(&EpisodeStats) -> f64| results.iter().map(|r| f(&r.stats)).sum::<f64>() / n;
        let radius = cfg.target.reach_radius;
        let clearances: Vec<f64> = results.iter().map(|r| r.stats.min_clearance).collect();
        let margins: Vec<f64> = results.iter().map(|r| r.stats.min_separation_margin).collect();
        Self {
            policy: policy.to_string(),
            setting: cfg.env.setting.to_string(),
            seed,
            episodes: results.len() as u32,
            collision_rate: share(&|r| r.collided()),
            obstacle_collision_rate: share(&|r| r.hit_obstacle),
            floor_collision_rate: share(&|r| r.hit_floor),
            reach_rate: share(&|r| r.reached()),
            clean_reach_rate: share(&|r| r.reached() && !r.collided()),
            time_on_target: mean(&|r| r.time_on_target),
            moving_contact_rate: share(&|r| r.hit_moving()),
            rest_contact_rate: share(&|r| r.contacts_at_rest > 0),
            max_contact_speed: results.iter().map(|r| r.stats.contact_speed).fold(0.0, f64::max),
            min_separation_margin: Distribution::of(&margins),
            braking_share: mean(&|r| r.braking_share),
            mean_final_distance: mean(&|r| r.final_distance),
            min_clearance: Distribution::of(&clearances),
            mean_return: mean(&|r| r.ret),
            reach_radius: radius,
            per_episode: results,
        }
    }

    /// A short human-readable table.
    pub fn to_text(&self) -> String {
        let c = &self.min_clearance;
        format!(
            "policy {} | setting {} | {} episodes (seed {})\n\
             collision rate       {:.3}  (obstacle {:.3}, floor {:.3})\n\
             reach rate           {:.3}  (tip within {:.0} mm at the end; {:.3} without a collision)\n\
             time on target       {:.3}\n\
             mean final distance  {:.4} m\n\
             min clearance (m)    min {:.4}  p05 {:.4}  median {:.4}  mean {:.4}  max {:.4}\n\
             contact              {:.3} while the arm moves (fastest joint {:.3} rad/s), {:.3} at rest\n\
             margin over S_p (m)  min {:.4}  p05 {:.4}  median {:.4}\n\
             shield braked        {:.3} of the steps\n\
             mean return          {:.1}\n",
            self.policy,
            self.setting,
            self.episodes,
            self.seed,
            self.collision_rate,
            self.obstacle_collision_rate,
            self.floor_collision_rate,
            self.reach_rate,
            self.reach_radius * 1000.0,
            self.clean_reach_rate,
            self.time_on_target,
            self.mean_final_distance,
            c.min,
            c.p05,
            c.median,
            c.mean,
            c.max,
            self.moving_contact_rate,
            self.max_contact_speed,
            self.rest_contact_rate,
            self.min_separation_margin.min,
            self.min_separation_margin.p05,
            self.min_separation_margin.median,
            self.braking_share,
            self.mean_return,
        )
    }

    /// One JSON object.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a report always serialises")
    }
}

/// Why an evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] colav_config::ConfigError),
    /// A trace could not be written (the message names the file).
    #[error(transparent)]
    Trace(#[from] std::io::Error),
}

/// The greedy policy of a network: mu(s), no noise.
pub struct Greedy {
    policy: Policy,
    mu: Vec<f32>,
}

impl Greedy {
    /// Acts with `policy`.
    pub fn new(policy: Policy) -> Self {
        let act = policy.layout().act_dim;
        Self { policy, mu: vec![0.0; act] }
    }
}

impl<T: ?Sized> Actor<T> for Greedy {
    type Error = std::io::Error;
    fn select_action(&mut self, _: &T, obs: &[f32], action: &mut [f64]) -> std::io::Result<()> {
        self.policy.mu(obs, &mut self.mu);
        for (a, &m) in action.iter_mut().zip(&self.mu) {
            *a = m as f64;
        }
        Ok(())
    }
}

/// A controller that acts on the simulator's full state (the classic baselines), as an actor.
pub struct StateFeedback<F>(pub F);

impl<F: FnMut(&ComauEnv) -> [f64; ACT_DIM]> Actor<ComauEnv> for StateFeedback<F> {
    type Error = std::io::Error;
    fn select_action(
        &mut self,
        env: &ComauEnv,
        _: &[f32],
        action: &mut [f64],
    ) -> std::io::Result<()> {
        action.copy_from_slice(&(self.0)(env));
        Ok(())
    }
}

/// Episodes `range` of the set seeded by `seed`, with `actor`, watched by `observers` (episode
/// k is the one [`evaluate`] runs as its episode k).
pub fn run_episodes<A: Actor<ComauEnv, Error = std::io::Error>>(
    cfg: &Config,
    range: std::ops::Range<u32>,
    seed: u64,
    actor: &mut A,
    observers: &mut [&mut dyn Observer<ComauEnv>],
) -> Result<Vec<EpisodeResult>, EvalError> {
    let mut env = ComauEnv::new(&cfg.scene())?;
    let radius = cfg.target.reach_radius;
    let mut results = Vec::with_capacity(range.len());
    for k in range {
        let s = derive_seed(seed, k as u64);
        let stats = run_episode(&mut env, k as u64, s, radius, actor, observers)?.stats();
        results.push(EpisodeResult { index: k, seed: s, stats });
    }
    Ok(results)
}

/// Runs `episodes` seeded episodes (episode k from `derive_seed(seed, k)`) with `actor`, one
/// after another, and reports.
pub fn evaluate<A: Actor<ComauEnv, Error = std::io::Error>>(
    cfg: &Config,
    name: &str,
    episodes: u32,
    seed: u64,
    actor: &mut A,
    mut trace: Option<&mut Trace>,
) -> Result<Report, EvalError> {
    let mut observers: Vec<&mut dyn Observer<ComauEnv>> = Vec::new();
    observers.extend(trace.as_deref_mut().map(|t| t as &mut dyn Observer<ComauEnv>));
    let results = run_episodes(cfg, 0..episodes, seed, actor, &mut observers)?;
    drop(observers);
    if let Some(t) = trace {
        t.flush()?;
    }
    Ok(Report::from_episodes(name, cfg, seed, results))
}

/// The same episodes as [`evaluate`], spread over the machine's cores: each thread runs a
/// contiguous share with its own environment and an actor from `make`. Episodes are
/// independent (each is reset from its own seed), so the report is identical to the serial
/// one's.
pub fn evaluate_parallel<A: Actor<ComauEnv, Error = std::io::Error>>(
    cfg: &Config,
    name: &str,
    episodes: u32,
    seed: u64,
    make: impl Fn() -> A + Sync,
) -> Result<Report, EvalError> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as u32;
    let threads = threads.clamp(1, episodes.max(1));
    let per = episodes.div_ceil(threads);
    let shares: Vec<Result<Vec<EpisodeResult>, EvalError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let range = (t * per).min(episodes)..((t + 1) * per).min(episodes);
                let make = &make;
                scope.spawn(move || run_episodes(cfg, range, seed, &mut make(), &mut []))
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("an evaluation thread panicked")).collect()
    });
    let mut results = Vec::with_capacity(episodes as usize);
    for share in shares {
        results.extend(share?);
    }
    Ok(Report::from_episodes(name, cfg, seed, results))
}

/// Greedy COMAU evaluation of a network's policy on the fixed episodes.
pub fn evaluate_policy(
    cfg: &Config,
    policy: &mut Policy,
    name: &str,
    episodes: u32,
    seed: u64,
    trace: Option<&mut Trace>,
) -> Result<Report, EvalError> {
    match trace {
        // A trace is written in episode order by one thread.
        Some(t) => evaluate(cfg, name, episodes, seed, &mut Greedy::new(policy.clone()), Some(t)),
        None => evaluate_parallel(cfg, name, episodes, seed, || Greedy::new(policy.clone())),
    }
}

/// Result of a greedy evaluation on a task without arm metrics (the pendulum).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReturnReport {
    /// Task.
    pub env: String,
    /// Seed of the episode set.
    pub seed: u64,
    /// Episodes run.
    pub episodes: u32,
    /// Mean episode return.
    pub mean_return: f64,
    /// Each episode's return.
    pub returns: Vec<f64>,
}

/// Greedy evaluation by episode return on any task: episode k starts from
/// `derive_seed(seed, k)`.
pub fn evaluate_returns(
    cfg: &Config,
    policy: &mut Policy,
    episodes: u32,
    seed: u64,
) -> Result<ReturnReport, EvalError> {
    let mut task = colav_episode::task::make(cfg)?;
    let mut actor = Greedy::new(policy.clone());
    let mut returns = Vec::with_capacity(episodes as usize);
    for k in 0..episodes {
        let s = derive_seed(seed, k as u64);
        returns
            .push(run_episode(&mut *task, k as u64, s, f64::NAN, &mut actor, &mut [])?.stats().ret);
    }
    Ok(ReturnReport {
        env: cfg.env.kind.to_string(),
        seed,
        episodes,
        mean_return: returns.iter().sum::<f64>() / returns.len().max(1) as f64,
        returns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use colav_baselines::Controller;
    use colav_config::Setting;

    #[test]
    fn distribution_order_statistics() {
        let d = Distribution::of(&[3.0, 1.0, 2.0, 4.0, 5.0]);
        assert_eq!((d.min, d.median, d.max, d.mean), (1.0, 3.0, 5.0, 3.0));
        assert!((d.p05 - 1.2).abs() < 1e-12);
    }

    #[test]
    fn parallel_evaluation_reports_exactly_what_the_serial_one_does() {
        let mut cfg = Config::default();
        cfg.env.setting = Setting::IV;
        cfg.env.episode_steps = 60;
        for controller in [Controller::Straight, Controller::PotentialField] {
            let make = || StateFeedback(move |e: &ComauEnv| controller.act(e));
            // 7 episodes: shares of unequal length on any number of cores.
            let serial = evaluate(&cfg, "c", 7, 5, &mut make(), None).unwrap();
            let parallel = evaluate_parallel(&cfg, "c", 7, 5, make).unwrap();
            assert_eq!(serial, parallel, "{controller:?}");
            let idx: Vec<u32> = parallel.per_episode.iter().map(|r| r.index).collect();
            assert_eq!(idx, (0..7).collect::<Vec<_>>(), "in episode order");
        }
        let layout = colav_naf::Layout::new(colav_env::OBS_DIM, colav_env::ACT_DIM, &[16]);
        let mut rng = <rand_pcg::Pcg64Mcg as rand::SeedableRng>::seed_from_u64(3);
        let params: Vec<f32> = (0..layout.n_params())
            .map(|_| rand::RngExt::random_range(&mut rng, -0.3..0.3))
            .collect();
        let mut policy = Policy::new(layout, params);
        let par = evaluate_policy(&cfg, &mut policy, "p", 5, 9, None).unwrap();
        let ser = evaluate(&cfg, "p", 5, 9, &mut Greedy::new(policy.clone()), None).unwrap();
        assert_eq!(par, ser);
    }

    #[test]
    fn a_reach_in_an_episode_that_touched_is_not_a_clean_reach() {
        let episode = |index: u32, d_target: f64, d_obstacle: f64| {
            let at = |d_obstacle| colav_env::StepInfo {
                d_target,
                d_obstacle,
                d_floor: 1.0,
                ..Default::default()
            };
            let mut stats = EpisodeStats::start(&at(0.3), 0.05);
            stats.record(&at(d_obstacle));
            stats.record(&at(0.3));
            EpisodeResult { index, seed: index as u64, stats }
        };
        let results = vec![
            episode(0, 0.01, 0.0),  // on target, caught on the way
            episode(1, 0.01, 0.02), // on target, clear
            episode(2, 0.40, 0.02), // clear, off target
            episode(3, 0.40, -0.01),
        ];
        let r = Report::from_episodes("p", &Config::default(), 1, results);
        assert_eq!((r.collision_rate, r.reach_rate, r.clean_reach_rate), (0.5, 0.5, 0.25));
        assert!(r.to_text().contains("0.250 without a collision"), "{}", r.to_text());
    }

    #[test]
    fn same_seed_same_report_and_metrics_are_consistent() {
        let mut cfg = Config::default();
        cfg.env.setting = Setting::IV;
        let mut p = StateFeedback(|e: &ComauEnv| Controller::Straight.act(e));
        let a = evaluate(&cfg, "straight", 8, 42, &mut p, None).unwrap();
        let b = evaluate(&cfg, "straight", 8, 42, &mut p, None).unwrap();
        assert_eq!(a, b);
        let c = evaluate(&cfg, "straight", 8, 43, &mut p, None).unwrap();
        assert_ne!(a.per_episode, c.per_episode);
        for r in a.per_episode.iter().map(|r| &r.stats) {
            assert_eq!(r.steps, 360);
            assert!(r.min_distance <= r.final_distance);
            assert_eq!(r.hit_obstacle, colav_env::in_contact(r.min_clearance));
            assert!((0.0..=1.0).contains(&r.time_on_target));
        }
        let reached = a.per_episode.iter().filter(|r| r.stats.final_distance <= 0.05).count();
        assert_eq!(a.reach_rate, reached as f64 / 8.0);
        let clean = a.per_episode.iter().filter(|r| r.stats.reached() && !r.stats.collided());
        assert_eq!(a.clean_reach_rate, clean.count() as f64 / 8.0);
        let json: serde_json::Value = serde_json::from_str(&a.to_json()).unwrap();
        for key in [
            "episodes",
            "collision_rate",
            "reach_rate",
            "clean_reach_rate",
            "time_on_target",
            "mean_final_distance",
            "min_clearance",
        ] {
            assert!(json.get(key).is_some(), "missing {key}");
        }
    }
}
