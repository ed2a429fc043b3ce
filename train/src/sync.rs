//! Synchronous training, the paper's Algorithm 1: one environment, act with mu(s) + noise,
//! store the transition, and after the warm-up do `updates_per_step` NAF updates per step.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use colav_config::{Config, EnvKind};
use colav_env::derive_seed;
use colav_naf::{Batch, Hyper, Naf};
use rand::SeedableRng;

use crate::metrics::{EpisodeRow, LearnerRow, Metrics};
use crate::noise::Noise;
use crate::progress::Progress;
use crate::replay::Replay;
use crate::{TrainError, io_err, layout_for, model_of, task};

/// Streams of one run's seed, so that each random choice has its own generator.
pub mod streams {
    /// Network initialisation.
    pub const INIT: u64 = 0;
    /// Minibatch sampling.
    pub const SAMPLE: u64 = 1;
    /// Exploration noise.
    pub const NOISE: u64 = 2;
    /// Training episodes' environment seeds.
    pub const EPISODES: u64 = 3;
}

/// What a training run did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainSummary {
    /// Run directory.
    pub run_dir: PathBuf,
    /// Episodes trained.
    pub episodes: u32,
    /// Environment steps.
    pub steps: u64,
    /// NAF updates.
    pub updates: u64,
    /// Wall-clock seconds of training (evaluations excluded).
    pub train_seconds: f64,
    /// Mean return of the last 10 training episodes.
    pub last_returns: f64,
}

/// Trains with `cfg` into `run_dir` (created if needed): `config.toml`, `metrics.csv`,
/// `model.safetensors`.
pub fn train_sync(
    cfg: &Config,
    run_dir: &Path,
    show_progress: bool,
) -> Result<TrainSummary, TrainError> {
    if cfg.env.kind == EnvKind::Comau {
        colav_env::validate(cfg)?;
    } else {
        cfg.validate()?;
    }
    std::fs::create_dir_all(run_dir).map_err(io_err(run_dir))?;
    let cfg_path = run_dir.join("config.toml");
    std::fs::write(&cfg_path, cfg.to_toml()).map_err(io_err(&cfg_path))?;
    let metrics_path = run_dir.join("metrics.csv");
    let mut metrics = Metrics::create(&metrics_path).map_err(io_err(&metrics_path))?;

    let seed = cfg.run.seed;
    let layout = layout_for(cfg);
    let mut init_rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(seed, streams::INIT));
    let mut sample_rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(seed, streams::SAMPLE));
    let mut noise_rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(seed, streams::NOISE));
    let episode_base = derive_seed(seed, streams::EPISODES);
    let n = &cfg.naf;
    let mut agent =
        Naf::<f32>::new(layout.clone(), Hyper::from_config(n), n.batch_size, &mut init_rng);
    let mut batch = Batch::<f32>::new(&layout, n.batch_size);
    let mut replay = Replay::new(n.replay_capacity, layout.obs_dim, layout.act_dim);
    let mut task = task::make(cfg)?;
    let mut noise = Noise::new(&cfg.noise, layout.act_dim);
    let (mut obs, mut next_obs) = (vec![0.0f32; layout.obs_dim], vec![0.0f32; layout.obs_dim]);
    let (mut mu, mut act) = (vec![0.0f32; layout.act_dim], vec![0.0f32; layout.act_dim]);
    let scale = cfg.reward.scale as f32;
    let start_updates = n.warmup.max(n.batch_size);

    let curve_path = run_dir.join("eval_curve.csv");
    let mut curve = std::fs::File::create(&curve_path).map_err(io_err(&curve_path))?;
    writeln!(curve, "episode,steps,updates,train_seconds,mean_return,collision_rate,reach_rate,mean_final_distance")
        .map_err(io_err(&curve_path))?;
    let mut eval_seconds = 0.0;

    let mut progress = Progress::new(cfg.run.episodes as u64, show_progress);
    let start = Instant::now();
    let (mut steps, mut updates) = (0u64, 0u64);
    let mut recent = std::collections::VecDeque::new();
    for episode in 0..cfg.run.episodes {
        let t_ep = Instant::now();
        let updates_before = updates;
        task.reset(derive_seed(episode_base, episode as u64));
        noise.reset();
        let sigma = noise.scale_at(episode as u64);
        let mut row = EpisodeRow {
            episode: episode as u64,
            min_distance: f64::INFINITY,
            min_clearance: f64::INFINITY,
            policy_version: updates,
            ..EpisodeRow::default()
        };
        let (mut loss_sum, mut q_sum) = (0.0, 0.0);
        task.observe(&mut obs);
        loop {
            agent.mu(&obs, &mut mu);
            let eps = noise.sample(&mut noise_rng);
            for i in 0..act.len() {
                act[i] = (mu[i] + (sigma * eps[i]) as f32).clamp(-1.0, 1.0);
            }
            let s = task.step(&act);
            task.observe(&mut next_obs);
            replay.push(&obs, &act, s.reward as f32 * scale, &next_obs, s.terminal);
            steps += 1;
            row.steps += 1;
            row.ret += s.reward;
            row.final_distance = s.d_target;
            row.min_distance = row.min_distance.min(s.d_target);
            row.min_clearance = row.min_clearance.min(s.d_obstacle);
            row.collided |= s.collided;
            if replay.len() >= start_updates {
                for _ in 0..n.updates_per_step {
                    replay.sample(&mut sample_rng, &mut batch);
                    let u = agent.update(&batch);
                    loss_sum += u.loss;
                    q_sum += u.mean_q;
                    updates += 1;
                }
            }
            std::mem::swap(&mut obs, &mut next_obs);
            if s.terminal || s.truncated {
                break;
            }
        }
        metrics.episode(&row).map_err(io_err(&metrics_path))?;
        let done_updates = (updates - updates_before).max(1) as f64;
        let secs = t_ep.elapsed().as_secs_f64();
        let ups = (updates - updates_before) as f64 / secs;
        metrics
            .learner(&LearnerRow {
                updates,
                loss: loss_sum / done_updates,
                mean_q: q_sum / done_updates,
                updates_per_s: ups,
                replay_size: replay.len() as u64,
                inserts_per_s: row.steps as f64 / secs,
                policy_lag: 0.0,
            })
            .map_err(io_err(&metrics_path))?;
        recent.push_back(row.ret);
        if recent.len() > 10 {
            recent.pop_front();
        }
        let status = if cfg.env.kind == EnvKind::Comau {
            format!(
                "return {:.0} | d_T {:.3} m | clearance {:.3} m{} | {ups:.0} upd/s",
                row.ret,
                row.final_distance,
                row.min_clearance,
                if row.collided { " HIT" } else { "" }
            )
        } else {
            format!("return {:.1} | {ups:.0} upd/s", row.ret)
        };
        progress.update(episode as u64 + 1, &status);
        let finished = episode + 1;
        let every = cfg.run.eval_every;
        if every > 0 && (finished % every == 0 || finished == cfg.run.episodes) {
            let t = Instant::now();
            let mut policy = agent.average_policy();
            let c = curve_point(cfg, &mut policy)?;
            eval_seconds += t.elapsed().as_secs_f64();
            writeln!(
                curve,
                "{finished},{steps},{updates},{:.3},{},{},{},{}",
                start.elapsed().as_secs_f64() - eval_seconds,
                c.0,
                c.1,
                c.2,
                c.3
            )
            .map_err(io_err(&curve_path))?;
        }
    }
    progress.finish();
    metrics.flush().map_err(io_err(&metrics_path))?;
    let train_seconds = start.elapsed().as_secs_f64() - eval_seconds;
    let model = model_of(
        &agent,
        cfg,
        &[
            ("updates", updates.to_string()),
            ("steps", steps.to_string()),
            ("episodes", cfg.run.episodes.to_string()),
        ],
    );
    model.save(&run_dir.join("model.safetensors"))?;
    crate::replay::file::save(&replay, &run_dir.join("replay.safetensors"), &replay_metadata(cfg))
        .map_err(TrainError::Mismatch)?;
    Ok(TrainSummary {
        run_dir: run_dir.to_path_buf(),
        episodes: cfg.run.episodes,
        steps,
        updates,
        train_seconds,
        last_returns: recent.iter().sum::<f64>() / recent.len().max(1) as f64,
    })
}

/// Metadata of a replay file: where the experience came from.
pub fn replay_metadata(cfg: &Config) -> Vec<(&'static str, String)> {
    vec![
        ("env", cfg.env.kind.to_string()),
        ("setting", cfg.env.setting.to_string()),
        ("reward_scale", cfg.reward.scale.to_string()),
        ("config", cfg.to_toml()),
    ]
}

/// A point of the learning curve: (mean return, collision rate, reach rate, mean final distance)
/// of the greedy policy on the first `eval_curve_episodes` evaluation episodes.
fn curve_point(
    cfg: &Config,
    policy: &mut colav_naf::Policy,
) -> Result<(f64, f64, f64, f64), TrainError> {
    let (n, seed) = (cfg.run.eval_curve_episodes, cfg.run.eval_seed);
    Ok(match cfg.env.kind {
        EnvKind::Comau => {
            let r = crate::evaluate_comau(cfg, policy, "curve", n, seed, None)?;
            (r.mean_return, r.collision_rate, r.reach_rate, r.mean_final_distance)
        }
        EnvKind::Pendulum => {
            let r = crate::evaluate_returns(cfg, policy, n, seed)?;
            (r.mean_return, f64::NAN, f64::NAN, f64::NAN)
        }
    })
}
