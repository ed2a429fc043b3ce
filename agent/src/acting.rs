//! The acting side that train-sync and the actor processes share, in Acme's terms: a policy
//! that explores (mu(s) + sigma noise, clamped), an [`Adder`] that takes transitions (the
//! in-process replay buffer, or the actor's publisher), and a [`VariableClient`] that keeps the
//! acting weights current (in train-sync the learner itself, acting with its own online
//! weights; in an actor, the weights subscriber). [`NafActor`] joins them into the episode
//! loop's [`Actor`], so train-sync and an actor are the same loop with different adapters.

use colav_config::NoiseConfig;
use colav_episode::{Actor, EpisodeStats, Flow, Transition};
use colav_naf::{Naf, Policy};
use rand::SeedableRng;

use crate::noise::Noise;

/// Anything that gives the greedy action mu(s).
pub trait Mu {
    /// mu(obs) into `out`.
    fn mu(&mut self, obs: &[f32], out: &mut [f32]);
}

impl Mu for Naf<f32> {
    fn mu(&mut self, obs: &[f32], out: &mut [f32]) {
        Naf::mu(self, obs, out);
    }
}

impl Mu for Policy {
    fn mu(&mut self, obs: &[f32], out: &mut [f32]) {
        Policy::mu(self, obs, out);
    }
}

/// Exploration noise on top of mu: its process, its random stream and this episode's scale.
pub struct Explorer {
    noise: Noise,
    rng: rand_pcg::Pcg64Mcg,
    sigma: f64,
}

impl Explorer {
    /// Noise of `cfg` for `dim` actions, drawn from `seed`.
    pub fn new(cfg: &NoiseConfig, dim: usize, seed: u64) -> Self {
        Self {
            noise: Noise::new(cfg, dim),
            rng: rand_pcg::Pcg64Mcg::seed_from_u64(seed),
            sigma: 0.0,
        }
    }

    /// Its generator, for a checkpoint (the process itself is at rest between episodes).
    pub fn rng(&self) -> &rand_pcg::Pcg64Mcg {
        &self.rng
    }

    /// Goes on drawing from a checkpoint's generator.
    pub fn set_rng(&mut self, rng: rand_pcg::Pcg64Mcg) {
        self.rng = rng;
    }

    /// The process starts at rest with the scale of `episode`.
    pub fn begin_episode(&mut self, episode: u64) {
        self.noise.reset();
        self.sigma = self.noise.scale_at(episode);
    }

    /// The exploring action clamp(mu + sigma eps, -1, 1), computed in f32 as the network's
    /// output is, into `out`.
    pub fn perturb(&mut self, mu: &[f32], out: &mut [f64]) {
        let eps = self.noise.sample(&mut self.rng);
        for i in 0..out.len() {
            out[i] = (mu[i] + (self.sigma * eps[i]) as f32).clamp(-1.0, 1.0) as f64;
        }
    }
}

/// Takes the transitions an actor makes.
pub trait Adder {
    /// Why a transition could not be taken.
    type Error: From<std::io::Error>;
    /// One transition, made by weights of version `version`.
    fn add(&mut self, t: &Transition<'_>, version: u64) -> Result<Flow, Self::Error>;
    /// Episode `episode`, begun with weights of version `version`, ended.
    fn end_episode(
        &mut self,
        _episode: u64,
        _stats: &EpisodeStats,
        _version: u64,
    ) -> Result<Flow, Self::Error> {
        Ok(Flow::Continue)
    }
}

/// Keeps the acting weights current; runs after every step.
pub trait VariableClient<P, A: Adder> {
    /// The version of the weights `policy` holds.
    fn version(&self) -> u64;
    /// Brings `policy` up to date (in train-sync: learns from what `adder` holds).
    fn update(&mut self, policy: &mut P, adder: &mut A) -> Result<Flow, A::Error>;
}

/// An exploring NAF policy with its adder and variable client: the actor of train-sync and of
/// every actor process.
pub struct NafActor<P, A, V> {
    /// The acting weights.
    pub policy: P,
    /// The exploration noise.
    pub explorer: Explorer,
    /// Where transitions go.
    pub adder: A,
    /// What keeps `policy` current.
    pub variables: V,
    mu: Vec<f32>,
    episode: u64,
    start_version: u64,
}

impl<P, A, V> NafActor<P, A, V> {
    /// Puts the parts together for `act_dim` actions.
    pub fn new(policy: P, explorer: Explorer, adder: A, variables: V, act_dim: usize) -> Self {
        Self {
            policy,
            explorer,
            adder,
            variables,
            mu: vec![0.0; act_dim],
            episode: 0,
            start_version: 0,
        }
    }
}

impl<T: ?Sized, P: Mu, A: Adder, V: VariableClient<P, A>> Actor<T> for NafActor<P, A, V> {
    type Error = A::Error;

    fn begin_episode(&mut self, episode: u64) {
        self.explorer.begin_episode(episode);
        self.episode = episode;
        self.start_version = self.variables.version();
    }

    fn select_action(&mut self, _: &T, obs: &[f32], action: &mut [f64]) -> Result<(), A::Error> {
        self.policy.mu(obs, &mut self.mu);
        self.explorer.perturb(&self.mu, action);
        Ok(())
    }

    fn observe(&mut self, t: &Transition<'_>) -> Result<Flow, A::Error> {
        self.adder.add(t, self.variables.version())
    }

    fn update(&mut self) -> Result<Flow, A::Error> {
        self.variables.update(&mut self.policy, &mut self.adder)
    }

    fn end_episode(&mut self, stats: &EpisodeStats) -> Result<Flow, A::Error> {
        self.adder.end_episode(self.episode, stats, self.start_version)
    }
}
