//! The shield's latency per call (`colav bench shield`): states recorded from episodes in which
//! an obstacle at person speed moves as setting iv's, as a person, or pursues an arm that keeps
//! moving, then one [`colav_safety::shield::shield`] call, as the safety layer makes it (with
//! its evasions), timed on each, alone.

use std::hint::black_box;
use std::time::Instant;

use colav_config::{Behaviour, Config};
use colav_env::{ACT_DIM, ComauEnv, derive_seed};
use colav_episode::Task;
use colav_safety::shield::{self, Actuators, Outcome, Sensed};
use serde::Serialize;

use crate::Summary;

/// What `colav bench shield` reports.
#[derive(Debug, Clone, Serialize)]
pub struct ShieldBench {
    /// States each repeat times.
    pub states: usize,
    /// Share of them on which the shield braked.
    pub braked: f64,
    /// Per repeat, the median call, microseconds.
    pub p50_us: Summary,
    /// Per repeat, the 99th percentile, microseconds.
    pub p99_us: Summary,
    /// Per repeat, the slowest call, microseconds.
    pub max_us: Summary,
}

/// A state the shield decides on, and the command it is asked to pass.
struct Probe {
    q: [f64; ACT_DIM],
    qd: [f64; ACT_DIM],
    sensed: Sensed,
    cmd: [f64; ACT_DIM],
}

/// The commands of the recorded episodes: every joint moving, turning now and then.
fn command(step: u32) -> [f64; ACT_DIM] {
    let t = step as f64 * 0.05;
    std::array::from_fn(|i| (0.9 * (t * (0.7 + 0.3 * i as f64) + i as f64).sin()).clamp(-1.0, 1.0))
}

/// Times the shield on the states of `episodes` episodes of `cfg`'s scene at obstacle speed
/// `speed` (in turn the setting's motion, a person's, and a pursuit of the arm), `repeats`
/// times.
pub fn shield_latency(
    cfg: &Config,
    speed: f64,
    episodes: u32,
    repeats: u32,
) -> Result<ShieldBench, colav_config::ConfigError> {
    let mut c = cfg.clone();
    c.obstacle.speed = speed;
    let behaviours = [Behaviour::Setting, Behaviour::Person, Behaviour::PursueNearest];
    let mut probes = Vec::new();
    for ep in 0..episodes {
        c.obstacle.behaviour = behaviours[ep as usize % behaviours.len()];
        let mut env = ComauEnv::new(&c.scene())?;
        Task::reset(&mut env, derive_seed(7, ep as u64));
        for k in 0..c.env.episode_steps {
            let cmd = command(k);
            let (q, qd) = (*env.q(), *env.qd());
            probes.push(Probe { q, qd, sensed: colav_safety::sensed(&env), cmd });
            Task::step(&mut env, &cmd);
        }
    }
    let act = Actuators::of(&c.scene());
    let mode = c.shield.mode;
    // The call as the safety layer makes it: with its evasions.
    let call =
        |p: &Probe| shield::shield(&act, &p.sensed, mode, &p.q, &p.qd, &p.cmd, c.shield.evade);
    let braked = probes.iter().filter(|p| call(p).outcome == Outcome::Brake).count() as f64
        / probes.len() as f64;
    let (mut p50, mut p99, mut max) = (Vec::new(), Vec::new(), Vec::new());
    let mut times = Vec::with_capacity(probes.len());
    for _ in 0..repeats {
        times.clear();
        for p in &probes {
            let t = Instant::now();
            black_box(call(black_box(p)));
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
        times.sort_by(f64::total_cmp);
        let at = |f: f64| times[((times.len() - 1) as f64 * f).round() as usize];
        p50.push(at(0.5));
        p99.push(at(0.99));
        max.push(at(1.0));
    }
    Ok(ShieldBench {
        states: probes.len(),
        braked,
        p50_us: Summary::of("shield call p50 (us)", p50),
        p99_us: Summary::of("shield call p99 (us)", p99),
        max_us: Summary::of("shield call max (us)", max),
    })
}
