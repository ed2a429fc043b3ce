//! `colav serve` with a second process playing the robot: colav's simulator, stepping by the
//! commands the node sends back. Loopback only, on a port the kernel had free.

use std::path::Path;
use std::time::{Duration, Instant};

use colav_e2e::{Proc, RunDir};
use colav_env::{ComauEnv, Intervention, StepInfo};
use colav_episode::{Actor, Task};
use colav_serve::Robot;
use colav_serve::wire::{Command, State, Track};

/// The scene both sides run: a pursuer at a person's speed, so that every stage of the safety
/// layer has its say; the shield's latency 0, so that the robot can tell it the obstacle as the
/// simulator has it (age 0), as `colav eval` gives it its centre now.
const SETS: &[&str] = &[
    "--set",
    "shield.latency=0",
    "--set",
    "obstacle.speed=2.0",
    "--set",
    "obstacle.behaviour=pursue-nearest",
];
const EPISODES: u32 = 6;
const ANSWER: Duration = Duration::from_secs(10);

/// A short train-sync run's model (40-step episodes on setting v).
fn train(dir: &Path) -> std::path::PathBuf {
    let run = dir.join("run");
    let mut p = Proc::start(
        &[
            "train-sync",
            "--setting",
            "v",
            "--episodes",
            "3",
            "--run",
            run.to_str().unwrap(),
            "--set",
            "env.episode_steps=40",
            "--set",
            "naf.warmup=40",
            "--set",
            "naf.batch_size=16",
            "--no-eval",
        ],
        &dir.join("train.log"),
    );
    let (code, _) = p.wait_for(Duration::from_secs(300)).expect("train-sync ends");
    assert_eq!(code, 0, "train-sync failed: see {}", dir.join("train.log").display());
    run.join("model.safetensors")
}

fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    format!("tcp/127.0.0.1:{port}")
}

fn serve(model: &Path, endpoint: &str, log: &Path) -> Proc {
    let mut args = vec!["serve", "--model", model.to_str().unwrap(), "--listen", endpoint];
    args.extend_from_slice(&["--name", "e2e"]);
    args.extend_from_slice(SETS);
    Proc::start(&args, log)
}

/// The robot's connection, once the node serves (it may still be starting).
fn connect(endpoint: &str) -> Robot {
    let start = Instant::now();
    let robot = loop {
        if let Ok(r) = Robot::connect(endpoint, "e2e") {
            break r;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no node at {endpoint}");
        std::thread::sleep(Duration::from_millis(100));
    };
    wait_alive(&robot);
    robot
}

fn wait_alive(robot: &Robot) {
    let start = Instant::now();
    while !robot.node_alive(Duration::from_millis(500)).unwrap() {
        assert!(start.elapsed() < Duration::from_secs(60), "the node never served");
    }
}

/// colav's simulator as the robot: each step it publishes its state and takes the command
/// that answers it, as it is (the node ran the safety layer), charging the correction cost as
/// `Task::step` does.
struct ServedArm<'a> {
    env: ComauEnv,
    robot: &'a Robot,
    seq: u64,
    round_trips: Vec<f64>,
}

impl Task for ServedArm<'_> {
    fn obs_dim(&self) -> usize {
        colav_env::OBS_DIM
    }
    fn act_dim(&self) -> usize {
        colav_env::ACT_DIM
    }
    fn reset(&mut self, seed: u64) -> StepInfo {
        self.env.reset(seed);
        *self.env.last()
    }
    fn observe(&self, out: &mut [f32]) {
        self.env.observe(out);
    }
    fn step(&mut self, _: &[f64]) -> StepInfo {
        let t = Instant::now();
        let c = self
            .robot
            .step(&State::of_sim(&self.env, self.seq, 0.0), ANSWER)
            .unwrap()
            .expect("the node answers");
        self.round_trips.push(t.elapsed().as_secs_f64() * 1e3);
        assert_eq!(c.reason, None, "step {}: the node braked on its own", self.seq);
        let cost = colav_episode::task::correction_cost(&self.env, &c.asked, &c.command);
        let mut info = self.env.step(&c.command);
        info.intervention = intervention(&c);
        if cost > 0.0 {
            info.terms.obstacle -= cost;
            info.reward = info.terms.total();
        }
        self.seq += 1;
        info
    }
}

fn intervention(c: &Command) -> Intervention {
    use Intervention::*;
    let all = [None, Filter, Gate, Limits, Evade, Brake];
    *all.iter().find(|i| i.name() == c.intervention).expect("a known intervention")
}

/// The node acts; the robot only steps.
struct Nothing;
impl<T: ?Sized> Actor<T> for Nothing {
    type Error = std::io::Error;
    fn select_action(&mut self, _: &T, _: &[f32], _: &mut [f64]) -> std::io::Result<()> {
        Ok(())
    }
}

/// `colav eval`'s report of `model` on its first episodes, and the robot's of the same
/// episodes served by `colav serve` from `served` (the model, or its export).
fn both(
    dir: &Path,
    model: &Path,
    served: &Path,
) -> (serde_json::Value, serde_json::Value, Vec<f64>) {
    let n = EPISODES.to_string();
    let mut args = vec!["eval", "--model", model.to_str().unwrap(), "--episodes", &n, "--json"];
    args.extend_from_slice(SETS);
    let (code, out) = Proc::start(&args, &dir.join("eval.log")).wait_for(ANSWER * 6).unwrap();
    assert_eq!(code, 0, "colav eval failed");
    let want: serde_json::Value = serde_json::from_str(&out).unwrap();

    let endpoint = free_endpoint();
    let _node = serve(served, &endpoint, &dir.join("serve.log"));
    let robot = connect(&endpoint);
    let (_, mut cfg) = colav_agent::load_model(model).unwrap();
    for s in SETS.iter().skip(1).step_by(2) {
        cfg.apply_override(s).unwrap();
    }
    let env = ComauEnv::new(&cfg.scene()).unwrap();
    let mut arm = ServedArm { env, robot: &robot, seq: 0, round_trips: Vec::new() };
    let seed = cfg.run.eval_seed;
    let mut results = Vec::new();
    for k in 0..EPISODES {
        let s = colav_env::derive_seed(seed, k as u64);
        let radius = cfg.target.reach_radius;
        let stats =
            colav_episode::run_episode(&mut arm, k as u64, s, radius, &mut Nothing, &mut [])
                .unwrap()
                .stats();
        results.push(colav_eval::EpisodeResult { index: k, seed: s, stats });
    }
    let got = colav_eval::Report::from_episodes("served", &cfg, seed, results);
    (want, serde_json::from_str(&got.to_json()).unwrap(), arm.round_trips)
}

const FIELDS: &[&str] = &[
    "collision_rate",
    "obstacle_collision_rate",
    "floor_collision_rate",
    "reach_rate",
    "clean_reach_rate",
    "time_on_target",
    "moving_contact_rate",
    "rest_contact_rate",
    "max_contact_speed",
    "min_separation_margin",
    "braking_share",
    "mean_final_distance",
    "min_clearance",
    "mean_return",
];

#[test]
fn a_robot_served_by_colav_serve_gets_colav_evals_episodes_from_the_model_and_its_export() {
    let dir = RunDir::new("serve-eval");
    let model = train(&dir);
    let export = dir.join("deploy");
    let (code, _) = Proc::start(
        &["export", "--model", model.to_str().unwrap(), "--out", export.to_str().unwrap()],
        &dir.join("export.log"),
    )
    .wait_for(ANSWER)
    .unwrap();
    assert_eq!(code, 0);
    for served in [model.clone(), export.join("policy.onnx")] {
        let (want, got, mut trips) = both(&dir, &model, &served);
        for f in FIELDS {
            assert_eq!(got[f], want[f], "{}: {f}", served.display());
        }
        assert!(want["braking_share"].as_f64().unwrap() > 0.0, "the shield braked: {want}");
        trips.sort_by(f64::total_cmp);
        let at = |q: f64| trips[((trips.len() - 1) as f64 * q).round() as usize];
        eprintln!(
            "{}: {} round trips state -> command, p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            served.display(),
            trips.len(),
            at(0.5),
            at(0.99),
            at(1.0)
        );
    }
}

#[test]
fn the_node_brakes_on_a_lost_track_a_bad_state_and_a_stale_one_and_serves_again_after_a_restart() {
    let dir = RunDir::new("serve-brakes");
    let model = train(&dir);
    let endpoint = free_endpoint();
    let mut node = serve(&model, &endpoint, &dir.join("serve.log"));
    let robot = connect(&endpoint);
    let home = colav_env::robot::HOME;
    let far = Track { position: [2.0, 1.2, 1.0], velocity: None, age: 0.05 };
    let state =
        |seq, obstacle| State { seq, q: home, qd: [0.0; 6], target: [1.0, 0.3, 1.0], obstacle };
    let ok = robot.step(&state(1, Some(far)), ANSWER).unwrap().unwrap();
    assert_eq!(ok.reason, None);

    let lost = robot.step(&state(2, None), ANSWER).unwrap().unwrap();
    assert_eq!((lost.command, lost.intervention.as_str()), ([0.0; 6], "brake"));
    assert_eq!(lost.reason.as_deref(), Some("no obstacle track"));
    let mut bad = state(3, Some(far));
    bad.q[2] = 4.0;
    let refused = robot.step(&bad, ANSWER).unwrap().unwrap();
    assert!(refused.reason.unwrap().contains("outside joint 3's limits"));

    // No state for more than dt: a brake for the last one, unasked.
    robot.step(&state(4, Some(far)), ANSWER).unwrap().unwrap();
    let stale =
        robot.command(Duration::from_secs(2)).unwrap().expect("a brake while no state comes");
    assert_eq!((stale.seq, stale.command), (4, [0.0; 6]));
    assert!(stale.reason.unwrap().starts_with("stale state"));

    // The node goes; the robot hears nothing; a new node answers the next state.
    node.kill();
    assert_eq!(robot.step(&state(5, Some(far)), Duration::from_millis(500)).unwrap(), None);
    let _again = serve(&model, &endpoint, &dir.join("serve-again.log"));
    wait_alive(&robot);
    let start = Instant::now();
    let answer = loop {
        if let Some(c) = robot.step(&state(6, Some(far)), Duration::from_millis(500)).unwrap() {
            break c;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "the restarted node never answered");
    };
    assert_eq!((answer.seq, answer.reason), (6, None));
    assert_eq!(answer.command, ok.command, "the same state, the same command");
}
