//! Setting v: a planner with the simulator as its model (the adversary is deterministic given
//! the arm's motion). It follows a base controller (the potential field, or a refuge pose held:
//! [`Base`]) and, every few steps, tries plans from the
//! present state on a copy of the environment: joint-space moves to an inverse-kinematics pose
//! on the target, direct or through the home pose turned to some base angle, then held to the
//! episode's end. It commits to the plan that ends on the target, never comes within a margin of
//! the obstacle and keeps the most clearance. It sees the future, which no policy of the state
//! does: what it reaches bounds what a policy could, and its plans show what a policy would
//! have to learn.
//!
//! With [`Search::escape`] it also escapes: where the base controller's own future touches the
//! obstacle and no plan onto the target is found, it tries moves through home poses turned to
//! other base angles, held there or handing back to the base controller, and takes the one
//! that keeps clear to the episode's end with the most clearance.
//!
//! [`Planner`] acts in its own episodes; [`Teacher`] labels the states another policy brings the
//! arm to (DAgger), following the plan it last chose as far as it stays feasible from there.

use colav_baselines::{ArmState, PotentialField, inverse_kinematics, normalise};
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
    /// Escape where the base controller would be caught (the module's header).
    pub escape: bool,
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

/// What the planner does between plans.
#[derive(Debug, Clone, Copy)]
pub enum Base {
    /// The potential field.
    Field(PotentialField),
    /// Servo to this pose and hold it: a refuge (the home pose turned to a base angle behind the
    /// base, out of the adversary's box's reach).
    Hold([f64; JOINTS]),
}

impl Base {
    /// The home pose turned to base angle `base`, held.
    pub fn refuge(base: f64) -> Self {
        Self::Hold(home_at(base))
    }

    /// Its action in `env`'s state.
    pub fn act(&self, env: &ComauEnv) -> Action {
        match self {
            Self::Field(field) => field.act(&ArmState::observed(env)),
            Self::Hold(pose) => servo(env.q(), pose, &env.scene().env.velocity_bound),
        }
    }
}

/// What a route does after its last waypoint, and where it must end to be feasible.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Tail {
    /// Holds the last waypoint; the episode must end on the target.
    HoldOnTarget,
    /// Holds the last waypoint; it need only keep clear (an escape).
    Hold,
    /// Hands back to the base controller; it need only keep clear (an escape).
    Base,
}

/// A plan being followed: its waypoints, the one it heads for, and what follows the last.
#[derive(Debug, Clone)]
struct Route {
    waypoints: Vec<Q>,
    next: usize,
    tail: Tail,
    handed_back: bool,
}

impl Route {
    fn new(waypoints: Vec<Q>, tail: Tail) -> Self {
        Self { waypoints, next: 0, tail, handed_back: false }
    }

    /// The action toward the waypoint due in `env`'s state, moving on past those already
    /// passed (and, past the last, the base controller's if the route hands back to it).
    fn act(&mut self, env: &ComauEnv, base: &Base) -> Action {
        let q = env.q();
        let passed = self.waypoints[self.next].iter().zip(q).all(|(w, x)| (w - x).abs() < PASSED);
        let last = self.next + 1 == self.waypoints.len();
        if passed && !last {
            self.next += 1;
        } else if passed && self.tail == Tail::Base {
            self.handed_back = true;
        }
        if self.handed_back {
            return base.act(env);
        }
        servo(q, &self.waypoints[self.next], &env.scene().env.velocity_bound)
    }
}

/// Follows `route` from `env`'s state to the episode's end; the actions taken and the least
/// clearance, or `None` when it comes within `margin` of the obstacle, touches the floor or
/// (a route onto the target) ends off the target.
fn rollout(
    env: &ComauEnv,
    mut route: Route,
    margin: f64,
    base: &Base,
) -> Option<(Vec<Action>, f64)> {
    let mut env = env.clone();
    let (end, radius) = (env.scene().env.episode_steps, env.scene().target.reach_radius);
    let (mut actions, mut least) = (Vec::new(), f64::INFINITY);
    while env.steps() < end {
        let a = route.act(&env, base);
        let info = env.step(&a);
        if info.collided || info.d_obstacle < margin {
            return None;
        }
        least = least.min(info.d_obstacle);
        actions.push(a);
    }
    let on_target = env.last().d_target <= radius;
    (on_target || route.tail != Tail::HoldOnTarget).then_some((actions, least))
}

/// Whether the base controller, left to itself from `env`'s state, touches the obstacle or the
/// floor before the episode ends.
fn base_touches(env: &ComauEnv, base: &Base) -> bool {
    let mut env = env.clone();
    let end = env.scene().env.episode_steps;
    while env.steps() < end {
        if env.step(&base.act(&env)).collided {
            return true;
        }
    }
    false
}

/// The candidate plans from `q` to the target poses `goals`, each with what kind it is: straight
/// to a pose, through the home pose turned to the present base angle or to the pose's, or
/// through one or two home poses turned to the angles of [`VIA_BASES`] (a lure: the adversary
/// follows the arm there, and the arm comes back faster than it).
fn candidates(q: &Q, goals: &[Q]) -> Vec<(&'static str, Vec<Q>)> {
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

/// The home pose turned to base angle `base`.
fn home_at(base: f64) -> Q {
    let mut h = robot::HOME;
    h[0] = base;
    h
}

/// The candidate escapes: through one or two home poses turned to the angles of [`VIA_BASES`],
/// each held there or handing back to the base controller.
fn escapes() -> Vec<(&'static str, Vec<Q>, Tail)> {
    let mut plans = Vec::new();
    for b in VIA_BASES {
        plans.push(("escape, held", vec![home_at(b)], Tail::Hold));
        plans.push(("escape, then the base", vec![home_at(b)], Tail::Base));
        for c in VIA_BASES.into_iter().filter(|c| *c != b) {
            plans.push(("escape, held", vec![home_at(b), home_at(c)], Tail::Hold));
            plans.push(("escape, then the base", vec![home_at(b), home_at(c)], Tail::Base));
        }
    }
    plans
}

/// A feasible plan: what kind it is, its waypoints, its actions to the episode's end and the
/// least clearance it keeps, metres.
struct Plan {
    kind: &'static str,
    route: Route,
    actions: Vec<Action>,
    least: f64,
}

/// Of `routes`, the feasible one from `env`'s state that keeps the most clearance.
fn most_clearance(
    env: &ComauEnv,
    routes: impl Iterator<Item = (&'static str, Route)>,
    margin: f64,
    base: &Base,
) -> Option<Plan> {
    routes
        .filter_map(|(kind, route)| {
            let (actions, least) = rollout(env, route.clone(), margin, base)?;
            Some(Plan { kind, route, actions, least })
        })
        .max_by(|a, b| a.least.total_cmp(&b.least))
}

/// The best plan from `env`'s state onto one of the target poses `goals`.
fn best_plan(env: &ComauEnv, goals: &[Q], margin: f64, base: &Base) -> Option<Plan> {
    let routes = candidates(env.q(), goals).into_iter();
    most_clearance(env, routes.map(|(k, w)| (k, Route::new(w, Tail::HoldOnTarget))), margin, base)
}

/// The best escape from `env`'s state, if the base controller left to itself would be caught.
fn best_escape(env: &ComauEnv, margin: f64, base: &Base) -> Option<Plan> {
    if !base_touches(env, base) {
        return None;
    }
    let routes = escapes().into_iter().map(|(k, w, tail)| (k, Route::new(w, tail)));
    most_clearance(env, routes, margin, base)
}

/// A plan an episode of the [`Planner`] committed to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commit {
    /// The step it began at.
    pub step: u32,
    /// What kind of plan: direct, via home, one lure or two lures onto the target, or an escape.
    pub kind: &'static str,
    /// The least clearance from then to the end, metres (the simulator is deterministic, so
    /// the plan's rollout is what happens).
    pub least: f64,
}

/// The planner acting in its own episodes: the base controller until a plan is found, then the
/// plan's actions to the end. An escape is followed until a plan onto the target is found.
pub struct Planner {
    base: Base,
    search: Search,
    goals: Vec<Q>,
    plan: Vec<Action>,
    next: usize,
    committed: Option<Commit>,
    escaped: Option<Commit>,
}

impl Planner {
    /// A planner that searches as `search` says and otherwise follows `base`.
    pub fn new(base: Base, search: Search) -> Self {
        let (goals, plan) = (Vec::new(), Vec::new());
        Self { base, search, goals, plan, next: 0, committed: None, escaped: None }
    }

    /// The plan onto the target this episode committed to, if any.
    pub fn committed(&self) -> Option<Commit> {
        self.committed
    }

    /// The escape this episode took, if any (with [`Search::escape`]).
    pub fn escaped(&self) -> Option<Commit> {
        self.escaped
    }

    /// The action in `env`'s state; step 0 starts a new episode.
    pub fn act(&mut self, env: &ComauEnv) -> Action {
        if env.steps() == 0 {
            self.goals = target_poses(&env.target(), env.q(), self.search.poses, self.search.seed);
            (self.plan, self.next, self.committed, self.escaped) = (Vec::new(), 0, None, None);
        }
        let due = env.steps().is_multiple_of(self.search.every);
        let (margin, base) = (self.search.margin, &self.base);
        let found = if self.committed.is_some() || !due {
            None
        } else if let Some(p) = best_plan(env, &self.goals, margin, base) {
            Some((p, &mut self.committed))
        } else if self.search.escape && self.escaped.is_none() {
            best_escape(env, margin, base).map(|p| (p, &mut self.escaped))
        } else {
            None
        };
        if let Some((p, slot)) = found {
            *slot = Some(Commit { step: env.steps(), kind: p.kind, least: p.least });
            (self.plan, self.next) = (p.actions, 0);
        }
        if self.committed.is_some() || self.escaped.is_some() {
            self.next += 1;
            return self.plan[self.next - 1];
        }
        self.base.act(env)
    }
}

/// The planner as a teacher: its action in a state another policy brought the arm to. The plan
/// it last chose is followed from wherever the arm is while it stays feasible from there (so
/// that a lure's label keeps heading for the same waypoint); otherwise it searches, every
/// `every` steps as the planner does, and between searches and when none succeeds it is the
/// base controller. An escape it follows gives way, as the planner's does, to a plan onto the
/// target found at a search.
pub struct Teacher {
    base: Base,
    search: Search,
    goals: Vec<Q>,
    route: Option<Route>,
}

impl Teacher {
    /// A teacher that searches as `search` says and otherwise follows `base`.
    pub fn new(base: Base, search: Search) -> Self {
        Self { base, search, goals: Vec::new(), route: None }
    }

    /// Whether the last label came from a plan or an escape (not the base controller).
    pub fn planning(&self) -> bool {
        self.route.is_some()
    }

    /// The teacher's action in `env`'s state; step 0 starts a new episode.
    pub fn label(&mut self, env: &ComauEnv) -> Action {
        if env.steps() == 0 {
            self.goals = target_poses(&env.target(), env.q(), self.search.poses, self.search.seed);
            self.route = None;
        }
        let (margin, base) = (self.search.margin, &self.base);
        let kept =
            self.route.take().and_then(|r| Some((rollout(env, r.clone(), margin, base)?.0, r)));
        let due = env.steps().is_multiple_of(self.search.every);
        let onto_target = kept.as_ref().is_some_and(|(_, r)| r.tail == Tail::HoldOnTarget);
        let plan = || best_plan(env, &self.goals, margin, base);
        let escape = || self.search.escape.then(|| best_escape(env, margin, base)).flatten();
        let found = if onto_target || !due {
            kept
        } else {
            let searched = plan().or_else(|| if kept.is_some() { None } else { escape() });
            searched.map(|p| (p.actions, p.route)).or(kept)
        };
        if let Some((plan, mut route)) = found {
            route.act(env, base);
            self.route = Some(route);
            return plan[0];
        }
        self.base.act(env)
    }
}
