//! The robot's side of the node: publish a state, take the command that answers it.

use std::time::{Duration, Instant};

use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;

use crate::wire::{Command, Keys, State};
use crate::{ServeError, zerr};

/// A robot's connection to node `node`.
pub struct Robot {
    session: zenoh::Session,
    alive: String,
    states: Publisher<'static>,
    commands: Subscriber<FifoChannelHandler<Sample>>,
}

impl Robot {
    /// Connects to the node called `node` at `endpoint`.
    pub fn connect(endpoint: &str, node: &str) -> Result<Self, ServeError> {
        let keys = Keys::of(node);
        let session = crate::session(endpoint, false)?;
        let states =
            session.declare_publisher(keys.state).wait().map_err(zerr("declaring states"))?;
        let commands = session
            .declare_subscriber(keys.command)
            .wait()
            .map_err(zerr("subscribing to commands"))?;
        Ok(Self { session, alive: keys.alive, states, commands })
    }

    /// Whether the node serves (its liveliness token is up), asking for up to `timeout`:
    /// states sent before it serves reach nobody.
    pub fn node_alive(&self, timeout: Duration) -> Result<bool, ServeError> {
        let end = Instant::now() + timeout;
        loop {
            // Zenoh answers at once, with nothing until the token is up.
            let replies = self
                .session
                .liveliness()
                .get(&self.alive)
                .timeout(Duration::from_millis(200))
                .wait()
                .map_err(zerr("asking for the node"))?;
            if replies.recv().is_ok() {
                return Ok(true);
            }
            if Instant::now() >= end {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Publishes `state`.
    pub fn send(&self, state: &State) -> Result<(), ServeError> {
        let json = serde_json::to_vec(state).expect("states serialise");
        self.states.put(json).wait().map_err(zerr("publishing a state"))
    }

    /// The next command within `timeout`, if one comes (commands that do not decode are
    /// skipped).
    pub fn command(&self, timeout: Duration) -> Result<Option<Command>, ServeError> {
        let end = Instant::now() + timeout;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            let Ok(Some(sample)) = self.commands.recv_timeout(left) else { return Ok(None) };
            if let Ok(c) = serde_json::from_slice(&sample.payload().to_bytes()) {
                return Ok(Some(c));
            }
        }
    }

    /// Publishes `state` and waits up to `timeout` for the command that answers it (other
    /// commands, such as brakes for an older state, are passed over).
    pub fn step(&self, state: &State, timeout: Duration) -> Result<Option<Command>, ServeError> {
        self.send(state)?;
        let end = Instant::now() + timeout;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.command(left)? {
                Some(c) if c.seq == state.seq => return Ok(Some(c)),
                Some(_) => continue,
                None => return Ok(None),
            }
        }
    }
}
