//! What arrives from the actors: transition batches (each inserted exactly once, in sequence
//! per actor process), episode summaries (metrics rows, up to the run's episode budget, each
//! once its process has delivered the transitions it claims), and goodbyes (an actor's last
//! word, after all its batches).

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use colav_agent::replay::Replay;
use colav_run::{EpisodeRow, Metrics};
use colav_shm_types::{EpisodeSummary, Goodbye, Rejection, ShmError, TransitionBatch, port_err};

use crate::LearnerError;
use crate::links::Links;

/// Which link an actor process's payloads come by: the one that brought its first.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Transport {
    /// iceoryx2, on this host.
    #[default]
    SharedMemory,
    /// Zenoh, from another host.
    Zenoh,
}

/// What one actor process (an actor id in one generation) delivered.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Delivery {
    /// The link it delivers by; the other link's payloads for it are refused.
    pub transport: Transport,
    /// Batches received.
    pub batches: u64,
    /// Transitions inserted.
    pub transitions: u64,
    /// Batches received twice (dropped).
    pub duplicates: u64,
    /// Batches missing in the sequence.
    pub gaps: u64,
    /// Batches that arrived in sequence but failed their payload's check (a non-finite value,
    /// a count beyond capacity): refused, and counted here as well as in `rejected`, their
    /// sequence numbers used up so that what follows them is still let in.
    pub refused: u64,
    /// Episodes reported.
    pub episodes: u64,
    /// Episode summaries waiting for the transitions they claim (`transitions_sent`) to be
    /// delivered; at the run's end, those still waiting are refused as `unbacked`. Counted
    /// from the held queue when asked ([`Ingest::delivery`]).
    pub held: u64,
    /// Lowest and highest policy version seen in its batches.
    pub versions: (u64, u64),
    /// It said goodbye.
    pub goodbye: bool,
    /// The sequence number its next batch should carry.
    #[serde(skip)]
    next_seq: u64,
    /// Transitions of its batches taken in sequence, refused ones included: what its episode
    /// summaries' `transitions_sent` is held against.
    #[serde(skip)]
    delivered: u64,
}

/// An actor process: its id and generation.
pub type Process = (u32, u64);

/// What the learner admits from its actors.
#[derive(Debug, Clone, Copy, Default)]
pub struct Admission {
    /// Actor ids run from 0 to this, less one.
    pub actors: u32,
    /// The furthest a batch's sequence number may run ahead of the one expected.
    pub window: u64,
    /// The most steps an episode has.
    pub max_steps: u64,
}

impl Admission {
    /// What a run of `cfg` admits: its actors, the larger of its two transports' windows.
    pub fn for_run(cfg: &colav_config::Config) -> Self {
        Self {
            actors: cfg.actors.count,
            window: cfg.actors.queue_batches.max(cfg.transport.window_batches) as u64,
            max_steps: cfg.env.episode_steps as u64,
        }
    }
}

/// The learner's account of every actor process.
#[derive(Debug, Default)]
pub struct Ingest {
    delivery: BTreeMap<Process, Delivery>,
    /// Episodes recorded (at most the budget).
    pub episodes: u64,
    budget: u64,
    admit: Admission,
    rejected: BTreeMap<Rejection, u64>,
    /// Per process, in order, the summaries whose transitions have not all come yet.
    held: BTreeMap<Process, VecDeque<EpisodeSummary>>,
    lag_sum: f64,
    lag_n: u64,
}

impl Ingest {
    /// An account that records at most `budget` episodes, of what `admit` lets in.
    pub fn new(budget: u64, admit: Admission) -> Self {
        Self { budget, admit, ..Self::default() }
    }

    /// Payloads refused, per cause (`learner.json`): every cause, zeros included; the episode
    /// summaries still held count as `unbacked`.
    pub fn rejected(&self) -> BTreeMap<String, u64> {
        let held = self.held.values().map(|q| q.len() as u64).sum::<u64>();
        Rejection::ALL
            .iter()
            .map(|r| {
                let n = self.rejected.get(r).copied().unwrap_or(0);
                (r.name().to_string(), n + if *r == Rejection::Unbacked { held } else { 0 })
            })
            .collect()
    }

    /// Counts a refusal, and logs it where [`colav_shm_types::logged`] says.
    fn reject(&mut self, why: Rejection, what: &str, actor: u32, generation: u64) {
        let n = self.rejected.entry(why).or_default();
        *n += 1;
        if colav_shm_types::logged(*n) {
            tracing::warn!(actor, generation, cause = %why, refused = *n, "{what} refused");
        }
    }

    /// Whether process `p` may deliver by `t`: a process first heard of by one link is that
    /// link's, so that local and remote senders never share a counter.
    fn claim(&mut self, p: Process, t: Transport) -> bool {
        self.delivery
            .entry(p)
            .or_insert_with(|| Delivery { transport: t, ..Delivery::default() })
            .transport
            == t
    }

    /// Per actor process, `"<id>.<generation>"`, what it delivered (`learner.json`).
    pub fn delivery(&self) -> BTreeMap<String, Delivery> {
        let row = |p: &Process, d: &Delivery| {
            let held = self.held.get(p).map_or(0, |q| q.len() as u64);
            (format!("{}.{}", p.0, p.1), Delivery { held, ..d.clone() })
        };
        self.delivery.iter().map(|(p, d)| row(p, d)).collect()
    }

    /// Every actor process heard from, with what it delivered.
    pub fn processes(&self) -> impl Iterator<Item = (&Process, &Delivery)> {
        self.delivery.iter()
    }

    /// Mean policy lag of the batches since the last call, in versions.
    pub fn take_lag(&mut self) -> f64 {
        let lag = if self.lag_n > 0 { self.lag_sum / self.lag_n as f64 } else { 0.0 };
        (self.lag_sum, self.lag_n) = (0.0, 0);
        lag
    }

    /// Books batch `b` against its sender's sequence; false for a duplicate, to be dropped, and
    /// for a batch whose payload fails its check (`check`), which uses up its sequence number.
    fn book(&mut self, b: &TransitionBatch, check: Result<(), Rejection>, version: u64) -> bool {
        let window = self.admit.window;
        let known = self.delivery.get(&(b.actor_id, b.generation)).map_or(0, |d| d.next_seq);
        if b.seq > known.saturating_add(window) {
            self.reject(Rejection::Sequence, "batch", b.actor_id, b.generation);
            return false;
        }
        let d = self.delivery.entry((b.actor_id, b.generation)).or_default();
        let expect = &mut d.next_seq;
        if b.seq < *expect {
            d.duplicates += 1;
            tracing::warn!(
                actor = b.actor_id,
                generation = b.generation,
                seq = b.seq,
                expected = *expect,
                "duplicate batch dropped"
            );
            return false;
        }
        if b.seq > *expect {
            d.gaps += b.seq - *expect;
            tracing::warn!(
                actor = b.actor_id,
                generation = b.generation,
                seq = b.seq,
                expected = *expect,
                "batches missing"
            );
        }
        *expect = b.seq + 1;
        d.delivered += (b.count as u64).min(colav_shm_types::BATCH as u64);
        if let Err(why) = check {
            d.refused += 1;
            self.reject(why, "batch", b.actor_id, b.generation);
            return false;
        }
        d.batches += 1;
        d.transitions += b.count as u64;
        d.versions = if d.batches == 1 {
            (b.policy_version, b.policy_version)
        } else {
            (d.versions.0.min(b.policy_version), d.versions.1.max(b.policy_version))
        };
        self.lag_sum += version.saturating_sub(b.policy_version) as f64;
        self.lag_n += 1;
        true
    }

    /// Inserts every queued batch into `replay`, rewards scaled by `scale`; `version` is the
    /// learner's newest. Taking the whole queue, not one batch per allowed insert, is what keeps
    /// actors fair: iceoryx2's `receive` serves the first publisher that has data, so a learner
    /// that took one batch at a time fed on one actor and left the other blocked for the run.
    pub fn transitions(
        &mut self,
        links: &mut Links<'_>,
        replay: &mut Replay,
        scale: f32,
        version: u64,
    ) -> Result<u64, ShmError> {
        let ports = links.ports;
        let mut got = 0;
        while let Some(sample) =
            ports.transitions.receive().map_err(port_err(&ports.run_id, "receiving transitions"))?
        {
            got += self.insert(sample.payload(), Transport::SharedMemory, replay, scale, version);
        }
        links.remote_batches(|b| got += self.insert(b, Transport::Zenoh, replay, scale, version));
        Ok(got)
    }

    /// Books batch `b` and inserts its transitions, unless it is a duplicate; how many.
    fn insert(
        &mut self,
        b: &TransitionBatch,
        by: Transport,
        replay: &mut Replay,
        scale: f32,
        version: u64,
    ) -> u64 {
        // Who sent it first: a batch not from an actor of this run, or by the other link, is
        // booked against no one.
        if b.actor_id >= self.admit.actors {
            self.reject(Rejection::Actor, "batch", b.actor_id, b.generation);
            return 0;
        }
        if !self.claim((b.actor_id, b.generation), by) {
            self.reject(Rejection::Transport, "batch", b.actor_id, b.generation);
            return 0;
        }
        if !self.book(b, b.check(), version) {
            return 0;
        }
        for t in &b.transitions[..b.count as usize] {
            replay.push(&t.obs, &t.act, t.reward * scale, &t.next_obs, t.terminal != 0);
        }
        b.count as u64
    }

    /// Episode summaries into metrics rows, up to the budget: episodes that actors finish
    /// while the run is stopping are counted in their delivery, not recorded.
    pub fn episodes(
        &mut self,
        links: &mut Links<'_>,
        metrics: &mut Metrics,
    ) -> Result<(), LearnerError> {
        self.release(metrics)?;
        let ports = links.ports;
        while let Some(s) =
            ports.episodes.receive().map_err(port_err(&ports.run_id, "receiving episodes"))?
        {
            self.episode(s.payload(), Transport::SharedMemory, metrics)?;
        }
        let mut result = Ok(());
        links.remote_episodes(|e| {
            if result.is_ok() {
                result = self.episode(&e, Transport::Zenoh, metrics);
            }
        });
        result
    }

    fn episode(
        &mut self,
        e: &EpisodeSummary,
        by: Transport,
        metrics: &mut Metrics,
    ) -> Result<(), LearnerError> {
        let known = if e.actor_id < self.admit.actors { Ok(()) } else { Err(Rejection::Actor) };
        let admissible = e.check(self.admit.max_steps).and(known);
        if let Err(why) = admissible {
            self.reject(why, "episode summary", e.actor_id, e.generation as u64);
            return Ok(());
        }
        if !self.claim((e.actor_id, e.generation as u64), by) {
            self.reject(Rejection::Transport, "episode summary", e.actor_id, e.generation as u64);
            return Ok(());
        }
        // Its batches may still wait in their queue, held back by the rate limiter: it counts
        // once they are in, so that summaries without transitions cannot end a run.
        let p = (e.actor_id, e.generation as u64);
        let d = self.delivery.entry(p).or_default();
        d.episodes += 1;
        let behind = self.held.contains_key(&p);
        if !behind && e.transitions_sent <= d.delivered {
            return self.record(e, metrics);
        }
        self.held.entry(p).or_default().push_back(*e);
        Ok(())
    }

    /// The held summaries whose transitions have come since, in order per process.
    fn release(&mut self, metrics: &mut Metrics) -> Result<(), LearnerError> {
        let mut ready = Vec::new();
        for (p, queue) in &mut self.held {
            let d = &self.delivery[p];
            while queue.front().is_some_and(|e| e.transitions_sent <= d.delivered) {
                ready.extend(queue.pop_front());
            }
        }
        self.held.retain(|_, q| !q.is_empty());
        ready.iter().try_for_each(|e| self.record(e, metrics))
    }

    /// Summary `e` as a metrics row, within the budget.
    fn record(&mut self, e: &EpisodeSummary, metrics: &mut Metrics) -> Result<(), LearnerError> {
        if self.episodes >= self.budget {
            return Ok(());
        }
        self.episodes += 1;
        let row = EpisodeRow {
            actor: e.actor_id,
            episode: e.episode,
            steps: e.steps as u32,
            ret: e.ret,
            final_distance: Some(e.final_distance),
            min_distance: Some(e.min_distance),
            min_clearance: Some(e.min_clearance),
            collided: e.hit_obstacle != 0 || e.hit_floor != 0,
            policy_version: e.policy_version,
        };
        metrics.episode(&row).map_err(crate::io(metrics.path()))
    }

    /// Actors' goodbyes.
    pub fn goodbyes(&mut self, links: &mut Links<'_>) -> Result<(), ShmError> {
        let ports = links.ports;
        while let Some(s) =
            ports.goodbyes.receive().map_err(port_err(&ports.run_id, "receiving goodbyes"))?
        {
            self.goodbye(s.payload(), Transport::SharedMemory);
        }
        links.remote_goodbyes(|g| self.goodbye(&g, Transport::Zenoh));
        Ok(())
    }

    fn goodbye(&mut self, g: &Goodbye, by: Transport) {
        if g.actor_id >= self.admit.actors {
            self.reject(Rejection::Actor, "goodbye", g.actor_id, g.generation as u64);
            return;
        }
        if !self.claim((g.actor_id, g.generation as u64), by) {
            self.reject(Rejection::Transport, "goodbye", g.actor_id, g.generation as u64);
            return;
        }
        self.delivery.entry((g.actor_id, g.generation as u64)).or_default().goodbye = true;
        tracing::info!(
            actor = g.actor_id,
            generation = g.generation,
            transitions = g.transitions_sent,
            episodes = g.episodes,
            "actor said goodbye"
        );
    }

    /// Every process that delivered anything, and at least `actors` actor ids, said goodbye.
    pub fn all_said_goodbye(&self, actors: u32) -> bool {
        let pending = self.delivery.values().any(|d| d.batches + d.refused > 0 && !d.goodbye);
        // An actor whose batches are still queued or in flight has delivered nothing yet: wait
        // for a goodbye from every configured actor id too.
        let said: BTreeSet<u32> =
            self.delivery.iter().filter(|(_, d)| d.goodbye).map(|(p, _)| p.0).collect();
        !pending && said.len() >= actors as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use colav_shm_types::{ACT, OBS};

    fn ingest() -> Ingest {
        Ingest::new(100, Admission { actors: 2, window: 8, max_steps: 360 })
    }

    fn batch(actor: u32, seq: u64) -> TransitionBatch {
        let mut b =
            TransitionBatch { actor_id: actor, seq, count: 4, ..TransitionBatch::default() };
        for t in &mut b.transitions[..4] {
            t.reward = -1.0;
            t.obs[0] = 0.1;
        }
        b
    }

    fn replay() -> Replay {
        Replay::new(10_000, OBS, ACT)
    }

    #[test]
    fn a_forged_sequence_jump_leaves_the_real_actors_delivery_complete() {
        let (mut i, mut r) = (ingest(), replay());
        for seq in 0..5 {
            assert_eq!(i.insert(&batch(0, seq), Transport::SharedMemory, &mut r, 1.0, 0), 4);
        }
        // Far beyond the window: refused, and the counter stays where the real actor is.
        assert_eq!(i.insert(&batch(0, 20_000), Transport::SharedMemory, &mut r, 1.0, 0), 0);
        assert_eq!(i.insert(&batch(0, u64::MAX), Transport::SharedMemory, &mut r, 1.0, 0), 0);
        for seq in 5..10 {
            assert_eq!(
                i.insert(&batch(0, seq), Transport::SharedMemory, &mut r, 1.0, 0),
                4,
                "real batch {seq}"
            );
        }
        let d = &i.delivery()["0.0"];
        assert_eq!((d.batches, d.transitions, d.duplicates, d.gaps), (10, 40, 0, 0));
        assert_eq!(i.rejected()["sequence"], 2);
        assert_eq!(r.len(), 40);
    }

    #[test]
    fn more_than_a_window_of_refused_batches_in_a_row_lets_every_good_one_after_in() {
        let (mut i, mut r) = (ingest(), replay());
        let local = Transport::SharedMemory;
        assert_eq!(i.insert(&batch(0, 0), local, &mut r, 1.0, 0), 4);
        // Twice the window of batches with a NaN, in sequence: each refused.
        for seq in 1..17 {
            let mut bad = batch(0, seq);
            bad.transitions[2].reward = f32::NAN;
            assert_eq!(i.insert(&bad, local, &mut r, 1.0, 0), 0, "bad batch {seq}");
        }
        for seq in 17..22 {
            assert_eq!(i.insert(&batch(0, seq), local, &mut r, 1.0, 0), 4, "good batch {seq}");
        }
        let d = &i.delivery()["0.0"];
        assert_eq!((d.batches, d.refused, d.duplicates, d.gaps), (6, 16, 0, 0));
        assert_eq!((i.rejected()["non_finite"], i.rejected()["sequence"]), (16, 0));
        assert_eq!(r.len(), 24);
        // A refused batch does not stand for a good one sent again with its number.
        assert_eq!(i.insert(&batch(0, 5), local, &mut r, 1.0, 0), 0);
        assert_eq!(i.delivery()["0.0"].duplicates, 1);
        // An actor whose batches were all refused is still waited for.
        let mut bad = batch(1, 0);
        bad.transitions[0].reward = f32::NAN;
        i.insert(&bad, local, &mut r, 1.0, 0);
        i.goodbye(&Goodbye { actor_id: 0, ..Default::default() }, local);
        assert!(!i.all_said_goodbye(1), "actor 1 has not said goodbye");
    }

    #[test]
    fn local_and_remote_senders_never_share_a_counter() {
        let (mut i, mut r) = (ingest(), replay());
        let local = Transport::SharedMemory;
        for seq in 0..3 {
            assert_eq!(i.insert(&batch(0, seq), local, &mut r, 1.0, 0), 4);
        }
        // A remote sender claiming the local process: refused, whatever its sequence.
        for seq in [3, 4, 0] {
            assert_eq!(i.insert(&batch(0, seq), Transport::Zenoh, &mut r, 1.0, 0), 0);
        }
        let e = EpisodeSummary { actor_id: 0, steps: 10, ..Default::default() };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        let mut metrics = Metrics::create(&path).unwrap();
        i.episode(&e, Transport::Zenoh, &mut metrics).unwrap();
        i.goodbye(&Goodbye { actor_id: 0, ..Default::default() }, Transport::Zenoh);
        for seq in 3..6 {
            assert_eq!(i.insert(&batch(0, seq), local, &mut r, 1.0, 0), 4, "local batch {seq}");
        }
        let d = &i.delivery()["0.0"];
        assert_eq!((d.batches, d.duplicates, d.gaps, d.episodes, d.goodbye), (6, 0, 0, 0, false));
        assert_eq!(d.transport, local);
        assert_eq!(i.rejected()["transport"], 5);
        // A process first heard of remotely is the remote link's.
        assert_eq!(i.insert(&batch(1, 0), Transport::Zenoh, &mut r, 1.0, 0), 4);
        assert_eq!(i.insert(&batch(1, 1), local, &mut r, 1.0, 0), 0);
    }

    #[test]
    fn no_non_finite_value_or_stranger_reaches_the_replay_buffer() {
        let (mut i, mut r) = (ingest(), replay());
        let mut nan = batch(1, 0);
        nan.transitions[3].next_obs[7] = f32::NAN;
        let mut huge = batch(1, 1);
        huge.transitions[0].reward = 1e30;
        let stranger = batch(7, 0);
        for b in [&nan, &huge, &stranger] {
            assert_eq!(i.insert(b, Transport::SharedMemory, &mut r, 1.0, 0), 0);
        }
        assert_eq!(r.len(), 0, "nothing was inserted");
        let delivery = i.delivery();
        assert_eq!(delivery.keys().collect::<Vec<_>>(), ["1.0"], "no counter for the stranger");
        assert_eq!((delivery["1.0"].batches, delivery["1.0"].refused), (0, 2));
        let rej = i.rejected();
        assert_eq!((rej["non_finite"], rej["out_of_range"], rej["actor"]), (1, 1, 1));
        // The refused batches used up their numbers: the actor's next one is taken.
        assert_eq!(i.insert(&batch(1, 2), Transport::SharedMemory, &mut r, 1.0, 0), 4);
        assert_eq!(i.delivery()["1.0"].gaps, 0);
    }

    #[test]
    fn a_forged_episode_summary_is_not_recorded() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("metrics.csv");
        let mut metrics = Metrics::create(&path).unwrap();
        let mut i = ingest();
        let good = EpisodeSummary { actor_id: 0, steps: 360, ret: -5.0, ..Default::default() };
        let forged = [
            EpisodeSummary { ret: f64::NAN, ..good },
            EpisodeSummary { actor_id: 9, ..good },
            EpisodeSummary { steps: 1_000_000, ..good },
            EpisodeSummary { hit_obstacle: 3, ..good },
        ];
        for e in &forged {
            i.episode(e, Transport::SharedMemory, &mut metrics).unwrap();
        }
        assert_eq!(i.episodes, 0);
        i.episode(&good, Transport::SharedMemory, &mut metrics).unwrap();
        assert_eq!(i.episodes, 1);
        let rej = i.rejected();
        assert_eq!(rej.values().sum::<u64>(), 4, "{rej:?}");
    }

    #[test]
    fn a_summary_counts_once_its_transitions_are_in_and_never_without_them() {
        let dir = tempfile::tempdir().unwrap();
        let mut metrics = Metrics::create(&dir.path().join("metrics.csv")).unwrap();
        let (mut i, mut r) = (ingest(), replay());
        let local = Transport::SharedMemory;
        let e =
            |n| EpisodeSummary { actor_id: 0, steps: 8, transitions_sent: n, ..Default::default() };
        // Ahead of its batches (held back by the rate limiter): waits for them.
        i.episode(&e(8), local, &mut metrics).unwrap();
        assert_eq!((i.episodes, i.delivery()["0.0"].held), (0, 1));
        i.insert(&batch(0, 0), local, &mut r, 1.0, 0);
        i.release(&mut metrics).unwrap();
        assert_eq!(i.episodes, 0, "4 of its 8 transitions are in");
        i.insert(&batch(0, 1), local, &mut r, 1.0, 0);
        i.release(&mut metrics).unwrap();
        assert_eq!((i.episodes, i.delivery()["0.0"].held), (1, 0));
        // A refused batch was delivered too: its episode is not held for ever.
        let mut bad = batch(0, 2);
        bad.transitions[0].reward = f32::NAN;
        i.insert(&bad, local, &mut r, 1.0, 0);
        i.episode(&e(12), local, &mut metrics).unwrap();
        assert_eq!(i.episodes, 2);
        // Summaries of a generation that sent no batch: never counted, refused at the end.
        for k in 0..200 {
            let forged = EpisodeSummary { generation: 80, episode: k, ..e(360 * (k + 1)) };
            i.episode(&forged, local, &mut metrics).unwrap();
        }
        i.release(&mut metrics).unwrap();
        assert_eq!(i.episodes, 2);
        assert_eq!((i.delivery()["0.80"].held, i.rejected()["unbacked"]), (200, 200));
    }
}
