//! An actor (DESIGN.md §5): waits for the first weights, then runs the episode loop in its own
//! COMAU environment with the exploring NAF policy, as train-sync does, but with the
//! shared-memory adapters: [`ShmAdder`] publishes transitions in batches and each finished
//! episode, [`ShmWeights`] picks up newer weights between steps without blocking. It stops on
//! the learner's stop flag, on SIGINT or SIGTERM (saying goodbye first), or by itself when the
//! learner is gone: at once when its process is dead, after `actors.learner_patience_seconds`
//! when it is alive but silent (stopped, or stalled by a long checkpoint or a busy machine).

use std::time::{Duration, Instant};

use colav_config::{Config, Valid};
use colav_env::ComauEnv;
use colav_episode::{EpisodeStats, Flow, Outcome, Transition, run_episode};
use colav_naf::Policy;
use colav_shm_types::{
    ActorPorts, BATCH, Domain, EpisodeSummary, Goodbye, LEARNER_TIMEOUT, ShmError, TransitionBatch,
    port_err,
};
use colav_train::acting::{Adder, Explorer, NafActor, VariableClient};
use colav_train::seeds::ActingSeeds;

/// How an actor runs.
#[derive(Debug, Clone)]
pub struct ActorOptions {
    /// The run's id (its iceoryx2 domain).
    pub run_id: String,
    /// This actor's index.
    pub actor_id: u32,
    /// Incremented by the launcher at each restart of this actor id, so seeds differ.
    pub generation: u64,
    /// The run's configuration.
    pub cfg: Valid,
    /// Stop after this many episodes (None: until the learner stops).
    pub max_episodes: Option<u64>,
    /// What this actor id did before the run was resumed: its episodes go on from there (the
    /// noise scale keeps decaying), its generations after those used.
    pub resumed: colav_train::checkpoint::ActorResume,
}

impl ActorOptions {
    /// The generation this process runs as: its restart count after the resumed ones.
    pub fn generation(&self) -> u64 {
        self.resumed.generations + self.generation
    }
}

/// Why the actor stopped and what it did.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorReport {
    /// Episodes finished.
    pub episodes: u64,
    /// Transitions published.
    pub transitions: u64,
    /// Newest policy version it acted with.
    pub last_version: u64,
    /// Why it stopped.
    pub reason: StopReason,
}

/// Why an actor stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The learner asked.
    Stopped,
    /// SIGINT or SIGTERM.
    Signal,
    /// The learner's process is gone, or stayed silent past the patience bound.
    LearnerGone,
    /// `max_episodes` reached.
    Done,
}

/// Why an actor failed.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    /// The transport failed.
    #[error(transparent)]
    Shm(#[from] ShmError),
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] colav_config::ConfigError),
    /// The broadcast weights do not fit this actor's network.
    #[error("run `{run_id}`: broadcast weights have {got} parameters, this actor's network {want}")]
    Weights {
        /// The run.
        run_id: String,
        /// Parameters received.
        got: usize,
        /// Parameters expected.
        want: usize,
    },
    /// Cannot happen: the actor has no observers that write.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// Whether process `pid` exists and is not a zombie (a dead child its parent has not reaped).
fn process_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the command name in parentheses, which may itself hold spaces.
        Ok(stat) => stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.trim_start().chars().next())
            .is_some_and(|state| state != 'Z' && state != 'X'),
        Err(_) => false,
    }
}

/// The learner's liveness as seen through its heartbeat, and the process's own signals.
struct Heartbeat<'a> {
    domain: &'a Domain,
    last_beat: u64,
    seen_at: Instant,
    learner_pid: Option<u32>,
    patience: Duration,
    warned_at: Option<Instant>,
}

impl<'a> Heartbeat<'a> {
    fn new(domain: &'a Domain, patience: Duration) -> Self {
        Self {
            domain,
            last_beat: 0,
            seen_at: Instant::now(),
            learner_pid: None,
            patience,
            warned_at: None,
        }
    }

    /// Reads the control channel: Some(reason) when the actor must stop.
    fn check(&mut self, ports: &ActorPorts) -> Result<Option<StopReason>, ShmError> {
        if self.domain.termination_requested() {
            return Ok(Some(StopReason::Signal));
        }
        while let Some(c) = ports
            .control
            .receive()
            .map_err(port_err(&ports.run_id, "reading the control channel"))?
        {
            if c.stop != 0 {
                return Ok(Some(StopReason::Stopped));
            }
            self.learner_pid = Some(c.learner_pid);
            if c.beat != self.last_beat {
                if let Some(t) = self.warned_at.take() {
                    tracing::info!(
                        silent_s = (t - self.seen_at).as_secs_f64(),
                        "the learner beats again"
                    );
                }
                self.last_beat = c.beat;
                self.seen_at = Instant::now();
            }
        }
        Ok(self.judge_silence())
    }

    /// A silent learner whose process is gone is dead; one whose process lives is slow, and
    /// is waited for up to the patience bound.
    fn judge_silence(&mut self) -> Option<StopReason> {
        let silent = self.seen_at.elapsed();
        if silent <= LEARNER_TIMEOUT {
            return None;
        }
        let alive = self.learner_pid.is_some_and(process_alive);
        if !alive {
            tracing::warn!(
                silent_s = silent.as_secs_f64(),
                pid = self.learner_pid,
                "the learner is gone"
            );
            return Some(StopReason::LearnerGone);
        }
        if silent > self.patience {
            tracing::warn!(
                silent_s = silent.as_secs_f64(),
                "the learner lives but stayed silent past actors.learner_patience_seconds"
            );
            return Some(StopReason::LearnerGone);
        }
        if self.warned_at.is_none_or(|t| t.elapsed() >= Duration::from_secs(5)) {
            tracing::warn!(
                silent_s = silent.as_secs_f64(),
                pid = self.learner_pid,
                "the learner is alive but silent; waiting"
            );
            self.warned_at = Some(Instant::now());
        }
        None
    }
}

/// The actor's noise scale: its entry of `actors.noise_scales`, else `noise.scale`.
pub fn noise_scale(cfg: &Config, actor_id: u32) -> f64 {
    let s = &cfg.actors.noise_scales;
    if s.is_empty() { cfg.noise.scale } else { s[actor_id as usize % s.len()] }
}

/// Runs an actor until it is told to stop, the learner is gone, or its episodes are done.
pub fn run_actor(opts: &ActorOptions) -> Result<ActorReport, ActorError> {
    let domain = Domain::join(&opts.run_id)?;
    let send_wait = Duration::from_millis(opts.cfg.actors.send_wait_ms);
    let ports = match domain.open_actor(Duration::from_secs(30), send_wait) {
        Err(ShmError::Interrupted(_)) => {
            let reason = StopReason::Signal;
            return Ok(ActorReport { episodes: 0, transitions: 0, last_version: 0, reason });
        }
        other => other?,
    };
    let patience = Duration::from_secs_f64(opts.cfg.actors.learner_patience_seconds);
    let mut beat = Heartbeat::new(&domain, patience);
    let report = act(opts, &ports, &mut beat)?;
    if report.reason != StopReason::LearnerGone {
        // The last word: the learner drains until every actor has said it.
        let bye = Goodbye {
            actor_id: opts.actor_id,
            generation: opts.generation() as u32,
            transitions_sent: report.transitions,
            episodes: report.episodes,
            last_version: report.last_version,
        };
        ports.goodbyes.send_copy(bye).map_err(port_err(&ports.run_id, "saying goodbye"))?;
        let _ = ports.wakeup.notify();
    }
    Ok(report)
}

/// This actor's exploring policy with the shared-memory adder and weights client.
type ShmActor<'p, 'd> = NafActor<Policy, ShmAdder<'p, 'd>, ShmWeights<'p>>;

fn act(
    opts: &ActorOptions,
    ports: &ActorPorts,
    beat: &mut Heartbeat<'_>,
) -> Result<ActorReport, ActorError> {
    let cfg = &opts.cfg;
    let layout = colav_train::layout_for(cfg);
    let mut policy = Policy::new(layout.clone(), vec![0.0; layout.n_params()]);
    let mut weights = ShmWeights { ports, version: 0 };
    let mut report =
        ActorReport { episodes: 0, transitions: 0, last_version: 0, reason: StopReason::Done };

    // The first weights: the history of 1 reaches us on the learner's next broadcast or beat.
    while !weights.take(&mut policy)? {
        if let Some(r) = beat.check(ports)? {
            report.reason = r;
            return Ok(report);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    tracing::info!(actor = opts.actor_id, version = weights.version, "first weights received");

    let seeds = ActingSeeds::actor(cfg.run.seed, opts.actor_id, opts.generation());
    let mut noise_cfg = cfg.noise.clone();
    noise_cfg.scale = noise_scale(cfg, opts.actor_id);
    let explorer = Explorer::new(&noise_cfg, layout.act_dim, seeds.noise);
    let adder = ShmAdder::new(ports, beat, opts.actor_id, opts.generation());
    let mut actor: ShmActor = NafActor::new(policy, explorer, adder, weights, layout.act_dim);
    let mut env = ComauEnv::new(&cfg.scene())?;
    loop {
        let episode = opts.resumed.episodes + report.episodes;
        let outcome = run_episode(
            &mut env,
            episode,
            seeds.episode(episode),
            cfg.target.reach_radius,
            &mut actor,
            &mut [],
        )?;
        report.transitions = actor.adder.sent;
        report.last_version = actor.variables.version;
        if let Outcome::Stopped(_) = outcome {
            report.reason = actor.adder.stop.unwrap_or(StopReason::Stopped);
            return Ok(report);
        }
        report.episodes += 1;
        if opts.max_episodes.is_some_and(|m| report.episodes >= m) {
            report.reason = StopReason::Done;
            return Ok(report);
        }
    }
}

/// The actor's variable client: the newest broadcast weights, taken between steps without
/// waiting for them.
pub struct ShmWeights<'p> {
    ports: &'p ActorPorts,
    version: u64,
}

impl ShmWeights<'_> {
    /// Copies the newest broadcast weights into `policy`; whether there were any.
    fn take(&mut self, policy: &mut Policy) -> Result<bool, ActorError> {
        let mut got = false;
        while let Some(sample) = self
            .ports
            .weights
            .receive()
            .map_err(port_err(&self.ports.run_id, "receiving weights"))?
        {
            if sample.payload().len() != policy.params().len() {
                return Err(ActorError::Weights {
                    run_id: self.ports.run_id.clone(),
                    got: sample.payload().len(),
                    want: policy.params().len(),
                });
            }
            policy.set_params(sample.payload());
            self.version = sample.user_header().version;
            got = true;
        }
        Ok(got)
    }
}

impl<'p, 'd> VariableClient<Policy, ShmAdder<'p, 'd>> for ShmWeights<'_> {
    fn version(&self) -> u64 {
        self.version
    }

    fn update(
        &mut self,
        policy: &mut Policy,
        _: &mut ShmAdder<'p, 'd>,
    ) -> Result<Flow, ActorError> {
        self.take(policy)?;
        Ok(Flow::Continue)
    }
}

/// The actor's adder: transitions in batches of [`BATCH`] (an episode's last batch may be
/// shorter), each sent losslessly, and each finished episode's statistics; it watches the
/// learner's heartbeat every 64 steps and while a send waits.
pub struct ShmAdder<'p, 'd> {
    ports: &'p ActorPorts,
    beat: &'p mut Heartbeat<'d>,
    batch: Box<TransitionBatch>,
    steps: u64,
    sent: u64,
    stop: Option<StopReason>,
}

impl<'p, 'd> ShmAdder<'p, 'd> {
    fn new(
        ports: &'p ActorPorts,
        beat: &'p mut Heartbeat<'d>,
        actor_id: u32,
        generation: u64,
    ) -> Self {
        let batch =
            Box::new(TransitionBatch { actor_id, generation, ..TransitionBatch::default() });
        Self { ports, beat, batch, steps: 0, sent: 0, stop: None }
    }

    /// Publishes the batch losslessly: a send that finds the learner's buffer full waits a
    /// bounded time, then is retried, checking the heartbeat in between.
    fn send_batch(&mut self) -> Result<Flow, ActorError> {
        loop {
            let sample = self
                .ports
                .transitions
                .loan_uninit()
                .map_err(port_err(&self.ports.run_id, "loaning a batch"))?;
            match sample.write_payload(*self.batch).send() {
                // Delivered into the learner's queue.
                Ok(n) if n > 0 => {
                    let _ = self.ports.wakeup.notify();
                    self.sent += self.batch.count as u64;
                    self.batch.seq += 1;
                    self.batch.count = 0;
                    return Ok(Flow::Continue);
                }
                // Nobody took it (the learner is gone or not connected yet), or its queue stayed
                // full for the bounded wait: look at the heartbeat and try again.
                _ => {
                    if let Some(r) = self.beat.check(self.ports)? {
                        return Ok(self.stopping(r));
                    }
                }
            }
        }
    }

    fn stopping(&mut self, r: StopReason) -> Flow {
        self.stop = Some(r);
        Flow::Stop
    }
}

impl Adder for ShmAdder<'_, '_> {
    type Error = ActorError;

    fn add(&mut self, t: &Transition<'_>, version: u64) -> Result<Flow, ActorError> {
        let b = &mut self.batch;
        if b.count == 0 {
            b.policy_version = version;
        }
        let slot = &mut b.transitions[b.count as usize];
        slot.obs.copy_from_slice(t.obs);
        slot.act.copy_from_slice(t.action);
        slot.reward = t.reward as f32;
        slot.terminal = t.terminal as u32;
        slot.next_obs.copy_from_slice(t.next_obs);
        b.count += 1;
        self.steps += 1;
        if (b.count as usize == BATCH || t.last) && self.send_batch()? == Flow::Stop {
            return Ok(Flow::Stop);
        }
        if self.steps.is_multiple_of(64)
            && let Some(r) = self.beat.check(self.ports)?
        {
            return Ok(self.stopping(r));
        }
        Ok(Flow::Continue)
    }

    fn end_episode(
        &mut self,
        episode: u64,
        s: &EpisodeStats,
        version: u64,
    ) -> Result<Flow, ActorError> {
        let summary = EpisodeSummary {
            actor_id: self.batch.actor_id,
            generation: self.batch.generation as u32,
            hit_obstacle: s.hit_obstacle as u32,
            hit_floor: s.hit_floor as u32,
            episode,
            steps: s.steps as u64,
            ret: s.ret,
            final_distance: s.final_distance,
            min_distance: s.min_distance,
            min_clearance: s.min_clearance,
            policy_version: version,
            transitions_sent: self.sent,
        };
        self.ports
            .episodes
            .send_copy(summary)
            .map_err(port_err(&self.ports.run_id, "sending an episode summary"))?;
        let _ = self.ports.wakeup.notify();
        // Every batch of this episode went first; the next episode's first batch starts a new
        // episode id.
        self.batch.episode_id = episode + 1;
        Ok(Flow::Continue)
    }
}
