//! Benchmarks of the real code paths. Each reports the median of repeated measurements,
//! since timings on shared machines are noisy.

use std::hint::black_box;
use std::time::Instant;

use colav_config::Config;
use colav_env::{ComauEnv, derive_seed};
use serde::Serialize;

pub mod checkpoint;
#[cfg(feature = "remote")]
pub mod serve;
pub mod shield;
pub mod transport;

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

/// Per repeat, the median, 99th percentile and slowest of a repeat's timings: what the
/// latency benchmarks report, each then summarised over repeats.
#[derive(Debug, Default)]
pub struct Tails {
    p50: Vec<f64>,
    p99: Vec<f64>,
    max: Vec<f64>,
}

impl Tails {
    /// Adds one repeat's timings (sorted here).
    pub fn add(&mut self, times: &mut [f64]) {
        times.sort_by(f64::total_cmp);
        let at = |f: f64| times[((times.len() - 1) as f64 * f).round() as usize];
        self.p50.push(at(0.5));
        self.p99.push(at(0.99));
        self.max.push(at(1.0));
    }

    /// The three summaries, named `<what> p50 (<unit>)` and so on.
    pub fn summaries(self, what: &str, unit: &str) -> [Summary; 3] {
        [
            Summary::of(&format!("{what} p50 ({unit})"), self.p50),
            Summary::of(&format!("{what} p99 ({unit})"), self.p99),
            Summary::of(&format!("{what} max ({unit})"), self.max),
        ]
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
    let mut env = ComauEnv::new(&cfg.scene())?;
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

/// Floating-point operations of one NAF update on a batch of `batch`: forward of the online
/// and target networks, weight gradients of every layer and input gradients of all but the
/// first (2 FLOP per multiply-add).
pub fn naf_update_flops(layout: &colav_naf::Layout, batch: usize) -> f64 {
    let first = layout.obs_dim * layout.hidden[0];
    2.0 * batch as f64 * (4 * layout.macs() - first) as f64
}

/// NAF updates per second on the calling thread, on random batches cycled from a pool.
pub fn naf_updates_per_second(
    cfg: &colav_config::NafConfig,
    obs_dim: usize,
    act_dim: usize,
    batch: usize,
    updates: u32,
    repeats: u32,
) -> Summary {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let layout = colav_naf::Layout::new(obs_dim, act_dim, &cfg.hidden);
    let mut agent = colav_naf::Naf::<f32>::new(
        layout.clone(),
        colav_naf::Hyper::from_config(cfg),
        batch,
        &mut rng,
    );
    agent.set_threads(cfg.update_threads());
    let pool: Vec<colav_naf::Batch<f32>> = (0..8)
        .map(|_| {
            let mut b = colav_naf::Batch::<f32>::new(&layout, batch);
            for v in b
                .obs
                .iter_mut()
                .chain(b.next_obs.iter_mut())
                .chain(b.act.iter_mut())
                .chain(b.reward.iter_mut())
            {
                *v = rng.random_range(-1.0..1.0);
            }
            b
        })
        .collect();
    // Warm-up: caches, page faults, Adam's first steps.
    for k in 0..20 {
        black_box(agent.update(&pool[k % pool.len()]));
    }
    let mut samples = Vec::with_capacity(repeats as usize);
    for _ in 0..repeats {
        let t = Instant::now();
        for k in 0..updates as usize {
            black_box(agent.update(&pool[k % pool.len()]));
        }
        samples.push(updates as f64 / t.elapsed().as_secs_f64());
    }
    Summary::of(&format!("NAF updates/s, batch {batch}, hidden {:?}", cfg.hidden), samples)
}

/// Latency in microseconds of one greedy action mu(s) from a single state.
pub fn policy_forward_micros(
    cfg: &colav_config::NafConfig,
    obs_dim: usize,
    act_dim: usize,
    calls: u32,
    repeats: u32,
) -> Summary {
    use rand::SeedableRng;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2);
    let layout = colav_naf::Layout::new(obs_dim, act_dim, &cfg.hidden);
    let mut policy = colav_naf::Policy::new(layout.clone(), layout.init::<f32>(&mut rng));
    let obs: Vec<f32> = (0..obs_dim).map(|i| (i as f32 * 0.37).sin()).collect();
    let mut out = vec![0.0f32; act_dim];
    let mut samples = Vec::with_capacity(repeats as usize);
    for _ in 0..repeats {
        let t = Instant::now();
        for _ in 0..calls {
            policy.mu(black_box(&obs), &mut out);
            black_box(&out);
        }
        samples.push(t.elapsed().as_secs_f64() * 1e6 / calls as f64);
    }
    Summary::of(&format!("policy forward latency (us), hidden {:?}", cfg.hidden), samples)
}

/// The f32 FLOP rate faer's matrix product reaches on one thread for large square matrices:
/// the attainable peak the NAF update is measured against, GFLOP/s. Report its `max`: the
/// clock of a shared machine varies, and the peak is the best it reached.
pub fn gemm_peak_gflops(n: usize, repeats: u32) -> Summary {
    let a = faer::Mat::<f32>::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f32 * 0.1);
    let b = faer::Mat::<f32>::from_fn(n, n, |i, j| ((i * 5 + j) % 13) as f32 * 0.1);
    let mut c = faer::Mat::<f32>::zeros(n, n);
    let mut samples = Vec::with_capacity(repeats as usize);
    for _ in 0..repeats {
        let t = Instant::now();
        faer::linalg::matmul::matmul(
            c.as_mut(),
            faer::Accum::Replace,
            a.as_ref(),
            b.as_ref(),
            1.0,
            faer::Par::Seq,
        );
        black_box(&c);
        samples.push(2.0 * (n * n * n) as f64 / t.elapsed().as_secs_f64() / 1e9);
    }
    Summary::of(&format!("f32 GEMM {n}x{n}x{n}, one thread (GFLOP/s)"), samples)
}
