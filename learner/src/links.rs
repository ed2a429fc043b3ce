//! The learner's links to its actors: the run's iceoryx2 services on this host, and Zenoh for
//! actors on other hosts when `transport.listen` is set. Both carry the same messages; what
//! arrives is taken in by [`crate::ingest`], what goes out (weights, heartbeat) goes here.

use colav_remote::{LearnerLink, RemoteError};
use colav_shm_types::{Control, LearnerPorts, WeightsHeader, port_err};
use colav_train::checkpoint::ActorResume;

use crate::LearnerError;

/// Both links; `remote` is None without `transport.listen`.
pub struct Links<'p> {
    /// The run's iceoryx2 services.
    pub ports: &'p LearnerPorts,
    /// The Zenoh router for remote actors.
    pub remote: Option<LearnerLink>,
}

impl<'p> Links<'p> {
    /// The iceoryx2 services, and a Zenoh router on `transport.listen` if it is set.
    pub fn open(ports: &'p LearnerPorts, cfg: &colav_config::Config) -> Result<Self, RemoteError> {
        let t = &cfg.transport;
        let remote = if t.listen.is_empty() {
            None
        } else {
            let every = std::time::Duration::from_millis(t.weights_every_ms);
            let creds = colav_remote::Credentials::named(&t.credentials)?;
            let link = LearnerLink::listen(&ports.run_id, &t.listen, every, creds.as_ref())?;
            link.serve("config", cfg.to_toml());
            Some(link)
        };
        Ok(Self { ports, remote })
    }

    /// Tells remote actors what each actor id has done (`colav_train::checkpoint::ActorResume`
    /// as JSON), so that a restarted or resumed one takes a new generation and goes on counting
    /// its episodes, as launch.sh's `--resume-from` does for local ones.
    /// `actors` is computed only when there is a remote link to serve it on.
    pub fn serve_actors(
        &self,
        actors: impl FnOnce() -> std::collections::BTreeMap<u32, ActorResume>,
    ) {
        if let Some(r) = &self.remote {
            r.serve("actors", serde_json::to_string(&actors()).expect("the map serialises"));
        }
    }

    /// Takes what arrived over Zenoh into its per-actor sequences (and acknowledges it).
    pub fn poll(&mut self) {
        if let Some(r) = &mut self.remote {
            r.poll();
        }
    }

    /// Remote actor processes whose presence token is up.
    pub fn remote_actors(&self) -> usize {
        self.remote.as_ref().map_or(0, |r| r.live_actors())
    }

    /// Broadcasts `params` as `h` to local actors, and to remote ones when their rate bound
    /// allows (always with `force`).
    pub fn publish(
        &mut self,
        h: &WeightsHeader,
        params: &[f32],
        force: bool,
    ) -> Result<(), LearnerError> {
        let ports = self.ports;
        let sample = ports
            .weights
            .loan_slice_uninit(params.len())
            .map_err(port_err(&ports.run_id, "loaning the weights"))?;
        let mut sample = sample.write_from_slice(params);
        *sample.user_header_mut() = *h;
        sample.send().map_err(port_err(&ports.run_id, "sending the weights"))?;
        if let Some(r) = &mut self.remote {
            r.publish_weights(h, params, force)?;
        }
        Ok(())
    }

    /// The heartbeat on both links.
    pub fn beat(&self, c: Control) -> Result<(), LearnerError> {
        let ports = self.ports;
        ports.control.send_copy(c).map_err(port_err(&ports.run_id, "sending the heartbeat"))?;
        if let Some(r) = &self.remote {
            r.beat(&c)?;
        }
        Ok(())
    }
}
