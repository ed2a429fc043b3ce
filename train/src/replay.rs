//! The replay buffer: a fixed-capacity ring of transitions stored as a struct of arrays, sampled
//! uniformly (with replacement) from a seeded RNG.

use colav_naf::Batch;
use rand::RngExt;

/// A fixed-capacity ring of (s, a, r, s', terminal).
#[derive(Debug, Clone)]
pub struct Replay {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    len: usize,
    next: usize,
    inserted: u64,
    obs: Vec<f32>,
    act: Vec<f32>,
    reward: Vec<f32>,
    next_obs: Vec<f32>,
    terminal: Vec<u8>,
}

impl Replay {
    /// An empty buffer; its memory is reserved up front.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        assert!(capacity >= 1);
        Self {
            capacity,
            obs_dim,
            act_dim,
            len: 0,
            next: 0,
            inserted: 0,
            obs: vec![0.0; capacity * obs_dim],
            act: vec![0.0; capacity * act_dim],
            reward: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            terminal: vec![0; capacity],
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Largest number it holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Transitions inserted since creation (including overwritten ones).
    pub fn inserted(&self) -> u64 {
        self.inserted
    }

    /// State size.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action size.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Inserts one transition, overwriting the oldest when full.
    pub fn push(
        &mut self,
        obs: &[f32],
        act: &[f32],
        reward: f32,
        next_obs: &[f32],
        terminal: bool,
    ) {
        let (i, o, a) = (self.next, self.obs_dim, self.act_dim);
        self.obs[i * o..(i + 1) * o].copy_from_slice(obs);
        self.act[i * a..(i + 1) * a].copy_from_slice(act);
        self.reward[i] = reward;
        self.next_obs[i * o..(i + 1) * o].copy_from_slice(next_obs);
        self.terminal[i] = terminal as u8;
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        self.inserted += 1;
    }

    /// Fills `batch` with `batch.size` transitions drawn uniformly with replacement.
    pub fn sample(&self, rng: &mut impl rand::Rng, batch: &mut Batch<f32>) {
        assert!(!self.is_empty(), "cannot sample an empty replay buffer");
        let (o, a) = (self.obs_dim, self.act_dim);
        for b in 0..batch.size {
            let i = rng.random_range(0..self.len);
            batch.obs[b * o..(b + 1) * o].copy_from_slice(&self.obs[i * o..(i + 1) * o]);
            batch.next_obs[b * o..(b + 1) * o].copy_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            batch.act[b * a..(b + 1) * a].copy_from_slice(&self.act[i * a..(i + 1) * a]);
            batch.reward[b] = self.reward[i];
            batch.not_done[b] = if self.terminal[i] != 0 { 0.0 } else { 1.0 };
        }
    }

    /// Transition `k` counted from the oldest held: (obs, act, reward, next_obs, terminal).
    pub fn get(&self, k: usize) -> (&[f32], &[f32], f32, &[f32], bool) {
        assert!(k < self.len);
        let i = if self.len < self.capacity { k } else { (self.next + k) % self.capacity };
        let (o, a) = (self.obs_dim, self.act_dim);
        (
            &self.obs[i * o..(i + 1) * o],
            &self.act[i * a..(i + 1) * a],
            self.reward[i],
            &self.next_obs[i * o..(i + 1) * o],
            self.terminal[i] != 0,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn ring_overwrites_the_oldest_and_samples_only_what_it_holds() {
        let mut r = Replay::new(4, 2, 1);
        for k in 0..6 {
            let x = k as f32;
            r.push(&[x, x], &[x], x, &[x + 1.0, x + 1.0], k == 5);
        }
        assert_eq!((r.len(), r.inserted()), (4, 6));
        let held: Vec<f32> = (0..4).map(|k| r.get(k).2).collect();
        assert_eq!(held, vec![2.0, 3.0, 4.0, 5.0]);
        assert!(r.get(3).4 && !r.get(0).4);
        let layout = colav_naf::Layout::new(2, 1, &[4]);
        let mut b = Batch::<f32>::new(&layout, 256);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(0);
        r.sample(&mut rng, &mut b);
        let mut seen = [0usize; 6];
        for s in 0..256 {
            let x = b.reward[s];
            assert!((2.0..=5.0).contains(&x));
            assert_eq!(b.obs[s * 2], x);
            assert_eq!(b.next_obs[s * 2 + 1], x + 1.0);
            assert_eq!(b.act[s], x);
            assert_eq!(b.not_done[s], if x == 5.0 { 0.0 } else { 1.0 });
            seen[x as usize] += 1;
        }
        // Uniform: each of the 4 held transitions about 64 times.
        assert!(seen[2..].iter().all(|&n| (30..=100).contains(&n)), "{seen:?}");
    }

    #[test]
    fn replay_file_round_trips_oldest_first_and_rejects_bad_files() {
        let mut r = Replay::new(3, 2, 1);
        for k in 0..5 {
            let x = k as f32;
            r.push(&[x, -x], &[0.5 * x], x, &[x + 1.0, 0.0], k == 4);
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("replay.safetensors");
        file::save(&r, &path, &[("setting", "iv".into())]).unwrap();
        let back = file::load(&path, 10).unwrap();
        assert_eq!((back.len(), back.capacity()), (3, 10));
        for k in 0..3 {
            assert_eq!(back.get(k), r.get(k), "transition {k}");
        }
        assert_eq!(back.get(0).2, 2.0, "oldest first");
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        assert!(file::load(&path, 10).unwrap_err().to_string().contains("truncated"));
    }
}

/// `replay.safetensors` (DESIGN.md §6): the held transitions, oldest first, as tensors `obs`
/// `[n, obs_dim]`, `action` `[n, act_dim]`, `reward` `[n]` (as inserted: scaled), `next_obs`
/// `[n, obs_dim]`, `terminal` `[n]` (u8), with sizes and `extra` (e.g. the setting) as metadata.
/// The in-process adder: transitions go straight into a replay buffer, rewards scaled by the
/// learner's factor.
pub struct ReplayAdder {
    /// The buffer.
    pub replay: Replay,
    /// `reward.scale`.
    pub scale: f32,
}

impl crate::acting::Adder for ReplayAdder {
    type Error = crate::TrainError;
    fn add(
        &mut self,
        t: &colav_episode::Transition<'_>,
        _version: u64,
    ) -> Result<colav_episode::Flow, Self::Error> {
        self.replay.push(t.obs, t.action, t.reward as f32 * self.scale, t.next_obs, t.terminal);
        Ok(colav_episode::Flow::Continue)
    }
}

pub mod file {
    use std::collections::BTreeMap;
    use std::path::Path;

    use safetensors::tensor::{Dtype, SafeTensors, TensorView};

    use super::Replay;

    /// Why a replay file could not be written or read.
    #[derive(Debug, thiserror::Error)]
    pub enum ReplayFileError {
        /// Reading or writing failed.
        #[error("replay file {path}")]
        Io {
            /// The file.
            path: String,
            /// The cause.
            source: std::io::Error,
        },
        /// The file is not a valid replay file.
        #[error("{path}: not a valid replay file: {message}")]
        Invalid {
            /// The file.
            path: String,
            /// What is wrong.
            message: String,
        },
    }

    /// Value of the `format` metadata key.
    pub const FORMAT: &str = "colav-replay";

    fn f32_bytes<'a>(it: impl Iterator<Item = &'a [f32]>) -> Vec<u8> {
        it.flat_map(|s| s.iter().flat_map(|v| v.to_le_bytes())).collect()
    }

    /// Writes the buffer atomically (temporary file, then rename).
    pub fn save(
        replay: &Replay,
        path: &Path,
        extra: &[(&str, String)],
    ) -> Result<(), ReplayFileError> {
        let n = replay.len();
        let obs = f32_bytes((0..n).map(|i| replay.get(i).0));
        let act = f32_bytes((0..n).map(|i| replay.get(i).1));
        let rew: Vec<u8> = (0..n).flat_map(|i| replay.get(i).2.to_le_bytes()).collect();
        let next = f32_bytes((0..n).map(|i| replay.get(i).3));
        let term: Vec<u8> = (0..n).map(|i| replay.get(i).4 as u8).collect();
        let (o, a) = (replay.obs_dim(), replay.act_dim());
        let err = |e: safetensors::SafeTensorError| ReplayFileError::Invalid {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        let views = vec![
            ("obs", TensorView::new(Dtype::F32, vec![n, o], &obs).map_err(err)?),
            ("action", TensorView::new(Dtype::F32, vec![n, a], &act).map_err(err)?),
            ("reward", TensorView::new(Dtype::F32, vec![n], &rew).map_err(err)?),
            ("next_obs", TensorView::new(Dtype::F32, vec![n, o], &next).map_err(err)?),
            ("terminal", TensorView::new(Dtype::U8, vec![n], &term).map_err(err)?),
        ];
        let views = views.into_iter().map(|(k, v)| (k.to_string(), v));
        let mut meta: BTreeMap<String, String> =
            extra.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
        meta.insert("format".into(), FORMAT.into());
        meta.insert("obs_dim".into(), o.to_string());
        meta.insert("act_dim".into(), a.to_string());
        meta.insert("count".into(), n.to_string());
        let bytes = colav_naf::model::serialize_sorted(views, meta).map_err(err)?;
        let tmp = path.with_extension("safetensors.tmp");
        let io = |p: &Path| {
            let path = p.display().to_string();
            move |source| ReplayFileError::Io { path, source }
        };
        std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
        std::fs::rename(&tmp, path).map_err(io(path))
    }

    /// Reads a replay file into a buffer of at least `capacity` transitions (experience
    /// transfer), checking every tensor's shape and type.
    pub fn load(path: &Path, capacity: usize) -> Result<Replay, ReplayFileError> {
        let bytes = std::fs::read(path)
            .map_err(|source| ReplayFileError::Io { path: path.display().to_string(), source })?;
        let bad = |message: String| ReplayFileError::Invalid {
            path: path.display().to_string(),
            message,
        };
        let (_, header) = SafeTensors::read_metadata(&bytes)
            .map_err(|e| bad(format!("truncated or corrupt ({e})")))?;
        let st = SafeTensors::deserialize(&bytes)
            .map_err(|e| bad(format!("truncated or corrupt ({e})")))?;
        let meta = header.metadata().clone().unwrap_or_default();
        if meta.get("format").map(String::as_str) != Some(FORMAT) {
            return Err(bad(format!("metadata `format` is not `{FORMAT}`")));
        }
        let num = |k: &str| -> Result<usize, ReplayFileError> {
            meta.get(k)
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| bad(format!("metadata `{k}` is missing")))
        };
        let (o, a, n) = (num("obs_dim")?, num("act_dim")?, num("count")?);
        let tensor =
            |name: &str, dtype: Dtype, shape: Vec<usize>| -> Result<Vec<u8>, ReplayFileError> {
                let t = st.tensor(name).map_err(|_| bad(format!("tensor `{name}` is missing")))?;
                if t.dtype() != dtype || t.shape() != shape.as_slice() {
                    return Err(bad(format!(
                        "tensor `{name}` is {:?} {:?}, expected {dtype:?} {shape:?}",
                        t.dtype(),
                        t.shape()
                    )));
                }
                Ok(t.data().to_vec())
            };
        let floats = |b: Vec<u8>| -> Vec<f32> {
            b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
        };
        let obs = floats(tensor("obs", Dtype::F32, vec![n, o])?);
        let act = floats(tensor("action", Dtype::F32, vec![n, a])?);
        let rew = floats(tensor("reward", Dtype::F32, vec![n])?);
        let next = floats(tensor("next_obs", Dtype::F32, vec![n, o])?);
        let term = tensor("terminal", Dtype::U8, vec![n])?;
        let mut r = Replay::new(capacity.max(n).max(1), o, a);
        for i in 0..n {
            r.push(
                &obs[i * o..(i + 1) * o],
                &act[i * a..(i + 1) * a],
                rew[i],
                &next[i * o..(i + 1) * o],
                term[i] != 0,
            );
        }
        Ok(r)
    }
}
