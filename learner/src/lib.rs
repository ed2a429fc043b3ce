//! The learner (docs/design.md §5): creates the run's services, waits on a WaitSet for actors'
//! transitions, ingests every one into the replay buffer exactly once ([`ingest`]), trains NAF
//! at a configured replay ratio ([`limiter`]) or free, broadcasts the weights every K updates,
//! beats a heartbeat, and writes metrics and checkpoints. It stops when the episodes are done,
//! at the time limit, on SIGINT/SIGTERM (then the actors say goodbye and the run is marked
//! interrupted), or when no actor has been alive for `learner.no_actor_seconds`.

pub mod ingest;
pub mod limiter;
pub mod links;
mod session;

use std::path::{Path, PathBuf};
use std::time::Instant;

use colav_agent::Learning;
use colav_config::{Config, EnvKind, Valid};
use colav_run::{LearnerRow, Metrics, RunDir};
use colav_shm_types::{Domain, Limits, ShmError, WeightsHeader};
use colav_train::checkpoint::{ActorResume, CheckpointError, LEARNER_KIND};
use colav_train::stop::Checked;
use links::Links;

pub use ingest::Delivery;
pub use limiter::RateLimiter;

/// How the learner runs.
#[derive(Debug, Clone)]
pub struct LearnerOptions {
    /// The run's id (its iceoryx2 domain).
    pub run_id: String,
    /// The run's configuration.
    pub cfg: Valid,
    /// Where the run's files go.
    pub run_dir: PathBuf,
    /// Stop after this many seconds even if episodes remain (for fixed-time experiments).
    pub max_seconds: Option<f64>,
    /// Show a progress display.
    pub progress: bool,
    /// Transfer files the learning starts from (a fresh run only).
    pub init: colav_train::transfer::Init,
    /// Go on from the run directory's checkpoint instead of starting afresh.
    pub resume: bool,
}

/// Why the learner stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The configured episodes are done.
    EpisodesDone,
    /// `max_seconds` passed.
    TimeLimit,
    /// SIGINT or SIGTERM: the run is interrupted, not finished.
    Interrupted,
    /// No actor process was alive for `learner.no_actor_seconds` while episodes remained.
    NoActors,
    /// `run.until_solved`: the stop check found the task solved on its own episodes.
    Solved,
}

/// What the learner did; written as `learner.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LearnerSummary {
    /// NAF updates.
    pub updates: u64,
    /// Transitions inserted.
    pub inserted: u64,
    /// Episodes recorded.
    pub episodes: u64,
    /// Weight broadcasts.
    pub versions: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Sampled transitions per inserted one over the run.
    pub replay_ratio: f64,
    /// Per actor id and generation, `"<id>.<generation>"`.
    pub delivery: std::collections::BTreeMap<String, Delivery>,
    /// Batches, episode summaries and goodbyes refused, per cause.
    pub rejected: std::collections::BTreeMap<String, u64>,
    /// Why it stopped.
    pub stop: StopReason,
    /// Episodes the run had done when this learner resumed it (0 for a fresh run).
    pub resumed_at: u64,
    /// With `run.until_solved`: the episodes recorded when the stop check first found the task
    /// solved (checked every `run.eval_every` episodes on `run.stop_episodes` of its own).
    pub solved_at_episode: Option<u64>,
    /// The learner's seconds when it took the weights that check played (the checks play
    /// beside the learning, which goes on meanwhile).
    pub solved_at_seconds: Option<f64>,
    /// Seconds the stop checks took, on their own thread (and an unsolved run's last check of
    /// its last weights, in line).
    pub stop_check_seconds: f64,
    /// With `run.until_solved`: the best stop check of this process (the policy
    /// `model.safetensors` holds when the run never solved).
    pub best_stop_check: Option<colav_train::stop::Checked>,
}

/// What the learner's checkpoint keeps besides the model and the replay buffer.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct LearnerState {
    /// The minibatch sampler.
    pub sgd: colav_agent::SgdState,
    /// Weight broadcasts so far.
    pub version: u64,
    /// Episodes recorded.
    pub episodes: u64,
    /// Transitions held before the replay ratio counts (warm-up, or the transferred ones).
    pub min_size: u64,
    /// Per actor id, for resumed actors.
    pub actors: std::collections::BTreeMap<u32, ActorResume>,
    /// Seconds on `metrics.csv`'s clock, and the bytes of it the checkpoint covers.
    pub metrics_seconds: f64,
    /// See `metrics_seconds`.
    pub metrics_bytes: u64,
}

/// Why the learner failed.
#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    /// The transport failed.
    #[error(transparent)]
    Shm(#[from] ShmError),
    /// The remote transport failed.
    #[cfg(feature = "remote")]
    #[error(transparent)]
    Remote(#[from] colav_remote::RemoteError),
    /// `transport.listen` asks for actors on other hosts, which this build cannot take.
    #[cfg(not(feature = "remote"))]
    #[error("transport.listen: {}", colav_shm_types::REMOTE_NOT_BUILT)]
    NoRemote,
    /// The configuration is invalid or does not fit the actor-learner system.
    #[error(transparent)]
    Config(#[from] colav_config::ConfigError),
    /// The actor-learner system trains the COMAU task only.
    #[error("the actor-learner system trains the comau task (use train-sync for the pendulum)")]
    NotComau,
    /// A model file could not be written.
    #[error(transparent)]
    Model(#[from] colav_naf::model::ModelError),
    /// A replay file could not be written.
    #[error(transparent)]
    Replay(#[from] colav_agent::replay::file::ReplayFileError),
    /// The run directory could not be started.
    #[error(transparent)]
    RunDir(#[from] colav_run::RunDirError),
    /// A checkpoint could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// A transfer file was refused.
    #[error(transparent)]
    Transfer(#[from] colav_train::transfer::TransferError),
    /// The stop check's evaluation failed.
    #[error(transparent)]
    StopCheck(#[from] colav_train::TrainError),
    /// An update diverged.
    #[error(transparent)]
    Diverged(#[from] colav_agent::Diverged),
    /// The run to resume is done.
    #[error(
        "the run has recorded {done} episodes, as many as the {asked} it is to have; give more with --episodes to go on"
    )]
    Finished {
        /// Episodes the checkpoint recorded.
        done: u64,
        /// run.episodes.
        asked: u64,
    },
    /// A run file could not be written.
    #[error("cannot write {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> LearnerError + '_ {
    move |source| LearnerError::Io { path: path.display().to_string(), source }
}

/// The learning state: the agent, its minibatch step, the replay buffer, the broadcasts.
struct Learner {
    core: Learning,
    scale: f32,
    version: u64,
    epoch: u64,
    /// Where the replay ratio starts counting.
    min_size: u64,
    /// Per actor id, what earlier runs of this run did.
    resumed: std::collections::BTreeMap<u32, ActorResume>,
    resumed_at: u64,
}

impl Learner {
    /// A fresh learner, started from the transfer files if any.
    fn start(cfg: &Config, loaded: colav_train::transfer::Loaded) -> Self {
        let core = loaded.learning(cfg);
        let n = &cfg.naf;
        // Transferred transitions count toward the warm-up, not toward the replay ratio: they
        // would otherwise allow a burst of updates before any actor has delivered.
        let min_size = (n.warmup.max(n.batch_size) as u64).max(core.replay.inserted());
        Self::assemble(cfg, core, min_size)
    }

    /// A learner going on from a checkpoint: counters, ratio and generators as they were.
    fn restore(cfg: &Config, ck: colav_train::checkpoint::Checkpoint<LearnerState>) -> Self {
        let core = Learning::restore(cfg, &ck.model, ck.state.sgd, &ck.replay);
        let mut l = Self::assemble(cfg, core, ck.state.min_size);
        (l.version, l.resumed, l.resumed_at) =
            (ck.state.version, ck.state.actors, ck.state.episodes);
        l
    }

    fn assemble(cfg: &Config, core: Learning, min_size: u64) -> Self {
        Self {
            core,
            scale: cfg.reward.scale as f32,
            version: 0,
            epoch: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_millis() as u64)
                .unwrap_or(0),
            min_size,
            resumed: Default::default(),
            resumed_at: 0,
        }
    }

    /// The next version of the weights to every actor (remote ones as their rate bound allows,
    /// or at once with `force`).
    fn publish(&mut self, links: &mut Links<'_>, force: bool) -> Result<(), LearnerError> {
        self.version += 1;
        let params = &self.core.agent.online;
        let h = WeightsHeader {
            epoch: self.epoch,
            version: self.version,
            step: self.core.sgd.updates(),
            len: params.len() as u64,
        };
        links.publish(&h, params, force)
    }

    /// The model with the run's counters.
    fn model(&self, cfg: &Config) -> colav_naf::model::Model {
        let counters = [
            ("updates", self.core.sgd.updates().to_string()),
            ("version", self.version.to_string()),
            ("inserted", self.core.replay.inserted().to_string()),
        ];
        self.core.model(cfg, &counters)
    }

    /// Per actor id, the episodes done and generations used, earlier runs' included.
    fn actors(&self, ingest: &ingest::Ingest) -> std::collections::BTreeMap<u32, ActorResume> {
        let mut out = self.resumed.clone();
        for ((id, generation), d) in ingest.processes() {
            let a = out.entry(*id).or_default();
            a.generations = a.generations.max(generation + 1);
            a.episodes += d.episodes;
        }
        out
    }

    /// Everything a checkpoint holds, copied so that it can be written while training goes on:
    /// the copy is the only time updates stop.
    fn snapshot(
        &self,
        cfg: &Config,
        ingest: &ingest::Ingest,
        files: &mut RunFiles,
    ) -> Result<Snapshot, LearnerError> {
        files.metrics.flush().map_err(io(files.metrics.path()))?;
        let metrics_bytes =
            std::fs::metadata(files.metrics.path()).map_err(io(files.metrics.path()))?.len();
        let state = LearnerState {
            sgd: self.core.sgd.state(),
            version: self.version,
            episodes: ingest.episodes,
            min_size: self.min_size,
            actors: self.actors(ingest),
            metrics_seconds: files.metrics.seconds(),
            metrics_bytes,
        };
        Ok(Snapshot { model: self.model(cfg), replay: self.core.replay.image(), state })
    }
}

/// A checkpoint's contents, taken from the learner.
struct Snapshot {
    model: colav_naf::model::Model,
    replay: colav_agent::replay::ReplayImage,
    state: LearnerState,
}

impl Snapshot {
    /// Writes `checkpoint.safetensors`, then `model.safetensors` (what evaluation and a viewer
    /// read), each atomically.
    fn write(&self, dir: &RunDir) -> Result<(), LearnerError> {
        self.write_with_model(dir, &self.model)
    }

    /// [`Snapshot::write`], with `model` as `model.safetensors`.
    fn write_with_model(
        &self,
        dir: &RunDir,
        model: &colav_naf::model::Model,
    ) -> Result<(), LearnerError> {
        let path = dir.file(colav_run::CHECKPOINT);
        colav_train::checkpoint::save(&path, LEARNER_KIND, &self.model, &self.replay, &self.state)?;
        model.save(&dir.file(colav_run::MODEL))?;
        Ok(())
    }
}

/// Writes checkpoints on a thread of their own, one at a time; a failed write ends the run.
struct CheckpointWriter {
    dir: RunDir,
    job: Option<std::thread::JoinHandle<Result<(), LearnerError>>>,
}

impl CheckpointWriter {
    fn busy(&self) -> bool {
        self.job.as_ref().is_some_and(|j| !j.is_finished())
    }

    /// The result of the last write, once it is done.
    fn collect(&mut self, wait: bool) -> Result<(), LearnerError> {
        if (wait || !self.busy())
            && let Some(j) = self.job.take()
        {
            return j.join().expect("the checkpoint writer does not panic");
        }
        Ok(())
    }

    fn start(&mut self, snap: Snapshot) {
        let dir = self.dir.clone();
        self.job = Some(std::thread::spawn(move || {
            let t = Instant::now();
            let r = snap.write(&dir);
            let (ms, replay) = (t.elapsed().as_secs_f64() * 1e3, snap.replay.len());
            tracing::debug!(write_ms = ms, replay, "checkpoint written");
            r
        }));
    }
}

/// The run directory's files as the learner writes them.
struct RunFiles {
    dir: RunDir,
    metrics: Metrics,
}

impl RunFiles {
    fn create(dir: &Path, cfg: &Config) -> Result<Self, LearnerError> {
        let dir = RunDir::new(dir);
        let metrics = dir.create(cfg)?;
        Ok(Self { dir, metrics })
    }

    /// A resumed run's files: `metrics.csv` cut back to what the checkpoint covers.
    fn reopen(dir: &Path, cfg: &Config, state: &LearnerState) -> Result<Self, LearnerError> {
        let dir = RunDir::new(dir);
        let metrics = dir.reopen(cfg, state.metrics_bytes, state.metrics_seconds)?;
        Ok(Self { dir, metrics })
    }

    fn learner_row(&mut self, row: &LearnerRow) -> Result<(), LearnerError> {
        self.metrics.learner(row).map_err(io(self.metrics.path()))?;
        self.metrics.flush().map_err(io(self.metrics.path()))
    }
}

/// Runs the learner until the configured episodes are done, `max_seconds` pass, SIGINT or
/// SIGTERM arrives, or no actor is left; then tells the actors to stop, takes in their last
/// batches, and writes the final model, replay buffer and `learner.json`.
pub fn run_learner(opts: &LearnerOptions) -> Result<LearnerSummary, LearnerError> {
    let result = learn(opts);
    // Every port and node is dropped by now; what the domain left behind goes too.
    colav_shm_types::remove_domain_files(&opts.run_id);
    result
}

/// Where a learner starts from, checked whole.
#[allow(clippy::large_enum_variant)] // one of them, once a run
enum Start {
    /// A fresh run, with what the transfer files give it.
    Fresh(colav_train::transfer::Loaded),
    /// A run going on from its checkpoint.
    Resume(colav_train::checkpoint::Checkpoint<LearnerState>),
}

/// Every check the learner makes before it writes anything: the run id, the task, the
/// credentials file (with `transport.credentials`), the run directory (a fresh run's holds no run; a resumed run's checkpoint fits the configuration
/// and has episodes left) and the transfer files. `colav learner --check` (which launch.sh
/// runs before it creates or touches anything) makes exactly these.
pub fn check(opts: &LearnerOptions) -> Result<(), LearnerError> {
    preflight(opts).map(|_| ())
}

/// The remote actors' credentials, if any, fit the run; a build without the `remote` feature
/// refuses `transport.listen`.
fn check_remote(cfg: &colav_config::Config) -> Result<(), LearnerError> {
    #[cfg(feature = "remote")]
    {
        let creds = colav_remote::Credentials::named(&cfg.transport.credentials)?;
        if let Some(c) = creds
            && let Some(id) = c.actors().into_iter().find(|&id| id >= cfg.actors.count)
        {
            let message = format!(
                "they admit actor {id}, but the run's actor ids are 0 to {} (actors.count)",
                cfg.actors.count.saturating_sub(1)
            );
            let path = c.path.display().to_string();
            return Err(colav_remote::RemoteError::Credentials { path, message }.into());
        }
        Ok(())
    }
    #[cfg(not(feature = "remote"))]
    if cfg.transport.listen.is_empty() { Ok(()) } else { Err(LearnerError::NoRemote) }
}

fn preflight(opts: &LearnerOptions) -> Result<Start, LearnerError> {
    let cfg = &opts.cfg;
    colav_shm_types::check_run_id(&opts.run_id)?;
    if cfg.env.kind != EnvKind::Comau {
        return Err(LearnerError::NotComau);
    }
    check_remote(cfg)?;
    if opts.resume {
        let path = opts.run_dir.join(colav_run::CHECKPOINT);
        let ck = colav_train::checkpoint::load::<LearnerState>(&path, LEARNER_KIND)?;
        colav_agent::check_trains(&ck.model, cfg)?;
        if ck.state.episodes >= cfg.run.episodes as u64 {
            return Err(LearnerError::Finished {
                done: ck.state.episodes,
                asked: cfg.run.episodes as u64,
            });
        }
        Ok(Start::Resume(ck))
    } else {
        RunDir::new(&opts.run_dir).check_fresh()?;
        Ok(Start::Fresh(opts.init.load(cfg)?))
    }
}

fn learn(opts: &LearnerOptions) -> Result<LearnerSummary, LearnerError> {
    let cfg = &opts.cfg;
    let (mut l, files) = match preflight(opts)? {
        Start::Resume(ck) => {
            let files = RunFiles::reopen(&opts.run_dir, cfg, &ck.state)?;
            tracing::info!(
                episodes = ck.state.episodes,
                updates = ck.state.sgd.updates,
                replay = ck.replay.len(),
                "resuming from the checkpoint"
            );
            (Learner::restore(cfg, ck), files)
        }
        Start::Fresh(loaded) => {
            let files = RunFiles::create(&opts.run_dir, cfg)?;
            (Learner::start(cfg, loaded), files)
        }
    };
    let domain = Domain::join(&opts.run_id)?;
    let limits = Limits::for_run(
        cfg.actors.count as usize,
        l.core.agent.layout().n_params(),
        cfg.actors.queue_batches as usize,
    );
    let ports = domain.create_learner(limits)?;
    let mut links = Links::open(&ports, cfg)?;
    links.serve_actors(|| l.resumed.clone());
    l.publish(&mut links, true)?;
    let mut ingest = ingest::Ingest::new(cfg.run.episodes as u64, ingest::Admission::for_run(cfg));
    ingest.episodes = l.resumed_at;
    let limiter = limiter_for(cfg, l.min_size);
    let clock = session::Clock::new(cfg, opts.progress, &opts.run_dir, l.resumed_at);
    let domain = &domain;
    session::Session { opts, limiter, domain, links, l, ingest, files, clock }.run()
}

fn limiter_for(cfg: &Config, min_size: u64) -> RateLimiter {
    let n = &cfg.naf;
    RateLimiter {
        ratio: cfg.learner.replay_ratio,
        tolerance: cfg.learner.ratio_tolerance.max(n.batch_size as f64),
        min_size,
        batch: n.batch_size as u64,
    }
}

/// `run.until_solved`'s checks, each played on a thread of its own while the learner goes on
/// learning, one at a time: played in line, the checks stalled a run's learning for a tenth
/// of its time, while the second core stood mostly idle (docs/results/main-command.md). The
/// thread runs at a lower priority, so that it takes what the learner and the actors leave.
struct StopCheck {
    next: u64,
    seconds: f64,
    solved: Option<(u64, f64)>,
    checks: colav_train::stop::StopCheck,
    playing: Option<Playing>,
}

/// A check in play: the weights it plays, the learner's seconds when it started, its thread.
struct Playing {
    average: Vec<f32>,
    at_seconds: f64,
    started: Instant,
    job: std::thread::JoinHandle<Result<Option<Checked>, colav_train::TrainError>>,
}

/// The nice value of a stop check's thread (and the evaluation threads it starts, which
/// inherit it): under the learner's and the actors' 0.
const CHECK_NICE: i32 = 10;

impl StopCheck {
    /// No check yet; the first after `next` episodes.
    fn new(next: u64) -> Self {
        Self { next, seconds: 0.0, solved: None, checks: Default::default(), playing: None }
    }

    /// Starts a check of `agent`'s averaged weights after `episode` episodes, at the learner's
    /// `seconds`.
    fn start(&mut self, cfg: &Config, agent: &colav_naf::Naf<f32>, episode: u64, seconds: f64) {
        let (cfg, policy) = (cfg.clone(), agent.average_policy());
        let job = std::thread::spawn(move || {
            lower_priority(CHECK_NICE);
            colav_train::stop::play(&cfg, &policy, episode)
        });
        let average = agent.average.clone();
        self.playing = Some(Playing { average, at_seconds: seconds, started: Instant::now(), job });
    }

    /// The check in play, recorded once it is done (`wait`: waiting for it); whether it
    /// solved.
    fn collect(&mut self, cfg: &Config, wait: bool) -> Result<bool, LearnerError> {
        let Some(p) = self.playing.take_if(|p| wait || p.job.is_finished()) else {
            return Ok(false);
        };
        let checked = p.job.join().expect("a stop check does not panic")?;
        self.seconds += p.started.elapsed().as_secs_f64();
        let Some(c) = checked else { return Ok(false) };
        self.checks.record(cfg, c, &p.average);
        if !c.solved(cfg) {
            return Ok(false);
        }
        tracing::info!(episode = c.episode, seconds = p.at_seconds, "solved on the stop episodes");
        self.solved = Some((c.episode, p.at_seconds));
        Ok(true)
    }
}

/// Lowers the calling thread's priority to `nice` (Linux keeps a nice value per thread); a
/// check that cannot is played at the learner's.
fn lower_priority(nice: i32) {
    // SAFETY: setpriority takes plain integers; `who` 0 is the calling thread.
    let r = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) };
    if r != 0 {
        let error = std::io::Error::last_os_error().to_string();
        tracing::debug!(error, "stop check at the learner's priority");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A configuration whose every stop check passes: no obstacle, a reach radius wider than
    /// the workspace, a few short episodes.
    fn always_solved() -> Config {
        let mut c = Config::default();
        c.obstacle.enabled = false;
        c.target.reach_radius = 10.0;
        c.env.episode_steps = 20;
        c.run.stop_episodes = 4;
        c.naf.hidden = vec![16, 16];
        c
    }

    fn stop_check() -> StopCheck {
        StopCheck::new(0)
    }

    #[test]
    fn a_solved_check_keeps_the_weights_it_played_not_those_learned_while_it_played() {
        let cfg = always_solved();
        let mut l = colav_agent::Learning::fresh(&cfg);
        let mut c = stop_check();
        c.start(&cfg, &l.agent, 50, 1.5);
        let played = l.agent.average.clone();
        // The learning goes on while the check plays.
        l.agent.average.iter_mut().for_each(|w| *w += 1.0);
        assert!(c.collect(&cfg, true).unwrap(), "every check of this configuration passes");
        assert_eq!(c.solved, Some((50, 1.5)), "the episode and seconds of the weights played");
        assert_eq!(c.checks.best_average(), Some(&played[..]));
        assert!(c.playing.is_none());
        assert!(!c.collect(&cfg, true).unwrap(), "nothing is left in play");
    }

    #[test]
    fn a_check_that_does_not_pass_is_recorded_and_not_solved() {
        let mut cfg = always_solved();
        cfg.target.reach_radius = 1e-6;
        let l = colav_agent::Learning::fresh(&cfg);
        let mut c = stop_check();
        c.start(&cfg, &l.agent, 7, 0.5);
        assert!(!c.collect(&cfg, true).unwrap());
        assert_eq!(c.solved, None);
        let best = c.checks.best().expect("the check is recorded");
        assert_eq!((best.episode, best.reach_rate, best.behaviour_collision_rate), (7, 0.0, None));
    }
}
