//! Running a training: the synchronous single-process loop of the paper's Algorithm 1 (one
//! environment, one update per step after a warm-up, bit-for-bit reproducible from its seed),
//! the checkpoints a run goes on from, the transfer files it starts from, and its progress
//! line. What learns and acts, which the actor and learner processes share with it, is
//! `colav-agent`'s.

pub mod checkpoint;
pub mod progress;
pub mod stop;
pub mod sync;
pub mod transfer;

use std::path::Path;

pub use sync::{TrainSummary, resume_sync, train_sync};

/// Why training failed.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] colav_config::ConfigError),
    /// A model file could not be read or written.
    #[error(transparent)]
    Model(#[from] colav_naf::model::ModelError),
    /// An evaluation failed.
    #[error(transparent)]
    Eval(#[from] colav_eval::EvalError),
    /// A replay file could not be read or written.
    #[error(transparent)]
    Replay(#[from] colav_agent::replay::file::ReplayFileError),
    /// The run directory could not be started.
    #[error(transparent)]
    RunDir(#[from] colav_run::RunDirError),
    /// A checkpoint could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::CheckpointError),
    /// A transfer file was refused.
    #[error(transparent)]
    Transfer(#[from] transfer::TransferError),
    /// An update diverged.
    #[error(transparent)]
    Diverged(#[from] colav_agent::Diverged),
    /// The run to resume has done all its episodes.
    #[error("{dir} has done all its {episodes} episodes; give more with --episodes to go on")]
    Finished {
        /// The run directory.
        dir: String,
        /// Episodes done.
        episodes: u64,
    },
    /// A run file could not be written.
    #[error("cannot write {path}")]
    Io {
        /// Which file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// An observer failed (its message names the file).
    #[error(transparent)]
    Observer(#[from] std::io::Error),
}

impl From<colav_agent::InProcessError> for TrainError {
    fn from(e: colav_agent::InProcessError) -> Self {
        match e {
            colav_agent::InProcessError::Diverged(d) => TrainError::Diverged(d),
            colav_agent::InProcessError::Io(e) => TrainError::Observer(e),
        }
    }
}

/// Wraps an I/O error with the file it concerns.
pub fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io { path: path.display().to_string(), source }
}
