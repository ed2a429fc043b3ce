//! An actor (docs/design.md §5): waits for the first weights, then runs the episode loop in its own
//! COMAU environment with the exploring NAF policy, as train-sync does, with an adder and a
//! weights client over a [`Link`]: [`LinkAdder`] delivers transitions in batches and each
//! finished episode, [`LinkWeights`] picks up newer weights between steps without blocking.
//! The link is the learner's iceoryx2 services on this host ([`ShmLink`]) or Zenoh to a learner
//! on another ([`ZenohLink`]). It stops on the learner's stop flag, on SIGINT or SIGTERM
//! (saying goodbye first), or by itself when the learner is gone: at once when its process (or,
//! remotely, its presence token) is gone, after `actors.learner_patience_seconds` when it is
//! alive but silent (stopped, or stalled by a long checkpoint or a busy machine).

use std::time::{Duration, Instant};

use colav_agent::acting::{Adder, Explorer, NafActor, VariableClient};
use colav_agent::seeds::ActingSeeds;
use colav_config::{Config, Valid};
use colav_env::ComauEnv;
use colav_episode::{EpisodeStats, Flow, Outcome, Transition, run_episode};
use colav_naf::Policy;
#[cfg(feature = "remote")]
mod zenoh_link;

use colav_shm_types::{
    ActorPorts, BATCH, Control, Domain, EpisodeSummary, Goodbye, LEARNER_TIMEOUT, ShmError,
    TransitionBatch, port_err,
};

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
    /// The remote transport failed.
    #[cfg(feature = "remote")]
    #[error(transparent)]
    Remote(#[from] colav_remote::RemoteError),
    /// `transport.connect` asks for a learner on another host, which this build cannot reach.
    #[cfg(not(feature = "remote"))]
    #[error("transport.connect: {}", colav_shm_types::REMOTE_NOT_BUILT)]
    NoRemote,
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

/// The learner's liveness as seen through its heartbeat, whatever carries it.
struct Heartbeat {
    last_beat: u64,
    seen_at: Instant,
    learner_pid: Option<u32>,
    patience: Duration,
    warned_at: Option<Instant>,
}

impl Heartbeat {
    fn new(patience: Duration) -> Self {
        Self { last_beat: 0, seen_at: Instant::now(), learner_pid: None, patience, warned_at: None }
    }

    /// A heartbeat: Some(reason) when it says stop.
    fn observe(&mut self, c: &Control) -> Option<StopReason> {
        if c.stop != 0 {
            return Some(StopReason::Stopped);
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
        None
    }

    /// A silent learner that `alive` says is gone is gone; one that lives is slow, and is
    /// waited for up to the patience bound.
    fn judge_silence(&mut self, alive: impl FnOnce(Option<u32>) -> bool) -> Option<StopReason> {
        let silent = self.seen_at.elapsed();
        if silent <= LEARNER_TIMEOUT {
            return None;
        }
        if !alive(self.learner_pid) {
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

/// What an actor needs of its transport: iceoryx2 on this host ([`ShmLink`]), or Zenoh to a
/// learner on another ([`ZenohLink`]).
pub trait Link {
    /// Some(reason) when the actor must stop: the learner said so, a signal came, or the
    /// learner is gone.
    fn check(&mut self) -> Result<Option<StopReason>, ActorError>;
    /// The newest weights into `policy`, if newer ones came; their version.
    fn take_weights(&mut self, policy: &mut Policy) -> Result<Option<u64>, ActorError>;
    /// One try at delivering `b` (its `seq` after the last delivered one's); false when there
    /// is no room yet, after a bounded wait: the caller checks and tries again.
    fn try_send(&mut self, b: &TransitionBatch) -> Result<bool, ActorError>;
    /// A finished episode, after its batches.
    fn send_episode(&mut self, e: &EpisodeSummary) -> Result<(), ActorError>;
    /// The last word, after everything else this actor sent.
    fn goodbye(&mut self, g: &Goodbye) -> Result<(), ActorError>;
}

/// The actor's link to a learner on this host: the run's iceoryx2 services, and the learner's
/// process id to tell a dead learner from a slow one.
pub struct ShmLink<'d> {
    domain: &'d Domain,
    ports: ActorPorts,
    beat: Heartbeat,
}

impl Link for ShmLink<'_> {
    fn check(&mut self) -> Result<Option<StopReason>, ActorError> {
        if self.domain.termination_requested() {
            return Ok(Some(StopReason::Signal));
        }
        let p = &self.ports;
        while let Some(c) =
            p.control.receive().map_err(port_err(&p.run_id, "reading the control channel"))?
        {
            if let Some(r) = self.beat.observe(&c) {
                return Ok(Some(r));
            }
        }
        Ok(self.beat.judge_silence(|pid| pid.is_some_and(process_alive)))
    }

    fn take_weights(&mut self, policy: &mut Policy) -> Result<Option<u64>, ActorError> {
        let p = &self.ports;
        let mut version = None;
        while let Some(sample) =
            p.weights.receive().map_err(port_err(&p.run_id, "receiving weights"))?
        {
            if sample.payload().len() != policy.params().len() {
                return Err(ActorError::Weights {
                    run_id: p.run_id.clone(),
                    got: sample.payload().len(),
                    want: policy.params().len(),
                });
            }
            policy.set_params(sample.payload());
            version = Some(sample.user_header().version);
        }
        Ok(version)
    }

    fn try_send(&mut self, b: &TransitionBatch) -> Result<bool, ActorError> {
        let p = &self.ports;
        let sample = p.transitions.loan_uninit().map_err(port_err(&p.run_id, "loaning a batch"))?;
        // Nobody took it (the learner is gone or not connected yet), or its queue stayed full
        // for the bounded wait (actors.send_wait_ms): not delivered.
        let delivered = matches!(sample.write_payload(*b).send(), Ok(n) if n > 0);
        if delivered {
            let _ = p.wakeup.notify();
        }
        Ok(delivered)
    }

    fn send_episode(&mut self, e: &EpisodeSummary) -> Result<(), ActorError> {
        let p = &self.ports;
        p.episodes.send_copy(*e).map_err(port_err(&p.run_id, "sending an episode summary"))?;
        let _ = p.wakeup.notify();
        Ok(())
    }

    fn goodbye(&mut self, g: &Goodbye) -> Result<(), ActorError> {
        let p = &self.ports;
        p.goodbyes.send_copy(*g).map_err(port_err(&p.run_id, "saying goodbye"))?;
        let _ = p.wakeup.notify();
        Ok(())
    }
}

/// The actor's noise scale: its entry of `actors.noise_scales`, else `noise.scale`.
pub fn noise_scale(cfg: &Config, actor_id: u32) -> f64 {
    let s = &cfg.actors.noise_scales;
    if s.is_empty() { cfg.noise.scale } else { s[actor_id as usize % s.len()] }
}

/// Runs an actor until it is told to stop, the learner is gone, or its episodes are done: over
/// shared memory, or over Zenoh when `transport.connect` names a learner on another host.
pub fn run_actor(opts: &ActorOptions) -> Result<ActorReport, ActorError> {
    let patience = Duration::from_secs_f64(opts.cfg.actors.learner_patience_seconds);
    let interrupted =
        ActorReport { episodes: 0, transitions: 0, last_version: 0, reason: StopReason::Signal };
    let endpoint = &opts.cfg.transport.connect;
    if !endpoint.is_empty() {
        #[cfg(feature = "remote")]
        return zenoh_link::run(opts, endpoint, patience);
        #[cfg(not(feature = "remote"))]
        return Err(ActorError::NoRemote);
    }
    let domain = Domain::join(&opts.run_id)?;
    let send_wait = Duration::from_millis(opts.cfg.actors.send_wait_ms);
    let ports = match domain.open_actor(Duration::from_secs(30), send_wait) {
        Err(ShmError::Interrupted(_)) => return Ok(interrupted),
        other => other?,
    };
    let mut link = ShmLink { domain: &domain, ports, beat: Heartbeat::new(patience) };
    run_on(opts, &mut link)
}

/// The episodes on `link`, then the goodbye (unless the learner is gone).
fn run_on<L: Link>(opts: &ActorOptions, link: &mut L) -> Result<ActorReport, ActorError> {
    let report = act(opts, link)?;
    if report.reason != StopReason::LearnerGone {
        // The last word: the learner drains until every actor has said it.
        link.goodbye(&Goodbye {
            actor_id: opts.actor_id,
            generation: opts.generation() as u32,
            transitions_sent: report.transitions,
            episodes: report.episodes,
            last_version: report.last_version,
        })?;
    }
    Ok(report)
}

/// This actor's exploring policy with the adder and weights client of its link.
type LinkActor<'l, L> = NafActor<Policy, LinkAdder<'l, L>, LinkWeights>;

fn act<L: Link>(opts: &ActorOptions, link: &mut L) -> Result<ActorReport, ActorError> {
    let cfg = &opts.cfg;
    let layout = colav_agent::layout_for(cfg);
    let mut policy = Policy::new(layout.clone(), vec![0.0; layout.n_params()]);
    let mut report =
        ActorReport { episodes: 0, transitions: 0, last_version: 0, reason: StopReason::Done };

    // The first weights: the learner's next broadcast or beat brings them (iceoryx2's history
    // of 1), or its queryable does (Zenoh).
    let version = loop {
        if let Some(v) = link.take_weights(&mut policy)? {
            break v;
        }
        if let Some(r) = link.check()? {
            report.reason = r;
            return Ok(report);
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    tracing::info!(actor = opts.actor_id, version, "first weights received");

    let seeds = ActingSeeds::actor(cfg.run.seed, opts.actor_id, opts.generation());
    let mut noise_cfg = cfg.noise.clone();
    noise_cfg.scale = noise_scale(cfg, opts.actor_id);
    let explorer = Explorer::new(&noise_cfg, layout.act_dim, seeds.noise);
    let step_cost = Duration::from_secs_f64(cfg.env.step_cost_ms / 1e3);
    let adder = LinkAdder::new(link, opts.actor_id, opts.generation(), step_cost);
    let weights = LinkWeights { version };
    let mut actor: LinkActor<L> = NafActor::new(policy, explorer, adder, weights, layout.act_dim);
    let mut env = ComauEnv::new(&cfg.training_scene())?;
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

/// The actor's variable client: the newest weights its link brought, taken between steps
/// without waiting for them.
pub struct LinkWeights {
    version: u64,
}

impl<'l, L: Link> VariableClient<Policy, LinkAdder<'l, L>> for LinkWeights {
    fn version(&self) -> u64 {
        self.version
    }

    fn update(
        &mut self,
        policy: &mut Policy,
        adder: &mut LinkAdder<'l, L>,
    ) -> Result<Flow, ActorError> {
        if let Some(v) = adder.link.take_weights(policy)? {
            self.version = v;
        }
        Ok(Flow::Continue)
    }
}

/// The actor's adder: transitions in batches of [`BATCH`] (an episode's last batch may be
/// shorter), each delivered losslessly, and each finished episode's statistics; it checks on
/// the learner every 64 steps (every step when steps cost time) and while a send waits.
pub struct LinkAdder<'l, L> {
    link: &'l mut L,
    batch: Box<TransitionBatch>,
    steps: u64,
    sent: u64,
    stop: Option<StopReason>,
    step_cost: Duration,
}

impl<'l, L: Link> LinkAdder<'l, L> {
    fn new(link: &'l mut L, actor_id: u32, generation: u64, step_cost: Duration) -> Self {
        let batch =
            Box::new(TransitionBatch { actor_id, generation, ..TransitionBatch::default() });
        Self { link, batch, steps: 0, sent: 0, stop: None, step_cost }
    }

    /// Delivers the batch, checking on the learner between tries.
    fn send_batch(&mut self) -> Result<Flow, ActorError> {
        while !self.link.try_send(&self.batch)? {
            if let Some(r) = self.link.check()? {
                return Ok(self.stopping(r));
            }
        }
        self.sent += self.batch.count as u64;
        self.batch.seq += 1;
        self.batch.count = 0;
        Ok(Flow::Continue)
    }

    fn stopping(&mut self, r: StopReason) -> Flow {
        self.stop = Some(r);
        Flow::Stop
    }
}

impl<L: Link> Adder for LinkAdder<'_, L> {
    type Error = ActorError;

    fn add(&mut self, t: &Transition<'_>, version: u64) -> Result<Flow, ActorError> {
        if !self.step_cost.is_zero() {
            // The simulated simulator's time for this step (env.step_cost_ms).
            std::thread::sleep(self.step_cost);
        }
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
        let due = self.steps.is_multiple_of(64) || !self.step_cost.is_zero();
        if due && let Some(r) = self.link.check()? {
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
        self.link.send_episode(&EpisodeSummary {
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
        })?;
        // Every batch of this episode went first; the next episode's first batch starts a new
        // episode id.
        self.batch.episode_id = episode + 1;
        Ok(Flow::Continue)
    }
}
