//! The payloads of `colav-shm-types` on the wire: fixed little-endian layouts, so that hosts
//! of either byte order and builds of different compilers read each other. A batch carries
//! only its valid transitions.

use colav_shm_types::{
    ACT, BATCH, Control, EpisodeSummary, Goodbye, OBS, TransitionBatch, WeightsHeader,
};

/// A message that does not decode: its length or contents are not what its kind needs.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("a {what} message of {len} bytes does not decode: {why}")]
pub struct WireError {
    /// Its kind.
    pub what: &'static str,
    /// Its length.
    pub len: usize,
    /// What is wrong.
    pub why: String,
}

/// Bytes of a batch's fixed header.
const BATCH_HEAD: usize = 40;
/// Bytes of one transition.
const TRANSITION: usize = 4 * (OBS + ACT + 1 + 1 + OBS);

#[derive(Default)]
struct Writer(Vec<u8>);

impl Writer {
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f64(&mut self, v: f64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f32s(&mut self, v: &[f32]) -> &mut Self {
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader of a message that must be `len` bytes long.
    fn exact(what: &'static str, bytes: &'a [u8], len: usize) -> Result<Self, WireError> {
        if bytes.len() != len {
            let why = format!("expected {len} bytes");
            return Err(WireError { what, len: bytes.len(), why });
        }
        Ok(Self { bytes, at: 0 })
    }
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let b = self.bytes[self.at..self.at + N].try_into().expect("the length was checked");
        self.at += N;
        b
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    fn f32s(&mut self, out: &mut [f32]) {
        for x in out {
            *x = f32::from_le_bytes(self.take());
        }
    }
}

/// A batch with its `count` valid transitions.
pub fn encode_batch(b: &TransitionBatch) -> Vec<u8> {
    let n = (b.count as usize).min(BATCH);
    let mut w = Writer(Vec::with_capacity(BATCH_HEAD + n * TRANSITION));
    w.u32(b.actor_id).u32(n as u32).u64(b.episode_id).u64(b.policy_version);
    w.u64(b.seq).u64(b.generation);
    for t in &b.transitions[..n] {
        w.f32s(&t.obs).f32s(&t.act).f32s(&[t.reward]).u32(t.terminal).f32s(&t.next_obs);
    }
    w.0
}

/// See [`encode_batch`].
pub fn decode_batch(bytes: &[u8]) -> Result<Box<TransitionBatch>, WireError> {
    let what = "transition batch";
    if bytes.len() < BATCH_HEAD {
        let why = format!("shorter than the {BATCH_HEAD}-byte header");
        return Err(WireError { what, len: bytes.len(), why });
    }
    let count = u32::from_le_bytes(bytes[4..8].try_into().expect("4 bytes")) as usize;
    if count > BATCH {
        let why = format!("it claims {count} transitions, at most {BATCH} fit");
        return Err(WireError { what, len: bytes.len(), why });
    }
    let mut r = Reader::exact(what, bytes, BATCH_HEAD + count * TRANSITION)?;
    let mut b = Box::<TransitionBatch>::default();
    b.actor_id = r.u32();
    b.count = r.u32();
    b.episode_id = r.u64();
    b.policy_version = r.u64();
    b.seq = r.u64();
    b.generation = r.u64();
    for t in &mut b.transitions[..count] {
        let mut reward = [0.0];
        r.f32s(&mut t.obs);
        r.f32s(&mut t.act);
        r.f32s(&mut reward);
        t.reward = reward[0];
        t.terminal = r.u32();
        r.f32s(&mut t.next_obs);
    }
    Ok(b)
}

/// An episode summary: 80 bytes.
pub fn encode_episode(e: &EpisodeSummary) -> Vec<u8> {
    let mut w = Writer::default();
    w.u32(e.actor_id).u32(e.hit_obstacle).u32(e.hit_floor).u32(e.generation);
    w.u64(e.episode).u64(e.steps).f64(e.ret).f64(e.final_distance).f64(e.min_distance);
    w.f64(e.min_clearance).u64(e.policy_version).u64(e.transitions_sent);
    w.0
}

/// See [`encode_episode`].
pub fn decode_episode(bytes: &[u8]) -> Result<EpisodeSummary, WireError> {
    let mut r = Reader::exact("episode summary", bytes, 80)?;
    Ok(EpisodeSummary {
        actor_id: r.u32(),
        hit_obstacle: r.u32(),
        hit_floor: r.u32(),
        generation: r.u32(),
        episode: r.u64(),
        steps: r.u64(),
        ret: r.f64(),
        final_distance: r.f64(),
        min_distance: r.f64(),
        min_clearance: r.f64(),
        policy_version: r.u64(),
        transitions_sent: r.u64(),
    })
}

/// A goodbye: 32 bytes.
pub fn encode_goodbye(g: &Goodbye) -> Vec<u8> {
    let mut w = Writer::default();
    w.u32(g.actor_id).u32(g.generation).u64(g.transitions_sent).u64(g.episodes);
    w.u64(g.last_version);
    w.0
}

/// See [`encode_goodbye`].
pub fn decode_goodbye(bytes: &[u8]) -> Result<Goodbye, WireError> {
    let mut r = Reader::exact("goodbye", bytes, 32)?;
    Ok(Goodbye {
        actor_id: r.u32(),
        generation: r.u32(),
        transitions_sent: r.u64(),
        episodes: r.u64(),
        last_version: r.u64(),
    })
}

/// The heartbeat: 24 bytes.
pub fn encode_control(c: &Control) -> Vec<u8> {
    let mut w = Writer::default();
    w.u64(c.beat).u32(c.stop).u32(c.learner_pid).u64(c.updates);
    w.0
}

/// See [`encode_control`].
pub fn decode_control(bytes: &[u8]) -> Result<Control, WireError> {
    let mut r = Reader::exact("control", bytes, 24)?;
    Ok(Control { beat: r.u64(), stop: r.u32(), learner_pid: r.u32(), updates: r.u64() })
}

/// A weight broadcast: the 32-byte header, then `len` parameters.
pub fn encode_weights(h: &WeightsHeader, params: &[f32]) -> Vec<u8> {
    let mut w = Writer(Vec::with_capacity(32 + 4 * params.len()));
    w.u64(h.epoch).u64(h.version).u64(h.step).u64(params.len() as u64).f32s(params);
    w.0
}

/// See [`encode_weights`]: the header, and the parameters into `params`, which must have the
/// broadcast's length (else the error says both).
pub fn decode_weights(bytes: &[u8], params: &mut [f32]) -> Result<WeightsHeader, WireError> {
    let what = "weights";
    let len = bytes.len();
    if len < 32 || !(len - 32).is_multiple_of(4) || (len - 32) / 4 != params.len() {
        let why = format!("this network has {} parameters", params.len());
        return Err(WireError { what, len, why });
    }
    let mut r = Reader::exact(what, bytes, len)?;
    let h = WeightsHeader { epoch: r.u64(), version: r.u64(), step: r.u64(), len: r.u64() };
    if h.len as usize != params.len() {
        return Err(WireError { what, len, why: format!("its header says {} parameters", h.len) });
    }
    r.f32s(params);
    Ok(h)
}

/// The learner's receipt for one actor process: every batch below `received` has arrived (in
/// order), every batch below `consumed` is in the replay buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ack {
    /// Batches that arrived.
    pub received: u64,
    /// Batches taken in.
    pub consumed: u64,
}

/// An ack: 16 bytes.
pub fn encode_ack(a: &Ack) -> Vec<u8> {
    let mut w = Writer::default();
    w.u64(a.received).u64(a.consumed);
    w.0
}

/// See [`encode_ack`].
pub fn decode_ack(bytes: &[u8]) -> Result<Ack, WireError> {
    let mut r = Reader::exact("ack", bytes, 16)?;
    Ok(Ack { received: r.u64(), consumed: r.u64() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use colav_shm_types::Transition;

    fn batch(count: u32) -> TransitionBatch {
        let mut b = TransitionBatch {
            actor_id: 3,
            count,
            episode_id: 7,
            policy_version: 11,
            seq: 13,
            generation: 2,
            ..TransitionBatch::default()
        };
        for (i, t) in b.transitions.iter_mut().enumerate().take(count as usize) {
            let f = i as f32;
            *t = Transition {
                obs: std::array::from_fn(|k| f + k as f32 * 0.5),
                act: std::array::from_fn(|k| -f - k as f32),
                reward: -f * 0.25,
                terminal: (i % 2) as u32,
                next_obs: std::array::from_fn(|k| f * 2.0 + k as f32),
            };
        }
        b
    }

    #[test]
    fn every_payload_comes_back_as_it_went() {
        for count in [0, 1, 17, BATCH as u32] {
            let b = batch(count);
            let bytes = encode_batch(&b);
            assert_eq!(bytes.len(), BATCH_HEAD + count as usize * TRANSITION);
            assert_eq!(*decode_batch(&bytes).unwrap(), b);
        }
        let e = EpisodeSummary {
            actor_id: 1,
            hit_obstacle: 1,
            hit_floor: 0,
            generation: 4,
            episode: 9,
            steps: 360,
            ret: -1234.5,
            final_distance: 0.01,
            min_distance: 0.005,
            min_clearance: -0.02,
            policy_version: 77,
            transitions_sent: 3600,
        };
        assert_eq!(decode_episode(&encode_episode(&e)).unwrap(), e);
        let g = Goodbye {
            actor_id: 2,
            generation: 1,
            transitions_sent: 5,
            episodes: 6,
            last_version: 8,
        };
        assert_eq!(decode_goodbye(&encode_goodbye(&g)).unwrap(), g);
        let c = Control { beat: 5, stop: 1, learner_pid: 42, updates: 99 };
        assert_eq!(decode_control(&encode_control(&c)).unwrap(), c);
        let a = Ack { received: 10, consumed: 8 };
        assert_eq!(decode_ack(&encode_ack(&a)).unwrap(), a);
        let h = WeightsHeader { epoch: 1, version: 2, step: 3, len: 4 };
        let p = [1.0, -2.0, 3.5, f32::MIN_POSITIVE];
        let mut out = [0.0; 4];
        assert_eq!(decode_weights(&encode_weights(&h, &p), &mut out).unwrap(), h);
        assert_eq!(out, p);
    }

    #[test]
    fn wrong_lengths_and_counts_are_refused() {
        let bytes = encode_batch(&batch(5));
        assert!(decode_batch(&bytes[..bytes.len() - 1]).is_err());
        assert!(decode_batch(&bytes[..10]).is_err());
        let mut lying = bytes.clone();
        lying[4..8].copy_from_slice(&(BATCH as u32 + 1).to_le_bytes());
        let e = decode_batch(&lying).unwrap_err();
        assert!(e.why.contains("at most 64"), "{e}");
        lying[4..8].copy_from_slice(&6u32.to_le_bytes());
        assert!(decode_batch(&lying).is_err(), "a count that disagrees with the length");
        assert!(decode_episode(&[0; 79]).is_err());
        assert!(decode_control(&[0; 25]).is_err());
        let h = WeightsHeader { epoch: 1, version: 2, step: 3, len: 4 };
        let w = encode_weights(&h, &[0.0; 4]);
        let e = decode_weights(&w, &mut [0.0; 5]).unwrap_err();
        assert!(e.to_string().contains("5 parameters"), "{e}");
        let mut bad = w.clone();
        bad[24..32].copy_from_slice(&3u64.to_le_bytes());
        assert!(decode_weights(&bad, &mut [0.0; 4]).is_err(), "a header that disagrees");
    }

    proptest::proptest! {
        /// No input makes a decoder panic; whatever the batch decoder takes in, encoding gives
        /// back the same bytes (nothing was invented on the way).
        #[test]
        fn no_bytes_make_a_decoder_panic(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..(BATCH_HEAD + 3 * TRANSITION))) {
            if let Ok(b) = decode_batch(&bytes) {
                proptest::prop_assert_eq!(encode_batch(&b), bytes.clone());
            }
            let _ = decode_episode(&bytes);
            let _ = decode_goodbye(&bytes);
            let _ = decode_control(&bytes);
            let _ = decode_ack(&bytes);
            let _ = decode_weights(&bytes, &mut [0.0; 4]);
        }

        /// A real batch head with any count and any body length.
        #[test]
        fn a_batch_head_with_any_count_never_panics(count in proptest::prelude::any::<u32>(), extra in 0usize..(2 * TRANSITION)) {
            let mut bytes = encode_batch(&batch(2));
            bytes[4..8].copy_from_slice(&count.to_le_bytes());
            bytes.resize(bytes.len() + extra, 0xff);
            let _ = decode_batch(&bytes);
        }
    }
}
