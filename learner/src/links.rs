//! The learner's links to its actors: the run's iceoryx2 services on this host, and Zenoh for
//! actors on other hosts when `transport.listen` is set (in a build with the `remote` feature).
//! Both carry the same messages; what arrives is taken in by [`crate::ingest`], what goes out
//! (weights, heartbeat) goes here.

#[cfg(feature = "remote")]
use colav_remote::LearnerLink;
use colav_shm_types::{
    Control, EpisodeSummary, Goodbye, LearnerPorts, TransitionBatch, WeightsHeader, port_err,
};
use colav_train::checkpoint::ActorResume;

use crate::LearnerError;

/// Both links; the remote one only with `transport.listen`.
pub struct Links<'p> {
    /// The run's iceoryx2 services.
    pub ports: &'p LearnerPorts,
    /// The Zenoh router for remote actors.
    #[cfg(feature = "remote")]
    remote: Option<LearnerLink>,
}

impl<'p> Links<'p> {
    /// The iceoryx2 services, and a Zenoh router on `transport.listen` if it is set.
    pub fn open(ports: &'p LearnerPorts, cfg: &colav_config::Config) -> Result<Self, LearnerError> {
        let t = &cfg.transport;
        if t.listen.is_empty() {
            return Ok(Self {
                ports,
                #[cfg(feature = "remote")]
                remote: None,
            });
        }
        #[cfg(feature = "remote")]
        {
            let every = std::time::Duration::from_millis(t.weights_every_ms);
            let creds = colav_remote::Credentials::named(&t.credentials)?;
            let link = LearnerLink::listen(&ports.run_id, &t.listen, every, creds.as_ref())?;
            link.serve("config", cfg.to_toml());
            Ok(Self { ports, remote: Some(link) })
        }
        #[cfg(not(feature = "remote"))]
        Err(LearnerError::NoRemote)
    }

    /// Whether actors on other hosts may deliver.
    pub fn has_remote(&self) -> bool {
        #[cfg(feature = "remote")]
        return self.remote.is_some();
        #[cfg(not(feature = "remote"))]
        false
    }

    /// Tells remote actors what each actor id has done (`colav_train::checkpoint::ActorResume`
    /// as JSON), so that a restarted or resumed one takes a new generation and goes on counting
    /// its episodes, as launch.sh's `--resume-from` does for local ones.
    /// `actors` is computed only when there is a remote link to serve it on.
    pub fn serve_actors(
        &self,
        actors: impl FnOnce() -> std::collections::BTreeMap<u32, ActorResume>,
    ) {
        #[cfg(feature = "remote")]
        if let Some(r) = &self.remote {
            r.serve("actors", serde_json::to_string(&actors()).expect("the map serialises"));
        }
        #[cfg(not(feature = "remote"))]
        let _ = actors;
    }

    /// Takes what arrived over Zenoh into its per-actor sequences (and acknowledges it).
    pub fn poll(&mut self) {
        #[cfg(feature = "remote")]
        if let Some(r) = &mut self.remote {
            r.poll();
        }
    }

    /// Remote actor processes whose presence token is up.
    pub fn remote_actors(&self) -> usize {
        #[cfg(feature = "remote")]
        return self.remote.as_ref().map_or(0, |r| r.live_actors());
        #[cfg(not(feature = "remote"))]
        0
    }

    /// The batches remote actors delivered, in sequence per actor process, to `take`.
    pub fn remote_batches(&mut self, take: impl FnMut(&TransitionBatch)) {
        #[cfg(feature = "remote")]
        if let Some(r) = &mut self.remote {
            r.take_batches(take);
        }
        #[cfg(not(feature = "remote"))]
        let _ = take;
    }

    /// The episode summaries remote actors sent, to `take`.
    pub fn remote_episodes(&mut self, take: impl FnMut(EpisodeSummary)) {
        #[cfg(feature = "remote")]
        if let Some(r) = &mut self.remote {
            r.take_episodes(take);
        }
        #[cfg(not(feature = "remote"))]
        let _ = take;
    }

    /// The goodbyes remote actors said, to `take`.
    pub fn remote_goodbyes(&mut self, take: impl FnMut(Goodbye)) {
        #[cfg(feature = "remote")]
        if let Some(r) = &mut self.remote {
            r.take_goodbyes(take);
        }
        #[cfg(not(feature = "remote"))]
        let _ = take;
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
        #[cfg(feature = "remote")]
        if let Some(r) = &mut self.remote {
            r.publish_weights(h, params, force)?;
        }
        #[cfg(not(feature = "remote"))]
        let _ = force;
        Ok(())
    }

    /// The heartbeat on both links.
    pub fn beat(&self, c: Control) -> Result<(), LearnerError> {
        let ports = self.ports;
        ports.control.send_copy(c).map_err(port_err(&ports.run_id, "sending the heartbeat"))?;
        #[cfg(feature = "remote")]
        if let Some(r) = &self.remote {
            r.beat(&c)?;
        }
        Ok(())
    }
}
