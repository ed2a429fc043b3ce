//! Training NAF: the replay buffer, exploration noise, the tasks, and the synchronous
//! single-process loop of the paper's Algorithm 1 (one environment, one update per step after a
//! warm-up), bit-for-bit reproducible from its seed.

pub mod metrics;
pub mod noise;
pub mod progress;
pub mod replay;
pub mod sync;
pub mod task;

use std::collections::BTreeMap;
use std::path::Path;

use colav_config::{Config, EnvKind};
use colav_naf::model::Model;
use colav_naf::{Layout, Naf, Policy};

pub use sync::{TrainSummary, train_sync};

/// Why training or evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] colav_config::ConfigError),
    /// A model file could not be read or written.
    #[error(transparent)]
    Model(#[from] colav_naf::model::ModelError),
    /// A run file could not be written.
    #[error("{what}: {source}")]
    Io {
        /// Which file.
        what: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A model does not fit the task it is asked to act in.
    #[error("{0}")]
    Mismatch(String),
}

/// Wraps an I/O error with the file it concerns.
pub fn io_err(what: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io { what: what.display().to_string(), source }
}

/// The network layout a configuration trains.
pub fn layout_for(cfg: &Config) -> Layout {
    let (obs, act) = match cfg.env.kind {
        EnvKind::Comau => (colav_env::OBS_DIM, colav_env::ACT_DIM),
        EnvKind::Pendulum => (3, 1),
    };
    Layout::new(obs, act, &cfg.naf.hidden)
}

/// What the state of a task's observations means (the model metadata's `state`).
pub fn state_layout(kind: EnvKind) -> &'static str {
    match kind {
        EnvKind::Comau => colav_env::STATE_LAYOUT,
        EnvKind::Pendulum => "pendulum-1: cos theta, sin theta, theta dot",
    }
}

/// The model file contents of an agent, with the configuration and counters as metadata.
pub fn model_of(agent: &Naf<f32>, cfg: &Config, counters: &[(&str, String)]) -> Model {
    let mut extra = BTreeMap::new();
    extra.insert("env".to_string(), cfg.env.kind.to_string());
    extra.insert("state".to_string(), state_layout(cfg.env.kind).to_string());
    extra.insert("setting".to_string(), cfg.env.setting.to_string());
    extra.insert("config".to_string(), cfg.to_toml());
    for (k, v) in counters {
        extra.insert(k.to_string(), v.clone());
    }
    Model::from_agent(agent, extra)
}

/// The configuration a model was trained with, if its metadata holds one.
pub fn config_of(model: &Model) -> Option<Result<Config, colav_config::ConfigError>> {
    model.extra.get("config").map(|t| Config::from_toml_str(t, "the model's metadata"))
}

/// Checks that a model's layout fits the task of `cfg`.
pub fn check_fits(model: &Model, cfg: &Config) -> Result<(), TrainError> {
    let want = layout_for(cfg);
    if model.layout.obs_dim != want.obs_dim || model.layout.act_dim != want.act_dim {
        return Err(TrainError::Mismatch(format!(
            "the model maps {} states to {} actions, but env `{}` has {} and {}",
            model.layout.obs_dim, model.layout.act_dim, cfg.env.kind, want.obs_dim, want.act_dim
        )));
    }
    let state = state_layout(cfg.env.kind);
    match model.extra.get("state") {
        Some(s) if s == state => Ok(()),
        Some(s) => Err(TrainError::Mismatch(format!(
            "the model was trained on the state `{s}`, but env `{}` now gives `{state}`: retrain it",
            cfg.env.kind
        ))),
        None => Err(TrainError::Mismatch(format!(
            "the model names no state layout: it predates `{state}` (the target entered the \
             state as p_t until 2026-12-13); retrain it"
        ))),
    }
}

/// Greedy COMAU evaluation of a policy on the fixed episodes (DESIGN.md §7).
pub fn evaluate_comau(
    cfg: &Config,
    policy: &mut Policy,
    name: &str,
    episodes: u32,
    seed: u64,
    trace: Option<&mut colav_eval::Trace>,
) -> Result<colav_eval::Report, TrainError> {
    let mut obs = [0.0f32; colav_env::OBS_DIM];
    let mut mu = [0.0f32; colav_env::ACT_DIM];
    let mut act = |env: &colav_env::ComauEnv| {
        env.observe(&mut obs);
        policy.mu(&obs, &mut mu);
        mu.map(|x| x as f64)
    };
    colav_eval::evaluate(cfg, name, episodes, seed, &mut act, trace).map_err(|e| {
        match e.downcast::<colav_config::ConfigError>() {
            Ok(c) => TrainError::Config(*c),
            Err(e) => TrainError::Mismatch(e.to_string()),
        }
    })
}

/// Result of a greedy evaluation on a task without arm metrics (the pendulum).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReturnReport {
    /// Task.
    pub env: String,
    /// Seed of the episode set.
    pub seed: u64,
    /// Episodes run.
    pub episodes: u32,
    /// Mean episode return.
    pub mean_return: f64,
    /// Each episode's return.
    pub returns: Vec<f64>,
}

/// Greedy evaluation by episode return: episode k starts from `derive_seed(seed, k)`.
pub fn evaluate_returns(
    cfg: &Config,
    policy: &mut Policy,
    episodes: u32,
    seed: u64,
) -> Result<ReturnReport, TrainError> {
    let mut task = task::make(cfg)?;
    let mut obs = vec![0.0f32; task.obs_dim()];
    let mut act = vec![0.0f32; task.act_dim()];
    let mut returns = Vec::with_capacity(episodes as usize);
    for k in 0..episodes {
        task.reset(colav_env::derive_seed(seed, k as u64));
        let mut ret = 0.0;
        loop {
            task.observe(&mut obs);
            policy.mu(&obs, &mut act);
            let s = task.step(&act);
            ret += s.reward;
            if s.terminal || s.truncated {
                break;
            }
        }
        returns.push(ret);
    }
    Ok(ReturnReport {
        env: cfg.env.kind.to_string(),
        seed,
        episodes,
        mean_return: returns.iter().sum::<f64>() / returns.len().max(1) as f64,
        returns,
    })
}

/// A run directory name from the current UTC time, `YYYYmmdd-HHMMSS`.
pub fn timestamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + (month <= 2) as i64;
    format!("{year:04}{month:02}{day:02}-{:02}{:02}{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}
