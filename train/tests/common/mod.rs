//! What the synchronous-training tests share.

use std::path::Path;

use colav_config::{Config, EnvKind, Setting};
use colav_train::transfer::Init;

/// A run of seconds: 4 episodes of 40 steps, a small network.
pub fn tiny(kind: EnvKind) -> Config {
    let mut c = Config::preset(kind);
    c.env.setting = Setting::IV;
    c.env.episode_steps = 40;
    c.run.episodes = 4;
    c.run.eval_every = 2;
    c.run.eval_curve_episodes = 2;
    c.naf.hidden = vec![32, 32];
    c.naf.batch_size = 16;
    c.naf.warmup = 50;
    c.naf.replay_capacity = 10_000;
    c
}

/// train-sync of `cfg` (validated here) into `dir`, starting from `init`; errors as text.
pub fn train(cfg: &Config, dir: &Path, init: &Init) -> Result<colav_train::TrainSummary, String> {
    let cfg = colav_episode::validate(cfg.clone()).map_err(|e| e.to_string())?;
    colav_train::train_sync(&cfg, dir, init, false).map_err(|e| e.to_string())
}
