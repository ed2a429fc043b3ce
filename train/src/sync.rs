//! Synchronous training, the paper's Algorithm 1: one environment, act with mu(s) + noise,
//! store the transition, and after the warm-up do `updates_per_step` NAF updates per step. It
//! is the episode loop with the in-process adapters: the replay buffer as the adder and the
//! learner, acting with its own online weights, as the variable client.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use colav_config::{Config, EnvKind, Valid};
use colav_episode::{EpisodeStats, Flow, run_episode};
use colav_naf::Naf;

use crate::progress::Progress;
use crate::stop::{Checked, StopCheck};
use crate::transfer::Init;
use crate::{TrainError, io_err};
use colav_agent::acting::{Explorer, NafActor, VariableClient};
use colav_agent::replay::ReplayAdder;
use colav_agent::seeds::ActingSeeds;
use colav_agent::{InProcessError, Learning, Sgd, model_of};
use colav_run::{EVAL_CURVE, EpisodeRow, LearnerRow, MODEL, Metrics, REPLAY, RunDir, metrics};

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
    /// The episode it was resumed at, if it was.
    pub resumed_at: Option<u64>,
    /// With `run.until_solved`: the episode after which the stop check found it solved.
    pub solved_at_episode: Option<u32>,
    /// And the training seconds by then.
    pub solved_at_seconds: Option<f64>,
    /// With `run.until_solved`: the best stop check of this process (the policy
    /// `model.safetensors` holds when the run never solved).
    pub best_stop_check: Option<Checked>,
}

/// The learner in the same process as its actor: after each step it learns from the replay
/// buffer once the warm-up is full, and the actor then acts with the new online weights.
pub struct InProcessLearner {
    /// The minibatch step.
    pub sgd: Sgd,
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
    ) -> Result<Flow, InProcessError> {
        if adder.replay.len() >= self.start {
            for _ in 0..self.per_step {
                let u = self.sgd.step(agent, &adder.replay)?;
                self.loss_sum += u.loss;
                self.q_sum += u.mean_q;
            }
        }
        Ok(Flow::Continue)
    }
}

/// train-sync's actor: the exploring NAF policy, the replay buffer, the in-process learner.
pub type SyncActor = NafActor<Naf<f32>, ReplayAdder, InProcessLearner>;

/// The actor of a synchronous run of `cfg` that acts with `learning`'s agent, learns from its
/// buffer and updates with its step; its exploration noise starts from the run's seed.
fn sync_actor(cfg: &Config, learning: Learning) -> SyncActor {
    let n = &cfg.naf;
    let Learning { agent, sgd, replay } = learning;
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

/// What a checkpoint of train-sync keeps besides the model and the replay buffer: everything
/// else its loop carries from one episode to the next.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SyncState {
    /// The next episode to run.
    pub episode: u64,
    /// Environment steps so far.
    pub steps: u64,
    /// The minibatch sampler.
    pub sgd: colav_agent::SgdState,
    /// The exploration noise's generator.
    pub noise_rng: rand_pcg::Pcg64Mcg,
    /// Returns of the last 10 episodes.
    pub recent: Vec<f64>,
    /// Seconds of training so far (evaluations excluded).
    pub train_seconds: f64,
    /// Seconds on `metrics.csv`'s clock.
    pub metrics_seconds: f64,
    /// Bytes of `metrics.csv` and `eval_curve.csv` that belong to the episodes done.
    pub metrics_bytes: u64,
    /// See `metrics_bytes`.
    pub curve_bytes: u64,
}

/// The kind name of train-sync's checkpoints.
pub const CHECKPOINT_KIND: &str = "train-sync";

/// Trains with `cfg` into `run_dir` (created if needed), starting from `init`'s files if any:
/// `config.toml`, `metrics.csv`, `eval_curve.csv`, `checkpoint.safetensors` (every
/// `learner.checkpoint_seconds` and at the end), `model.safetensors`, `replay.safetensors`,
/// `train.json`.
/// The transfer files are read and checked before anything is written.
pub fn train_sync(
    cfg: &Valid,
    run_dir: &Path,
    init: &Init,
    show_progress: bool,
) -> Result<TrainSummary, TrainError> {
    let loaded = init.load(cfg)?;
    if loaded.transitions() > 0 {
        tracing::info!(transitions = loaded.transitions(), "replay buffer filled from files");
    }
    let actor = sync_actor(cfg, loaded.learning(cfg));
    let files = RunFiles::create(run_dir, cfg)?;
    SyncLoop::new(cfg.clone(), files, actor, None, show_progress)?.run()
}

/// Goes on with the train-sync run in `run_dir` from its checkpoint, to `episodes` episodes
/// in all if given (to lengthen a finished run), else to the run's own number. The result is
/// bit-identical to the run never interrupted.
pub fn resume_sync(
    run_dir: &Path,
    episodes: Option<u32>,
    show_progress: bool,
) -> Result<TrainSummary, TrainError> {
    let path = run_dir.join(colav_run::CHECKPOINT);
    let ck = crate::checkpoint::load::<SyncState>(&path, CHECKPOINT_KIND)?;
    let invalid = |message: String| crate::checkpoint::CheckpointError::Invalid {
        path: path.display().to_string(),
        message,
    };
    let mut cfg = match ck.model.config() {
        Some(c) => c?,
        None => return Err(invalid("its metadata holds no configuration".into()).into()),
    };
    if let Some(e) = episodes {
        cfg.run.episodes = e;
    }
    let cfg = colav_episode::validate(cfg)?;
    let done = ck.state.episode;
    if done >= cfg.run.episodes as u64 {
        return Err(TrainError::Finished { dir: run_dir.display().to_string(), episodes: done });
    }
    colav_agent::check_trains(&ck.model, &cfg)?;
    let learning = Learning::restore(&cfg, &ck.model, ck.state.sgd.clone(), &ck.replay);
    let mut actor = sync_actor(&cfg, learning);
    actor.explorer.set_rng(ck.state.noise_rng.clone());
    let files = RunFiles::reopen(run_dir, &cfg, &ck.state)?;
    tracing::info!(
        episode = done,
        updates = ck.state.sgd.updates,
        replay = ck.replay.len(),
        "resuming from the checkpoint"
    );
    SyncLoop::new(cfg, files, actor, Some(&ck.state), show_progress)?.run()
}

/// train-sync's loop and what it carries between episodes.
struct SyncLoop {
    cfg: Valid,
    files: RunFiles,
    actor: SyncActor,
    task: Box<dyn colav_episode::Task>,
    progress: Progress,
    episode: u64,
    steps: u64,
    recent: std::collections::VecDeque<f64>,
    train_before: f64,
    started: Instant,
    eval_seconds: f64,
    last_checkpoint: Instant,
    resumed_at: Option<u64>,
    solved: Option<(u32, f64)>,
    stop: StopCheck,
}

impl SyncLoop {
    /// The loop of a fresh run, or of one resumed from a checkpoint's `resumed` state (its
    /// generators are already back in `actor`).
    fn new(
        cfg: Valid,
        files: RunFiles,
        actor: SyncActor,
        resumed: Option<&SyncState>,
        show_progress: bool,
    ) -> Result<Self, TrainError> {
        let task = colav_episode::task::make_training(&cfg)?;
        let episode = resumed.map_or(0, |s| s.episode);
        let progress = Progress::new(cfg.run.episodes as u64, show_progress).resumed(episode);
        Ok(Self {
            task,
            progress,
            files,
            actor,
            episode,
            steps: resumed.map_or(0, |s| s.steps),
            recent: resumed.map(|s| s.recent.iter().copied().collect()).unwrap_or_default(),
            train_before: resumed.map_or(0.0, |s| s.train_seconds),
            started: Instant::now(),
            eval_seconds: 0.0,
            last_checkpoint: Instant::now(),
            resumed_at: resumed.map(|s| s.episode),
            solved: None,
            stop: StopCheck::default(),
            cfg,
        })
    }

    /// Seconds of training, this process's and the earlier ones', evaluations excluded.
    fn train_seconds(&self) -> f64 {
        self.train_before + self.started.elapsed().as_secs_f64() - self.eval_seconds
    }

    fn run(mut self) -> Result<TrainSummary, TrainError> {
        let seeds = ActingSeeds::sync(self.cfg.run.seed);
        let total = self.cfg.run.episodes as u64;
        while self.episode < total {
            let episode = self.episode;
            let (t_ep, updates_before) = (Instant::now(), self.actor.variables.version());
            let reach = self.cfg.target.reach_radius;
            let stats = run_episode(
                &mut *self.task,
                episode,
                seeds.episode(episode),
                reach,
                &mut self.actor,
                &mut [],
            )?
            .stats();
            self.steps += stats.steps as u64;
            let ups = self.files.episode(&mut self.actor, episode, &stats, updates_before, t_ep)?;
            self.recent.push_back(stats.ret);
            if self.recent.len() > 10 {
                self.recent.pop_front();
            }
            let replay = self.actor.adder.replay.len();
            self.progress.update(episode + 1, &status(self.cfg.env.kind, &stats, ups, replay));
            self.episode += 1;
            if self.curve_point_if_due()? {
                break;
            }
            let due =
                self.last_checkpoint.elapsed().as_secs_f64() >= self.cfg.learner.checkpoint_seconds;
            if due && self.episode < total {
                self.checkpoint()?;
            }
        }
        self.progress.finish();
        // The last checkpoint's model and buffer copy are also the run's model and replay files;
        // a run that never solved keeps the best policy its stop checks saw.
        let (model, image) = self.checkpoint()?;
        let model = match self.solved {
            Some(_) => model,
            None => self.stop.unsolved_model(&self.cfg, &self.actor.policy, self.episode, model)?,
        };
        model.save(&self.files.dir.file(MODEL))?;
        let replay_path = self.files.dir.file(REPLAY);
        colav_agent::replay::file::save(
            &image,
            &replay_path,
            &colav_agent::replay::file::run_metadata(&self.cfg),
        )?;
        let summary = TrainSummary {
            run_dir: self.files.dir.path().to_path_buf(),
            episodes: self.episode as u32,
            steps: self.steps,
            updates: self.actor.variables.version(),
            train_seconds: self.train_seconds(),
            last_returns: self.recent.iter().sum::<f64>() / self.recent.len().max(1) as f64,
            resumed_at: self.resumed_at,
            solved_at_episode: self.solved.map(|s| s.0),
            solved_at_seconds: self.solved.map(|s| s.1),
            best_stop_check: self.stop.best(),
        };
        self.files.dir.write_json(colav_run::TRAIN_SUMMARY, &summary)?;
        Ok(summary)
    }

    /// The learning curve's point after every `run.eval_every` episodes and the last; with
    /// `run.until_solved`, whether the stop check now finds the task solved.
    fn curve_point_if_due(&mut self) -> Result<bool, TrainError> {
        let (finished, every) = (self.episode as u32, self.cfg.run.eval_every);
        if every == 0 || !(finished.is_multiple_of(every) || finished == self.cfg.run.episodes) {
            return Ok(false);
        }
        let t = Instant::now();
        let c = curve_point(&self.cfg, &mut self.actor.policy.average_policy())?;
        let checked = match self.cfg.run.until_solved {
            true => self.stop.check(&self.cfg, &self.actor.policy, finished as u64)?,
            false => None,
        };
        let solved = checked.is_some_and(|c| c.solved(&self.cfg));
        self.eval_seconds += t.elapsed().as_secs_f64();
        let (steps, updates) = (self.steps, self.actor.variables.version());
        self.files.curve(finished, steps, updates, self.train_seconds(), c)?;
        if solved {
            let secs = self.train_seconds();
            tracing::info!(episode = finished, train_seconds = secs, "solved on the stop episodes");
            self.solved = Some((finished, secs));
        }
        Ok(solved)
    }

    /// The model file of the run so far, with its counters.
    fn model(&self) -> colav_naf::model::Model {
        let counters = [
            ("updates", self.actor.variables.version().to_string()),
            ("steps", self.steps.to_string()),
            ("episodes", self.episode.to_string()),
        ];
        model_of(&self.actor.policy, &self.cfg, &counters)
    }

    /// Writes `checkpoint.safetensors`, the state after the episodes done; returns the model
    /// and the buffer copy it wrote.
    fn checkpoint(
        &mut self,
    ) -> Result<(colav_naf::model::Model, colav_agent::replay::ReplayImage), TrainError> {
        let (metrics_bytes, curve_bytes) = self.files.flush()?;
        let state = SyncState {
            episode: self.episode,
            steps: self.steps,
            sgd: self.actor.variables.sgd.state(),
            noise_rng: self.actor.explorer.rng().clone(),
            recent: self.recent.iter().copied().collect(),
            train_seconds: self.train_seconds(),
            metrics_seconds: self.files.metrics.seconds(),
            metrics_bytes,
            curve_bytes,
        };
        let (model, image) = (self.model(), self.actor.adder.replay.image());
        let path = self.files.dir.file(colav_run::CHECKPOINT);
        crate::checkpoint::save(&path, CHECKPOINT_KIND, &model, &image, &state)?;
        self.last_checkpoint = Instant::now();
        Ok((model, image))
    }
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
    /// The task: which fields of its rows apply.
    kind: EnvKind,
    dir: RunDir,
    metrics: Metrics,
    curve: BufWriter<std::fs::File>,
    curve_path: PathBuf,
}

impl RunFiles {
    fn create(dir: &Path, cfg: &Config) -> Result<Self, TrainError> {
        let dir = RunDir::new(dir);
        let metrics = dir.create(cfg)?;
        let curve_path = dir.file(EVAL_CURVE);
        let mut curve =
            BufWriter::new(std::fs::File::create(&curve_path).map_err(io_err(&curve_path))?);
        writeln!(curve, "episode,steps,updates,train_seconds,mean_return,collision_rate,reach_rate,mean_final_distance")
            .map_err(io_err(&curve_path))?;
        Ok(Self { kind: cfg.env.kind, dir, metrics, curve, curve_path })
    }

    /// The files of a resumed run, cut back to what the checkpoint covers (rows written after
    /// it belong to episodes that run again) and appended to; `config.toml` follows `cfg`.
    fn reopen(dir: &Path, cfg: &Config, state: &SyncState) -> Result<Self, TrainError> {
        let dir = RunDir::new(dir);
        let metrics = dir.reopen(cfg, state.metrics_bytes, state.metrics_seconds)?;
        let curve_path = dir.file(EVAL_CURVE);
        let curve =
            metrics::reopen_at(&curve_path, state.curve_bytes).map_err(io_err(&curve_path))?;
        Ok(Self { kind: cfg.env.kind, dir, metrics, curve, curve_path })
    }

    /// Flushes both files; their lengths.
    fn flush(&mut self) -> Result<(u64, u64), TrainError> {
        self.metrics.flush().map_err(io_err(self.metrics.path()))?;
        self.curve.flush().map_err(io_err(&self.curve_path))?;
        let len = |p: &Path| std::fs::metadata(p).map(|m| m.len()).map_err(io_err(p));
        Ok((len(self.metrics.path())?, len(&self.curve_path)?))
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
        let row = match self.kind {
            EnvKind::Comau => EpisodeRow::new(0, episode, stats, updates_before),
            EnvKind::Pendulum => EpisodeRow::new(0, episode, stats, updates_before).without_arm(),
        };
        self.metrics.episode(&row).map_err(io_err(self.metrics.path()))?;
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
        self.metrics.learner(&learner).map_err(io_err(self.metrics.path()))?;
        Ok(ups)
    }

    fn curve(
        &mut self,
        episode: u32,
        steps: u64,
        updates: u64,
        train_seconds: f64,
        c: CurvePoint,
    ) -> Result<(), TrainError> {
        let [collision, reach, distance] = c.comau.map(|a| a.map(Some)).unwrap_or_default();
        writeln!(
            self.curve,
            "{episode},{steps},{updates},{train_seconds:.3},{},{},{},{}",
            c.mean_return,
            metrics::field(collision),
            metrics::field(reach),
            metrics::field(distance)
        )
        .map_err(io_err(&self.curve_path))
    }
}

/// A point of the learning curve: the greedy policy (as it trains, without the backup's gate)
/// on the first `eval_curve_episodes` evaluation episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
struct CurvePoint {
    mean_return: f64,
    /// [collision rate, reach rate, mean final distance]: the arm's task only (Pendulum has no
    /// target or obstacle; its fields are left empty).
    comau: Option<[f64; 3]>,
}

fn curve_point(cfg: &Config, policy: &mut colav_naf::Policy) -> Result<CurvePoint, TrainError> {
    let (n, seed) = (cfg.run.eval_curve_episodes, cfg.run.eval_seed);
    Ok(match cfg.env.kind {
        EnvKind::Comau => {
            let r = colav_eval::evaluate_policy(&cfg.as_trained(), policy, "curve", n, seed, None)?;
            let comau = Some([r.collision_rate, r.reach_rate, r.mean_final_distance]);
            CurvePoint { mean_return: r.mean_return, comau }
        }
        EnvKind::Pendulum => {
            let r = colav_eval::evaluate_returns(cfg, policy, n, seed)?;
            CurvePoint { mean_return: r.mean_return, comau: None }
        }
    })
}
