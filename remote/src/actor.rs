//! A remote actor's side of the link: a Zenoh client that sends its batches within the
//! window, sends again what was not acknowledged, and distrusts what arrives.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use colav_shm_types::{Control, EpisodeSummary, Goodbye, TransitionBatch, WeightsHeader};
use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::handlers::{FifoChannel, FifoChannelHandler, RingChannel, RingChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Sample, SampleKind};

use crate::wire::{self, Ack};
use crate::{
    Credentials, Keys, Process, RESEND_AFTER, RemoteError, Side, config, no_learner, publisher,
    zerr,
};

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

/// Counts a refusal in `n`, and logs it where [`colav_shm_types::logged`] says.
fn refuse(n: &mut u64, what: &str, why: &dyn std::fmt::Display) {
    *n += 1;
    if colav_shm_types::logged(*n) {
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
