//! Latency per call of the shield (`colav bench shield`) and of the whole safety layer as a
//! component (`colav bench safety`): states recorded from episodes in which an obstacle at
//! person speed moves as setting iv's, as a person, or pursues an arm that keeps moving, then
//! on each, alone, one [`colav_safety::shield::shield`] call as the safety layer makes it (with
//! its evasions), or one [`colav_safety::SafetyLayer::decide`] (filter, gate and shield).

use std::hint::black_box;
use std::time::Instant;

use colav_config::{Behaviour, Config};
use colav_env::Intervention;
use colav_env::{ACT_DIM, ComauEnv, derive_seed};
use colav_episode::Task;
use colav_safety::shield::{self, Actuators, Outcome, Sensed};
use colav_safety::{Measured, SafetyLayer, Track};
use serde::Serialize;

use crate::{Summary, Tails};

/// What `colav bench shield` and `colav bench safety` report.
#[derive(Debug, Clone, Serialize)]
pub struct ShieldBench {
    /// States each repeat times.
    pub states: usize,
    /// Share of them on which the arm was braked.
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
    /// The obstacle's velocity then, as a tracker would report it.
    velocity: nalgebra::Vector3<f64>,
    cmd: [f64; ACT_DIM],
}

impl Probe {
    /// The state as the safety layer's caller measures it.
    fn measured(&self) -> Measured {
        let (position, age) = (self.sensed.centre, self.sensed.age);
        let track = Track { position, velocity: Some(self.velocity), age };
        Measured { q: self.q, qd: self.qd, obstacle: Some(track) }
    }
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
    let (c, probes) = record(cfg, speed, episodes)?;
    let act = Actuators::of(&c.scene());
    let mode = c.shield.mode;
    // The call as the safety layer makes it: with its evasions.
    let call =
        |p: &Probe| shield::shield(&act, &p.sensed, mode, &p.q, &p.qd, &p.cmd, c.shield.evade);
    let braked = share(&probes, |p| call(p).outcome == Outcome::Brake);
    Ok(time_calls("shield call", &probes, braked, repeats, |p| {
        black_box(call(p));
    }))
}

/// Times [`SafetyLayer::decide`] on the states [`shield_latency`] times the shield on.
pub fn safety_latency(
    cfg: &Config,
    speed: f64,
    episodes: u32,
    repeats: u32,
) -> Result<ShieldBench, colav_safety::LayerError> {
    let (c, probes) = record(cfg, speed, episodes)?;
    let mut layer = SafetyLayer::new(&c.scene())?;
    let mut call =
        |p: &Probe| layer.decide(&p.measured(), &p.cmd).expect("recorded states are valid");
    let braked = share(&probes, |p| call(p).intervention == Intervention::Brake);
    Ok(time_calls("safety layer call", &probes, braked, repeats, |p| {
        black_box(call(p));
    }))
}

/// `cfg` at obstacle speed `speed`, and the probes of its recorded episodes.
fn record(
    cfg: &Config,
    speed: f64,
    episodes: u32,
) -> Result<(Config, Vec<Probe>), colav_config::ConfigError> {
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
            let (q, qd, velocity) = (*env.q(), *env.qd(), env.obstacle_state().1);
            probes.push(Probe { q, qd, sensed: colav_safety::sensed(&env), velocity, cmd });
            Task::step(&mut env, &cmd);
        }
    }
    Ok((c, probes))
}

fn share(probes: &[Probe], mut f: impl FnMut(&Probe) -> bool) -> f64 {
    probes.iter().filter(|p| f(p)).count() as f64 / probes.len() as f64
}

/// `call` timed on each probe, `repeats` times: the median, 99th percentile and slowest call
/// of each repeat.
fn time_calls(
    what: &str,
    probes: &[Probe],
    braked: f64,
    repeats: u32,
    mut call: impl FnMut(&Probe),
) -> ShieldBench {
    let mut tails = Tails::default();
    let mut times = Vec::with_capacity(probes.len());
    for _ in 0..repeats {
        times.clear();
        for p in probes {
            let t = Instant::now();
            call(black_box(p));
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
        tails.add(&mut times);
    }
    let [p50_us, p99_us, max_us] = tails.summaries(what, "us");
    ShieldBench { states: probes.len(), braked, p50_us, p99_us, max_us }
}
