//! Synchronous training, the paper's Algorithm 1: one environment, act with mu(s) + noise,
//! store the transition, and after the warm-up do `updates_per_step` NAF updates per step. It
//! is the episode loop with the in-process adapters: the replay buffer as the adder and the
//! learner, acting with its own online weights, as the variable client.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use colav_config::{Config, EnvKind, Valid};
use colav_episode::{EpisodeStats, Flow, run_episode};
use colav_naf::Naf;

use crate::acting::{Explorer, NafActor, VariableClient};
use crate::metrics::{EpisodeRow, LearnerRow, Metrics};
use crate::progress::Progress;
use crate::replay::ReplayAdder;
use crate::seeds::ActingSeeds;
use crate::{Sgd, TrainError, io_err, model_of};

/// What a training run did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainSummary {
    /// Run directory.
    pub run_dir: PathBuf,
    /// Episodes trained.
    pub episodes: u32,
    /// Environment steps.
    pub steps: u64,
    /// NAF updates.
    pub updates: u64,
    /// Wall-clock seconds of training (evaluations excluded).
    pub train_seconds: f64,
    /// Mean return of the last 10 training episodes.
    pub last_returns: f64,
}

/// The learner in the same process as its actor: after each step it learns from the replay
/// buffer once the warm-up is full, and the actor then acts with the new online weights.
pub struct InProcessLearner {
    sgd: Sgd,
    start: usize,
    per_step: usize,
    loss_sum: f64,
    q_sum: f64,
}

impl InProcessLearner {
    /// Mean loss and Q since the last call, and the updates they cover.
    fn take_means(&mut self, since: u64) -> (f64, f64) {
        let n = (self.sgd.updates() - since).max(1) as f64;
        let means = (self.loss_sum / n, self.q_sum / n);
        (self.loss_sum, self.q_sum) = (0.0, 0.0);
        means
    }
}

impl VariableClient<Naf<f32>, ReplayAdder> for InProcessLearner {
    fn version(&self) -> u64 {
        self.sgd.updates()
    }

    fn update(
        &mut self,
        agent: &mut Naf<f32>,
        adder: &mut ReplayAdder,
    ) -> Result<Flow, TrainError> {
        if adder.replay.len() >= self.start {
            for _ in 0..self.per_step {
                let u = self.sgd.step(agent, &adder.replay);
                self.loss_sum += u.loss;
                self.q_sum += u.mean_q;
            }
        }
        Ok(Flow::Continue)
    }
}

/// train-sync's actor: the exploring NAF policy, the replay buffer, the in-process learner.
pub type SyncActor = NafActor<Naf<f32>, ReplayAdder, InProcessLearner>;

/// The actor of a synchronous run of `cfg`, freshly initialised from the run's seed.
pub fn sync_actor(cfg: &Config) -> SyncActor {
    let n = &cfg.naf;
    let (agent, sgd, replay) = crate::fresh_learner(cfg);
    let act_dim = agent.layout().act_dim;
    let learner = InProcessLearner {
        sgd,
        start: n.warmup.max(n.batch_size),
        per_step: n.updates_per_step,
        loss_sum: 0.0,
        q_sum: 0.0,
    };
    let adder = ReplayAdder { replay, scale: cfg.reward.scale as f32 };
    let explorer = Explorer::new(&cfg.noise, act_dim, ActingSeeds::sync(cfg.run.seed).noise);
    NafActor::new(agent, explorer, adder, learner, act_dim)
}

/// Trains with `cfg` into `run_dir` (created if needed): `config.toml`, `metrics.csv`,
/// `eval_curve.csv`, `model.safetensors`, `replay.safetensors`.
pub fn train_sync(
    cfg: &Valid,
    run_dir: &Path,
    show_progress: bool,
) -> Result<TrainSummary, TrainError> {
    let mut files = RunFiles::create(run_dir, cfg)?;
    let mut actor = sync_actor(cfg);
    let mut task = colav_episode::task::make(cfg)?;
    let seeds = ActingSeeds::sync(cfg.run.seed);
    let mut progress = Progress::new(cfg.run.episodes as u64, show_progress);
    let start = Instant::now();
    let mut eval_seconds = 0.0;
    let mut steps = 0u64;
    let mut recent = std::collections::VecDeque::new();
    for episode in 0..cfg.run.episodes as u64 {
        let (t_ep, updates_before) = (Instant::now(), actor.variables.version());
        let stats = run_episode(
            &mut *task,
            episode,
            seeds.episode(episode),
            cfg.target.reach_radius,
            &mut actor,
            &mut [],
        )?
        .stats();
        steps += stats.steps as u64;
        let ups = files.episode(&mut actor, episode, &stats, updates_before, t_ep)?;
        recent.push_back(stats.ret);
        if recent.len() > 10 {
            recent.pop_front();
        }
        progress.update(episode + 1, &status(cfg.env.kind, &stats, ups, actor.adder.replay.len()));
        let finished = episode as u32 + 1;
        let every = cfg.run.eval_every;
        if every > 0 && (finished.is_multiple_of(every) || finished == cfg.run.episodes) {
            let t = Instant::now();
            let c = curve_point(cfg, &mut actor.policy.average_policy())?;
            eval_seconds += t.elapsed().as_secs_f64();
            let train_s = start.elapsed().as_secs_f64() - eval_seconds;
            files.curve(finished, steps, actor.variables.version(), train_s, c)?;
        }
    }
    progress.finish();
    let train_seconds = start.elapsed().as_secs_f64() - eval_seconds;
    let updates = actor.variables.version();
    files.finish(&actor, cfg, steps)?;
    Ok(TrainSummary {
        run_dir: run_dir.to_path_buf(),
        episodes: cfg.run.episodes,
        steps,
        updates,
        train_seconds,
        last_returns: recent.iter().sum::<f64>() / recent.len().max(1) as f64,
    })
}

/// The progress line after an episode.
fn status(kind: EnvKind, s: &EpisodeStats, ups: f64, replay: usize) -> String {
    match kind {
        EnvKind::Comau => format!(
            "return {:.0} | d_T {:.3} m | clearance {:.3} m{} | {ups:.0} upd/s | replay {replay}",
            s.ret,
            s.final_distance,
            s.min_clearance,
            if s.collided() { " HIT" } else { "" }
        ),
        EnvKind::Pendulum => format!("return {:.1} | {ups:.0} upd/s | replay {replay}", s.ret),
    }
}

/// The files a synchronous run writes as it goes.
struct RunFiles {
    dir: PathBuf,
    metrics: Metrics,
    metrics_path: PathBuf,
    curve: std::fs::File,
    curve_path: PathBuf,
}

impl RunFiles {
    fn create(dir: &Path, cfg: &Config) -> Result<Self, TrainError> {
        let (metrics, metrics_path) = crate::metrics::create_run(dir, cfg)?;
        let curve_path = dir.join("eval_curve.csv");
        let mut curve = std::fs::File::create(&curve_path).map_err(io_err(&curve_path))?;
        writeln!(curve, "episode,steps,updates,train_seconds,mean_return,collision_rate,reach_rate,mean_final_distance")
            .map_err(io_err(&curve_path))?;
        Ok(Self { dir: dir.to_path_buf(), metrics, metrics_path, curve, curve_path })
    }

    /// The episode's row and a learner row for it; returns its updates per second.
    fn episode(
        &mut self,
        actor: &mut SyncActor,
        episode: u64,
        stats: &EpisodeStats,
        updates_before: u64,
        started: Instant,
    ) -> Result<f64, TrainError> {
        let updates = actor.variables.version();
        let row = EpisodeRow::new(0, episode, stats, updates_before);
        self.metrics.episode(&row).map_err(io_err(&self.metrics_path))?;
        let secs = started.elapsed().as_secs_f64();
        let ups = (updates - updates_before) as f64 / secs;
        let (loss, mean_q) = actor.variables.take_means(updates_before);
        let learner = LearnerRow {
            updates,
            loss,
            mean_q,
            updates_per_s: ups,
            replay_size: actor.adder.replay.len() as u64,
            inserts_per_s: stats.steps as f64 / secs,
            policy_lag: 0.0,
        };
        self.metrics.learner(&learner).map_err(io_err(&self.metrics_path))?;
        Ok(ups)
    }

    fn curve(
        &mut self,
        episode: u32,
        steps: u64,
        updates: u64,
        train_seconds: f64,
        c: (f64, f64, f64, f64),
    ) -> Result<(), TrainError> {
        writeln!(
            self.curve,
            "{episode},{steps},{updates},{train_seconds:.3},{},{},{},{}",
            c.0, c.1, c.2, c.3
        )
        .map_err(io_err(&self.curve_path))
    }

    /// Flushes the metrics and writes the model and the replay buffer.
    fn finish(mut self, actor: &SyncActor, cfg: &Config, steps: u64) -> Result<(), TrainError> {
        self.metrics.flush().map_err(io_err(&self.metrics_path))?;
        let counters = [
            ("updates", actor.variables.version().to_string()),
            ("steps", steps.to_string()),
            ("episodes", cfg.run.episodes.to_string()),
        ];
        model_of(&actor.policy, cfg, &counters).save(&self.dir.join("model.safetensors"))?;
        let replay_path = self.dir.join("replay.safetensors");
        crate::replay::file::save(&actor.adder.replay, &replay_path, &replay_metadata(cfg))?;
        Ok(())
    }
}

/// Metadata of a replay file: where the experience came from.
pub fn replay_metadata(cfg: &Config) -> Vec<(&'static str, String)> {
    vec![
        ("env", cfg.env.kind.to_string()),
        ("setting", cfg.env.setting.to_string()),
        ("reward_scale", cfg.reward.scale.to_string()),
        ("config", cfg.to_toml()),
    ]
}

/// A point of the learning curve: (mean return, collision rate, reach rate, mean final distance)
/// of the greedy policy on the first `eval_curve_episodes` evaluation episodes.
fn curve_point(
    cfg: &Config,
    policy: &mut colav_naf::Policy,
) -> Result<(f64, f64, f64, f64), TrainError> {
    let (n, seed) = (cfg.run.eval_curve_episodes, cfg.run.eval_seed);
    Ok(match cfg.env.kind {
        EnvKind::Comau => {
            let r = colav_eval::evaluate_policy(cfg, policy, "curve", n, seed, None)?;
            (r.mean_return, r.collision_rate, r.reach_rate, r.mean_final_distance)
        }
        EnvKind::Pendulum => {
            let r = colav_eval::evaluate_returns(cfg, policy, n, seed)?;
            (r.mean_return, f64::NAN, f64::NAN, f64::NAN)
        }
    })
}
