//! Knowledge transfer (the paper's section IV.A): a new training starts from an earlier run's
//! approximators (model transfer), from its stored experience (experience transfer), from both,
//! or from a classic controller's demonstrations. Every file is read and checked against the
//! new run's task before anything of the run is written.
//!
//! Stored rewards were computed under the old run's reward constants (and its obstacle radius,
//! which sets d_O). They are not recomputed: the state holds the quantities only as scaled f32,
//! so recomputed rewards would differ in their last bits from what a run would have stored. A
//! file whose constants differ is refused with the fields that differ named.

use std::path::{Path, PathBuf};

use colav_agent::Learning;
use colav_config::Config;
use colav_episode::{Actor, EpisodeStats, Flow, Transition};
use colav_naf::model::{Model, ModelError};

use colav_agent::replay::Replay;
use colav_agent::replay::file::{self as replay_file, ReplayFileError};

/// What a new training starts from besides its seed.
#[derive(Debug, Clone, Default)]
pub struct Init {
    /// A model file whose online, target and averaged weights initialise the network.
    pub model: Option<PathBuf>,
    /// Also take the model's Adam moments and step (otherwise the optimiser starts fresh).
    pub keep_optimizer: bool,
    /// Replay files whose transitions fill the buffer, in order, before the first update.
    pub replay: Vec<PathBuf>,
}

/// Why a transfer file was refused.
#[derive(Debug, thiserror::Error)]
pub enum TransferError {
    /// The model file could not be read.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A replay file could not be read.
    #[error(transparent)]
    Replay(#[from] ReplayFileError),
    /// A transition of a replay file is not one the simulator could have made.
    #[error(
        "{path}: transition {row} (of {rows}), {field}: {why}; nothing was written (a replay file is held to the checks of live batches, design.md §5.1)"
    )]
    Transition {
        /// The file.
        path: String,
        /// The transition, from 0, oldest first.
        row: usize,
        /// Transitions in the file.
        rows: usize,
        /// The field at fault.
        field: &'static str,
        /// What is wrong with it.
        why: colav_shm_types::Rejection,
    },
    /// The file does not fit the new run.
    #[error("{path} does not fit this run: {message}; nothing was written")]
    Mismatch {
        /// The file.
        path: String,
        /// What differs.
        message: String,
    },
}

fn mismatch(path: &Path, message: String) -> TransferError {
    TransferError::Mismatch { path: path.display().to_string(), message }
}

/// The files of an [`Init`], read and checked against the new run's configuration.
#[derive(Debug, Default)]
pub struct Loaded {
    model: Option<Model>,
    keep_optimizer: bool,
    replay: Option<Replay>,
}

impl Init {
    /// Whether it starts from anything.
    pub fn is_empty(&self) -> bool {
        self.model.is_none() && self.replay.is_empty()
    }

    /// Reads every file and checks it fits `cfg`: the same task, state layout, network sizes,
    /// and, for experience, the same reward constants.
    pub fn load(&self, cfg: &Config) -> Result<Loaded, TransferError> {
        let model = self.model.as_deref().map(|p| load_model(p, cfg)).transpose()?;
        let replay = if self.replay.is_empty() {
            None
        } else {
            let layout = colav_agent::layout_for(cfg);
            let mut r = Replay::new(cfg.naf.replay_capacity, layout.obs_dim, layout.act_dim);
            for p in &self.replay {
                fill_from(&mut r, p, cfg)?;
            }
            Some(r)
        };
        Ok(Loaded { model, keep_optimizer: self.keep_optimizer, replay })
    }
}

impl Loaded {
    /// Transitions it brings.
    pub fn transitions(&self) -> usize {
        self.replay.as_ref().map_or(0, Replay::len)
    }

    /// A fresh learner of a run of `cfg` with what was loaded in it: the model's weights,
    /// the transitions.
    pub fn learning(self, cfg: &Config) -> Learning {
        let mut l = Learning::fresh(cfg);
        if let Some(m) = &self.model {
            colav_agent::load_weights(&mut l.agent, m, self.keep_optimizer);
        }
        if let Some(r) = self.replay {
            l.replay = r;
        }
        l
    }
}

/// A model file that fits `cfg`'s network and task.
fn load_model(path: &Path, cfg: &Config) -> Result<Model, TransferError> {
    let m = Model::load(path)?;
    colav_agent::check_trains(&m, cfg).map_err(|e| mismatch(path, e.to_string()))?;
    Ok(m)
}

/// Adds the transitions of replay file `path` to `r`, after checking it fits `cfg`.
fn fill_from(r: &mut Replay, path: &Path, cfg: &Config) -> Result<(), TransferError> {
    let (img, meta) = replay_file::read(path)?;
    let get = |k: &str| meta.get(k).map(String::as_str).unwrap_or("(none)");
    let env = cfg.env.kind.to_string();
    if get("env") != env {
        return Err(mismatch(
            path,
            format!("its experience is of `{}`, this run is `{env}`", get("env")),
        ));
    }
    let state = colav_episode::task::state_layout(cfg);
    match meta.get("state") {
        Some(s) if *s == state => {}
        Some(s) => {
            return Err(mismatch(
                path,
                format!("its states follow the layout `{s}`, this run's `{state}`"),
            ));
        }
        None => {
            return Err(mismatch(
                path,
                format!(
                    "it names no state layout (an older colav wrote it), so its states cannot be checked against `{state}`"
                ),
            ));
        }
    }
    if (img.obs_dim, img.act_dim) != (r.obs_dim(), r.act_dim()) {
        return Err(mismatch(
            path,
            format!(
                "its transitions have {} states and {} actions, this run {} and {}",
                img.obs_dim,
                img.act_dim,
                r.obs_dim(),
                r.act_dim()
            ),
        ));
    }
    let theirs = meta
        .get("config")
        .map(|t| Config::from_toml_str(t, "the replay file's metadata"))
        .ok_or_else(|| mismatch(path, "its metadata holds no configuration".into()))?
        .map_err(|e| mismatch(path, e.to_string()))?;
    let differ = reward_differences(&theirs, cfg);
    if !differ.is_empty() {
        return Err(mismatch(
            path,
            format!(
                "its rewards were computed with other constants ({}); train with the same ones \
                 (the rewards are not recomputed)",
                differ.join(", ")
            ),
        ));
    }
    check_transitions(&img, path)?;
    for k in 0..img.len() {
        r.push_marked(img.get(k), img.demo[k] != 0);
    }
    if img.len() > r.capacity() {
        tracing::warn!(file = %path.display(), transitions = img.len(), capacity = r.capacity(), "the replay buffer keeps only the newest transitions");
    }
    Ok(())
}

/// Every transition of `img`, read from `path`, is one a live batch could have brought, and
/// its demonstration mark is 0 or 1.
fn check_transitions(
    img: &colav_agent::replay::ReplayImage,
    path: &Path,
) -> Result<(), TransferError> {
    for k in 0..img.len() {
        // `get` reads the terminal flag as a bool; the check needs the byte as stored.
        let (obs, act, reward, next, _) = img.get(k);
        let terminal = u32::from(img.terminal[k]);
        let demo = match img.demo[k] {
            0 | 1 => Ok(()),
            _ => Err(("demo", colav_shm_types::Rejection::Flag)),
        };
        colav_shm_types::transition(obs, act, reward, next, terminal).and(demo).map_err(
            |(field, why)| TransferError::Transition {
                path: path.display().to_string(),
                row: k,
                rows: img.len(),
                field,
                why,
            },
        )?;
    }
    Ok(())
}

/// The fields that set a stored reward (`reward.*`, with its scale, and `obstacle.radius`) in
/// which `a` and `b` differ, as `field: a vs b`.
pub fn reward_differences(a: &Config, b: &Config) -> Vec<String> {
    let table = |c: &Config| {
        let section = match serde_json::to_value(&c.reward).expect("a section serialises") {
            serde_json::Value::Object(m) => m,
            _ => unreachable!("a section is a table"),
        };
        let mut t: serde_json::Map<String, serde_json::Value> =
            section.into_iter().map(|(k, v)| (format!("reward.{k}"), v)).collect();
        t.insert("obstacle.radius".into(), serde_json::json!(c.obstacle.radius));
        t
    };
    let (ta, tb) = (table(a), table(b));
    ta.iter()
        .filter(|(k, v)| tb.get(*k) != Some(v))
        .map(|(k, v)| format!("{k}: {v} vs {}", tb.get(k).map_or("-".into(), |x| x.to_string())))
        .collect()
}

/// An actor whose transitions are also stored, rewards scaled as a learner stores them, with
/// its actions clamped to [-1, 1] as the environment applies them: a controller's episodes as
/// demonstrations for experience transfer.
pub struct Recording<A> {
    /// The actor that acts.
    pub actor: A,
    /// What it did.
    pub replay: Replay,
    /// `reward.scale`.
    pub scale: f32,
}

impl<T: ?Sized, A: Actor<T>> Actor<T> for Recording<A> {
    type Error = A::Error;

    fn begin_episode(&mut self, episode: u64) {
        self.actor.begin_episode(episode);
    }

    fn select_action(&mut self, task: &T, obs: &[f32], action: &mut [f64]) -> Result<(), A::Error> {
        self.actor.select_action(task, obs, action)?;
        action.iter_mut().for_each(|a| *a = if a.is_nan() { 0.0 } else { a.clamp(-1.0, 1.0) });
        Ok(())
    }

    fn observe(&mut self, t: &Transition<'_>) -> Result<Flow, A::Error> {
        let reward = t.reward as f32 * self.scale;
        self.replay.push_marked((t.obs, t.action, reward, t.next_obs, t.terminal), true);
        self.actor.observe(t)
    }

    fn update(&mut self) -> Result<Flow, A::Error> {
        self.actor.update()
    }

    fn end_episode(&mut self, stats: &EpisodeStats) -> Result<Flow, A::Error> {
        self.actor.end_episode(stats)
    }
}

/// Runs `actor` on episodes 0..`episodes` of the set seeded by `seed` and writes its transitions,
/// marked as demonstrations, to `path` as a replay file for `--init-replay`, with `source` (what
/// made them) in its metadata: `colav baseline --export-replay` and the escape planner's
/// `--demos`. Returns the episodes' report and how many transitions were written.
#[allow(clippy::too_many_arguments)]
pub fn record_demonstrations<A>(
    cfg: &Config,
    name: &str,
    episodes: u32,
    seed: u64,
    actor: A,
    trace: Option<&mut colav_eval::Trace>,
    path: &Path,
    source: String,
) -> Result<(colav_eval::Report, usize), crate::TrainError>
where
    A: Actor<colav_env::ComauEnv, Error = std::io::Error>,
{
    let layout = colav_agent::layout_for(cfg);
    let capacity = episodes as usize * cfg.env.episode_steps as usize;
    let mut rec = Recording {
        actor,
        replay: Replay::new(capacity, layout.obs_dim, layout.act_dim),
        scale: cfg.reward.scale as f32,
    };
    let report = colav_eval::evaluate(cfg, name, episodes, seed, &mut rec, trace)?;
    let mut meta = colav_agent::replay::file::run_metadata(cfg);
    meta.push(("source", source));
    replay_file::save(&rec.replay.image(), path, &meta)?;
    Ok((report, rec.replay.len()))
}
