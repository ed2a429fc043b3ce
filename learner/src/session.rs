//! A run of the learner once its files and links are open: its parts in one [`Session`],
//! whose methods are the training loop, its periodic work, the wait for the actors' goodbyes
//! and the finish.

use std::time::{Duration, Instant};

use colav_run::{LearnerRow, RunDir};
use colav_shm_types::{Control, Domain, HEARTBEAT, port_err};
use colav_train::progress::Progress;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::ingest::Ingest;
use crate::links::Links;
use crate::{
    CheckpointWriter, Learner, LearnerError, LearnerOptions, LearnerSummary, RateLimiter, RunFiles,
    StopCheck, StopReason,
};

/// The learner's parts, each its own owner: what the loop reads and changes.
pub(crate) struct Session<'a, 'p> {
    pub(crate) opts: &'a LearnerOptions,
    pub(crate) limiter: RateLimiter,
    pub(crate) domain: &'a Domain,
    pub(crate) links: Links<'p>,
    pub(crate) l: Learner,
    pub(crate) ingest: Ingest,
    pub(crate) files: RunFiles,
    pub(crate) clock: Clock,
}

impl Session<'_, '_> {
    /// Trains until a stop, then tells the actors, takes in what they still send, catches the
    /// updates up to the ratio and writes the run's last files.
    pub(crate) fn run(mut self) -> Result<LearnerSummary, LearnerError> {
        let trained = self.train();
        // A write in flight finishes before anything else is written.
        let written = self.clock.writer.collect(true);
        let stop = trained?;
        written?;
        self.say_stop();
        self.wait_for_goodbyes()?;
        // The final drain took in what was still buffered; catch the updates up to the ratio
        // (a free-running learner has no ratio to catch up to; an interrupted run stops at
        // once).
        while self.limiter.ratio > 0.0 && stop != StopReason::Interrupted && self.can_update() {
            self.l.core.step()?;
        }
        self.finish(stop)
    }

    /// The training loop: ingest, learn at the allowed rate, then the periodic work.
    fn train(&mut self) -> Result<StopReason, LearnerError> {
        let ports = self.links.ports;
        // Zenoh wakes no iceoryx2 waitset: with remote actors an idle learner looks every 2 ms.
        let idle = if self.links.has_remote() { Duration::from_millis(2) } else { HEARTBEAT };
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(port_err(&ports.run_id, "creating the waitset"))?;
        let guard = waitset
            .attach_notification(&ports.wakeup)
            .map_err(port_err(&ports.run_id, "attaching the wakeup event"))?;
        loop {
            // Block for events only when there is nothing to compute; never poll in a loop.
            let busy = self.can_update();
            let timeout = if busy { Duration::ZERO } else { idle };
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
                .map_err(port_err(&ports.run_id, "waiting for actors"))?;
            if matches!(woke, WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) {
                return Ok(StopReason::Interrupted);
            }
            self.links.poll();
            let l = &mut self.l;
            if self.limiter.can_insert(l.core.replay.inserted(), l.core.sgd.updates()) {
                self.ingest.transitions(&mut self.links, &mut l.core.replay, l.scale, l.version)?;
            }
            self.ingest.episodes(&mut self.links, &mut self.files.metrics)?;
            self.ingest.goodbyes(&mut self.links)?;
            self.learn_some()?;
            self.tick()?;
            if self.solved_now()? {
                self.clock.progress.finish();
                return Ok(StopReason::Solved);
            }
            if let Some(stop) = self.should_stop() {
                self.clock.progress.finish();
                return Ok(stop);
            }
        }
    }

    fn can_update(&self) -> bool {
        self.limiter.can_update(self.l.core.replay.inserted(), self.l.core.sgd.updates())
    }

    /// Up to 16 updates the rate limiter allows, broadcasting every `publish_every`.
    fn learn_some(&mut self) -> Result<(), LearnerError> {
        for _ in 0..16 {
            if !self.can_update() {
                break;
            }
            let u = self.l.core.step()?;
            let rows = &mut self.clock.rows;
            (rows.loss_sum, rows.q_sum, rows.n) =
                (rows.loss_sum + u.loss, rows.q_sum + u.mean_q, rows.n + 1);
            if self.l.core.sgd.updates().is_multiple_of(self.opts.cfg.learner.publish_every) {
                self.l.publish(&mut self.links, false)?;
            }
        }
        Ok(())
    }

    /// With `run.until_solved`, every `run.eval_every` episodes (or as soon as the check
    /// before is done): a check of the averaged weights, which solve or not the stop check's
    /// own episodes (never the evaluation or held-out ones); whether one that is done solved.
    fn solved_now(&mut self) -> Result<bool, LearnerError> {
        let cfg = &self.opts.cfg;
        let c = &mut self.clock.stop_check;
        if !cfg.run.until_solved || c.collect(cfg, false)? {
            return Ok(cfg.run.until_solved);
        }
        let episodes = self.ingest.episodes;
        if c.playing.is_none() && episodes >= c.next {
            c.next = episodes + cfg.run.eval_every as u64;
            let seconds = self.clock.start.elapsed().as_secs_f64();
            c.start(cfg, &self.l.core.agent, episodes, seconds);
        }
        Ok(false)
    }

    /// The periodic work: heartbeat and progress, metrics rows and the check for live actors,
    /// checkpoints.
    fn tick(&mut self) -> Result<(), LearnerError> {
        let (cfg, c, l, links) = (&self.opts.cfg, &mut self.clock, &self.l, &self.links);
        let now = Instant::now();
        if now - c.last_beat >= HEARTBEAT {
            c.beat.send(links, false, l.core.sgd.updates())?;
            c.last_beat = now;
            // History reaches a late subscriber (a new or restarted actor) only on the next
            // send or connection update, and broadcasts may be far apart before training
            // starts.
            let _ = links.ports.weights.update_connections();
            let ups = l.core.sgd.updates() as f64 / c.start.elapsed().as_secs_f64();
            let (u, r, v) = (l.core.sgd.updates(), l.core.replay.len(), l.version);
            let status = format!("{u} updates | {ups:.0} upd/s | replay {r} | v{v}");
            c.progress.update(self.ingest.episodes, &status);
        }
        if (now - c.rows.at).as_secs_f64() >= cfg.learner.metrics_seconds {
            links.serve_actors(|| l.actors(&self.ingest));
            self.files.learner_row(&c.rows.row(l, self.ingest.take_lag()))?;
            // A SIGKILLed actor leaves its ports behind; freeing them lets a restarted one in.
            clean_dead(self.domain);
            if self.domain.alive_peers() + links.remote_actors() > 0 {
                c.last_peer = now;
            }
        }
        c.writer.collect(false)?;
        let due = (now - c.last_checkpoint).as_secs_f64() >= cfg.learner.checkpoint_seconds;
        if due && !c.writer.busy() {
            let t = Instant::now();
            let snap = l.snapshot(cfg, &self.ingest, &mut self.files)?;
            let stall_ms = t.elapsed().as_secs_f64() * 1e3;
            tracing::debug!(stall_ms, replay = snap.replay.len(), "checkpoint taken");
            c.writer.start(snap);
            c.last_checkpoint = Instant::now();
        }
        Ok(())
    }

    fn should_stop(&self) -> Option<StopReason> {
        let (opts, c) = (self.opts, &self.clock);
        let cfg = &opts.cfg;
        if self.ingest.episodes >= cfg.run.episodes as u64 {
            return Some(StopReason::EpisodesDone);
        }
        if opts.max_seconds.is_some_and(|m| c.start.elapsed().as_secs_f64() >= m) {
            return Some(StopReason::TimeLimit);
        }
        if c.last_peer.elapsed().as_secs_f64() >= cfg.learner.no_actor_seconds {
            let seconds = cfg.learner.no_actor_seconds;
            tracing::error!(seconds, "no actor process alive; ending the run");
            return Some(StopReason::NoActors);
        }
        None
    }

    /// The stop flag, a few times over (the control channel keeps only the newest message), on
    /// the heartbeat's own counter.
    fn say_stop(&mut self) {
        for _ in 0..3 {
            let _ = self.clock.beat.send(&self.links, true, self.l.core.sgd.updates());
        }
    }

    /// Takes in what the actors still send until each has said goodbye, none is alive any
    /// more, or 5 s pass (beyond an actor's own time-out for a dead learner).
    fn wait_for_goodbyes(&mut self) -> Result<(), LearnerError> {
        // A remote actor flushes its batches (up to 10 s) before its goodbye.
        let wait = if self.links.has_remote() { 12 } else { 5 };
        let give_up = Instant::now() + Duration::from_secs(wait);
        let mut last_beat = Instant::now();
        let (links, l, ingest) = (&mut self.links, &mut self.l, &mut self.ingest);
        loop {
            // Who is alive is asked before the queues are read: an actor that says goodbye and
            // leaves between a read and the question would otherwise count as gone with its
            // goodbye unread (seen under load: sigterm_to_launch_sh_stops_everything…).
            let gone = self.domain.alive_peers() + links.remote_actors() == 0;
            // Goodbyes first: an actor sends its last word after everything else, so what it
            // sent before is in the queues when the goodbye is seen, and the drain below takes
            // it in.
            ingest.goodbyes(links)?;
            links.poll();
            ingest.transitions(links, &mut l.core.replay, l.scale, l.version)?;
            ingest.episodes(links, &mut self.files.metrics)?;
            if last_beat.elapsed() >= HEARTBEAT {
                // Remote actors still flushing need the stop flag and their acks repeated.
                let _ = self.clock.beat.send(links, true, l.core.sgd.updates());
                last_beat = Instant::now();
            }
            let all = ingest.all_said_goodbye(self.opts.cfg.actors.count);
            if all || gone || Instant::now() >= give_up {
                return Ok(());
            }
            clean_dead(self.domain);
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The last learner row (since the previous one), the model, the replay buffer and
    /// `learner.json`.
    fn finish(mut self, mut stop: StopReason) -> Result<LearnerSummary, LearnerError> {
        let (cfg, l, ingest, files) = (&self.opts.cfg, &self.l, &mut self.ingest, &mut self.files);
        files.learner_row(&self.clock.rows.row(l, ingest.take_lag()))?;
        // One copy of the buffer serves the last checkpoint and replay.safetensors. A run that
        // never solved keeps, as its policy, the best the stop checks saw, its last weights
        // checked too.
        let snap = l.snapshot(cfg, ingest, files)?;
        let c = &mut self.clock.stop_check;
        // A check still in play counts: it may be the one that solves. An interrupted run does
        // not wait for it (its thread ends with the process), so that it stops at once.
        let solved_late = c.collect(cfg, stop != StopReason::Interrupted)?;
        c.playing = None;
        if solved_late && matches!(stop, StopReason::EpisodesDone | StopReason::TimeLimit) {
            stop = StopReason::Solved;
        }
        // A solved run's policy is the weights its check played, which the learner has trained
        // on from since; the online and target weights stay the last, as in an unsolved run's.
        let mut model = snap.model.clone();
        match (stop, c.checks.best_average()) {
            (StopReason::Solved, Some(average)) => model.average.copy_from_slice(average),
            (StopReason::Solved, None) => {}
            _ => {
                let t = Instant::now();
                model = c.checks.unsolved_model(cfg, &l.core.agent, ingest.episodes, model)?;
                c.seconds += t.elapsed().as_secs_f64();
            }
        }
        snap.write_with_model(&files.dir, &model)?;
        colav_agent::replay::file::save(
            &snap.replay,
            &files.dir.file(colav_run::REPLAY),
            &colav_agent::replay::file::run_metadata(cfg),
        )?;
        let summary = LearnerSummary {
            updates: l.core.sgd.updates(),
            inserted: l.core.replay.inserted(),
            episodes: ingest.episodes,
            versions: l.version,
            seconds: self.clock.start.elapsed().as_secs_f64(),
            replay_ratio: (l.core.sgd.updates() * cfg.naf.batch_size as u64) as f64
                / l.core.replay.inserted().max(1) as f64,
            delivery: ingest.delivery(),
            rejected: ingest.rejected(),
            stop,
            resumed_at: l.resumed_at,
            solved_at_episode: c.solved.map(|s| s.0),
            solved_at_seconds: c.solved.map(|s| s.1),
            stop_check_seconds: c.seconds,
            best_stop_check: c.checks.best(),
        };
        files.dir.write_json(colav_run::LEARNER_SUMMARY, &summary)?;
        Ok(summary)
    }
}

/// Frees what dead peers left, and says so.
fn clean_dead(domain: &Domain) {
    let removed = domain.cleanup_dead();
    if removed > 0 {
        tracing::warn!(nodes = removed, "removed the ports of dead actor processes");
    }
}

/// The learner's periodic work's clocks and counters: heartbeat and progress, metrics rows and
/// the check for live actors, checkpoints, stop checks.
pub(crate) struct Clock {
    start: Instant,
    last_beat: Instant,
    last_checkpoint: Instant,
    last_peer: Instant,
    beat: Beat,
    rows: RowStats,
    progress: Progress,
    writer: CheckpointWriter,
    stop_check: StopCheck,
}

impl Clock {
    pub(crate) fn new(
        cfg: &colav_config::Config,
        progress: bool,
        dir: &std::path::Path,
        resumed_at: u64,
    ) -> Self {
        let now = Instant::now();
        Self {
            start: now,
            last_beat: now,
            last_checkpoint: now,
            last_peer: now,
            beat: Beat { n: 0, pid: std::process::id() },
            rows: RowStats::new(),
            progress: Progress::new(cfg.run.episodes as u64, progress).resumed(resumed_at),
            writer: CheckpointWriter { dir: RunDir::new(dir), job: None },
            stop_check: StopCheck::new(resumed_at + cfg.run.eval_every as u64),
        }
    }
}

/// The heartbeat's counter and the learner's process id.
struct Beat {
    n: u64,
    pid: u32,
}

impl Beat {
    fn send(&mut self, links: &Links<'_>, stop: bool, updates: u64) -> Result<(), LearnerError> {
        self.n += 1;
        links.beat(Control { beat: self.n, stop: stop as u32, learner_pid: self.pid, updates })
    }
}

/// Loss and rates between two learner rows of `metrics.csv`.
struct RowStats {
    loss_sum: f64,
    q_sum: f64,
    n: u64,
    updates: u64,
    inserted: u64,
    at: Instant,
}

impl RowStats {
    fn new() -> Self {
        Self { loss_sum: 0.0, q_sum: 0.0, n: 0, updates: 0, inserted: 0, at: Instant::now() }
    }

    /// A learner row for the time since the last one; then the counters start again.
    fn row(&mut self, l: &Learner, lag: f64) -> LearnerRow {
        let now = Instant::now();
        let secs = (now - self.at).as_secs_f64().max(1e-9);
        let k = self.n.max(1) as f64;
        let (updates, inserted) = (l.core.sgd.updates(), l.core.replay.inserted());
        let row = LearnerRow {
            updates,
            loss: self.loss_sum / k,
            mean_q: self.q_sum / k,
            updates_per_s: (updates - self.updates) as f64 / secs,
            replay_size: l.core.replay.len() as u64,
            inserts_per_s: (inserted - self.inserted) as f64 / secs,
            policy_lag: lag,
        };
        *self = Self { updates, inserted, at: now, ..Self::new() };
        row
    }
}
