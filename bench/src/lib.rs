//! Benchmarks of the real code paths. Each reports the median of repeated measurements,
//! since timings on shared machines are noisy.

use std::hint::black_box;
use std::time::Instant;

use colav_config::Config;
use colav_env::{ComauEnv, derive_seed};
use serde::Serialize;

/// Median, minimum and maximum of repeated measurements.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// What was measured, with its unit.
    pub name: String,
    /// Median over repeats.
    pub median: f64,
    /// Smallest repeat.
    pub min: f64,
    /// Largest repeat.
    pub max: f64,
    /// Every repeat.
    pub samples: Vec<f64>,
}

impl Summary {
    /// Summarises repeats.
    pub fn of(name: &str, mut samples: Vec<f64>) -> Self {
        samples.sort_by(f64::total_cmp);
        let n = samples.len();
        let median =
            if n % 2 == 1 { samples[n / 2] } else { 0.5 * (samples[n / 2 - 1] + samples[n / 2]) };
        Self { name: name.to_string(), median, min: samples[0], max: samples[n - 1], samples }
    }
}

/// The fixed action of the environment benchmark: every joint moves, none saturates at once.
pub const BENCH_ACTION: [f64; 6] = [0.3, -0.2, 0.25, 0.5, -0.4, 0.2];

/// Environment steps per second on the calling thread with a fixed action; resets are not timed.
pub fn env_steps_per_second(
    cfg: &Config,
    episodes: u32,
    repeats: u32,
) -> Result<Summary, colav_config::ConfigError> {
    let mut env = ComauEnv::new(cfg)?;
    let steps = cfg.env.episode_steps;
    let mut samples = Vec::with_capacity(repeats as usize);
    for r in 0..repeats {
        let mut elapsed = 0.0;
        for ep in 0..episodes {
            env.reset(derive_seed(r as u64, ep as u64));
            let t = Instant::now();
            for _ in 0..steps {
                black_box(env.step(black_box(&BENCH_ACTION)));
            }
            elapsed += t.elapsed().as_secs_f64();
        }
        samples.push((episodes * steps) as f64 / elapsed);
    }
    Ok(Summary::of(&format!("env steps/s, setting {}", cfg.env.setting), samples))
}
