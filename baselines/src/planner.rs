//! Setting v: a planner with the simulator as its model (the adversary is deterministic given
//! the arm's motion). It follows the potential field and, every few steps, tries plans from the
//! present state on a copy of the environment: joint-space moves to an inverse-kinematics pose
//! on the target, direct or through the home pose turned to some base angle, then held to the
//! episode's end. It commits to the plan that ends on the target, never comes within a margin of
//! the obstacle and keeps the most clearance. It sees the future, which no policy of the state
//! does: what it reaches bounds what a policy could, and its plans show what a policy would
//! have to learn.
//!
//! [`Planner`] acts in its own episodes; [`Teacher`] labels the states another policy brings the
//! arm to (DAgger), following the plan it last chose as far as it stays feasible from there.

use crate::{ArmState, PotentialField, inverse_kinematics, normalise};
use colav_env::robot::{self, FIRST_FLOOR_CAPSULE, Frames, JOINTS};
use colav_env::{ACT_DIM, ComauEnv, SimRng};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};

type Q = [f64; JOINTS];
type Action = [f64; ACT_DIM];

/// Joint-space servo gain toward a waypoint, 1/s.
const GAIN: f64 = 4.0;
/// A waypoint counts as passed within this of every joint, radians.
const PASSED: f64 = 0.05;
/// Base angles of the home-pose waypoints a plan may pass through on its way, radians.
const VIA_BASES: [f64; 10] = [-2.6, -2.0, -1.4, -0.8, -0.3, 0.3, 0.8, 1.4, 2.0, 2.6];

/// How the planner searches.
#[derive(Debug, Clone, Copy)]
pub struct Search {
    /// Plans are tried every this many steps.
    pub every: u32,
    /// The least clearance a plan may come to, metres. The adversary stops where it touches,
    /// at a clearance of +0 that does not count as a collision; a plan that let it sit there
    /// would win by rounding.
    pub margin: f64,
    /// How many inverse-kinematics poses on the target a plan may end in (the escape planner
    /// tries 16).
    pub poses: usize,
    /// Seeds the inverse-kinematics restarts (with each episode's target).
    pub seed: u64,
}

/// Up to `n` distinct poses with the tip on `target` and the moving links off the floor. The
/// random restarts are seeded by `seed` and the target, so that an episode's poses do not
/// depend on the episodes run before it (a teacher asked about one episode agrees with the
/// planner that ran a hundred).
fn target_poses(target: &Vector3<f64>, start: &Q, n: usize, seed: u64) -> Vec<Q> {
    let bits = target.iter().fold(seed, |h, x| colav_env::derive_seed(h, x.to_bits()));
    let mut rng = SimRng::seed_from_u64(bits);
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
fn servo(q: &Q, w: &Q, bound: &Q) -> Action {
    let qd: Q = std::array::from_fn(|i| GAIN * (w[i] - q[i]));
    normalise(&qd, bound)
}

/// A plan being followed: its waypoints and the one it heads for.
#[derive(Debug, Clone)]
struct Route {
    waypoints: Vec<Q>,
    next: usize,
}

impl Route {
    fn new(waypoints: Vec<Q>) -> Self {
        Self { waypoints, next: 0 }
    }

    /// The action toward the waypoint due at `q`, moving on past those already passed.
    fn act(&mut self, q: &Q, bound: &Q) -> Action {
        let passed = self.waypoints[self.next].iter().zip(q).all(|(w, x)| (w - x).abs() < PASSED);
        if passed && self.next + 1 < self.waypoints.len() {
            self.next += 1;
        }
        servo(q, &self.waypoints[self.next], bound)
    }
}

/// Follows `route` from `env`'s state to the episode's end; the actions taken and the least
/// clearance, or `None` when it comes within `margin` of the obstacle, touches the floor or
/// ends off the target.
fn rollout(env: &ComauEnv, mut route: Route, margin: f64) -> Option<(Vec<Action>, f64)> {
    let mut env = env.clone();
    let bound = env.scene().env.velocity_bound;
    let (end, radius) = (env.scene().env.episode_steps, env.scene().target.reach_radius);
    let (mut actions, mut least) = (Vec::new(), f64::INFINITY);
    while env.steps() < end {
        let a = route.act(env.q(), &bound);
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

/// A feasible plan: what kind it is, its waypoints, its actions to the episode's end and the
/// least clearance it keeps, metres.
struct Plan {
    kind: &'static str,
    waypoints: Vec<Q>,
    actions: Vec<Action>,
    least: f64,
}

/// The feasible plan from `env`'s state that keeps the most clearance.
fn best_plan(env: &ComauEnv, goals: &[Q], margin: f64) -> Option<Plan> {
    candidates(env.q(), goals)
        .into_iter()
        .filter_map(|(kind, waypoints)| {
            let (actions, least) = rollout(env, Route::new(waypoints.clone()), margin)?;
            Some(Plan { kind, waypoints, actions, least })
        })
        .max_by(|a, b| a.least.total_cmp(&b.least))
}

/// The plan an episode of the [`Planner`] committed to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commit {
    /// The step it began at.
    pub step: u32,
    /// What kind of plan: direct, via home, one lure or two lures.
    pub kind: &'static str,
    /// The least clearance from then to the end, metres (the simulator is deterministic, so
    /// the plan's rollout is what happens).
    pub least: f64,
}

/// The planner acting in its own episodes: the potential field until a plan is found, then the
/// plan's actions to the end.
pub struct Planner {
    field: PotentialField,
    search: Search,
    goals: Vec<Q>,
    plan: Vec<Action>,
    next: usize,
    committed: Option<Commit>,
}

impl Planner {
    /// A planner that searches as `search` says and otherwise follows `field`.
    pub fn new(field: PotentialField, search: Search) -> Self {
        Self { field, search, goals: Vec::new(), plan: Vec::new(), next: 0, committed: None }
    }

    /// The plan this episode committed to, if any.
    pub fn committed(&self) -> Option<Commit> {
        self.committed
    }

    /// The action in `env`'s state; step 0 starts a new episode.
    pub fn act(&mut self, env: &ComauEnv) -> Action {
        if env.steps() == 0 {
            self.goals = target_poses(&env.target(), env.q(), self.search.poses, self.search.seed);
            (self.plan, self.next, self.committed) = (Vec::new(), 0, None);
        }
        let due = env.steps().is_multiple_of(self.search.every);
        if self.committed.is_none()
            && due
            && let Some(p) = best_plan(env, &self.goals, self.search.margin)
        {
            let commit = Commit { step: env.steps(), kind: p.kind, least: p.least };
            (self.plan, self.next, self.committed) = (p.actions, 0, Some(commit));
        }
        if self.committed.is_some() {
            self.next += 1;
            return self.plan[self.next - 1];
        }
        self.field.act(&ArmState::observed(env))
    }
}

/// The planner as a teacher: its action in a state another policy brought the arm to. The plan
/// it last chose is followed from wherever the arm is while it stays feasible from there (so
/// that a lure's label keeps heading for the same waypoint); otherwise it searches, every
/// `every` steps as the planner does, and between searches and when none succeeds it is the
/// potential field.
pub struct Teacher {
    field: PotentialField,
    search: Search,
    goals: Vec<Q>,
    route: Option<Route>,
}

impl Teacher {
    /// A teacher that searches as `search` says and otherwise follows `field`.
    pub fn new(field: PotentialField, search: Search) -> Self {
        Self { field, search, goals: Vec::new(), route: None }
    }

    /// Whether the last label came from a plan (not the potential field).
    pub fn planning(&self) -> bool {
        self.route.is_some()
    }

    /// The teacher's action in `env`'s state; step 0 starts a new episode.
    pub fn label(&mut self, env: &ComauEnv) -> Action {
        if env.steps() == 0 {
            self.goals = target_poses(&env.target(), env.q(), self.search.poses, self.search.seed);
            self.route = None;
        }
        let margin = self.search.margin;
        let kept = self.route.take().and_then(|r| Some((rollout(env, r.clone(), margin)?.0, r)));
        let due = env.steps().is_multiple_of(self.search.every);
        let found =
            || best_plan(env, &self.goals, margin).map(|p| (p.actions, Route::new(p.waypoints)));
        if let Some((plan, mut route)) = kept.or_else(|| due.then(found).flatten()) {
            route.act(env.q(), &env.scene().env.velocity_bound);
            self.route = Some(route);
            return plan[0];
        }
        self.field.act(&ArmState::observed(env))
    }
}
