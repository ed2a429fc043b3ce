//! `checkpoint.safetensors`: everything a run needs to go on where it stopped, in one file, so
//! that it is one consistent unit: the model (online, target and averaged weights, Adam), the
//! replay buffer with its ring, and the trainer's own state (counters, random generators) as
//! JSON in the metadata. It is written atomically, so a kill at any moment leaves the previous
//! complete checkpoint.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use colav_naf::model::Model;
use colav_naf::tensors::{WriteError, write_atomic};
use serde::Serialize;
use serde::de::DeserializeOwned;

use colav_agent::replay::ReplayImage;
use colav_agent::replay::file as replay_file;

/// Value of its `format` metadata key.
pub const FORMAT: &str = "colav-checkpoint";
/// Version of its layout.
pub const FORMAT_VERSION: &str = "1";
const STATE: &str = "checkpoint.state";
const KIND: &str = "checkpoint.kind";
const REPLAY: &str = "replay.";

/// What a resumed actor process needs of the learner's checkpoint: for its actor id, the
/// episodes done and the generations used, so that its noise scale goes on decaying from
/// where it was and its random streams are new ones.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ActorResume {
    /// Episodes that actor id finished, over all its processes.
    pub episodes: u64,
    /// Generations (process starts) that actor id used.
    pub generations: u64,
}

/// The part of the learner's checkpoint state an actor reads (serde skips the rest).
#[derive(Debug, Clone, Default, serde::Deserialize)]
pub struct ActorsResume {
    /// Per actor id.
    pub actors: BTreeMap<u32, ActorResume>,
}

/// The kind name of the learner's checkpoints.
pub const LEARNER_KIND: &str = "learner";

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Reading failed.
    #[error("checkpoint {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Writing failed; the previous checkpoint is unchanged.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The model to be saved holds a NaN or an infinity; nothing was written.
    #[error(transparent)]
    Model(#[from] colav_naf::model::ModelError),
    /// The file is not a checkpoint this build can resume.
    #[error("{path}: cannot resume from it: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// A checkpoint's contents; `S` is the trainer's state (train-sync's or the learner's).
#[derive(Debug, Clone)]
pub struct Checkpoint<S> {
    /// Weights and optimiser.
    pub model: Model,
    /// The replay buffer.
    pub replay: ReplayImage,
    /// Counters and generators.
    pub state: S,
}

/// Writes a checkpoint of trainer `kind` atomically.
pub fn save<S: Serialize>(
    path: &Path,
    kind: &str,
    model: &Model,
    replay: &ReplayImage,
    state: &S,
) -> Result<(), CheckpointError> {
    model.check_finite()?;
    let mut tensors = model.tensors();
    tensors.extend(replay_file::tensors(replay, REPLAY));
    let mut meta: BTreeMap<String, String> = model.metadata();
    meta.extend(replay_file::metadata(replay, REPLAY));
    meta.insert("format".into(), FORMAT.into());
    meta.insert("checkpoint.format_version".into(), FORMAT_VERSION.into());
    meta.insert(KIND.into(), kind.into());
    meta.insert(STATE.into(), serde_json::to_string(state).expect("a trainer state serialises"));
    Ok(write_atomic(path, &tensors, &meta)?)
}

fn invalid(path: &Path) -> impl Fn(String) -> CheckpointError + '_ {
    move |message| CheckpointError::Invalid { path: path.display().to_string(), message }
}

/// The trainer state alone, from the file's header (a resumed actor reads its counters so).
pub fn read_state<S: DeserializeOwned>(path: &Path, kind: &str) -> Result<S, CheckpointError> {
    let meta = colav_naf::tensors::read_metadata(path)
        .map_err(|source| CheckpointError::Io { path: path.display().to_string(), source })?;
    state_of(&meta.into_iter().collect(), kind).map_err(invalid(path))
}

fn state_of<S: DeserializeOwned>(meta: &HashMap<String, String>, kind: &str) -> Result<S, String> {
    if meta.get("format").map(String::as_str) != Some(FORMAT) {
        return Err(format!("metadata `format` is not `{FORMAT}`"));
    }
    let version = meta.get("checkpoint.format_version").map(String::as_str).unwrap_or("?");
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version} is not supported (this build reads {FORMAT_VERSION})"
        ));
    }
    match meta.get(KIND) {
        Some(k) if k == kind => {}
        Some(k) => return Err(format!("it is a `{k}` checkpoint, not a `{kind}` one")),
        None => return Err(format!("metadata `{KIND}` is missing")),
    }
    let text = meta.get(STATE).ok_or_else(|| format!("metadata `{STATE}` is missing"))?;
    serde_json::from_str(text).map_err(|e| format!("metadata `{STATE}` is not valid ({e})"))
}

/// Reads and checks a checkpoint of trainer `kind`.
pub fn load<S: DeserializeOwned>(
    path: &Path,
    kind: &str,
) -> Result<Checkpoint<S>, CheckpointError> {
    let bad = invalid(path);
    let bytes = std::fs::read(path).map_err(|source| match source.kind() {
        std::io::ErrorKind::NotFound => {
            bad("there is no checkpoint there (is it the directory of a run?)".into())
        }
        _ => CheckpointError::Io { path: path.display().to_string(), source },
    })?;
    let (st, meta) = colav_naf::tensors::parse(&bytes).map_err(&bad)?;
    let state = state_of(&meta, kind).map_err(&bad)?;
    let replay = replay_file::from_tensors(&st, &meta, REPLAY).map_err(&bad)?;
    let model_meta = meta
        .into_iter()
        .filter(|(k, _)| !k.starts_with(REPLAY) && !k.starts_with("checkpoint."))
        .collect();
    let model = Model::from_tensors(&st, model_meta, false).map_err(&bad)?;
    if replay.obs_dim != model.layout.obs_dim || replay.act_dim != model.layout.act_dim {
        return Err(bad("its replay buffer and its model disagree on the sizes".into()));
    }
    Ok(Checkpoint { model, replay, state })
}
