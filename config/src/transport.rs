//! The Zenoh transport of remote actors (docs/design.md §5).

use serde::{Deserialize, Serialize};

use crate::Checker;
use crate::rules::*;

/// Actors on other hosts (docs/design.md §5): the learner listens on a Zenoh endpoint besides its
/// iceoryx2 services, and remote actors connect to it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransportConfig {
    /// The learner's Zenoh endpoint, `tcp/ADDR:PORT` or `tls/ADDR:PORT` (`colav learner
    /// --listen`); empty: no remote actors.
    pub listen: String,
    /// The learner a remote actor connects to, `tcp/HOST:PORT` or `tls/HOST:PORT` (`colav
    /// actor --connect`); empty: the actor joins the local learner over shared memory.
    pub connect: String,
    /// Transition batches (of 64) a remote actor may have sent beyond what the learner has taken
    /// in: the link's flow control, as `actors.queue_batches` is the local queue's.
    pub window_batches: u32,
    /// Shortest time between two weight broadcasts to remote actors, milliseconds (each is the
    /// whole network, 320 KB at the default size, to every remote actor).
    pub weights_every_ms: u64,
    /// A file of one line `user:password` (launch.sh --listen makes one per run): the learner
    /// admits only Zenoh sessions that prove it, and a remote actor proves it; empty: none. For
    /// a tls/ endpoint, `ca.pem`, `cert.pem` and `key.pem` lie beside it.
    pub credentials: String,
    /// Listen beyond loopback without credentials: anyone who reaches the port can read the
    /// run and send it data. Refused unless this says so.
    pub insecure: bool,
}

impl Default for TransportConfig {
    fn default() -> Self {
        Self {
            listen: String::new(),
            connect: String::new(),
            window_batches: 8,
            weights_every_ms: 50,
            credentials: String::new(),
            insecure: false,
        }
    }
}

impl TransportConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let t = self;
        check!(c, t.listen, endpoint);
        check!(c, t.connect, endpoint);
        check!(c, t.window_batches, |n| (!(1..=1024).contains(n))
            .then(|| "must be in 1..=1024".into()));
        check!(c, t.weights_every_ms, |n| (*n > 60_000).then(|| "must be at most 60000".into()));
        let valid = endpoint(&t.listen).is_none();
        let tls = t.listen.starts_with("tls/");
        let open = !t.listen.is_empty()
            && valid
            && !is_loopback(&t.listen)
            && (t.credentials.is_empty() || !tls);
        c.rule(
            "insecure",
            t.insecure,
            !open || t.insecure,
            "must be true to listen beyond this machine (transport.listen) without both transport.credentials and a tls/ endpoint: launch.sh --listen makes the credentials and the TLS certificates; or say --insecure".into(),
        );
        for (name, e) in [("listen", &t.listen), ("connect", &t.connect)] {
            c.rule(
                "credentials",
                &t.credentials,
                !e.starts_with("tls/") || !t.credentials.is_empty(),
                format!("must name the credentials file (with ca.pem, cert.pem and key.pem beside it) for the tls/ endpoint transport.{name}"),
            );
        }
    }
}

/// Whether a Zenoh endpoint `tcp/HOST:PORT` listens on this machine only.
pub fn is_loopback(endpoint: &str) -> bool {
    let host = endpoint
        .strip_prefix("tcp/")
        .or_else(|| endpoint.strip_prefix("tls/"))
        .and_then(|a| a.rsplit_once(':'))
        .map_or("", |(h, _)| h.trim_start_matches('[').trim_end_matches(']'));
    host == "localhost" || host.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}
