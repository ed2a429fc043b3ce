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
    demo: Vec<u8>,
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
            demo: vec![0; capacity],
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
        self.push_marked((obs, act, reward, next_obs, terminal), false);
    }

    /// Whether transition `k`, counted from the oldest held, was demonstrated.
    pub fn is_demonstration(&self, k: usize) -> bool {
        assert!(k < self.len);
        self.demo[self.ring_index(k)] != 0
    }

    fn ring_index(&self, k: usize) -> usize {
        if self.len < self.capacity { k } else { (self.next + k) % self.capacity }
    }

    /// Inserts one transition, marked as a controller's demonstration or not ([`Replay::push`]
    /// is the unmarked one): the behaviour-cloning term (`naf.bc_weight`) imitates the marked
    /// ones, and images and files keep the mark.
    pub fn push_marked(&mut self, t: Transition<'_>, demonstrated: bool) {
        let (obs, act, reward, next_obs, terminal) = t;
        let (i, o, a) = (self.next, self.obs_dim, self.act_dim);
        self.demo[i] = demonstrated as u8;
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
            batch.demo[b] = self.demo[i] as f32;
        }
    }

    /// A copy of what it holds, oldest first, with where the oldest lies in the ring: what a
    /// file stores, and what a checkpoint writer takes away while training goes on.
    pub fn image(&self) -> ReplayImage {
        let (o, a, n) = (self.obs_dim, self.act_dim, self.len);
        let start = if n < self.capacity { 0 } else { self.next };
        fn oldest_first<T: Copy>(v: &[T], start: usize, n: usize, w: usize) -> Vec<T> {
            [&v[start * w..n * w], &v[..start * w]].concat()
        }
        ReplayImage {
            obs_dim: o,
            act_dim: a,
            capacity: self.capacity,
            ring_start: start,
            inserted: self.inserted,
            obs: oldest_first(&self.obs, start, n, o),
            act: oldest_first(&self.act, start, n, a),
            reward: oldest_first(&self.reward, start, n, 1),
            next_obs: oldest_first(&self.next_obs, start, n, o),
            terminal: oldest_first(&self.terminal, start, n, 1),
            demo: oldest_first(&self.demo, start, n, 1),
        }
    }

    /// A buffer of `capacity` holding `img`: with the capacity it was taken at, the same ring
    /// (every transition at its old place, so sampling draws exactly what it would have drawn);
    /// otherwise the transitions pushed oldest first (the newest `capacity` stay).
    pub fn from_image(img: &ReplayImage, capacity: usize) -> Self {
        let mut r = Self::new(capacity, img.obs_dim, img.act_dim);
        let n = img.len();
        if capacity == img.capacity && n == capacity {
            let (o, a, s) = (img.obs_dim, img.act_dim, img.ring_start);
            // The inverse of `image`'s `oldest_first`: the oldest back at ring index s.
            fn place<T: Copy>(dst: &mut [T], src: &[T], s: usize, n: usize, w: usize) {
                dst[s * w..].copy_from_slice(&src[..(n - s) * w]);
                dst[..s * w].copy_from_slice(&src[(n - s) * w..]);
            }
            place(&mut r.obs, &img.obs, s, n, o);
            place(&mut r.act, &img.act, s, n, a);
            place(&mut r.reward, &img.reward, s, n, 1);
            place(&mut r.next_obs, &img.next_obs, s, n, o);
            place(&mut r.terminal, &img.terminal, s, n, 1);
            place(&mut r.demo, &img.demo, s, n, 1);
            (r.len, r.next) = (n, s);
        } else {
            for k in 0..n {
                r.push_marked(img.get(k), img.demo[k] != 0);
            }
        }
        if capacity == img.capacity {
            r.inserted = img.inserted;
        }
        r
    }

    /// Transition `k` counted from the oldest held: (obs, act, reward, next_obs, terminal).
    pub fn get(&self, k: usize) -> Transition<'_> {
        assert!(k < self.len);
        let i = self.ring_index(k);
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

/// One stored transition: (obs, act, reward, next_obs, terminal).
pub type Transition<'a> = (&'a [f32], &'a [f32], f32, &'a [f32], bool);

/// What a replay buffer holds, oldest first, and where its oldest transition lay in its ring.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayImage {
    /// State size.
    pub obs_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Capacity of the buffer it was taken from.
    pub capacity: usize,
    /// Ring index of the oldest transition in that buffer (0 until it was full).
    pub ring_start: usize,
    /// Transitions ever inserted into that buffer.
    pub inserted: u64,
    /// `[n, obs_dim]`.
    pub obs: Vec<f32>,
    /// `[n, act_dim]`.
    pub act: Vec<f32>,
    /// `[n]`, as inserted (scaled).
    pub reward: Vec<f32>,
    /// `[n, obs_dim]`.
    pub next_obs: Vec<f32>,
    /// `[n]`, 1 for a true terminal.
    pub terminal: Vec<u8>,
    /// `[n]`, 1 for a demonstrated transition ([`Replay::push_marked`]).
    pub demo: Vec<u8>,
}

impl ReplayImage {
    /// Transitions held.
    pub fn len(&self) -> usize {
        self.reward.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.reward.is_empty()
    }

    /// Transition `k`, oldest first: (obs, act, reward, next_obs, terminal).
    pub fn get(&self, k: usize) -> Transition<'_> {
        let (o, a) = (self.obs_dim, self.act_dim);
        (
            &self.obs[k * o..(k + 1) * o],
            &self.act[k * a..(k + 1) * a],
            self.reward[k],
            &self.next_obs[k * o..(k + 1) * o],
            self.terminal[k] != 0,
        )
    }
}

/// The in-process adder: transitions go straight into a replay buffer, rewards scaled by the
/// learner's factor.
pub struct ReplayAdder {
    /// The buffer.
    pub replay: Replay,
    /// `reward.scale`.
    pub scale: f32,
}

impl crate::acting::Adder for ReplayAdder {
    type Error = crate::InProcessError;
    fn add(
        &mut self,
        t: &colav_episode::Transition<'_>,
        _version: u64,
    ) -> Result<colav_episode::Flow, Self::Error> {
        self.replay.push(t.obs, t.action, t.reward as f32 * self.scale, t.next_obs, t.terminal);
        Ok(colav_episode::Flow::Continue)
    }
}

/// `replay.safetensors` (docs/design.md §6): the held transitions, oldest first, as tensors `obs`
/// `[n, obs_dim]`, `action` `[n, act_dim]`, `reward` `[n]` (as inserted: scaled), `next_obs`
/// `[n, obs_dim]`, `terminal` `[n]` (u8), `demo` `[n]` (u8, 1 for a demonstrated transition; absent
/// in older files, which hold none), with sizes and `extra` (e.g. the setting) as metadata.
pub mod file {
    use std::collections::{BTreeMap, HashMap};
    use std::path::Path;

    use colav_naf::tensors::{Tensor, WriteError, write_atomic};
    use safetensors::tensor::{Dtype, SafeTensors};

    use super::{Replay, ReplayImage};

    /// Metadata of a replay file of a run of `cfg`: where the experience came from.
    pub fn run_metadata(cfg: &colav_config::Config) -> Vec<(&'static str, String)> {
        vec![
            ("env", cfg.env.kind.to_string()),
            ("state", colav_episode::task::state_layout(cfg)),
            ("setting", cfg.env.setting.to_string()),
            ("reward_scale", cfg.reward.scale.to_string()),
            ("config", cfg.to_toml()),
        ]
    }

    /// Why a replay file could not be written or read.
    #[derive(Debug, thiserror::Error)]
    pub enum ReplayFileError {
        /// Reading failed.
        #[error("replay file {path}")]
        Io {
            /// The file.
            path: String,
            /// The cause.
            source: std::io::Error,
        },
        /// Writing failed; the previous file is unchanged.
        #[error(transparent)]
        Write(#[from] WriteError),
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
    /// Version of the layout written here (2 added the ring's capacity, start and count; files
    /// of version 1 are still read, for transfer).
    pub const FORMAT_VERSION: &str = "2";

    /// The image's tensors, named `<prefix>obs`, `<prefix>action`, ...
    pub fn tensors<'a>(img: &'a ReplayImage, prefix: &str) -> Vec<Tensor<'a>> {
        let (n, o, a) = (img.len(), img.obs_dim, img.act_dim);
        vec![
            Tensor::f32(format!("{prefix}obs"), vec![n, o], &img.obs),
            Tensor::f32(format!("{prefix}action"), vec![n, a], &img.act),
            Tensor::f32(format!("{prefix}reward"), vec![n], &img.reward),
            Tensor::f32(format!("{prefix}next_obs"), vec![n, o], &img.next_obs),
            Tensor::u8(format!("{prefix}terminal"), vec![n], &img.terminal),
            Tensor::u8(format!("{prefix}demo"), vec![n], &img.demo),
        ]
    }

    /// The image's sizes and ring, keys prefixed by `prefix`.
    pub fn metadata(img: &ReplayImage, prefix: &str) -> BTreeMap<String, String> {
        [
            ("obs_dim", img.obs_dim.to_string()),
            ("act_dim", img.act_dim.to_string()),
            ("count", img.len().to_string()),
            ("capacity", img.capacity.to_string()),
            ("ring_start", img.ring_start.to_string()),
            ("inserted", img.inserted.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (format!("{prefix}{k}"), v))
        .collect()
    }

    /// The image held in `st` under `prefix`, every tensor's shape and type checked.
    pub fn from_tensors(
        st: &SafeTensors<'_>,
        meta: &HashMap<String, String>,
        prefix: &str,
    ) -> Result<ReplayImage, String> {
        let num = |k: &str| -> Result<usize, String> {
            meta.get(&format!("{prefix}{k}"))
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| format!("metadata `{prefix}{k}` is missing"))
        };
        let (o, a, n) = (num("obs_dim")?, num("act_dim")?, num("count")?);
        // Version 1 files (before the ring was recorded) read as a buffer that held just them.
        let v1 = !meta.contains_key(&format!("{prefix}capacity"));
        let (capacity, ring_start, inserted) = if v1 {
            (n, 0, n as u64)
        } else {
            (num("capacity")?, num("ring_start")?, num("inserted")? as u64)
        };
        if n > capacity || ring_start >= capacity.max(1) || (n < capacity && ring_start != 0) {
            return Err(format!(
                "metadata describes an impossible ring: {n} held of {capacity}, oldest at {ring_start}"
            ));
        }
        let tensor = |name: &str, dtype: Dtype, shape: Vec<usize>| -> Result<&[u8], String> {
            let name = format!("{prefix}{name}");
            let t = st.tensor(&name).map_err(|_| format!("tensor `{name}` is missing"))?;
            if t.dtype() != dtype || t.shape() != shape.as_slice() {
                return Err(format!(
                    "tensor `{name}` is {:?} {:?}, expected {dtype:?} {shape:?}",
                    t.dtype(),
                    t.shape()
                ));
            }
            Ok(t.data())
        };
        let floats = |b: &[u8]| -> Vec<f32> {
            b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
        };
        Ok(ReplayImage {
            obs_dim: o,
            act_dim: a,
            capacity,
            ring_start,
            inserted,
            obs: floats(tensor("obs", Dtype::F32, vec![n, o])?),
            act: floats(tensor("action", Dtype::F32, vec![n, a])?),
            reward: floats(tensor("reward", Dtype::F32, vec![n])?),
            next_obs: floats(tensor("next_obs", Dtype::F32, vec![n, o])?),
            terminal: tensor("terminal", Dtype::U8, vec![n])?.to_vec(),
            // Files written before demonstrations were marked hold none.
            demo: match st.tensor(&format!("{prefix}demo")) {
                Ok(_) => tensor("demo", Dtype::U8, vec![n])?.to_vec(),
                Err(_) => vec![0; n],
            },
        })
    }

    /// Writes a buffer's image atomically (temporary file, then rename), with `extra`
    /// metadata.
    pub fn save(
        img: &ReplayImage,
        path: &Path,
        extra: &[(&str, String)],
    ) -> Result<(), ReplayFileError> {
        let mut meta = metadata(img, "");
        meta.extend(extra.iter().map(|(k, v)| (k.to_string(), v.clone())));
        meta.insert("format".into(), FORMAT.into());
        meta.insert("format_version".into(), FORMAT_VERSION.into());
        Ok(write_atomic(path, &tensors(img, ""), &meta)?)
    }

    /// Reads and checks a replay file: its transitions and its metadata.
    pub fn read(path: &Path) -> Result<(ReplayImage, HashMap<String, String>), ReplayFileError> {
        let bytes = std::fs::read(path)
            .map_err(|source| ReplayFileError::Io { path: path.display().to_string(), source })?;
        let bad = |message: String| ReplayFileError::Invalid {
            path: path.display().to_string(),
            message,
        };
        let (st, meta) = colav_naf::tensors::parse(&bytes).map_err(&bad)?;
        if meta.get("format").map(String::as_str) != Some(FORMAT) {
            return Err(bad(format!("metadata `format` is not `{FORMAT}`")));
        }
        let version = meta.get("format_version").map(String::as_str).unwrap_or("1");
        if version != FORMAT_VERSION && version != "1" {
            return Err(bad(format!(
                "format version {version} is not supported (this build reads {FORMAT_VERSION})"
            )));
        }
        let img = from_tensors(&st, &meta, "").map_err(bad)?;
        Ok((img, meta))
    }

    /// Reads a replay file into a buffer of at least `capacity` transitions.
    pub fn load(path: &Path, capacity: usize) -> Result<Replay, ReplayFileError> {
        let (img, _) = read(path)?;
        Ok(Replay::from_image(&img, capacity.max(img.len()).max(1)))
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
        file::save(&r.image(), &path, &[("setting", "iv".into())]).unwrap();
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

    #[test]
    fn an_image_restores_the_same_ring_so_sampling_draws_the_same_transitions() {
        for (pushed, capacity) in [(3usize, 5usize), (5, 5), (12, 5), (13, 5)] {
            let mut r = Replay::new(capacity, 2, 1);
            for k in 0..pushed {
                let x = k as f32;
                r.push(&[x, 1.0], &[-x], x, &[x, 2.0], k % 4 == 0);
            }
            let back = Replay::from_image(&r.image(), capacity);
            assert_eq!((back.len(), back.inserted()), (r.len(), r.inserted()));
            let layout = colav_naf::Layout::new(2, 1, &[4]);
            let (mut b1, mut b2) = (Batch::<f32>::new(&layout, 64), Batch::<f32>::new(&layout, 64));
            r.sample(&mut rand_pcg::Pcg64Mcg::seed_from_u64(3), &mut b1);
            back.sample(&mut rand_pcg::Pcg64Mcg::seed_from_u64(3), &mut b2);
            assert_eq!((b1.reward, b1.obs, b1.not_done), (b2.reward, b2.obs, b2.not_done));
            // Both go on the same way: the next push overwrites the same slot.
            let (mut r, mut back) = (r, back);
            r.push(&[9.0, 9.0], &[9.0], 9.0, &[9.0, 9.0], false);
            back.push(&[9.0, 9.0], &[9.0], 9.0, &[9.0, 9.0], false);
            let all = |q: &Replay| (0..q.len()).map(|k| q.get(k).2).collect::<Vec<_>>();
            assert_eq!(all(&r), all(&back), "{pushed} into {capacity}");
        }
        // Into a smaller buffer: the newest stay.
        let mut r = Replay::new(6, 1, 1);
        (0..6).for_each(|k| r.push(&[0.0], &[0.0], k as f32, &[0.0], false));
        let small = Replay::from_image(&r.image(), 4);
        assert_eq!((0..4).map(|k| small.get(k).2).collect::<Vec<_>>(), vec![2.0, 3.0, 4.0, 5.0]);
    }

    #[test]
    fn a_demonstration_keeps_its_mark_through_sampling_images_rings_and_files() {
        // Odd rewards are demonstrations; 7 into 5 wraps the ring.
        let mut r = Replay::new(5, 1, 1);
        for k in 0..7 {
            let x = k as f32;
            r.push_marked((&[x], &[x], x, &[x], false), k % 2 == 1);
        }
        let marks = |q: &Replay| {
            (0..q.len()).map(|k| (q.get(k).2, q.is_demonstration(k))).collect::<Vec<_>>()
        };
        let want: Vec<(f32, bool)> = (2..7).map(|k| (k as f32, k % 2 == 1)).collect();
        assert_eq!(marks(&r), want);
        let layout = colav_naf::Layout::new(1, 1, &[4]);
        let mut b = Batch::<f32>::new(&layout, 128);
        r.sample(&mut rand_pcg::Pcg64Mcg::seed_from_u64(1), &mut b);
        for s in 0..128 {
            assert_eq!(b.demo[s], (b.reward[s] as u32 % 2) as f32, "sample {s}");
        }
        assert!(b.demo.contains(&1.0) && b.demo.contains(&0.0));
        for capacity in [5, 8, 3] {
            let back = Replay::from_image(&r.image(), capacity);
            assert_eq!(marks(&back), want[5 - back.len()..], "into {capacity}");
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("replay.safetensors");
        file::save(&r.image(), &path, &[]).unwrap();
        assert_eq!(marks(&file::load(&path, 5).unwrap()), want);
    }
}
