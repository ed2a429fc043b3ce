//! The streams of one run's seed, so that each random choice has its own generator; train-sync
//! and every actor process draw from the same streams.

use colav_env::derive_seed;

/// Network initialisation.
pub const INIT: u64 = 0;
/// Minibatch sampling.
pub const SAMPLE: u64 = 1;
/// Exploration noise.
pub const NOISE: u64 = 2;
/// Training episodes' environment seeds.
pub const EPISODES: u64 = 3;
/// A controller's demonstration episodes (`colav baseline --export-replay`): drawn like
/// training episodes, never the evaluation episodes that judge what is learnt from them.
pub const DEMOS: u64 = 4;
/// The episodes on which `run.until_solved` decides to stop: the result is then judged on
/// the evaluation episodes, which the decision never saw.
pub const STOP: u64 = 5;

/// The seeds of one acting process: its episodes' and its noise's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActingSeeds {
    /// Episode k is reset with `derive_seed(episodes, k)`.
    pub episodes: u64,
    /// Seed of the exploration noise's generator.
    pub noise: u64,
}

impl ActingSeeds {
    /// train-sync's: the streams themselves.
    pub fn sync(seed: u64) -> Self {
        Self { episodes: derive_seed(seed, EPISODES), noise: derive_seed(seed, NOISE) }
    }

    /// Actor `actor` in its `generation`th process: the same streams, split by actor and by
    /// restart so that no two processes repeat each other's episodes or noise.
    pub fn actor(seed: u64, actor: u32, generation: u64) -> Self {
        let split = |stream: u64| {
            derive_seed(derive_seed(derive_seed(seed, stream), actor as u64), generation)
        };
        Self { episodes: split(EPISODES), noise: split(NOISE) }
    }

    /// The reset seed of episode `episode`.
    pub fn episode(&self, episode: u64) -> u64 {
        derive_seed(self.episodes, episode)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actors_and_generations_get_their_own_streams() {
        let mut seen = std::collections::BTreeSet::new();
        seen.insert(ActingSeeds::sync(5).episode(0));
        for a in 0..4 {
            for g in 0..3 {
                let s = ActingSeeds::actor(5, a, g);
                assert_ne!(s.episodes, s.noise);
                assert!(seen.insert(s.episode(0)), "actor {a} generation {g} repeats a stream");
            }
        }
        assert_eq!(ActingSeeds::actor(5, 1, 2), ActingSeeds::actor(5, 1, 2));
    }
}
