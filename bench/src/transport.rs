//! Transport benchmarks: transition batches through iceoryx2 between two processes against an
//! in-process crossbeam channel carrying the same batches, and the round trip of a weight
//! broadcast of the default network. The iceoryx2 side uses the real ports of the learner
//! (`Domain::create_learner`) and of an actor (`Domain::open_actor`).

use std::hint::black_box;
use std::time::{Duration, Instant};

use colav_shm_types::{BATCH, Domain, Limits, ShmError, TransitionBatch, WeightsHeader, port_err};

use crate::Summary;

/// Why a transport benchmark failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The transport failed.
    #[error(transparent)]
    Shm(#[from] ShmError),
    /// The peer process could not be started.
    #[error("cannot start the benchmark's peer process")]
    Spawn(#[source] std::io::Error),
    /// The Zenoh transport failed.
    #[cfg(feature = "remote")]
    #[error(transparent)]
    Remote(Box<colav_remote::RemoteError>),
    /// The peer did not say hello in time.
    #[error("run `{0}`: the benchmark's peer did not start within 30 s")]
    NoPeer(String),
}

/// What the transport benchmark measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TransportReport {
    /// Transitions per second through iceoryx2, process to process, per repeat.
    pub iceoryx2_transitions_per_s: Summary,
    /// Transitions per second through a bounded crossbeam channel, thread to thread.
    pub crossbeam_transitions_per_s: Summary,
    /// Round trip of a weight broadcast (publish, receive and copy into the actor's policy,
    /// answer with a small message), microseconds; the one-way latency is below it.
    pub weights_round_trip_us: Summary,
    /// Parameters in the broadcast.
    pub n_params: usize,
}

/// The learner side: creates the services, starts `peer` (a command that runs
/// [`transport_peer`] with the same run id), measures `echoes` round trips and `repeats` times
/// `batches` batches.
pub fn transport(
    run_id: &str,
    n_params: usize,
    batches: u64,
    repeats: u32,
    echoes: u32,
    peer: std::process::Command,
) -> Result<TransportReport, Error> {
    let r = measure(run_id, n_params, batches, repeats, echoes, peer);
    // Both processes' nodes are gone now; so go the files they left.
    colav_shm_types::remove_domain_files(run_id);
    r
}

fn measure(
    run_id: &str,
    n_params: usize,
    batches: u64,
    repeats: u32,
    echoes: u32,
    mut peer: std::process::Command,
) -> Result<TransportReport, Error> {
    let domain = Domain::join(run_id)?;
    let ports = domain.create_learner(Limits { max_actors: 4, n_params, transition_buffer: 64 })?;
    let mut child = peer.spawn().map_err(Error::Spawn)?;
    let result = (|| {
        // The peer says hello with seq 0 once its ports are up.
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if ports.transitions.receive().map_err(port_err(run_id, "receive"))?.is_some() {
                break;
            }
            if Instant::now() > deadline {
                return Err::<TransportReport, Error>(Error::NoPeer(run_id.to_string()));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let params: Vec<f32> = (0..n_params).map(|i| (i as f32 * 1e-3).sin()).collect();
        let mut rtts = Vec::with_capacity(echoes as usize);
        for v in 1..=echoes as u64 {
            let t = Instant::now();
            let s = ports.weights.loan_slice_uninit(n_params).map_err(port_err(run_id, "loan"))?;
            let mut s = s.write_from_slice(&params);
            *s.user_header_mut() =
                WeightsHeader { epoch: 0, version: v, step: 0, len: n_params as u64 };
            s.send().map_err(port_err(run_id, "send weights"))?;
            loop {
                if let Some(b) = ports.transitions.receive().map_err(port_err(run_id, "receive"))?
                    && b.payload().seq == v
                {
                    break;
                }
                std::hint::spin_loop();
            }
            rtts.push(t.elapsed().as_secs_f64() * 1e6);
        }
        let mut rates = Vec::with_capacity(repeats as usize);
        for _ in 0..repeats {
            let (mut got, mut first) = (0u64, None);
            while got < batches {
                if let Some(b) = ports.transitions.receive().map_err(port_err(run_id, "receive"))? {
                    first.get_or_insert_with(Instant::now);
                    black_box(b.payload().transitions[0].reward);
                    got += 1;
                }
            }
            let secs = first.map(|f| f.elapsed().as_secs_f64()).unwrap_or(f64::NAN);
            // The first batch starts the clock, so batches - 1 of them were timed.
            rates.push(((batches - 1) * BATCH as u64) as f64 / secs);
        }
        Ok(TransportReport {
            iceoryx2_transitions_per_s: Summary::of("iceoryx2 transitions/s", rates),
            crossbeam_transitions_per_s: crossbeam(batches, repeats),
            weights_round_trip_us: Summary::of("weight broadcast round trip (us)", rtts),
            n_params,
        })
    })();
    let _ = child.kill();
    let _ = child.wait();
    result
}

/// The actor side of [`transport`]: answers `echoes` weight broadcasts, then sends `repeats`
/// times `batches` full batches as fast as the transport takes them.
pub fn transport_peer(run_id: &str, batches: u64, repeats: u32, echoes: u32) -> Result<(), Error> {
    let domain = Domain::join(run_id)?;
    let ports = domain.open_actor(Duration::from_secs(30), Duration::from_millis(50))?;
    let mut batch = Box::new(TransitionBatch { count: BATCH as u32, ..TransitionBatch::default() });
    let send = |b: &TransitionBatch| -> Result<(), Error> {
        loop {
            let s = ports.transitions.loan_uninit().map_err(port_err(run_id, "loan"))?;
            if s.write_payload(*b).send().is_ok() {
                return Ok(());
            }
        }
    };
    send(&batch)?;
    let mut copy = Vec::new();
    let mut answered = 0u64;
    while answered < echoes as u64 {
        if let Some(w) = ports.weights.receive().map_err(port_err(run_id, "receive weights"))? {
            copy.clear();
            copy.extend_from_slice(w.payload());
            batch.seq = w.user_header().version;
            answered = batch.seq;
            send(&batch)?;
        }
    }
    for _ in 0..repeats as u64 * batches {
        batch.seq += 1;
        send(&batch)?;
    }
    Ok(())
}

/// The same batches between two threads of one process through a bounded crossbeam channel.
pub fn crossbeam(batches: u64, repeats: u32) -> Summary {
    let mut rates = Vec::with_capacity(repeats as usize);
    for _ in 0..repeats {
        let (tx, rx) = crossbeam_channel::bounded::<TransitionBatch>(64);
        let sender = std::thread::spawn(move || {
            let b = TransitionBatch { count: BATCH as u32, ..TransitionBatch::default() };
            for k in 0..batches {
                let mut b = b;
                b.seq = k;
                tx.send(b).expect("receiver alive");
            }
        });
        let first = rx.recv().expect("first batch");
        black_box(first.seq);
        let t = Instant::now();
        for _ in 1..batches {
            black_box(rx.recv().expect("batch").transitions[0].reward);
        }
        rates.push(((batches - 1) * BATCH as u64) as f64 / t.elapsed().as_secs_f64());
        sender.join().expect("sender");
    }
    Summary::of("crossbeam transitions/s", rates)
}

/// What the Zenoh benchmark measured: the same two figures as iceoryx2's, through the real
/// links of a remote actor and the learner (`colav_remote`), acks and flow control included.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ZenohReport {
    /// Where the learner side listened.
    pub endpoint: String,
    /// Transitions per second, per repeat.
    pub transitions_per_s: Summary,
    /// Round trip of a weight broadcast (publish, receive and decode into the actor's copy,
    /// answer with an episode summary), microseconds.
    pub weights_round_trip_us: Summary,
}

#[cfg(feature = "remote")]
fn remote(e: colav_remote::RemoteError) -> Error {
    Error::Remote(Box::new(e))
}

/// The learner side over Zenoh: listens on `endpoint`, starts `peer` (a command that runs
/// [`transport_peer_zenoh`] with the same run id and endpoint), then times `echoes` weight
/// broadcasts and `repeats` times `batches` batches.
#[cfg(feature = "remote")]
pub fn zenoh(
    run_id: &str,
    endpoint: &str,
    n_params: usize,
    (batches, repeats, echoes): (u64, u32, u32),
    mut peer: std::process::Command,
) -> Result<ZenohReport, Error> {
    use colav_remote::LearnerLink;
    let mut link = LearnerLink::listen(run_id, endpoint, Duration::ZERO, None).map_err(remote)?;
    let mut child = peer.spawn().map_err(Error::Spawn)?;
    let result = (|| {
        let deadline = Instant::now() + Duration::from_secs(30);
        let mut heard = None;
        while heard.is_none() {
            link.take_episodes(|e| heard = Some(e.episode));
            if Instant::now() > deadline {
                return Err(Error::NoPeer(run_id.to_string()));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let params: Vec<f32> = (0..n_params).map(|i| (i as f32 * 1e-3).sin()).collect();
        let mut rtts = Vec::with_capacity(echoes as usize);
        for v in 1..=echoes as u64 {
            let h = WeightsHeader { epoch: 0, version: v, step: 0, len: n_params as u64 };
            let t = Instant::now();
            link.publish_weights(&h, &params, true).map_err(remote)?;
            let mut answered = false;
            while !answered {
                link.take_episodes(|e| answered |= e.episode == v);
                if Instant::now() > t + Duration::from_secs(10) {
                    return Err(Error::NoPeer(run_id.to_string()));
                }
                std::hint::spin_loop();
            }
            rtts.push(t.elapsed().as_secs_f64() * 1e6);
        }
        // The link hands over all that arrived at once, so a repeat may take some of the next
        // one's batches: each repeat is timed from the moment the one before it was complete.
        let mut rates = Vec::with_capacity(repeats as usize);
        let (mut got, mut start) = (0u64, None::<Instant>);
        for k in 1..=repeats as u64 {
            let (from, begun) = (got, start);
            while got < k * batches {
                link.poll();
                got += link.take_batches(|b| {
                    start.get_or_insert_with(Instant::now);
                    black_box(b.transitions[0].reward);
                });
            }
            let now = Instant::now();
            // The first batch starts the clock, so one batch fewer was timed.
            let timed = (got - from) - u64::from(begun.is_none());
            let secs = (now - begun.or(start).expect("a batch arrived")).as_secs_f64();
            rates.push((timed * BATCH as u64) as f64 / secs);
            start = Some(now);
        }
        Ok(ZenohReport {
            endpoint: endpoint.to_string(),
            transitions_per_s: Summary::of("Zenoh transitions/s", rates),
            weights_round_trip_us: Summary::of("Zenoh weight broadcast round trip (us)", rtts),
        })
    })();
    // The peer flushes its last batches and leaves; give it a moment, then make sure.
    wait_or_kill(&mut child, Duration::from_secs(5));
    result
}

/// The actor side of [`zenoh`]: says hello, answers `echoes` weight broadcasts with an episode
/// summary each, then sends `repeats` times `batches` full batches as fast as the link's window
/// lets it.
#[cfg(feature = "remote")]
pub fn transport_peer_zenoh(
    run_id: &str,
    endpoint: &str,
    n_params: usize,
    (batches, repeats, echoes): (u64, u32, u32),
) -> Result<(), Error> {
    use colav_remote::ActorLink;
    let mut link = ActorLink::connect(run_id, endpoint, (0, 0), 64, Duration::from_secs(30), None)
        .map_err(remote)?;
    let mut params = vec![0.0f32; n_params];
    let episode = |v: u64| colav_shm_types::EpisodeSummary { episode: v, ..Default::default() };
    // Hello until the first broadcast shows the learner heard it.
    let mut version = loop {
        link.send_episode(&episode(0)).map_err(remote)?;
        if let Some(h) = link.take_weights(&mut params).map_err(remote)? {
            break h.version;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    link.send_episode(&episode(version)).map_err(remote)?;
    while version < echoes as u64 {
        if let Some(h) = link.take_weights(&mut params).map_err(remote)?
            && h.version > version
        {
            version = h.version;
            black_box(params[0]);
            link.send_episode(&episode(version)).map_err(remote)?;
        }
    }
    let mut batch = Box::new(TransitionBatch { count: BATCH as u32, ..TransitionBatch::default() });
    for seq in 0..repeats as u64 * batches {
        batch.seq = seq;
        while !link.try_send(&batch, Duration::from_millis(1)).map_err(remote)? {}
    }
    link.flush(Instant::now() + Duration::from_secs(10)).map_err(remote)?;
    Ok(())
}

/// Waits up to `limit` for a child that should end by itself, then kills it.
#[cfg(feature = "remote")]
fn wait_or_kill(child: &mut std::process::Child, limit: Duration) {
    let t = Instant::now();
    while t.elapsed() < limit {
        if child.try_wait().ok().flatten().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
}
