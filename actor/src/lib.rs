//! An actor (DESIGN.md §5): waits for the first weights, then steps its own COMAU environment
//! acting with mu(s) + noise, publishes transitions in batches and wakes the learner, picks up
//! newer weights between steps without blocking, and reports each finished episode. It stops
//! on the learner's stop flag, or by itself when the learner's heartbeat is gone.

use std::time::{Duration, Instant};

use colav_config::Config;
use colav_env::{ComauEnv, derive_seed};
use colav_naf::Policy;
use colav_shm_types::{
    ACT, ActorPorts, BATCH, Domain, EpisodeSummary, LEARNER_TIMEOUT, OBS, ShmError, Transition,
    TransitionBatch,
};
use colav_train::noise::Noise;
use rand::SeedableRng;

/// How an actor runs.
#[derive(Debug, Clone)]
pub struct ActorOptions {
    /// The run's id (its iceoryx2 domain).
    pub run_id: String,
    /// This actor's index.
    pub actor_id: u32,
    /// Incremented by the launcher at each restart of this actor id, so seeds differ.
    pub generation: u64,
    /// The run's configuration.
    pub cfg: Config,
    /// Stop after this many episodes (None: until the learner stops).
    pub max_episodes: Option<u64>,
}

/// Why the actor stopped and what it did.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorReport {
    /// Episodes finished.
    pub episodes: u64,
    /// Transitions published.
    pub transitions: u64,
    /// Newest policy version it acted with.
    pub last_version: u64,
    /// Why it stopped.
    pub reason: StopReason,
}

/// Why an actor stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The learner asked.
    Stopped,
    /// No heartbeat for longer than the timeout.
    LearnerGone,
    /// `max_episodes` reached.
    Done,
}

/// Errors of an actor.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// The learner's liveness as seen through its heartbeat.
struct Heartbeat {
    last_beat: u64,
    seen_at: Instant,
}

impl Heartbeat {
    /// Reads the control channel: Some(reason) when the actor must stop.
    fn check(&mut self, ports: &ActorPorts) -> Result<Option<StopReason>, Error> {
        while let Some(c) =
            ports.control.receive().map_err(|e| ShmError(format!("control: {e:?}")))?
        {
            if c.stop != 0 {
                return Ok(Some(StopReason::Stopped));
            }
            if c.beat != self.last_beat {
                self.last_beat = c.beat;
                self.seen_at = Instant::now();
            }
        }
        Ok((self.seen_at.elapsed() > LEARNER_TIMEOUT).then_some(StopReason::LearnerGone))
    }
}

/// The actor's noise scale: its entry of `actors.noise_scales`, else `noise.scale`.
pub fn noise_scale(cfg: &Config, actor_id: u32) -> f64 {
    let s = &cfg.actors.noise_scales;
    if s.is_empty() { cfg.noise.scale } else { s[actor_id as usize % s.len()] }
}

/// Runs an actor until it is told to stop, the learner is gone, or its episodes are done.
pub fn run_actor(opts: &ActorOptions) -> Result<ActorReport, Error> {
    let domain = Domain::join(&opts.run_id)?;
    let send_wait = Duration::from_millis(opts.cfg.actors.send_wait_ms);
    let ports = domain.open_actor(Duration::from_secs(30), send_wait)?;
    let report = act(opts, &ports)?;
    if report.reason != StopReason::LearnerGone {
        // The last word: the learner drains until every actor has said it.
        let bye = EpisodeSummary {
            actor_id: opts.actor_id,
            generation: opts.generation as u32,
            bye: 1,
            transitions_sent: report.transitions,
            policy_version: report.last_version,
            ..EpisodeSummary::default()
        };
        let _ = send_summary(&ports, &bye);
    }
    Ok(report)
}

fn act(opts: &ActorOptions, ports: &ActorPorts) -> Result<ActorReport, Error> {
    let cfg = &opts.cfg;
    let layout = colav_train::layout_for(cfg);
    let mut policy = Policy::new(layout.clone(), vec![0.0; layout.n_params()]);
    let mut beat = Heartbeat { last_beat: 0, seen_at: Instant::now() };
    let mut report =
        ActorReport { episodes: 0, transitions: 0, last_version: 0, reason: StopReason::Done };

    // The first weights: the history of 1 reaches us on the learner's next broadcast or beat.
    let mut version = loop {
        if let Some(v) = take_weights(ports, &mut policy)? {
            break v;
        }
        if let Some(r) = beat.check(ports)? {
            report.reason = r;
            return Ok(report);
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    tracing::info!(actor = opts.actor_id, version, "first weights received");

    let mut env = ComauEnv::new(cfg)?;
    let base = derive_seed(
        derive_seed(derive_seed(cfg.run.seed, 100 + opts.actor_id as u64), opts.generation),
        0,
    );
    let mut noise_cfg = cfg.noise.clone();
    noise_cfg.scale = noise_scale(cfg, opts.actor_id);
    let mut noise = Noise::new(&noise_cfg, ACT);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(base, u64::MAX));
    let mut batch = Box::new(TransitionBatch {
        actor_id: opts.actor_id,
        generation: opts.generation,
        ..TransitionBatch::default()
    });
    let (mut obs, mut next_obs) = ([0.0f32; OBS], [0.0f32; OBS]);
    let mut mu = [0.0f32; ACT];
    let mut step_count = 0u64;
    loop {
        let episode = report.episodes;
        env.reset(derive_seed(base, episode));
        noise.reset();
        let sigma = noise.scale_at(episode);
        let start_version = version;
        let mut summary = EpisodeSummary {
            actor_id: opts.actor_id,
            generation: opts.generation as u32,
            episode,
            policy_version: version,
            min_distance: f64::INFINITY,
            min_clearance: f64::INFINITY,
            ..EpisodeSummary::default()
        };
        env.observe(&mut obs);
        loop {
            // Newer weights, if any, without waiting for them.
            if let Some(v) = take_weights(ports, &mut policy)? {
                version = v;
                report.last_version = v;
            }
            policy.mu(&obs, &mut mu);
            let eps = noise.sample(&mut rng);
            let mut a = [0.0f64; ACT];
            let mut act = [0.0f32; ACT];
            for i in 0..ACT {
                act[i] = (mu[i] + (sigma * eps[i]) as f32).clamp(-1.0, 1.0);
                a[i] = act[i] as f64;
            }
            let info = env.step(&a);
            env.observe(&mut next_obs);
            if batch.count == 0 {
                batch.episode_id = episode;
                batch.policy_version = version;
            }
            batch.transitions[batch.count as usize] = Transition {
                obs,
                act,
                reward: info.reward as f32,
                terminal: info.terminal as u32,
                next_obs,
            };
            batch.count += 1;
            summary.steps += 1;
            summary.ret += info.reward;
            summary.final_distance = info.d_target;
            summary.min_distance = summary.min_distance.min(info.d_target);
            summary.min_clearance = summary.min_clearance.min(info.d_obstacle);
            summary.collided |= info.collided as u32;
            obs = next_obs;
            step_count += 1;
            let done = info.terminal || info.truncated;
            if batch.count as usize == BATCH || done {
                if let Some(r) = send_batch(ports, &mut beat, &batch)? {
                    report.reason = r;
                    return Ok(report);
                }
                report.transitions += batch.count as u64;
                batch.seq += 1;
                batch.count = 0;
            }
            if step_count.is_multiple_of(64)
                && let Some(r) = beat.check(ports)?
            {
                report.reason = r;
                return Ok(report);
            }
            if done {
                break;
            }
        }
        summary.transitions_sent = report.transitions;
        summary.policy_version = start_version;
        send_summary(ports, &summary)?;
        report.episodes += 1;
        if opts.max_episodes.is_some_and(|m| report.episodes >= m) {
            report.reason = StopReason::Done;
            return Ok(report);
        }
    }
}

/// Copies the newest broadcast weights into the policy; returns their version if there were any.
fn take_weights(ports: &ActorPorts, policy: &mut Policy) -> Result<Option<u64>, Error> {
    let mut newest = None;
    while let Some(sample) =
        ports.weights.receive().map_err(|e| ShmError(format!("weights: {e:?}")))?
    {
        let h = *sample.user_header();
        if sample.payload().len() != policy.params().len() {
            return Err(Box::new(ShmError(format!(
                "broadcast weights have {} parameters, this actor's network {}",
                sample.payload().len(),
                policy.params().len()
            ))));
        }
        policy.set_params(sample.payload());
        newest = Some(h.version);
    }
    Ok(newest)
}

/// Publishes a batch losslessly: a send that finds the learner's buffer full waits a bounded
/// time, then is retried, checking the heartbeat in between.
fn send_batch(
    ports: &ActorPorts,
    beat: &mut Heartbeat,
    batch: &TransitionBatch,
) -> Result<Option<StopReason>, Error> {
    loop {
        let sample =
            ports.transitions.loan_uninit().map_err(|e| ShmError(format!("loan: {e:?}")))?;
        match sample.write_payload(*batch).send() {
            // Delivered into the learner's queue.
            Ok(n) if n > 0 => {
                let _ = ports.wakeup.notify();
                return Ok(None);
            }
            // Nobody took it (the learner is gone or not connected yet), or its queue stayed
            // full for the bounded wait: look at the heartbeat and try again.
            _ => {
                if let Some(r) = beat.check(ports)? {
                    return Ok(Some(r));
                }
            }
        }
    }
}

fn send_summary(ports: &ActorPorts, s: &EpisodeSummary) -> Result<(), Error> {
    ports.episodes.send_copy(*s).map_err(|e| ShmError(format!("episode summary: {e:?}")))?;
    let _ = ports.wakeup.notify();
    Ok(())
}
