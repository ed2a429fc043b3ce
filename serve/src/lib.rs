//! `colav serve`: a control node over Zenoh. A robot's control loop (or a simulator standing in
//! for one) publishes its joint state, target and obstacle track each control step
//! ([`wire::State`] on `colav/serve/<node>/state`); the node answers each with the policy's
//! command behind colav's safety layer ([`wire::Command`] on `colav/serve/<node>/command`).
//!
//! It brakes on its own, saying why in the command's `reason`:
//! - a state that is no measurement (the safety layer's checks: a joint beyond its limits, a
//!   value that is not finite, a negative age) or a target that is not finite;
//! - no obstacle track in the state, while the scene has an obstacle;
//! - no state for more than `env.dt` since the last: one brake command per `dt` until a state
//!   comes.
//!
//! The node keeps nothing between states but the last one's `seq` and time, so a restarted
//! node answers the next state as the old one would have; while it is away the robot hears
//! nothing and must brake by itself after a step without a command (its liveliness token
//! `colav/serve/<node>/alive` goes with it). [`Robot`] is the robot's side.

mod node;
mod robot;
pub mod wire;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use zenoh::Wait;

pub use node::{Node, brake};
pub use robot::Robot;

/// Why the node could not serve.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The model cannot be served.
    #[error("{0}")]
    Unsupported(String),
    /// The configuration is not valid.
    #[error("{0}")]
    Config(String),
    /// The node did not serve or did not answer in time.
    #[error("{0}")]
    NoAnswer(String),
    /// A Zenoh call failed.
    #[error("{what} failed: {message}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// Zenoh's error.
        message: String,
    },
}

fn zerr<E: std::fmt::Display>(what: &str) -> impl FnOnce(E) -> ServeError + '_ {
    move |e| ServeError::Zenoh { what: what.to_string(), message: e.to_string() }
}

/// A Zenoh session that listens on `endpoint` (a router) or connects to it (a client), with
/// discovery off: explicit endpoints only.
fn session(endpoint: &str, listen: bool) -> Result<zenoh::Session, ServeError> {
    let mut c = zenoh::Config::default();
    let mode = if listen { "\"router\"" } else { "\"client\"" };
    let ends = if listen { "listen/endpoints" } else { "connect/endpoints" };
    for (k, v) in [
        ("mode", mode.to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        (ends, format!("[\"{endpoint}\"]")),
    ] {
        c.insert_json5(k, &v).map_err(zerr("configuring Zenoh"))?;
    }
    zenoh::open(c).wait().map_err(zerr(&format!("opening a Zenoh session at {endpoint}")))
}

/// Serves `node` as `name` on `endpoint` until `stop` is set, braking after `dt` seconds
/// without a state. Every answer goes out as it is decided.
pub fn serve(
    mut node: Node,
    name: &str,
    endpoint: &str,
    dt: f64,
    stop: &AtomicBool,
) -> Result<(), ServeError> {
    let keys = wire::Keys::of(name);
    let s = session(endpoint, true)?;
    let states = s.declare_subscriber(&keys.state).wait().map_err(zerr("subscribing to states"))?;
    let commands = s.declare_publisher(&keys.command).wait().map_err(zerr("declaring commands"))?;
    let _alive = s.liveliness().declare_token(&keys.alive).wait().map_err(zerr("liveliness"))?;
    tracing::info!(node = name, endpoint, state = keys.state, command = keys.command, "serving");
    let period = Duration::from_secs_f64(dt);
    let (mut last_seq, mut last_state, mut last_sent) = (None, Instant::now(), Instant::now());
    let (mut answered, mut braked) = (0u64, 0u64);
    while !stop.load(Ordering::Relaxed) {
        let command = match states.recv_timeout(period.min(Duration::from_millis(100))) {
            Ok(Some(sample)) => {
                let c = match serde_json::from_slice::<wire::State>(&sample.payload().to_bytes()) {
                    Ok(state) => node.answer(&state),
                    // No seq to answer: the last one's.
                    Err(e) => brake(last_seq.unwrap_or(0), format!("undecodable state: {e}")),
                };
                (last_seq, last_state) = (Some(c.seq), Instant::now());
                answered += 1;
                c
            }
            _ => match last_seq {
                Some(seq) if last_state.elapsed() > period && last_sent.elapsed() >= period => {
                    let waited = last_state.elapsed().as_secs_f64();
                    brake(seq, format!("stale state: none for {waited:.3} s (dt {dt} s)"))
                }
                _ => continue,
            },
        };
        if let Some(reason) = &command.reason {
            braked += 1;
            if colav_shm_types::logged(braked) {
                tracing::warn!(seq = command.seq, reason, braked, "braking");
            }
        }
        let json = serde_json::to_vec(&command).expect("commands serialise");
        commands.put(json).wait().map_err(zerr("publishing a command"))?;
        last_sent = Instant::now();
    }
    tracing::info!(answered, braked_on_its_own = braked, "stopped");
    Ok(())
}
