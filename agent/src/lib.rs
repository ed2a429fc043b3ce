//! The NAF agent's learning and acting, what every way of training shares: the replay buffer,
//! exploration noise, the acting side (explorer, adder, variable client) that train-sync and
//! the actor processes run, the minibatch learner step ([`Learning`]), the random streams of a
//! run, and the checks that a model file fits a task. Running a training (train-sync, its
//! checkpoints, transfer files, progress) is `colav-train`'s; the design is docs/design.md.

pub mod acting;
pub mod learning;
pub mod noise;
pub mod replay;
pub mod seeds;

use colav_config::Config;
use colav_naf::{Layout, Naf};

pub use learning::{Diverged, InProcessError, Learning, Sgd, SgdState};

/// Why a model file cannot be acted with.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file is no valid model (or holds a non-finite weight).
    #[error(transparent)]
    Model(#[from] colav_naf::model::ModelError),
    /// The configuration it stores does not parse or validate.
    #[error(transparent)]
    Config(#[from] colav_config::ConfigError),
}

/// The network layout a configuration trains.
pub fn layout_for(cfg: &Config) -> Layout {
    let (obs, act) = colav_episode::task::dims(cfg.env.kind);
    Layout::new(obs, act, &cfg.naf.hidden)
}

/// The model file contents of an agent trained under `cfg`, with counters as metadata.
pub fn model_of(
    agent: &Naf<f32>,
    cfg: &Config,
    counters: &[(&str, String)],
) -> colav_naf::model::Model {
    let state = colav_episode::task::state_layout(cfg);
    colav_naf::model::Model::for_run(agent, cfg, &state, counters)
}

/// A model file to act with, and the configuration it was trained under (the defaults for a
/// model that names none): the checks `colav eval`, `render`, `view` and Python's
/// `Policy.load` all make. Refused: a file that is no valid model, one with a non-finite
/// weight (naming the tensor), one whose configuration does not parse or validate.
pub fn load_model(
    path: &std::path::Path,
) -> Result<(colav_naf::model::Model, colav_config::Config), LoadError> {
    let model = colav_naf::model::Model::load(path)?;
    let cfg = model.config().transpose()?.unwrap_or_default();
    Ok((model, cfg))
}

/// Checks that a model fits the task of `cfg`.
pub fn check_fits(
    model: &colav_naf::model::Model,
    cfg: &Config,
) -> Result<(), colav_naf::model::ModelError> {
    let state = colav_episode::task::state_layout(cfg);
    model.check_fits(&layout_for(cfg), &cfg.env.kind.to_string(), &state)
}

/// Checks that a model can go on training under `cfg`: it fits the task (as [`check_fits`]),
/// and it has this run's hidden layers and task, so its tensors can take the network's place.
pub fn check_trains(
    model: &colav_naf::model::Model,
    cfg: &Config,
) -> Result<(), colav_naf::model::ModelError> {
    check_fits(model, cfg)?;
    let mismatch = colav_naf::model::ModelError::Mismatch;
    let want = layout_for(cfg);
    if model.layout.hidden != want.hidden {
        return Err(mismatch(format!(
            "its hidden layers are {:?}, this run's naf.hidden is {:?}",
            model.layout.hidden, want.hidden
        )));
    }
    let env = cfg.env.kind.to_string();
    match model.extra.get("env") {
        Some(e) if *e == env => Ok(()),
        other => Err(mismatch(format!("it was trained on `{other:?}`, this run is `{env}`"))),
    }
}

/// Sets `agent`'s online, target and averaged weights to `model`'s, and its Adam state too
/// when `optimizer` (a resumed run; a transferred model starts a fresh optimiser).
pub fn load_weights(agent: &mut Naf<f32>, model: &colav_naf::model::Model, optimizer: bool) {
    agent.online.copy_from_slice(&model.online);
    agent.target.copy_from_slice(&model.target);
    agent.average.copy_from_slice(&model.average);
    if optimizer {
        agent.adam = model.adam.clone();
    }
}
