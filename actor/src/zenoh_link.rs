//! The actor's link to a learner on another host, over Zenoh (built with the `remote`
//! feature).

use std::time::{Duration, Instant};

use colav_naf::Policy;
use colav_remote::ActorLink;
use colav_shm_types::{EpisodeSummary, Goodbye, TransitionBatch};

use crate::{ActorError, ActorOptions, ActorReport, Heartbeat, Link, StopReason};

/// Runs the actor against the learner at `endpoint`.
pub(crate) fn run(
    opts: &ActorOptions,
    endpoint: &str,
    patience: Duration,
) -> Result<ActorReport, ActorError> {
    // Installs the signal handlers before the (possibly long) wait for the learner.
    colav_shm_types::termination_requested();
    let process = (opts.actor_id, opts.generation());
    let window = opts.cfg.transport.window_batches as u64;
    let creds = colav_remote::Credentials::named(&opts.cfg.transport.credentials)?;
    let wait = Duration::from_secs(30);
    let link = ActorLink::connect(&opts.run_id, endpoint, process, window, wait, creds.as_ref())?;
    tracing::info!(endpoint, actor = opts.actor_id, "connected to the learner");
    let mut link = ZenohLink { link, beat: Heartbeat::new(patience), params: Vec::new() };
    crate::run_on(opts, &mut link)
}

/// The actor's link to a learner on another host, over Zenoh: the learner's presence token
/// tells a dead learner (its token goes with its connection) from a slow one.
pub struct ZenohLink {
    link: ActorLink,
    beat: Heartbeat,
    /// Where broadcast weights are decoded.
    params: Vec<f32>,
}

impl Link for ZenohLink {
    fn check(&mut self) -> Result<Option<StopReason>, ActorError> {
        if colav_shm_types::termination_requested() {
            return Ok(Some(StopReason::Signal));
        }
        if let Some(c) = self.link.control()?
            && let Some(r) = self.beat.observe(&c)
        {
            return Ok(Some(r));
        }
        let link = &mut self.link;
        Ok(self.beat.judge_silence(|_| link.learner_present()))
    }

    fn take_weights(&mut self, policy: &mut Policy) -> Result<Option<u64>, ActorError> {
        self.params.resize(policy.params().len(), 0.0);
        let Some(h) = self.link.take_weights(&mut self.params)? else { return Ok(None) };
        policy.set_params(&self.params);
        Ok(Some(h.version))
    }

    fn try_send(&mut self, b: &TransitionBatch) -> Result<bool, ActorError> {
        Ok(self.link.try_send(b, Duration::from_millis(10))?)
    }

    fn send_episode(&mut self, e: &EpisodeSummary) -> Result<(), ActorError> {
        Ok(self.link.send_episode(e)?)
    }

    fn goodbye(&mut self, g: &Goodbye) -> Result<(), ActorError> {
        // Everything sent before arrives first; the learner counts on it.
        let flushed = self.link.flush(Instant::now() + Duration::from_secs(10))?;
        if !flushed {
            tracing::warn!("the learner did not acknowledge every batch within 10 s");
        }
        if !self.link.goodbye(g, Duration::from_secs(2))? {
            tracing::warn!("the learner did not answer the goodbye");
        }
        let refused = self.link.refused();
        tracing::info!(
            resent = self.link.resent(),
            refused_weights = refused.weights,
            refused_control = refused.control,
            "remote actor done"
        );
        Ok(())
    }
}
