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
