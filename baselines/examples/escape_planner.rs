//! Setting v: is there any way onto the target that keeps clear of the adversary? A planner
//! with the simulator as its model (the adversary is deterministic given the arm's motion)
//! follows the potential field and, every few steps, tries plans from the present state on a
//! copy of the environment: joint-space moves to an inverse-kinematics pose on the target,
//! direct or through the home pose turned to some base angle, then held to the episode's end.
//! It commits to the plan that ends on the target, never comes within 1 cm of the obstacle
//! (`MARGIN` in metres in the environment) and keeps the most clearance. It sees the future, which no policy of the state does: what it reaches bounds
//! what a policy could, and its plans show what a policy would have to learn.
//! Run: `cargo run --release -p colav-baselines --example escape_planner [EVERY [EPISODES
//! [TRACE.csv]]] [--set KEY=VALUE]... [--demos FILE]` (plans tried every EVERY steps, default 5;
//! 100 episodes; a trace for `colav render --trace` and `colav view --trace`; `--demos` runs the
//! run seed's demonstration episodes instead of the evaluation ones and writes them as a replay
//! file for `colav train-sync --init-replay`).

use colav_baselines::{ArmState, PotentialField, inverse_kinematics, normalise};
use colav_config::{Config, Setting};
use colav_env::robot::{self, FIRST_FLOOR_CAPSULE, Frames, JOINTS};
use colav_env::{ACT_DIM, ComauEnv, SimRng};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};

type Q = [f64; JOINTS];

/// Joint-space servo gain toward a waypoint, 1/s.
const GAIN: f64 = 4.0;
/// A waypoint counts as passed within this of every joint, radians.
const PASSED: f64 = 0.05;
/// How many inverse-kinematics poses on the target a plan may end in.
const POSES: usize = 16;
/// Base angles of the home-pose waypoints a plan may pass through on its way, radians.
const VIA_BASES: [f64; 10] = [-2.6, -2.0, -1.4, -0.8, -0.3, 0.3, 0.8, 1.4, 2.0, 2.6];

/// The least clearance a plan may come to, metres (`MARGIN` in the environment, default 1 cm).
/// The adversary stops where it touches, at a clearance of +0 that does not count as a
/// collision; a plan that let it sit there would win by rounding.
fn margin() -> f64 {
    std::env::var("MARGIN").map_or(0.01, |m| m.parse().expect("MARGIN in metres"))
}

/// Up to `n` distinct poses with the tip on `target` and the moving links off the floor.
fn target_poses(target: &Vector3<f64>, start: &Q, n: usize, rng: &mut SimRng) -> Vec<Q> {
    let (lo, hi) = (robot::min_limits(), robot::max_limits());
    let mut poses: Vec<Q> = Vec::new();
    for attempt in 0..300 {
        let start = match attempt {
            0 => *start,
            1 => robot::HOME,
            _ => std::array::from_fn(|i| rng.random_range(lo[i]..hi[i])),
        };
        let q = inverse_kinematics(&start, target, 200);
        let f = Frames::at(&q);
        let floor = robot::capsules(&f)[FIRST_FLOOR_CAPSULE..]
            .iter()
            .map(colav_env::geometry::capsule_floor)
            .fold(f64::INFINITY, f64::min);
        let distinct = poses.iter().all(|p| p.iter().zip(&q).any(|(a, b)| (a - b).abs() > 0.3));
        if (f.tip() - target).norm() < 0.01 && floor > 0.02 && distinct {
            poses.push(q);
            if poses.len() == n {
                break;
            }
        }
    }
    poses
}

/// The action that servos `q` toward `w` in joint space.
fn servo(q: &Q, w: &Q, bound: &Q) -> [f64; ACT_DIM] {
    let qd: Q = std::array::from_fn(|i| GAIN * (w[i] - q[i]));
    normalise(&qd, bound)
}

/// Follows `waypoints` from `env`'s state to the episode's end; the actions taken and the
/// least clearance, or `None` when it comes within `margin` of the obstacle, touches the floor
/// or ends off the target.
fn rollout(env: &ComauEnv, waypoints: &[Q], margin: f64) -> Option<(Vec<[f64; ACT_DIM]>, f64)> {
    let mut env = env.clone();
    let bound = env.scene().env.velocity_bound;
    let (end, radius) = (env.scene().env.episode_steps, env.scene().target.reach_radius);
    let (mut next, mut actions, mut least) = (0, Vec::new(), f64::INFINITY);
    while env.steps() < end {
        let q = *env.q();
        let passed = waypoints[next].iter().zip(&q).all(|(w, x)| (w - x).abs() < PASSED);
        if passed && next + 1 < waypoints.len() {
            next += 1;
        }
        let a = servo(&q, &waypoints[next], &bound);
        let info = env.step(&a);
        if info.collided || info.d_obstacle < margin {
            return None;
        }
        least = least.min(info.d_obstacle);
        actions.push(a);
    }
    (env.last().d_target <= radius).then_some((actions, least))
}

/// The candidate plans from `q` to the target poses `goals`, each with what kind it is: straight
/// to a pose, through the home pose turned to the present base angle or to the pose's, or
/// through one or two home poses turned to the angles of [`VIA_BASES`] (a lure: the adversary
/// follows the arm there, and the arm comes back faster than it).
fn candidates(q: &Q, goals: &[Q]) -> Vec<(&'static str, Vec<Q>)> {
    let home_at = |base: f64| {
        let mut h = robot::HOME;
        h[0] = base;
        h
    };
    let mut plans = Vec::new();
    for g in goals {
        plans.push(("direct", vec![*g]));
        plans.push(("via home", vec![home_at(q[0]), *g]));
        plans.push(("via home", vec![home_at(g[0]), *g]));
        for b in VIA_BASES {
            plans.push(("one lure", vec![home_at(b), *g]));
            for c in VIA_BASES.into_iter().filter(|c| *c != b) {
                plans.push(("two lures", vec![home_at(b), home_at(c), *g]));
            }
        }
    }
    plans
}

/// The planner's state over one episode.
struct Planner {
    field: PotentialField,
    every: u32,
    margin: f64,
    goals: Vec<Q>,
    plan: Vec<[f64; ACT_DIM]>,
    next: usize,
    /// The step and kind of the plan committed to.
    committed: Option<(u32, &'static str)>,
    rng: SimRng,
}

impl Planner {
    fn act(&mut self, env: &ComauEnv) -> [f64; ACT_DIM] {
        if env.steps() == 0 {
            self.goals = target_poses(&env.target(), env.q(), POSES, &mut self.rng);
            (self.plan, self.next, self.committed) = (Vec::new(), 0, None);
        }
        if self.committed.is_none() && env.steps().is_multiple_of(self.every) {
            let best = candidates(env.q(), &self.goals)
                .into_iter()
                .filter_map(|(kind, c)| {
                    rollout(env, &c, self.margin).map(|(plan, least)| (kind, plan, least))
                })
                .max_by(|a, b| a.2.total_cmp(&b.2));
            if let Some((kind, plan, _)) = best {
                (self.plan, self.next, self.committed) = (plan, 0, Some((env.steps(), kind)));
            }
        }
        if self.committed.is_some() {
            self.next += 1;
            return self.plan[self.next - 1];
        }
        self.field.act(&ArmState::observed(env))
    }
}

/// The command line: positional EVERY, EPISODES and TRACE.csv, then `--set KEY=VALUE` (the
/// configuration, as `colav --set`) and `--demos FILE`.
struct Args {
    every: u32,
    episodes: u32,
    trace: Option<String>,
    demos: Option<std::path::PathBuf>,
    cfg: Config,
}

fn parse_args() -> Args {
    let mut cfg = Config::default();
    cfg.env.setting = Setting::V;
    let (mut positional, mut demos) = (Vec::new(), None);
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--set" => {
                let kv = it.next().expect("--set KEY=VALUE");
                cfg.apply_override(&kv).unwrap_or_else(|e| panic!("--set {kv}: {e}"));
            }
            "--demos" => demos = Some(it.next().expect("--demos FILE").into()),
            _ => positional.push(a),
        }
    }
    let cfg = colav_episode::validate(cfg).unwrap_or_else(|e| panic!("{e}")).into_inner();
    let number = |i: usize, default: u32| {
        positional.get(i).map_or(default, |s: &String| s.parse().expect("a number"))
    };
    Args {
        every: number(0, 5),
        episodes: number(1, 100),
        trace: positional.get(2).cloned(),
        demos,
        cfg,
    }
}

fn main() {
    let Args { every, episodes, trace, demos, cfg } = parse_args();
    let mut trace = trace.map(|p| colav_eval::Trace::create(p.as_ref()).unwrap());
    let mut planner = Planner {
        field: PotentialField::new(&cfg.controllers),
        every,
        margin: margin(),
        goals: Vec::new(),
        plan: Vec::new(),
        next: 0,
        committed: None,
        rng: SimRng::seed_from_u64(7),
    };
    let mut commits = Vec::new();
    let mut act = |e: &ComauEnv| {
        let a = planner.act(e);
        if e.steps() + 1 == e.scene().env.episode_steps {
            commits.push(planner.committed);
        }
        a
    };
    let name = "escape-planner";
    let r = match &demos {
        None => {
            let mut actor = colav_eval::StateFeedback(&mut act);
            let seed = cfg.run.eval_seed;
            colav_eval::evaluate(&cfg, name, episodes, seed, &mut actor, trace.as_mut()).unwrap()
        }
        Some(path) => {
            record(&cfg, episodes, colav_eval::StateFeedback(&mut act), path, trace.as_mut())
        }
    };
    println!("collision_rate,reach_rate,time_on_target,mean_final_distance");
    println!("{}", r.headline_csv());
    for (k, c) in commits.iter().enumerate() {
        if let Some((step, kind)) = c {
            let e = &r.per_episode[k].stats;
            println!(
                "episode {k}: {kind} from step {step}, final distance {:.3} m",
                e.final_distance
            );
        }
    }
    println!("plans committed in {} of {episodes} episodes", commits.iter().flatten().count());
}

/// Runs the planner on the run seed's demonstration episodes (never the evaluation ones, as
/// `colav baseline --export-replay`) and writes its transitions to `path` for `--init-replay`.
fn record<A>(
    cfg: &Config,
    episodes: u32,
    actor: A,
    path: &std::path::Path,
    trace: Option<&mut colav_eval::Trace>,
) -> colav_eval::Report
where
    A: colav_episode::Actor<ComauEnv, Error = std::io::Error>,
{
    let seed = colav_env::derive_seed(cfg.run.seed, colav_train::seeds::DEMOS);
    let name = "escape-planner (demonstrations)";
    let source = "the escape_planner example of colav-baselines".to_string();
    let (report, transitions) = colav_train::transfer::record_demonstrations(
        cfg, name, episodes, seed, actor, trace, path, source,
    )
    .unwrap();
    eprintln!(
        "{transitions} transitions of {episodes} episodes (seed {seed}) written to {}",
        path.display()
    );
    report
}
