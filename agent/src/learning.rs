//! The learning state that train-sync and the learner process share: the agent, its
//! minibatch step and the replay buffer, started fresh or restored from a checkpoint, and one
//! NAF update at a time.

use colav_config::Config;
use colav_naf::model::Model;
use colav_naf::{Batch, Hyper, Layout, Naf, UpdateStats};
use rand::SeedableRng;

use crate::replay::{Replay, ReplayImage};
use crate::{layout_for, load_weights, seeds};

/// The agent that learns, the minibatch step that updates it and the buffer it samples.
pub struct Learning {
    /// The NAF agent: online, target and averaged weights, Adam's state.
    pub agent: Naf<f32>,
    /// The minibatch step.
    pub sgd: Sgd,
    /// The replay buffer.
    pub replay: Replay,
}

impl Learning {
    /// A fresh learner of a run of `cfg`: the agent initialised from the run's `INIT` stream,
    /// its minibatch step sampling from the `SAMPLE` stream, an empty replay buffer.
    pub fn fresh(cfg: &Config) -> Self {
        let (n, seed) = (&cfg.naf, cfg.run.seed);
        let agent = fresh_agent(cfg);
        let layout = agent.layout();
        let sgd = Sgd::new(layout, n.batch_size, colav_env::derive_seed(seed, seeds::SAMPLE));
        let replay = Replay::new(n.replay_capacity, layout.obs_dim, layout.act_dim);
        Self { agent, sgd, replay }
    }

    /// A learner going on from a checkpoint: its weights and Adam's state, the sampler's
    /// generator and count, the replay buffer, as they were.
    pub fn restore(cfg: &Config, model: &Model, sgd: SgdState, replay: &ReplayImage) -> Self {
        let mut agent = fresh_agent(cfg);
        load_weights(&mut agent, model, true);
        let sgd = Sgd::restore(agent.layout(), cfg.naf.batch_size, sgd);
        let replay = Replay::from_image(replay, cfg.naf.replay_capacity);
        Self { agent, sgd, replay }
    }

    /// One update from a minibatch of the buffer (see [`Sgd::step`]).
    pub fn step(&mut self) -> Result<UpdateStats, Diverged> {
        self.sgd.step(&mut self.agent, &self.replay)
    }

    /// The model file contents of the agent, with `counters` as metadata.
    pub fn model(&self, cfg: &Config, counters: &[(&str, String)]) -> Model {
        crate::model_of(&self.agent, cfg, counters)
    }
}

/// The agent of a run of `cfg` as initialised from the run's `INIT` stream (a restored run
/// overwrites its weights, not its layout, hyperparameters or threads).
fn fresh_agent(cfg: &Config) -> Naf<f32> {
    let n = &cfg.naf;
    let seed = colav_env::derive_seed(cfg.run.seed, seeds::INIT);
    let mut init = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut agent = Naf::new(layout_for(cfg), Hyper::from_config(n), n.batch_size, &mut init);
    agent.set_threads(n.update_threads());
    agent
}

/// The learner's step: a minibatch sampled uniformly from the replay buffer, one NAF update.
pub struct Sgd {
    batch: Batch<f32>,
    rng: rand_pcg::Pcg64Mcg,
    updates: u64,
}

/// An update that made the loss or the gradient non-finite: training stops there, and the
/// model and checkpoint files keep their last finite state.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "update {update} diverged (loss {loss}, gradient norm {grad_norm}); the run stops, its model and checkpoint files keep their last finite state"
)]
pub struct Diverged {
    /// The update.
    pub update: u64,
    /// Its loss.
    pub loss: f64,
    /// Its gradient's norm before clipping.
    pub grad_norm: f64,
}

/// Why learning in the actor's own process (train-sync's) stopped an episode: an update
/// diverged, or an observer could not write.
#[derive(Debug, thiserror::Error)]
pub enum InProcessError {
    /// An update diverged.
    #[error(transparent)]
    Diverged(#[from] Diverged),
    /// An observer failed (its message names the file).
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl Sgd {
    /// Minibatches of `batch_size` for `layout`, sampled from `seed`.
    pub fn new(layout: &Layout, batch_size: usize, seed: u64) -> Self {
        Self {
            batch: Batch::new(layout, batch_size),
            rng: rand_pcg::Pcg64Mcg::seed_from_u64(seed),
            updates: 0,
        }
    }

    /// One update of `agent` from `replay`; an update whose loss or gradient is not finite is
    /// an error, for the weights it leaves are no policy (nothing may save them).
    pub fn step(&mut self, agent: &mut Naf<f32>, replay: &Replay) -> Result<UpdateStats, Diverged> {
        replay.sample(&mut self.rng, &mut self.batch);
        self.updates += 1;
        let u = agent.update(&self.batch);
        if !(u.loss.is_finite() && u.grad_norm.is_finite()) {
            return Err(Diverged { update: self.updates, loss: u.loss, grad_norm: u.grad_norm });
        }
        Ok(u)
    }

    /// Updates so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Its generator and count, for a checkpoint.
    pub fn state(&self) -> SgdState {
        SgdState { rng: self.rng.clone(), updates: self.updates }
    }

    /// Minibatches of `batch_size` for `layout`, going on from a checkpoint's `state`.
    pub fn restore(layout: &Layout, batch_size: usize, state: SgdState) -> Self {
        Self { batch: Batch::new(layout, batch_size), rng: state.rng, updates: state.updates }
    }
}

/// What a checkpoint keeps of an [`Sgd`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SgdState {
    /// The sampling generator.
    pub rng: rand_pcg::Pcg64Mcg,
    /// Updates so far.
    pub updates: u64,
}
