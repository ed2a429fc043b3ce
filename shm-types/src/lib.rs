//! What crosses colav's process boundaries (docs/design.md §5): fixed-size `#[repr(C)]` payloads and
//! one set of factory functions that create (learner) or open (actors) every service with all
//! of its limits in one place.
//!
//! Each run lives in its own iceoryx2 domain: the run id becomes the prefix of every file
//! iceoryx2 creates, and every service name starts with `colav/<run id>/`, so two runs (or two
//! tests) never see each other.

use std::time::{Duration, Instant};

use iceoryx2::config::Config as IoxConfig;
use iceoryx2::node::NodeView;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::signal::SignalHandler;

mod check;
pub use check::{MAX_OBS, MAX_REWARD, Rejection, transition};

/// State size of the COMAU task.
pub const OBS: usize = 24;
/// Action size of the COMAU task.
pub const ACT: usize = 6;
/// Transitions per batch.
pub const BATCH: usize = 64;

/// Whether the `n`th refusal of a kind is logged: the first, then every thousandth, so that a
/// flood of them (a sender gone wrong, an attacker) cannot flood the log; the counts keep
/// every one.
pub fn logged(n: u64) -> bool {
    n == 1 || n.is_multiple_of(1000)
}

/// What a build without the `remote` feature says when asked for actors on other hosts.
pub const REMOTE_NOT_BUILT: &str = "this colav was built without remote actors (Zenoh); build it with `cargo build --release --bin colav --features colav-cli/remote`, as `launch.sh --listen` and scripts/remote-actors.sh do";

/// One transition (s, a, r, s', terminal).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("colav::Transition")]
#[repr(C)]
pub struct Transition {
    /// State.
    pub obs: [f32; OBS],
    /// Action taken.
    pub act: [f32; ACT],
    /// Reward (unscaled).
    pub reward: f32,
    /// 1 for a true terminal, 0 otherwise.
    pub terminal: u32,
    /// Next state.
    pub next_obs: [f32; OBS],
}

impl Default for Transition {
    fn default() -> Self {
        Self { obs: [0.0; OBS], act: [0.0; ACT], reward: 0.0, terminal: 0, next_obs: [0.0; OBS] }
    }
}

/// A batch of transitions from one actor, stamped with who made it and with which policy.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("colav::TransitionBatch")]
#[repr(C)]
pub struct TransitionBatch {
    /// Actor that produced it.
    pub actor_id: u32,
    /// Valid transitions at the front of `transitions`.
    pub count: u32,
    /// The actor's episode the first transition belongs to.
    pub episode_id: u64,
    /// Version of the weights that acted (the oldest in the batch).
    pub policy_version: u64,
    /// The actor's batch counter, from 0, so gaps and repeats are visible.
    pub seq: u64,
    /// The actor's process generation (restarts of one actor id differ here).
    pub generation: u64,
    /// The transitions.
    pub transitions: [Transition; BATCH],
}

impl Default for TransitionBatch {
    fn default() -> Self {
        Self {
            actor_id: 0,
            count: 0,
            episode_id: 0,
            policy_version: 0,
            seq: 0,
            generation: 0,
            transitions: [Transition::default(); BATCH],
        }
    }
}

/// A finished episode as an actor reports it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("colav::EpisodeSummary")]
#[repr(C)]
pub struct EpisodeSummary {
    /// Actor.
    pub actor_id: u32,
    /// 1 if the arm touched the obstacle.
    pub hit_obstacle: u32,
    /// 1 if the arm touched the floor.
    pub hit_floor: u32,
    /// The actor's process generation.
    pub generation: u32,
    /// Episode index within the actor.
    pub episode: u64,
    /// Steps taken.
    pub steps: u64,
    /// Sum of rewards.
    pub ret: f64,
    /// Final tip-target distance, metres.
    pub final_distance: f64,
    /// Smallest tip-target distance, metres.
    pub min_distance: f64,
    /// Smallest arm-obstacle clearance, metres.
    pub min_clearance: f64,
    /// Version of the weights that acted at the episode's start.
    pub policy_version: u64,
    /// Transitions the actor has published so far, this episode's included.
    pub transitions_sent: u64,
}

/// An actor's last word, sent after all its batches and episodes: the learner drains until
/// every actor has said it (or is known dead).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("colav::Goodbye")]
#[repr(C)]
pub struct Goodbye {
    /// Actor.
    pub actor_id: u32,
    /// The actor's process generation.
    pub generation: u32,
    /// Transitions it published.
    pub transitions_sent: u64,
    /// Episodes it finished.
    pub episodes: u64,
    /// Newest policy version it acted with.
    pub last_version: u64,
}

/// The header of a weight broadcast; the payload is the flat `[f32]` parameter vector.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("colav::WeightsHeader")]
#[repr(C)]
pub struct WeightsHeader {
    /// Learner process epoch (its start time in ms), so a restarted learner is recognised.
    pub epoch: u64,
    /// Policy version: increases with every broadcast.
    pub version: u64,
    /// Learner updates when these weights were taken.
    pub step: u64,
    /// Number of parameters.
    pub len: u64,
}

/// The learner's heartbeat and stop flag.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("colav::Control")]
#[repr(C)]
pub struct Control {
    /// Increases with every heartbeat.
    pub beat: u64,
    /// 1 asks every actor to stop.
    pub stop: u32,
    /// Learner process id.
    pub learner_pid: u32,
    /// Learner updates so far.
    pub updates: u64,
}

/// How often the learner beats, and how long an actor waits for a beat before it concludes the
/// learner is gone (it must stop within 2 s).
pub const HEARTBEAT: Duration = Duration::from_millis(100);
/// See [`HEARTBEAT`].
pub const LEARNER_TIMEOUT: Duration = Duration::from_millis(1500);

/// Limits of a run's services, fixed by the learner that creates them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Actor processes that may be alive at once (restarted ones included while the dead are
    /// being cleaned up).
    pub max_actors: usize,
    /// Parameters of the weight broadcast.
    pub n_params: usize,
    /// Transition batches a subscriber buffers before an actor's send must wait.
    pub transition_buffer: usize,
}

impl Limits {
    /// Limits for `actors` actors, a network of `n_params` parameters and a transition queue
    /// of `queue_per_actor` batches per actor (`actors.queue_batches`).
    pub fn for_run(actors: usize, n_params: usize, queue_per_actor: usize) -> Self {
        let transition_buffer = queue_per_actor.max(1) * actors.max(1);
        Self { max_actors: 2 * actors.max(1) + 2, n_params, transition_buffer }
    }
}

/// A failure of the shared-memory transport: which run, what was being done, and iceoryx2's
/// word for it.
#[derive(Debug, thiserror::Error)]
pub enum ShmError {
    /// An iceoryx2 call failed.
    #[error("run `{run_id}`: {what} failed: {message}")]
    Port {
        /// The run.
        run_id: String,
        /// What was being done.
        what: String,
        /// iceoryx2's error.
        message: String,
    },
    /// The run id cannot name files and services.
    #[error("run id `{0}` must be 1 to 40 characters of letters, digits and '-'")]
    RunId(String),
    /// SIGINT or SIGTERM arrived while waiting for the learner.
    #[error("run `{0}`: interrupted while waiting for the learner")]
    Interrupted(String),
    /// An actor found no learner.
    #[error(
        "run `{run_id}`: the learner's services did not appear within {seconds} s (last: {last})"
    )]
    NoLearner {
        /// The run.
        run_id: String,
        /// How long it waited.
        seconds: u64,
        /// The last failure.
        last: String,
    },
}

/// The error of iceoryx2 call `what` in run `run_id`; allocates only when there is one.
pub fn port_err<'a, E: std::fmt::Debug>(
    run_id: &'a str,
    what: &'a str,
) -> impl FnOnce(E) -> ShmError + 'a {
    move |e| ShmError::Port {
        run_id: run_id.to_string(),
        what: what.to_string(),
        message: format!("{e:?}"),
    }
}

/// A run's iceoryx2 domain: its node and the names of its services.
pub struct Domain {
    node: Node<ipc::Service>,
    config: IoxConfig,
    run_id: String,
}

/// The file-name prefix of a run's domain (what `launch.sh` removes from /dev/shm at the end).
pub fn domain_prefix(run_id: &str) -> String {
    format!("colav_{run_id}_")
}

/// Removes the files a run's domain left in /dev/shm and iceoryx2's folders (the global
/// management segment of each node outlives the node). Returns how many were removed.
pub fn remove_domain_files(run_id: &str) -> usize {
    domain_files(run_id)
        .into_iter()
        .filter(|p| {
            let gone =
                if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) }
                    .is_ok();
            // A node's folder (`nodes/<node id>/`) holds only that node's files: once they are
            // gone, so is it (remove_dir fails, harmlessly, on a folder that still holds some).
            if gone
                && let Some(parent) = p.parent()
                && parent.parent().is_some_and(|g| g.ends_with("nodes"))
            {
                let _ = std::fs::remove_dir(parent);
            }
            gone
        })
        .count()
}

/// Folders where iceoryx2 keeps a domain's files: the shared-memory segments, and its own
/// tree (nodes keep theirs in `nodes/<node id>/`, services in `services/`).
const DOMAIN_DIRS: [&str; 2] = ["/dev/shm", "/tmp/iceoryx2"];

/// Files of a run's domain that exist now, at any depth below iceoryx2's folders (for tests
/// and the launcher); a folder named with the prefix counts as one.
pub fn domain_files(run_id: &str) -> Vec<std::path::PathBuf> {
    let prefix = domain_prefix(run_id);
    let mut found = Vec::new();
    for dir in DOMAIN_DIRS {
        collect(std::path::Path::new(dir), &prefix, 0, &mut found);
    }
    found
}

fn collect(dir: &std::path::Path, prefix: &str, depth: u32, found: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let path = e.path();
        if e.file_name().to_string_lossy().starts_with(prefix) {
            found.push(path);
        } else if depth < 4 && e.file_type().is_ok_and(|t| t.is_dir()) {
            collect(&path, prefix, depth + 1, found);
        }
    }
}

/// Whether SIGINT or SIGTERM has arrived, for a process without a domain (a remote actor).
/// The first call installs the handlers that set the flag: until then SIGTERM ends the process
/// at once.
pub fn termination_requested() -> bool {
    SignalHandler::termination_requested()
}

/// Checks that a run id is usable in file and service names.
pub fn check_run_id(run_id: &str) -> Result<(), ShmError> {
    if run_id.is_empty()
        || run_id.len() > 40
        || !run_id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
    {
        return Err(ShmError::RunId(run_id.to_string()));
    }
    Ok(())
}

/// The services of a run as the learner holds them.
pub struct LearnerPorts {
    /// The run, for error messages.
    pub run_id: String,
    /// Actors' last words.
    pub goodbyes: Subscriber<ipc::Service, Goodbye, ()>,
    /// Transition batches from every actor.
    pub transitions: Subscriber<ipc::Service, TransitionBatch, ()>,
    /// Woken by an actor after each batch or episode.
    pub wakeup: iceoryx2::port::listener::Listener<ipc::Service>,
    /// Finished episodes.
    pub episodes: Subscriber<ipc::Service, EpisodeSummary, ()>,
    /// The weight broadcast.
    pub weights: Publisher<ipc::Service, [f32], WeightsHeader>,
    /// Heartbeat and stop flag.
    pub control: Publisher<ipc::Service, Control, ()>,
}

/// The services of a run as an actor holds them.
pub struct ActorPorts {
    /// The run, for error messages.
    pub run_id: String,
    /// Where the last word goes.
    pub goodbyes: Publisher<ipc::Service, Goodbye, ()>,
    /// Where transition batches go.
    pub transitions: Publisher<ipc::Service, TransitionBatch, ()>,
    /// Wakes the learner.
    pub wakeup: iceoryx2::port::notifier::Notifier<ipc::Service>,
    /// Where finished episodes go.
    pub episodes: Publisher<ipc::Service, EpisodeSummary, ()>,
    /// The latest weights.
    pub weights: Subscriber<ipc::Service, [f32], WeightsHeader>,
    /// The learner's heartbeat and stop flag.
    pub control: Subscriber<ipc::Service, Control, ()>,
}

impl Domain {
    /// Joins (or starts) the domain of run `run_id`. From here on the process catches SIGINT
    /// and SIGTERM, so that it can say goodbye before it goes ([`Domain::termination_requested`]).
    pub fn join(run_id: &str) -> Result<Self, ShmError> {
        check_run_id(run_id)?;
        // iceoryx2 installs its signal handlers on the first look at the signal flag, not when a
        // node or waitset is made; until then SIGTERM would end the process at once. Look now
        // (nothing can be pending yet: it would have ended the process).
        SignalHandler::termination_requested();
        let mut config = IoxConfig::default();
        config.global.prefix = iceoryx2::prelude::FileName::new(domain_prefix(run_id).as_bytes())
            .map_err(port_err(run_id, "naming the domain"))?;
        let node = NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(port_err(run_id, "creating the iceoryx2 node"))?;
        Ok(Self { node, config, run_id: run_id.to_string() })
    }

    /// Whether SIGINT or SIGTERM has arrived: the flag the handlers set, read without a
    /// system call (`Node::wait(0)` would sleep), so the actor can look every 64 steps.
    pub fn termination_requested(&self) -> bool {
        SignalHandler::termination_requested()
    }

    /// Other live processes in the domain (actors, as the learner sees them).
    pub fn alive_peers(&self) -> usize {
        let me = self.node.id();
        let mut n = 0;
        let _ = Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Alive(view) = &state
                && view.id() != me
            {
                n += 1;
            }
            CallbackProgression::Continue
        });
        n
    }

    /// The node (for cleanup of dead peers).
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    fn name(&self, service: &str) -> Result<ServiceName, ShmError> {
        format!("colav/{}/{service}", self.run_id)
            .as_str()
            .try_into()
            .map_err(port_err(&self.run_id, "service name"))
    }

    /// Removes what dead peers (e.g. a SIGKILLed actor) left behind; how many it removed.
    pub fn cleanup_dead(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }

    /// A many-to-one queue that never loses a sample: a full buffer makes the sender wait
    /// (bounded) instead of overwriting. Creates the service and the learner's subscriber.
    fn lossless_queue<T: std::fmt::Debug + ZeroCopySend + 'static>(
        &self,
        service: &str,
        senders: usize,
        buffer: usize,
    ) -> Result<Subscriber<ipc::Service, T, ()>, ShmError> {
        let what = format!("the {service} queue");
        self.node
            .service_builder(&self.name(service)?)
            .publish_subscribe::<T>()
            .max_publishers(senders)
            .max_subscribers(1)
            .subscriber_max_buffer_size(buffer)
            .enable_safe_overflow(false)
            .history_size(0)
            .max_nodes(senders + 2)
            .create()
            .map_err(port_err(&self.run_id, &what))?
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(port_err(&self.run_id, &what))
    }

    /// An actor's sender on a [`Domain::lossless_queue`]: a send that finds the queue full
    /// waits up to `send_wait`, then fails and is retried by the caller.
    fn lossless_sender<T: std::fmt::Debug + ZeroCopySend + 'static>(
        &self,
        service: &str,
        send_wait: Duration,
    ) -> Result<Publisher<ipc::Service, T, ()>, ShmError> {
        use iceoryx2::port::BackpressureAction;
        use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
        let what = format!("opening the {service} queue");
        let bounded = move |info: &iceoryx2::port::BackpressureInfo| {
            if info.elapsed_time < send_wait {
                // iceoryx2 retries at once, yielding in between: an actor whose queue is full
                // would spin on sched_yield on the learner's core for as long as the learner
                // takes to drain it. A sleep that doubles from 20 us to 1 ms between tries
                // gives the core back, late by at most 1 ms of the 60-odd ms a batch waits.
                std::thread::sleep(retry_pause(info.retries));
                BackpressureAction::Retry
            } else {
                BackpressureAction::DiscardDataAndFail
            }
        };
        self.node
            .service_builder(&self.name(service)?)
            .publish_subscribe::<T>()
            .open()
            .map_err(port_err(&self.run_id, &what))?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(bounded)
            .create()
            .map_err(port_err(&self.run_id, &what))
    }

    /// Creates every service of the run with its limits and the learner's ports.
    pub fn create_learner(&self, limits: Limits) -> Result<LearnerPorts, ShmError> {
        let n = limits.max_actors;
        let weights = self
            .node
            .service_builder(&self.name("weights")?)
            .publish_subscribe::<[f32]>()
            .user_header::<WeightsHeader>()
            .max_publishers(1)
            .max_subscribers(n + 1)
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .max_nodes(n + 2)
            .create()
            .map_err(port_err(&self.run_id, "creating the weights service"))?;
        let control = self
            .node
            .service_builder(&self.name("control")?)
            .publish_subscribe::<Control>()
            .max_publishers(1)
            .max_subscribers(n + 1)
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .max_nodes(n + 2)
            .create()
            .map_err(port_err(&self.run_id, "creating the control service"))?;
        let wakeup = self
            .node
            .service_builder(&self.name("wakeup")?)
            .event()
            .max_notifiers(n)
            .max_listeners(1)
            .max_nodes(n + 2)
            .create()
            .map_err(port_err(&self.run_id, "creating the wakeup event"))?;
        Ok(LearnerPorts {
            run_id: self.run_id.clone(),
            transitions: self.lossless_queue("transitions", n, limits.transition_buffer)?,
            episodes: self.lossless_queue("episodes", n, 1024)?,
            goodbyes: self.lossless_queue("goodbyes", n, 256)?,
            weights: weights
                .publisher_builder()
                .initial_max_slice_len(limits.n_params)
                .max_loaned_samples(2)
                .create()
                .map_err(port_err(&self.run_id, "weights publisher"))?,
            control: control
                .publisher_builder()
                .create()
                .map_err(port_err(&self.run_id, "control publisher"))?,
            wakeup: wakeup
                .listener_builder()
                .create()
                .map_err(port_err(&self.run_id, "wakeup listener"))?,
        })
    }

    /// Opens the run's services (waiting up to `timeout` for the learner to create them) and
    /// an actor's ports. Sends wait at most `send_wait` for room, then fail (and are retried by
    /// the caller), so an actor never blocks for long on a stalled learner.
    pub fn open_actor(
        &self,
        timeout: Duration,
        send_wait: Duration,
    ) -> Result<ActorPorts, ShmError> {
        let start = Instant::now();
        loop {
            match self.try_open_actor(send_wait) {
                Ok(p) => return Ok(p),
                Err(e) if start.elapsed() >= timeout => {
                    return Err(ShmError::NoLearner {
                        run_id: self.run_id.clone(),
                        seconds: timeout.as_secs(),
                        last: e.to_string(),
                    });
                }
                Err(_) if self.termination_requested() => {
                    return Err(ShmError::Interrupted(self.run_id.clone()));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }

    fn try_open_actor(&self, send_wait: Duration) -> Result<ActorPorts, ShmError> {
        let weights = self
            .node
            .service_builder(&self.name("weights")?)
            .publish_subscribe::<[f32]>()
            .user_header::<WeightsHeader>()
            .open()
            .map_err(port_err(&self.run_id, "opening the weights service"))?;
        let control = self
            .node
            .service_builder(&self.name("control")?)
            .publish_subscribe::<Control>()
            .open()
            .map_err(port_err(&self.run_id, "opening the control service"))?;
        let wakeup = self
            .node
            .service_builder(&self.name("wakeup")?)
            .event()
            .open()
            .map_err(port_err(&self.run_id, "opening the wakeup event"))?;
        Ok(ActorPorts {
            run_id: self.run_id.clone(),
            transitions: self.lossless_sender("transitions", send_wait)?,
            episodes: self.lossless_sender("episodes", send_wait)?,
            goodbyes: self.lossless_sender("goodbyes", send_wait)?,
            weights: weights
                .subscriber_builder()
                .create()
                .map_err(port_err(&self.run_id, "weights subscriber"))?,
            control: control
                .subscriber_builder()
                .create()
                .map_err(port_err(&self.run_id, "control subscriber"))?,
            wakeup: wakeup
                .notifier_builder()
                .create()
                .map_err(port_err(&self.run_id, "wakeup notifier"))?,
        })
    }
}

/// How long a full queue's sender sleeps before its `retries`-th try: 20 us, doubling, at
/// most 1 ms.
pub fn retry_pause(retries: u64) -> Duration {
    Duration::from_micros(20u64 << retries.min(6)).min(Duration::from_millis(1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    /// The shared-memory contract: a change here must be deliberate (actor and learner of
    /// different builds would misread each other).
    #[test]
    fn payload_layouts_are_fixed() {
        assert_eq!(size_of::<Transition>(), 4 * (OBS + ACT + 1 + 1 + OBS));
        assert_eq!(size_of::<Transition>(), 224);
        assert_eq!(align_of::<Transition>(), 4);
        assert_eq!(offset_of!(Transition, act), 96);
        assert_eq!(offset_of!(Transition, reward), 120);
        assert_eq!(offset_of!(Transition, terminal), 124);
        assert_eq!(offset_of!(Transition, next_obs), 128);
        assert_eq!(size_of::<TransitionBatch>(), 40 + BATCH * 224);
        assert_eq!(align_of::<TransitionBatch>(), 8);
        assert_eq!(offset_of!(TransitionBatch, count), 4);
        assert_eq!(offset_of!(TransitionBatch, episode_id), 8);
        assert_eq!(offset_of!(TransitionBatch, policy_version), 16);
        assert_eq!(offset_of!(TransitionBatch, seq), 24);
        assert_eq!(offset_of!(TransitionBatch, generation), 32);
        assert_eq!(offset_of!(TransitionBatch, transitions), 40);
        assert_eq!(size_of::<EpisodeSummary>(), 80);
        assert_eq!(offset_of!(EpisodeSummary, hit_floor), 8);
        assert_eq!(size_of::<Goodbye>(), 32);
        assert_eq!(offset_of!(Goodbye, transitions_sent), 8);
        assert_eq!(offset_of!(EpisodeSummary, generation), 12);
        assert_eq!(offset_of!(EpisodeSummary, ret), 32);
        assert_eq!(offset_of!(EpisodeSummary, transitions_sent), 72);
        assert_eq!(size_of::<WeightsHeader>(), 32);
        assert_eq!(offset_of!(WeightsHeader, len), 24);
        assert_eq!(size_of::<Control>(), 24);
        assert_eq!(offset_of!(Control, learner_pid), 12);
        assert_eq!(offset_of!(Control, updates), 16);
    }

    #[test]
    fn run_ids_are_checked() {
        assert!(check_run_id("20261213-0530-ab12").is_ok());
        for bad in ["", "a/b", "a b", "x".repeat(41).as_str(), "ü"] {
            assert!(check_run_id(bad).is_err(), "{bad}");
        }
        assert_eq!(domain_prefix("r1"), "colav_r1_");
    }
}
