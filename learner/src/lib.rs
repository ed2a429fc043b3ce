//! The learner (DESIGN.md §5): creates the run's services, waits on a WaitSet for actors'
//! transitions, inserts every one into the replay buffer exactly once, trains NAF at a
//! configured replay ratio (a rate limiter in the manner of Reverb's) or free, broadcasts the
//! weights every K updates, beats a heartbeat, and writes metrics and checkpoints.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use colav_config::{Config, EnvKind};
use colav_env::derive_seed;
use colav_naf::{Batch, Hyper, Naf};
use colav_shm_types::{Control, Domain, HEARTBEAT, LearnerPorts, Limits, ShmError, WeightsHeader};
use colav_train::metrics::{EpisodeRow, LearnerRow, Metrics};
use colav_train::progress::Progress;
use colav_train::replay::Replay;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use rand::SeedableRng;

/// How the learner runs.
#[derive(Debug, Clone)]
pub struct LearnerOptions {
    /// The run's id (its iceoryx2 domain).
    pub run_id: String,
    /// The run's configuration.
    pub cfg: Config,
    /// Where the run's files go.
    pub run_dir: PathBuf,
    /// Stop after this many seconds even if episodes remain (for fixed-time experiments).
    pub max_seconds: Option<f64>,
    /// Show a progress display.
    pub progress: bool,
}

/// What one actor process (an actor id in one generation) delivered.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Delivery {
    /// Batches received.
    pub batches: u64,
    /// Transitions inserted.
    pub transitions: u64,
    /// Batches received twice (dropped).
    pub duplicates: u64,
    /// Batches missing in the sequence.
    pub gaps: u64,
    /// Episodes reported.
    pub episodes: u64,
    /// Lowest and highest policy version seen in its batches.
    pub versions: (u64, u64),
}

/// What the learner did; written as `learner.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LearnerSummary {
    /// NAF updates.
    pub updates: u64,
    /// Transitions inserted.
    pub inserted: u64,
    /// Episodes reported by actors.
    pub episodes: u64,
    /// Weight broadcasts.
    pub versions: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// Sampled transitions per inserted one over the run.
    pub replay_ratio: f64,
    /// Per actor id and generation, `"<id>.<generation>"`.
    pub delivery: BTreeMap<String, Delivery>,
    /// Why it stopped.
    pub stop: String,
}

/// Errors of the learner.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |e| format!("{}: {e}", path.display()).into()
}

/// The replay-ratio rate limiter: sampled transitions (updates x batch) per inserted
/// transition stays within `tolerance` of `ratio`; `ratio == 0` runs free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimiter {
    /// Target sampled per inserted.
    pub ratio: f64,
    /// Allowed drift, in sampled transitions.
    pub tolerance: f64,
    /// Transitions needed before the first update.
    pub min_size: u64,
    /// Transitions per update.
    pub batch: u64,
}

impl RateLimiter {
    /// May another update run, given what has been inserted and updated?
    pub fn can_update(&self, inserted: u64, updates: u64) -> bool {
        inserted >= self.min_size
            && (self.ratio == 0.0
                || ((updates + 1) * self.batch) as f64
                    <= self.ratio * (inserted - self.min_size) as f64 + self.tolerance)
    }

    /// May more transitions be inserted?
    pub fn can_insert(&self, inserted: u64, updates: u64) -> bool {
        inserted < self.min_size
            || self.ratio == 0.0
            || self.ratio * (inserted - self.min_size) as f64
                <= (updates * self.batch) as f64 + self.tolerance
    }
}

struct State {
    agent: Naf<f32>,
    batch: Batch<f32>,
    replay: Replay,
    rng: rand_pcg::Pcg64Mcg,
    updates: u64,
    version: u64,
    epoch: u64,
    delivery: BTreeMap<String, Delivery>,
    next_seq: BTreeMap<(u32, u64), u64>,
    episodes: u64,
    lag_sum: f64,
    lag_n: u64,
    loss_sum: f64,
    q_sum: f64,
    loss_n: u64,
    reward_scale: f32,
    row_updates: u64,
    row_inserted: u64,
    byes: std::collections::BTreeSet<(u32, u64)>,
}

impl State {
    fn publish(&mut self, ports: &LearnerPorts) -> Result<(), Error> {
        self.version += 1;
        let params = &self.agent.online;
        let sample = ports
            .weights
            .loan_slice_uninit(params.len())
            .map_err(|e| ShmError(format!("loan weights: {e:?}")))?;
        let mut sample = sample.write_from_slice(params);
        *sample.user_header_mut() = WeightsHeader {
            epoch: self.epoch,
            version: self.version,
            step: self.updates,
            len: params.len() as u64,
        };
        sample.send().map_err(|e| ShmError(format!("send weights: {e:?}")))?;
        Ok(())
    }

    /// When the rate limiter allows an insert (or always, when `all`), inserts every queued
    /// batch. Taking the whole queue, not one batch per allowed insert, is what keeps actors
    /// fair: iceoryx2's `receive` serves the first publisher that has data, so a learner that
    /// took one batch at a time fed on one actor and left the other blocked for the whole run.
    /// The ratio overshoots by at most the queue (`actors.queue_batches` per actor).
    fn drain(
        &mut self,
        ports: &LearnerPorts,
        limiter: &RateLimiter,
        all: bool,
    ) -> Result<u64, Error> {
        if !all && !limiter.can_insert(self.replay.inserted(), self.updates) {
            return Ok(0);
        }
        let mut got = 0;
        while let Some(sample) =
            ports.transitions.receive().map_err(|e| ShmError(format!("receive: {e:?}")))?
        {
            let b = sample.payload();
            let key = (b.actor_id, b.generation);
            let d = self.delivery.entry(format!("{}.{}", b.actor_id, b.generation)).or_default();
            let expect = self.next_seq.entry(key).or_insert(0);
            if b.seq < *expect {
                d.duplicates += 1;
                continue;
            }
            d.gaps += b.seq - *expect;
            *expect = b.seq + 1;
            d.batches += 1;
            d.transitions += b.count as u64;
            d.versions = if d.batches == 1 {
                (b.policy_version, b.policy_version)
            } else {
                (d.versions.0.min(b.policy_version), d.versions.1.max(b.policy_version))
            };
            self.lag_sum += self.version.saturating_sub(b.policy_version) as f64;
            self.lag_n += 1;
            for t in &b.transitions[..b.count as usize] {
                self.replay.push(
                    &t.obs,
                    &t.act,
                    t.reward * self.reward_scale,
                    &t.next_obs,
                    t.terminal != 0,
                );
            }
            got += b.count as u64;
        }
        Ok(got)
    }

    /// One NAF update on a minibatch sampled from the replay buffer.
    fn train_step(&mut self) -> colav_naf::UpdateStats {
        self.replay.sample(&mut self.rng, &mut self.batch);
        self.updates += 1;
        self.agent.update(&self.batch)
    }

    /// A learner row for the time since the last one, then the counters start again.
    fn learner_row(
        &mut self,
        metrics: &mut Metrics,
        path: &Path,
        last_row: &mut Instant,
    ) -> Result<(), Error> {
        let now = Instant::now();
        let secs = (now - *last_row).as_secs_f64().max(1e-9);
        let k = self.loss_n.max(1) as f64;
        metrics
            .learner(&LearnerRow {
                updates: self.updates,
                loss: self.loss_sum / k,
                mean_q: self.q_sum / k,
                updates_per_s: (self.updates - self.row_updates) as f64 / secs,
                replay_size: self.replay.len() as u64,
                inserts_per_s: (self.replay.inserted() - self.row_inserted) as f64 / secs,
                policy_lag: if self.lag_n > 0 { self.lag_sum / self.lag_n as f64 } else { 0.0 },
            })
            .map_err(io(path))?;
        metrics.flush().map_err(io(path))?;
        (self.loss_sum, self.q_sum, self.loss_n, self.lag_sum, self.lag_n) = (0.0, 0.0, 0, 0.0, 0);
        (self.row_updates, self.row_inserted, *last_row) =
            (self.updates, self.replay.inserted(), now);
        Ok(())
    }

    /// Episode summaries into metrics rows.
    fn episodes(
        &mut self,
        ports: &LearnerPorts,
        metrics: &mut Metrics,
        path: &Path,
    ) -> Result<(), Error> {
        while let Some(s) =
            ports.episodes.receive().map_err(|e| ShmError(format!("receive: {e:?}")))?
        {
            let e = *s.payload();
            if e.bye != 0 {
                // An actor's last word, after all its batches: no episode.
                self.byes.insert((e.actor_id, e.generation as u64));
                continue;
            }
            self.episodes += 1;
            metrics
                .episode(&EpisodeRow {
                    actor: e.actor_id,
                    episode: e.episode,
                    steps: e.steps as u32,
                    ret: e.ret,
                    final_distance: e.final_distance,
                    min_distance: e.min_distance,
                    min_clearance: e.min_clearance,
                    collided: e.collided != 0,
                    policy_version: e.policy_version,
                })
                .map_err(io(path))?;
            if let Some(d) = self.delivery.get_mut(&format!("{}.{}", e.actor_id, e.generation)) {
                d.episodes += 1;
            }
        }
        Ok(())
    }
}

/// Runs the learner until the configured episodes are done, `max_seconds` pass, or SIGINT or
/// SIGTERM arrives; then tells the actors to stop and writes the final model.
pub fn run_learner(opts: &LearnerOptions) -> Result<LearnerSummary, Error> {
    let result = learn(opts);
    // Every port and node is dropped by now; what the domain left behind goes too.
    colav_shm_types::remove_domain_files(&opts.run_id);
    result
}

fn learn(opts: &LearnerOptions) -> Result<LearnerSummary, Error> {
    let cfg = &opts.cfg;
    if cfg.env.kind != EnvKind::Comau {
        return Err(
            "the actor-learner system trains the comau task (use train-sync for the pendulum)"
                .into(),
        );
    }
    colav_env::validate(cfg)?;
    let dir = &opts.run_dir;
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let cfg_path = dir.join("config.toml");
    std::fs::write(&cfg_path, cfg.to_toml()).map_err(io(&cfg_path))?;
    let metrics_path = dir.join("metrics.csv");
    let mut metrics = Metrics::create(&metrics_path).map_err(io(&metrics_path))?;

    let layout = colav_train::layout_for(cfg);
    let domain = Domain::join(&opts.run_id)?;
    let ports = domain.create_learner(Limits::for_run(
        cfg.actors.count as usize,
        layout.n_params(),
        cfg.actors.queue_batches as usize,
    ))?;
    let n = &cfg.naf;
    let mut init_rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(
        cfg.run.seed,
        colav_train::sync::streams::INIT,
    ));
    let mut st = State {
        agent: Naf::new(layout.clone(), Hyper::from_config(n), n.batch_size, &mut init_rng),
        batch: Batch::new(&layout, n.batch_size),
        replay: Replay::new(n.replay_capacity, layout.obs_dim, layout.act_dim),
        rng: rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(
            cfg.run.seed,
            colav_train::sync::streams::SAMPLE,
        )),
        updates: 0,
        version: 0,
        epoch: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis() as u64)
            .unwrap_or(0),
        delivery: BTreeMap::new(),
        next_seq: BTreeMap::new(),
        episodes: 0,
        lag_sum: 0.0,
        lag_n: 0,
        loss_sum: 0.0,
        q_sum: 0.0,
        loss_n: 0,
        reward_scale: cfg.reward.scale as f32,
        row_updates: 0,
        row_inserted: 0,
        byes: std::collections::BTreeSet::new(),
    };
    let limiter = RateLimiter {
        ratio: cfg.learner.replay_ratio,
        tolerance: cfg.learner.ratio_tolerance.max(n.batch_size as f64),
        min_size: n.warmup.max(n.batch_size) as u64,
        batch: n.batch_size as u64,
    };
    st.publish(&ports)?;

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| ShmError(format!("waitset: {e:?}")))?;
    let guard = waitset
        .attach_notification(&ports.wakeup)
        .map_err(|e| ShmError(format!("attach: {e:?}")))?;
    let mut progress = Progress::new(cfg.run.episodes as u64, opts.progress);
    let start = Instant::now();
    let (mut last_beat, mut last_row, mut last_ckpt, mut last_cleanup) =
        (start, start, start, start);
    let mut beat = 0u64;
    let stop = loop {
        let busy = limiter.can_update(st.replay.inserted(), st.updates);
        // Block for events only when there is nothing to compute; never poll in a loop.
        let timeout = if busy { Duration::ZERO } else { HEARTBEAT };
        let woke = waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&guard) {
                        ports.wakeup.try_wait(|_| {}).ok();
                    }
                    CallbackProgression::Continue
                },
                timeout,
            )
            .map_err(|e| ShmError(format!("wait: {e:?}")))?;
        if matches!(woke, WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) {
            break "signal";
        }
        st.drain(&ports, &limiter, false)?;
        st.episodes(&ports, &mut metrics, &metrics_path)?;
        for _ in 0..16 {
            if !limiter.can_update(st.replay.inserted(), st.updates) {
                break;
            }
            let u = st.train_step();
            st.loss_sum += u.loss;
            st.q_sum += u.mean_q;
            st.loss_n += 1;
            if st.updates.is_multiple_of(cfg.learner.publish_every) {
                st.publish(&ports)?;
            }
        }
        let now = Instant::now();
        if now - last_beat >= HEARTBEAT {
            beat += 1;
            ports
                .control
                .send_copy(Control {
                    beat,
                    stop: 0,
                    learner_pid: std::process::id(),
                    updates: st.updates,
                })
                .map_err(|e| ShmError(format!("heartbeat: {e:?}")))?;
            last_beat = now;
            // History reaches a late subscriber (a new or restarted actor) only on the next
            // send or connection update, and broadcasts may be far apart before training starts.
            let _ = ports.weights.update_connections();
            progress.update(
                st.episodes.min(cfg.run.episodes as u64),
                &format!("{} updates | replay {} | v{}", st.updates, st.replay.len(), st.version),
            );
        }
        if (now - last_cleanup).as_secs_f64() >= 1.0 {
            // A SIGKILLed actor leaves its ports behind; freeing them lets a restarted one in.
            domain.cleanup_dead();
            last_cleanup = now;
        }
        if (now - last_row).as_secs_f64() >= cfg.learner.metrics_seconds {
            st.learner_row(&mut metrics, &metrics_path, &mut last_row)?;
        }
        if (now - last_ckpt).as_secs_f64() >= cfg.learner.checkpoint_seconds {
            save(&st, cfg, dir)?;
            last_ckpt = now;
        }
        if st.episodes >= cfg.run.episodes as u64 {
            break "episodes done";
        }
        if opts.max_seconds.is_some_and(|m| start.elapsed().as_secs_f64() >= m) {
            break "time limit";
        }
    };
    progress.finish();
    // Tell the actors, then take in whatever they had already sent.
    for _ in 0..3 {
        beat += 1;
        let _ = ports.control.send_copy(Control {
            beat,
            stop: 1,
            learner_pid: std::process::id(),
            updates: st.updates,
        });
    }
    // Each live actor answers the stop flag with a last word, sent after all its batches:
    // drain until every actor that delivered anything has said it. One that died cannot, so
    // the wait is bounded (beyond an actor's own 1.5 s heartbeat time-out).
    let give_up = Instant::now() + Duration::from_secs(5);
    loop {
        st.drain(&ports, &limiter, true)?;
        st.episodes(&ports, &mut metrics, &metrics_path)?;
        let pending = st.next_seq.keys().filter(|k| !st.byes.contains(k)).count();
        // An actor whose batches are still queued or in flight is not in next_seq yet: wait
        // for a goodbye from every configured actor id too.
        let said: std::collections::BTreeSet<u32> = st.byes.iter().map(|k| k.0).collect();
        let silent = (cfg.actors.count as usize).saturating_sub(said.len());
        if (pending == 0 && silent == 0) || Instant::now() >= give_up {
            break;
        }
        // A dead actor's ports are cleaned up; it will never answer.
        domain.cleanup_dead();
        std::thread::sleep(Duration::from_millis(5));
    }
    st.drain(&ports, &limiter, true)?;
    // The final drain took in what was still buffered; catch the updates up to the ratio
    // (a free-running learner has no ratio to catch up to).
    while limiter.ratio > 0.0
        && stop != "signal"
        && limiter.can_update(st.replay.inserted(), st.updates)
    {
        st.train_step();
    }
    st.learner_row(&mut metrics, &metrics_path, &mut last_row)?;
    save(&st, cfg, dir)?;
    colav_train::replay::file::save(
        &st.replay,
        &dir.join("replay.safetensors"),
        &colav_train::sync::replay_metadata(cfg),
    )?;
    let seconds = start.elapsed().as_secs_f64();
    let summary = LearnerSummary {
        updates: st.updates,
        inserted: st.replay.inserted(),
        episodes: st.episodes,
        versions: st.version,
        seconds,
        replay_ratio: (st.updates * n.batch_size as u64) as f64
            / st.replay.inserted().max(1) as f64,
        delivery: st.delivery.clone(),
        stop: stop.to_string(),
    };
    let path = dir.join("learner.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?).map_err(io(&path))?;
    Ok(summary)
}

fn save(st: &State, cfg: &Config, dir: &Path) -> Result<(), Error> {
    let model = colav_train::model_of(
        &st.agent,
        cfg,
        &[
            ("updates", st.updates.to_string()),
            ("version", st.version.to_string()),
            ("inserted", st.replay.inserted().to_string()),
        ],
    );
    model.save(&dir.join("model.safetensors"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_limiter_keeps_the_ratio_within_tolerance() {
        let l = RateLimiter { ratio: 32.0, tolerance: 128.0, min_size: 100, batch: 64 };
        assert!(!l.can_update(99, 0), "warm-up first");
        assert!(l.can_insert(99, 0));
        // Simulate: insert when allowed, update when allowed; the ratio stays in its band.
        let (mut inserted, mut updates) = (0u64, 0u64);
        for _ in 0..100_000 {
            if l.can_update(inserted, updates) {
                updates += 1;
            } else {
                assert!(l.can_insert(inserted, updates), "never both blocked");
                inserted += 1;
            }
            if inserted > 1000 {
                let drift = (updates * 64) as f64 - 32.0 * (inserted - 100) as f64;
                assert!(drift.abs() <= 128.0 + 64.0, "drift {drift}");
            }
        }
        let free = RateLimiter { ratio: 0.0, ..l };
        assert!(free.can_update(100, 1_000_000) && free.can_insert(1_000_000, 0));
    }
}
