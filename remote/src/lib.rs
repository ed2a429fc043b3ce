//! colav's actors on other hosts (docs/design.md §5): the actor-learner contract of the
//! shared-memory transport, over Zenoh's TCP transport.
//!
//! The learner listens as a Zenoh router; remote actors connect as clients (multicast and
//! gossip scouting off: explicit endpoints only). Every key starts with `colav/<run id>/`, so
//! two runs on one router exchange nothing; what an actor sends is under `…/actor/<id>/`, so
//! that the access control of [`auth`] can confine each actor's credentials to its own keys,
//! and the learner refuses a payload whose actor id is not its key's.
//!
//! Exactly once across a broken link: an actor keeps each batch until the learner acknowledges
//! it, sends at most `window` batches beyond what the learner has taken in (the link's flow
//! control, so that a learner held back by its replay ratio never makes Zenoh's queues block),
//! and sends again what was not received when acknowledgements stop coming; the learner takes
//! batches of each actor process in sequence only, so a repeat or an early one is dropped and
//! the ack says where it stands. Weights are broadcast as they change (at most every
//! `transport.weights_every_ms`) and served for the latest by a queryable, so a new actor acts
//! with current weights at once; presence is by liveliness tokens.

mod auth;
pub mod wire;

pub use auth::{ACTOR_USER, Credentials, MIN_PASSWORD, actor_user};

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use colav_shm_types::{Control, EpisodeSummary, Goodbye, TransitionBatch, WeightsHeader};
use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::handlers::{FifoChannel, FifoChannelHandler, RingChannel, RingChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::Queryable;
use zenoh::sample::{Sample, SampleKind};

pub use wire::{Ack, WireError};

/// A failure of the Zenoh transport.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// A Zenoh call failed.
    #[error("run `{run_id}`: {what} failed: {message}")]
    Zenoh {
        /// The run.
        run_id: String,
        /// What was being done.
        what: String,
        /// Zenoh's error.
        message: String,
    },
    /// No learner of the run answered at the endpoint.
    #[error("run `{run_id}`: no learner answered at {endpoint} within {seconds} s ({message})")]
    NoLearner {
        /// The run.
        run_id: String,
        /// Where it was looked for.
        endpoint: String,
        /// How long it was waited for.
        seconds: u64,
        /// The last word of Zenoh or the learner.
        message: String,
    },
    /// A credentials file that cannot be used.
    #[error("credentials file {path}: {message}")]
    Credentials {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A message from the other side does not decode.
    #[error("run `{run_id}`: {source}")]
    Wire {
        /// The run.
        run_id: String,
        /// What is wrong with it.
        source: WireError,
    },
}

fn no_learner(
    run_id: &str,
    endpoint: &str,
    timeout: Duration,
) -> impl FnOnce(zenoh::Error) -> RemoteError {
    let (run_id, endpoint) = (run_id.to_string(), endpoint.to_string());
    move |e| RemoteError::NoLearner {
        run_id,
        endpoint,
        seconds: timeout.as_secs(),
        message: e.to_string(),
    }
}

fn zerr<'a, E: std::fmt::Display>(
    run_id: &'a str,
    what: &'a str,
) -> impl FnOnce(E) -> RemoteError + 'a {
    move |e| RemoteError::Zenoh {
        run_id: run_id.to_string(),
        what: what.to_string(),
        message: e.to_string(),
    }
}

/// How long an actor waits for acknowledgements before it sends again what was not received.
pub const RESEND_AFTER: Duration = Duration::from_secs(1);

/// The keys of a run.
pub(crate) struct Keys(String);

impl Keys {
    pub(crate) fn new(run_id: &str) -> Self {
        Self(format!("colav/{run_id}"))
    }
    pub(crate) fn key(&self, what: &str) -> String {
        format!("{}/{what}", self.0)
    }
    /// What actor `id` sends: its `transitions`, `episodes` and `goodbye`.
    pub(crate) fn actor(&self, id: u32, what: &str) -> String {
        format!("{}/actor/{id}/{what}", self.0)
    }
    /// Every actor's `what`, for the learner's subscribers.
    pub(crate) fn actors(&self, what: &str) -> String {
        format!("{}/actor/*/{what}", self.0)
    }
    fn ack(&self, (actor, generation): Process) -> String {
        format!("{}/ack/{actor}/{generation}", self.0)
    }
    fn actor_token(&self, (actor, generation): Process) -> String {
        format!("{}/alive/actor/{actor}/{generation}", self.0)
    }
}

/// An actor process: its id and generation.
pub type Process = (u32, u64);

/// The actor id of a key `…/actor/<id>/<what>`.
fn sender_of(key: &str) -> Option<u32> {
    let mut parts = key.rsplit('/');
    parts.next()?;
    parts.next()?.parse().ok()
}

/// The process of a presence token's key (`…/alive/actor/<id>/<generation>`).
fn process_of(key: &str) -> Option<Process> {
    let mut parts = key.rsplit('/');
    let generation = parts.next()?.parse().ok()?;
    Some((parts.next()?.parse().ok()?, generation))
}

/// Which side a Zenoh configuration is for.
enum Side<'a> {
    /// The learner's router, listening on the endpoint.
    Listen(&'a str),
    /// Actor `actor`'s client, connecting to the endpoint (waiting up to `timeout` for it at
    /// the start, and connecting again, for as long as it runs, after a broken link).
    Connect { endpoint: &'a str, timeout: Duration, actor: u32 },
}

/// The Zenoh configuration of one side.
fn config(
    run_id: &str,
    side: Side<'_>,
    creds: Option<&Credentials>,
) -> Result<zenoh::Config, RemoteError> {
    let mut c = zenoh::Config::default();
    match (&side, creds) {
        (Side::Listen(_), Some(creds)) => {
            auth::router(&mut c, run_id, creds).map_err(|message| RemoteError::Zenoh {
                run_id: run_id.to_string(),
                what: "configuring Zenoh's authentication".into(),
                message,
            })?
        }
        (Side::Connect { actor, .. }, Some(creds)) => auth::client(&mut c, creds, *actor)?,
        (_, None) => {}
    }
    let listen = matches!(side, Side::Listen(_));
    let mut set = |key: &str, value: String| {
        c.insert_json5(key, &value).map_err(zerr(run_id, &format!("configuring Zenoh ({key})")))
    };
    set("mode", if listen { "\"router\"" } else { "\"client\"" }.into())?;
    set("scouting/multicast/enabled", "false".into())?;
    set("scouting/gossip/enabled", "false".into())?;
    // Zenoh closes a link whose blocking sends waited 5 s; a link that is down for that long
    // (TCP keeps the data) must come back with its session, not lose what was queued.
    set("transport/link/tx/queue/congestion_control/block/wait_before_close", "60000000".into())?;
    // After an outage TCP resends on its backed-off timer, seconds after the link is back (up
    // to 6 s after a 5 s outage from a 200 ms timeout, more on a loaded host whose timeout has
    // grown): with Zenoh's 10 s lease such a session expired although the link was up again.
    // 30 s keeps it; a peer that dies without closing its socket is noticed that much later.
    set("transport/link/tx/lease", "30000".into())?;
    match side {
        Side::Listen(l) => set("listen/endpoints", format!("[\"{l}\"]"))?,
        Side::Connect { endpoint, timeout, .. } => {
            set("connect/endpoints", format!("[\"{endpoint}\"]"))?;
            set("connect/timeout_ms", timeout.as_millis().to_string())?;
        }
    }
    Ok(c)
}

/// A publisher on `key` with congestion control `cc`; `what` names it in errors.
fn publisher(
    session: &zenoh::Session,
    run_id: &str,
    key: String,
    cc: CongestionControl,
    what: &str,
) -> Result<Publisher<'static>, RemoteError> {
    session
        .declare_publisher(key)
        .congestion_control(cc)
        .wait()
        .map_err(zerr(run_id, &format!("declaring {what}")))
}

/// What arrived of one actor process, in sequence, and not yet taken in.
#[derive(Default)]
struct Pending {
    ack: Ack,
    queue: VecDeque<Box<TransitionBatch>>,
    done: bool,
}

/// What the link counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Batches that arrived out of sequence or twice (sent again after a stall) and were dropped.
    pub dropped_repeats: u64,
    /// Messages that did not decode.
    pub malformed: u64,
    /// Payloads whose actor id is not the one of the key they came under (which the access
    /// control confines to that actor's credentials): dropped.
    pub misattributed: u64,
}

/// The learner's side: a Zenoh router on the listen endpoint.
pub struct LearnerLink {
    run_id: String,
    keys: Keys,
    session: zenoh::Session,
    transitions: Subscriber<FifoChannelHandler<Sample>>,
    episodes: Subscriber<FifoChannelHandler<Sample>>,
    actors: Subscriber<FifoChannelHandler<Sample>>,
    goodbyes: Arc<Mutex<Vec<Goodbye>>>,
    weights: Publisher<'static>,
    control: Publisher<'static>,
    latest: Arc<Mutex<Option<ZBytes>>>,
    weights_every: Duration,
    last_weights: Option<Instant>,
    pending: BTreeMap<Process, Pending>,
    live: BTreeSet<String>,
    stats: LinkStats,
    documents: Arc<Mutex<BTreeMap<String, String>>>,
    _queryables: [Queryable<()>; 3],
    _token: LivelinessToken,
}

impl LearnerLink {
    /// Listens on `endpoint` (`tcp/ADDR:PORT`) for the actors of run `run_id`, broadcasting
    /// weights at most every `weights_every`; [`LearnerLink::serve`] adds documents for actors
    /// to [`fetch`].
    pub fn listen(
        run_id: &str,
        endpoint: &str,
        weights_every: Duration,
        creds: Option<&Credentials>,
    ) -> Result<Self, RemoteError> {
        let keys = Keys::new(run_id);
        let what = format!("listening on {endpoint}");
        let session = zenoh::open(config(run_id, Side::Listen(endpoint), creds)?)
            .wait()
            .map_err(zerr(run_id, &what))?;
        let fifo = |key: String, what: &str| {
            session
                .declare_subscriber(key)
                .with(FifoChannel::new(4096))
                .wait()
                .map_err(zerr(run_id, what))
        };
        let transitions = fifo(keys.actors("transitions"), "subscribing to transitions")?;
        let episodes = fifo(keys.actors("episodes"), "subscribing to episodes")?;
        let actors = session
            .liveliness()
            .declare_subscriber(keys.key("alive/actor/**"))
            .history(true)
            .with(FifoChannel::new(1024))
            .wait()
            .map_err(zerr(run_id, "watching remote actors"))?;
        // What goes to the actors never blocks the learner: a lost heartbeat or ack is
        // repeated, lost weights are superseded.
        let drop = CongestionControl::Drop;
        let weights =
            publisher(&session, run_id, keys.key("weights"), drop, "the weight broadcast")?;
        let control = publisher(&session, run_id, keys.key("control"), drop, "the heartbeat")?;
        let latest = Arc::new(Mutex::new(None::<ZBytes>));
        let served = latest.clone();
        let latest_q = session
            .declare_queryable(keys.key("weights/latest"))
            .callback(move |q| {
                let w = served.lock().expect("the weights lock").clone();
                if let Some(w) = w {
                    let _ = q.reply(q.key_expr().clone(), w).wait();
                }
            })
            .wait()
            .map_err(zerr(run_id, "serving the latest weights"))?;
        let goodbyes = Arc::new(Mutex::new(Vec::new()));
        let said = goodbyes.clone();
        // A goodbye is a query, so that the actor knows it arrived before it goes.
        let goodbye_q = session
            .declare_queryable(keys.actors("goodbye"))
            .callback(move |q| {
                let bytes = q.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
                let sender = sender_of(q.key_expr().as_str());
                match wire::decode_goodbye(&bytes) {
                    Ok(g) if Some(g.actor_id) != sender => {
                        tracing::warn!(actor = g.actor_id, key = %q.key_expr(), "a goodbye under another actor's key refused");
                        let _ = q.reply_err("not this key's actor").wait();
                    }
                    Ok(g) => {
                        said.lock().expect("the goodbye lock").push(g);
                        let _ = q.reply(q.key_expr().clone(), "ok").wait();
                    }
                    Err(e) => {
                        tracing::warn!(error = %e, "a goodbye that does not decode");
                        let _ = q.reply_err(e.to_string()).wait();
                    }
                }
            })
            .wait()
            .map_err(zerr(run_id, "taking goodbyes"))?;
        let documents = Arc::new(Mutex::new(BTreeMap::<String, String>::new()));
        let docs = documents.clone();
        let docs_q = session
            .declare_queryable(keys.key("doc/*"))
            .callback(move |q| {
                let name = q.key_expr().as_str().rsplit('/').next().unwrap_or_default();
                let text = docs.lock().expect("the documents lock").get(name).cloned();
                if let Some(text) = text {
                    let _ = q.reply(q.key_expr().clone(), text).wait();
                }
            })
            .wait()
            .map_err(zerr(run_id, "serving documents"))?;
        let token = session
            .liveliness()
            .declare_token(keys.key("alive/learner"))
            .wait()
            .map_err(zerr(run_id, "declaring the learner's presence"))?;
        tracing::info!(endpoint, "listening for remote actors");
        Ok(Self {
            run_id: run_id.to_string(),
            keys,
            transitions,
            episodes,
            actors,
            goodbyes,
            weights,
            control,
            latest,
            weights_every,
            last_weights: None,
            pending: BTreeMap::new(),
            live: BTreeSet::new(),
            stats: LinkStats::default(),
            documents,
            _queryables: [latest_q, goodbye_q, docs_q],
            _token: token,
            session,
        })
    }

    /// Serves `text` as document `name` (a key chunk: letters, digits, '-', '_') to actors that
    /// [`fetch`] it, replacing what was served under that name.
    pub fn serve(&self, name: &str, text: String) {
        self.documents.lock().expect("the documents lock").insert(name.to_string(), text);
    }

    /// What the link counted.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// Remote actor processes whose presence token is up.
    pub fn live_actors(&self) -> usize {
        self.live.len()
    }

    /// Takes what arrived into the per-actor sequences and acknowledges it; notes actors that
    /// came and went. Call it often: batches wait in Zenoh's queue until it runs.
    pub fn poll(&mut self) {
        let mut arrived = BTreeSet::new();
        while let Ok(Some(s)) = self.transitions.try_recv() {
            match wire::decode_batch(&s.payload().to_bytes()) {
                Ok(b) if self.own(&s, b.actor_id) => {
                    arrived.insert(self.arrived(b));
                }
                Ok(_) => {}
                Err(e) => self.malformed(&e),
            }
        }
        for p in arrived {
            self.ack(p);
        }
        self.watch_actors();
    }

    fn arrived(&mut self, b: Box<TransitionBatch>) -> Process {
        let p = (b.actor_id, b.generation);
        let pending = self.pending.entry(p).or_default();
        if b.seq == pending.ack.received {
            pending.ack.received += 1;
            pending.queue.push_back(b);
        } else {
            self.stats.dropped_repeats += 1;
            tracing::debug!(actor = p.0, generation = p.1, seq = b.seq, "repeat dropped");
        }
        p
    }

    /// Whether a payload of actor `actor` came under that actor's key; counted and logged
    /// when not.
    fn own(&mut self, s: &Sample, actor: u32) -> bool {
        let key = s.key_expr().as_str();
        if sender_of(key) == Some(actor) {
            return true;
        }
        self.stats.misattributed += 1;
        if self.stats.misattributed == 1 || self.stats.misattributed.is_multiple_of(1000) {
            tracing::warn!(
                actor,
                key,
                n = self.stats.misattributed,
                "a payload under another actor's key dropped"
            );
        }
        false
    }

    fn malformed(&mut self, e: &WireError) {
        self.stats.malformed += 1;
        tracing::warn!(error = %e, "a remote message that does not decode was dropped");
    }

    fn ack(&self, p: Process) {
        if let Some(pending) = self.pending.get(&p) {
            let bytes = wire::encode_ack(&pending.ack);
            let _ = self
                .session
                .put(self.keys.ack(p), bytes)
                .congestion_control(CongestionControl::Drop)
                .wait();
        }
    }

    fn watch_actors(&mut self) {
        while let Ok(Some(s)) = self.actors.try_recv() {
            let key = s.key_expr().as_str().to_string();
            match s.kind() {
                SampleKind::Put => {
                    tracing::info!(token = key, "a remote actor joined");
                    self.live.insert(key);
                }
                SampleKind::Delete => {
                    // Its goodbye may wait, not yet taken, beside the ones already taken.
                    let said = process_of(&key).is_some_and(|p| {
                        self.pending.get(&p).is_some_and(|q| q.done)
                            || self
                                .goodbyes
                                .lock()
                                .expect("the goodbye lock")
                                .iter()
                                .any(|g| (g.actor_id, g.generation as u64) == p)
                    });
                    if said {
                        tracing::info!(token = key, "a remote actor left after its goodbye");
                    } else {
                        tracing::warn!(token = key, "a remote actor vanished without a goodbye");
                    }
                    self.live.remove(&key);
                }
            }
        }
    }

    /// Every batch that arrived, in sequence per actor process, to `take`; acknowledged as
    /// taken in. Returns how many.
    pub fn take_batches(&mut self, mut take: impl FnMut(&TransitionBatch)) -> u64 {
        let mut n = 0;
        let mut taken = Vec::new();
        for (p, pending) in &mut self.pending {
            if pending.queue.is_empty() {
                continue;
            }
            while let Some(b) = pending.queue.pop_front() {
                take(&b);
                pending.ack.consumed = b.seq + 1;
                n += 1;
            }
            taken.push(*p);
        }
        for p in taken {
            self.ack(p);
        }
        n
    }

    /// Every episode summary that arrived, to `take`.
    pub fn take_episodes(&mut self, mut take: impl FnMut(EpisodeSummary)) {
        while let Ok(Some(s)) = self.episodes.try_recv() {
            match wire::decode_episode(&s.payload().to_bytes()) {
                Ok(e) if self.own(&s, e.actor_id) => take(e),
                Ok(_) => {}
                Err(e) => self.malformed(&e),
            }
        }
    }

    /// Every goodbye that arrived, to `take`.
    pub fn take_goodbyes(&mut self, mut take: impl FnMut(Goodbye)) {
        let said = std::mem::take(&mut *self.goodbyes.lock().expect("the goodbye lock"));
        for g in said {
            if let Some(p) = self.pending.get_mut(&(g.actor_id, g.generation as u64)) {
                p.done = true;
            }
            take(g);
        }
    }

    /// Broadcasts the weights when `weights_every` has passed since the last broadcast (or
    /// always, with `force`), and keeps them for the queryable.
    pub fn publish_weights(
        &mut self,
        h: &WeightsHeader,
        params: &[f32],
        force: bool,
    ) -> Result<(), RemoteError> {
        if !force && self.last_weights.is_some_and(|t| t.elapsed() < self.weights_every) {
            return Ok(());
        }
        self.last_weights = Some(Instant::now());
        let bytes = ZBytes::from(wire::encode_weights(h, params));
        *self.latest.lock().expect("the weights lock") = Some(bytes.clone());
        self.weights.put(bytes).wait().map_err(zerr(&self.run_id, "broadcasting the weights"))
    }

    /// The heartbeat (and stop flag), and every unfinished actor's ack again, so that a lost
    /// one is repaired.
    pub fn beat(&self, c: &Control) -> Result<(), RemoteError> {
        self.control
            .put(wire::encode_control(c))
            .wait()
            .map_err(zerr(&self.run_id, "sending the heartbeat"))?;
        for (p, pending) in &self.pending {
            if !pending.done {
                self.ack(*p);
            }
        }
        Ok(())
    }
}

/// Documents `names` that the learner of run `run_id` at `endpoint` serves (its configuration,
/// say, so that a remote actor has no copy of the file to keep in step), in order, over one
/// session of actor `actor`, waiting up to `timeout` for them all.
pub fn fetch(
    run_id: &str,
    endpoint: &str,
    actor: u32,
    names: &[&str],
    timeout: Duration,
    creds: Option<&Credentials>,
) -> Result<Vec<String>, RemoteError> {
    let side = Side::Connect { endpoint, timeout, actor };
    let session = zenoh::open(config(run_id, side, creds)?)
        .wait()
        .map_err(no_learner(run_id, endpoint, timeout))?;
    let start = Instant::now();
    let mut texts = Vec::with_capacity(names.len());
    for name in names {
        loop {
            let replies = session
                .get(Keys::new(run_id).key(&format!("doc/{name}")))
                .timeout(Duration::from_millis(500))
                .wait()
                .map_err(zerr(run_id, &format!("asking for the learner's {name}")))?;
            if let Some(s) = replies.recv().ok().and_then(|r| r.into_result().ok()) {
                texts.push(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned());
                break;
            }
            if start.elapsed() >= timeout {
                return Err(RemoteError::NoLearner {
                    run_id: run_id.to_string(),
                    endpoint: endpoint.to_string(),
                    seconds: timeout.as_secs(),
                    message: format!(
                        "a router answers, but no learner of this run serves its {name}"
                    ),
                });
            }
        }
    }
    let _ = session.close().wait();
    Ok(texts)
}

/// A remote actor's side: a Zenoh client of the learner's router.
pub struct ActorLink {
    run_id: String,
    id: u32,
    keys: Keys,
    session: zenoh::Session,
    batches: Publisher<'static>,
    episodes: Publisher<'static>,
    acks: Subscriber<RingChannelHandler<Sample>>,
    weights: Subscriber<RingChannelHandler<Sample>>,
    control: Subscriber<RingChannelHandler<Sample>>,
    learner: Subscriber<FifoChannelHandler<Sample>>,
    learner_present: bool,
    got_weights: bool,
    unacked: VecDeque<(u64, ZBytes)>,
    ack: Ack,
    next_seq: u64,
    progress_at: Instant,
    window: u64,
    resent: u64,
    refused: Refused,
    /// Where broadcast weights are decoded before they are checked.
    scratch: Vec<f32>,
    _token: LivelinessToken,
}

/// What an actor refused of what arrived: it keeps going on what it had.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Refused {
    /// Weight broadcasts of the wrong shape, that do not decode, or that hold a NaN or an
    /// infinity: the actor keeps its last good weights.
    pub weights: u64,
    /// Control messages that do not decode: ignored, as if they had not come.
    pub control: u64,
}

/// Counts a refusal in `n`; logs the first and then every thousandth, so that a flood of
/// them cannot flood the log.
fn refuse(n: &mut u64, what: &str, why: &dyn std::fmt::Display) {
    *n += 1;
    if *n == 1 || n.is_multiple_of(1000) {
        tracing::warn!(refused = *n, reason = %why, "{what} refused; the actor goes on as it was");
    }
}

impl ActorLink {
    /// Connects actor process `process` of run `run_id` to the learner at `endpoint`, waiting
    /// up to `timeout` for it; at most `window` batches beyond what the learner took in.
    pub fn connect(
        run_id: &str,
        endpoint: &str,
        process: Process,
        window: u64,
        timeout: Duration,
        creds: Option<&Credentials>,
    ) -> Result<Self, RemoteError> {
        let keys = Keys::new(run_id);
        let side = Side::Connect { endpoint, timeout, actor: process.0 };
        let session = zenoh::open(config(run_id, side, creds)?)
            .wait()
            .map_err(no_learner(run_id, endpoint, timeout))?;
        // A full queue waits, never drops: the default (Drop) would lose data silently.
        let block = CongestionControl::Block;
        let (id, transitions) = (process.0, "the transition sender");
        let batches =
            publisher(&session, run_id, keys.actor(id, "transitions"), block, transitions)?;
        let episodes =
            publisher(&session, run_id, keys.actor(id, "episodes"), block, "the episode sender")?;
        let latest = |key: String, what: &str| {
            session
                .declare_subscriber(key)
                .with(RingChannel::new(1))
                .wait()
                .map_err(zerr(run_id, what))
        };
        let acks = latest(keys.ack(process), "subscribing to acks")?;
        let weights = latest(keys.key("weights"), "subscribing to the weights")?;
        let control = latest(keys.key("control"), "subscribing to the heartbeat")?;
        let learner = session
            .liveliness()
            .declare_subscriber(keys.key("alive/learner"))
            .history(true)
            .with(FifoChannel::new(64))
            .wait()
            .map_err(zerr(run_id, "watching the learner"))?;
        let token = session
            .liveliness()
            .declare_token(keys.actor_token(process))
            .wait()
            .map_err(zerr(run_id, "declaring the actor's presence"))?;
        Ok(Self {
            run_id: run_id.to_string(),
            id,
            keys,
            batches,
            episodes,
            acks,
            weights,
            control,
            learner,
            learner_present: false,
            got_weights: false,
            unacked: VecDeque::new(),
            ack: Ack::default(),
            next_seq: 0,
            progress_at: Instant::now(),
            window,
            resent: 0,
            refused: Refused::default(),
            scratch: Vec::new(),
            _token: token,
            session,
        })
    }

    /// Batches sent again after a stall.
    pub fn resent(&self) -> u64 {
        self.resent
    }

    /// Whether the learner's presence token is up (as last seen).
    pub fn learner_present(&mut self) -> bool {
        while let Ok(Some(s)) = self.learner.try_recv() {
            self.learner_present = s.kind() == SampleKind::Put;
        }
        self.learner_present
    }

    /// What it refused so far.
    pub fn refused(&self) -> Refused {
        self.refused
    }

    /// The newest heartbeat, if one came since the last call; one that does not decode is
    /// counted in [`Refused::control`] and ignored.
    pub fn control(&mut self) -> Result<Option<Control>, RemoteError> {
        let Ok(Some(s)) = self.control.try_recv() else { return Ok(None) };
        match wire::decode_control(&s.payload().to_bytes()) {
            Ok(c) => Ok(Some(c)),
            Err(e) => {
                refuse(&mut self.refused.control, "a control message", &e);
                Ok(None)
            }
        }
    }

    /// The newest weights into `params`, if newer ones came (the first ones asked of the
    /// learner's queryable, waiting up to 200 ms); their header. Weights of another shape,
    /// that do not decode or that hold a value that is not finite are counted in
    /// [`Refused::weights`] and leave `params` as they were.
    pub fn take_weights(
        &mut self,
        params: &mut [f32],
    ) -> Result<Option<WeightsHeader>, RemoteError> {
        let mut sample = self.weights.try_recv().ok().flatten();
        if sample.is_none() && !self.got_weights {
            let replies = self
                .session
                .get(self.keys.key("weights/latest"))
                .timeout(Duration::from_millis(200))
                .wait()
                .map_err(zerr(&self.run_id, "asking for the latest weights"))?;
            sample = replies.recv().ok().and_then(|r| r.into_result().ok());
        }
        let Some(s) = sample else { return Ok(None) };
        self.scratch.resize(params.len(), 0.0);
        let h = match wire::decode_weights(&s.payload().to_bytes(), &mut self.scratch) {
            Ok(h) => h,
            Err(e) => {
                refuse(&mut self.refused.weights, "a weight broadcast", &e);
                return Ok(None);
            }
        };
        if let Some(i) = self.scratch.iter().position(|x| !x.is_finite()) {
            let why = format!("parameter {i} is {}", self.scratch[i]);
            refuse(&mut self.refused.weights, "a weight broadcast", &why);
            return Ok(None);
        }
        params.copy_from_slice(&self.scratch);
        self.got_weights = true;
        Ok(Some(h))
    }

    /// Sends batch `b` (whose `seq` follows the last one's) if the window has room; false when it
    /// has none, after waiting up to `wait` for acks: the caller checks on the learner and
    /// tries again.
    pub fn try_send(&mut self, b: &TransitionBatch, wait: Duration) -> Result<bool, RemoteError> {
        self.read_acks(Duration::ZERO);
        if self.next_seq - self.ack.consumed >= self.window {
            self.pump(wait)?;
            return Ok(false);
        }
        if self.unacked.is_empty() {
            self.progress_at = Instant::now();
        }
        let bytes = ZBytes::from(wire::encode_batch(b));
        self.batches.put(bytes.clone()).wait().map_err(zerr(&self.run_id, "sending a batch"))?;
        self.unacked.push_back((b.seq, bytes));
        self.next_seq = b.seq + 1;
        Ok(true)
    }

    /// Waits up to `wait` for acks; sends again what the learner did not receive when
    /// [`RESEND_AFTER`] passed without one.
    fn pump(&mut self, wait: Duration) -> Result<(), RemoteError> {
        self.read_acks(wait);
        if !self.unacked.is_empty() && self.progress_at.elapsed() >= RESEND_AFTER {
            for (seq, bytes) in &self.unacked {
                tracing::debug!(seq, "sending again");
                self.batches
                    .put(bytes.clone())
                    .wait()
                    .map_err(zerr(&self.run_id, "sending a batch again"))?;
                self.resent += 1;
            }
            self.progress_at = Instant::now();
        }
        Ok(())
    }

    fn read_acks(&mut self, wait: Duration) {
        let got = if wait.is_zero() { self.acks.try_recv() } else { self.acks.recv_timeout(wait) };
        let Ok(Some(s)) = got else { return };
        let Ok(a) = wire::decode_ack(&s.payload().to_bytes()) else { return };
        if a.received > self.ack.received {
            self.progress_at = Instant::now();
        }
        self.ack = Ack {
            received: self.ack.received.max(a.received),
            consumed: self.ack.consumed.max(a.consumed),
        };
        while self.unacked.front().is_some_and(|(seq, _)| *seq < self.ack.received) {
            self.unacked.pop_front();
        }
    }

    /// Waits, sending again as needed, until the learner has received every batch sent, or
    /// until `deadline`; whether it has.
    pub fn flush(&mut self, deadline: Instant) -> Result<bool, RemoteError> {
        while self.ack.received < self.next_seq {
            if Instant::now() >= deadline {
                return Ok(false);
            }
            self.pump(Duration::from_millis(10))?;
        }
        Ok(true)
    }

    /// An episode's summary, after the batches sent before it.
    pub fn send_episode(&self, e: &EpisodeSummary) -> Result<(), RemoteError> {
        self.episodes
            .put(wire::encode_episode(e))
            .wait()
            .map_err(zerr(&self.run_id, "sending an episode"))
    }

    /// The last word, answered by the learner; whether it answered within `timeout`.
    pub fn goodbye(&self, g: &Goodbye, timeout: Duration) -> Result<bool, RemoteError> {
        let replies = self
            .session
            .get(self.keys.actor(self.id, "goodbye"))
            .payload(wire::encode_goodbye(g))
            .timeout(timeout)
            .wait()
            .map_err(zerr(&self.run_id, "saying goodbye"))?;
        Ok(replies.recv().ok().is_some_and(|r| r.result().is_ok()))
    }
}
