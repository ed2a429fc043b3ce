//! The learner's side of the link: a Zenoh router that takes in each actor process's batches
//! in sequence, acknowledges them, and broadcasts the weights and the heartbeat.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use colav_shm_types::{Control, EpisodeSummary, Goodbye, TransitionBatch, WeightsHeader};
use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::Queryable;
use zenoh::sample::{Sample, SampleKind};

use crate::wire::{self, Ack, WireError};
use crate::{
    Credentials, Keys, Process, RemoteError, Side, config, process_of, publisher, sender_of, zerr,
};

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
            .declare_subscriber(keys.all_tokens())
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
        if colav_shm_types::logged(self.stats.misattributed) {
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
