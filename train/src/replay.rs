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
}
