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

mod actor;
mod auth;
mod learner;
pub mod wire;

pub use actor::{ActorLink, Refused, fetch};
pub use auth::{ACTOR_USER, Credentials, MIN_PASSWORD, actor_user};
pub use learner::{LearnerLink, LinkStats};

use std::time::Duration;

use zenoh::Wait;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;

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

pub(crate) fn no_learner(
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

pub(crate) fn zerr<'a, E: std::fmt::Display>(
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
    pub(crate) fn ack(&self, (actor, generation): Process) -> String {
        self.ack_of(actor, &generation)
    }
    /// Every generation's acks of actor `actor`.
    pub(crate) fn acks(&self, actor: u32) -> String {
        self.ack_of(actor, &"*")
    }
    fn ack_of(&self, actor: u32, generation: &dyn std::fmt::Display) -> String {
        format!("{}/ack/{actor}/{generation}", self.0)
    }
    pub(crate) fn actor_token(&self, (actor, generation): Process) -> String {
        self.token_of(actor, &generation)
    }
    /// Every generation's presence token of actor `actor`.
    pub(crate) fn actor_tokens(&self, actor: u32) -> String {
        self.token_of(actor, &"*")
    }
    /// Every actor's presence tokens, for the learner's watch.
    pub(crate) fn all_tokens(&self) -> String {
        self.key("alive/actor/**")
    }
    fn token_of(&self, actor: u32, generation: &dyn std::fmt::Display) -> String {
        format!("{}/alive/actor/{actor}/{generation}", self.0)
    }
}

/// An actor process: its id and generation.
pub type Process = (u32, u64);

/// The actor id of a key `…/actor/<id>/<what>`.
pub(crate) fn sender_of(key: &str) -> Option<u32> {
    let mut parts = key.rsplit('/');
    parts.next()?;
    parts.next()?.parse().ok()
}

/// The process of a presence token's key (`…/alive/actor/<id>/<generation>`).
pub(crate) fn process_of(key: &str) -> Option<Process> {
    let mut parts = key.rsplit('/');
    let generation = parts.next()?.parse().ok()?;
    Some((parts.next()?.parse().ok()?, generation))
}

/// Which side a Zenoh configuration is for.
pub(crate) enum Side<'a> {
    /// The learner's router, listening on the endpoint.
    Listen(&'a str),
    /// Actor `actor`'s client, connecting to the endpoint (waiting up to `timeout` for it at
    /// the start, and connecting again, for as long as it runs, after a broken link).
    Connect { endpoint: &'a str, timeout: Duration, actor: u32 },
}

/// The Zenoh configuration of one side.
pub(crate) fn config(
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
pub(crate) fn publisher(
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
