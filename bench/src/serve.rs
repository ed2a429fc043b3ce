//! `colav bench serve`: the round trip of `colav serve` over Zenoh on loopback, as a robot's
//! loop sees it: from publishing a state to holding the command that answers it. The node runs
//! in a thread of this process, the robot (colav's simulator stepping by the commands) in
//! another; each pays JSON, Zenoh's TCP link, the policy and the safety layer.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use colav_config::Config;
use colav_env::{ComauEnv, derive_seed};
use colav_serve::wire::State;
use colav_serve::{Node, Robot, ServeError};
use serde::Serialize;

use crate::{Summary, Tails};

/// What `colav bench serve` reports.
#[derive(Debug, Clone, Serialize)]
pub struct ServeBench {
    /// Round trips each repeat times.
    pub round_trips: usize,
    /// Share of the commands the shield braked.
    pub braked: f64,
    /// Per repeat, the median round trip, milliseconds.
    pub p50_ms: Summary,
    /// Per repeat, the 99th percentile.
    pub p99_ms: Summary,
    /// Per repeat, the slowest.
    pub max_ms: Summary,
}

/// Times `episodes` episodes of `cfg`'s scene served by a node of `policy`, `repeats` times.
pub fn round_trip(
    cfg: &Config,
    policy: colav_naf::Policy,
    episodes: u32,
    repeats: u32,
) -> Result<ServeBench, ServeError> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| ServeError::NoAnswer(format!("no free loopback port for the node: {e}")))?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let node = Node::new(cfg, policy)?;
    let stop = Arc::new(AtomicBool::new(false));
    let (at, flag, dt) = (endpoint.clone(), stop.clone(), cfg.env.dt);
    let server = std::thread::spawn(move || colav_serve::serve(node, "bench", &at, dt, &flag));
    let robot = Robot::connect(&endpoint, "bench")?;
    let start = Instant::now();
    while !robot.node_alive(Duration::from_millis(500))? {
        if start.elapsed() > Duration::from_secs(30) {
            return Err(ServeError::NoAnswer("the benchmark's node never served".into()));
        }
    }
    let result = time(cfg, &robot, episodes, repeats);
    stop.store(true, Ordering::Relaxed);
    server.join().expect("the node's thread")?;
    result
}

fn time(
    cfg: &Config,
    robot: &Robot,
    episodes: u32,
    repeats: u32,
) -> Result<ServeBench, ServeError> {
    let mut env = ComauEnv::new(&cfg.scene()).map_err(|e| ServeError::Config(e.to_string()))?;
    let mut tails = Tails::default();
    let (mut times, mut braked, mut seq) = (Vec::new(), 0usize, 0u64);
    for _ in 0..repeats {
        times.clear();
        for ep in 0..episodes {
            env.reset(derive_seed(7, ep as u64));
            for _ in 0..cfg.env.episode_steps {
                let t = Instant::now();
                let answer = robot.step(&State::of_sim(&env, seq, 0.0), Duration::from_secs(5))?;
                let c = answer.ok_or_else(|| {
                    ServeError::NoAnswer("the node did not answer within 5 s".into())
                })?;
                times.push(t.elapsed().as_secs_f64() * 1e3);
                braked += usize::from(c.intervention == "brake");
                env.step(&c.command);
                seq += 1;
            }
        }
        tails.add(&mut times);
    }
    let [p50_ms, p99_ms, max_ms] = tails.summaries("round trip", "ms");
    Ok(ServeBench {
        round_trips: times.len(),
        braked: braked as f64 / (times.len() * repeats as usize) as f64,
        p50_ms,
        p99_ms,
        max_ms,
    })
}
