//! The safety filter (docs/design.md, "The safety filter"): a control barrier function on
//! each moving capsule's clearance to the obstacle, solved as the smallest change to the
//! commanded joint velocities.
//!
//! With d_k the clearance of capsule k, p_k the point of its axis nearest the obstacle's
//! centre c and n_k the unit vector from p_k to c, the clearance changes as
//! d_k' = n_k . c' - n_k . J_k(p_k) q', and n_k . c' >= -a_k, with a_k = min(turn - n_k . v, s)
//! for an obstacle now moving at v, of speed bound s, whose velocity may change by `turn`
//! within a step ([`approach`]; a turn of 2 s is the worst case, a_k = s). The filter asks, for
//! every k,
//!
//!   -n_k . J_k q'  >=  a_k - rate (d_k - margin),
//!
//! so that d_k can close on the margin no faster than exponentially, at `rate`, whatever the
//! obstacle does. The floor is a barrier too: with f_k the height of capsule k's lowest point
//! above the floor, f_k' = z . J_k(p_low) q' >= -rate (f_k - margin); without it an obstacle
//! that presses down drives the arm into the floor (most of the filtered policy's collisions
//! under a pursuit were floor contacts: docs/results/main-command.md). q' is the velocity the arm reaches by the end of the step: a command inside
//! what the actuators reach in one step (|q' - q'_now| <= a_max dt, |q'| <= bound). Of the
//! velocities that satisfy every row it takes the one nearest the agent's (in normalised
//! units), by Dykstra's alternating projections; where no velocity can satisfy a row (the
//! obstacle is faster than the arm can flee there), the row asks for the best the arm can do.
//! The filter is the identity whenever the agent's command already satisfies every row.

use colav_config::SafetyConfig;
use nalgebra::Vector3;

use colav_env::ComauEnv;
use colav_env::geometry::{capsule_floor, capsule_sphere};
use colav_env::robot::{
    self, CAPSULE_JOINTS, CAPSULES, Capsule, FIRST_FLOOR_CAPSULE, Frames, JOINTS,
};

/// The moving capsules: every one but the column.
pub const MOVING: usize = CAPSULES - FIRST_FLOOR_CAPSULE;
/// Rows: per moving capsule its clearance to the obstacle (the first [`MOVING`]), then its
/// height above the floor.
pub const ROWS: usize = 2 * MOVING;
/// Dykstra sweeps at most; each sweep projects on every row and the box (nearly parallel
/// rows take thousands).
pub const SWEEPS: usize = 5000;
/// The iteration ends when a sweep moves the solution less than this (normalised units) and
/// no row is violated by more than it.
pub const TOLERANCE: f64 = 1e-10;

/// One barrier row, `g . u >= bound` in normalised joint velocities u = q' / velocity_bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// The clearance's rate of change per unit of each normalised joint velocity, m/s.
    pub g: [f64; JOINTS],
    /// The least rate it may have, m/s.
    pub bound: f64,
    /// The capsule's clearance now, metres.
    pub clearance: f64,
}

/// The gradient of capsule `k`'s clearance to a sphere at `centre` with respect to the joint
/// angles, m/rad: -n . J(p) with p the axis point nearest the centre (the nearest point moves
/// along the axis too, but to first order that does not change the distance).
pub fn clearance_gradient(
    frames: &Frames,
    capsule: &Capsule,
    k: usize,
    centre: &Vector3<f64>,
    radius: f64,
) -> (f64, [f64; JOINTS]) {
    let (d, g, _) = clearance_and_normal(frames, capsule, k, centre, radius);
    (d, g)
}

/// [`clearance_gradient`], and the unit vector n from the capsule toward the centre.
fn clearance_and_normal(
    frames: &Frames,
    capsule: &Capsule,
    k: usize,
    centre: &Vector3<f64>,
    radius: f64,
) -> (f64, [f64; JOINTS], Vector3<f64>) {
    let (d, p) = capsule_sphere(capsule, centre, radius);
    let out = centre - p;
    let n = if out.norm() > 1e-12 { out.normalize() } else { Vector3::z() };
    let jac = frames.point_jacobian(CAPSULE_JOINTS[k], &p);
    (d, std::array::from_fn(|j| -n.dot(&jac[j])), n)
}

/// How fast an obstacle moving at `vel` (its speed bounded by `speed`) may close on a point
/// whose outward direction toward it is `n`, when its velocity may change by `turn` within a
/// step: the least n . c' over every c' with |c' - vel| <= turn and |c'| <= speed is
/// max(n . vel - turn, -speed), so the approach is min(turn - n . vel, speed). A turn of twice
/// the speed or more is the worst case: any way, at full speed.
pub fn approach(n: &Vector3<f64>, vel: &Vector3<f64>, speed: f64, turn: f64) -> f64 {
    (turn - n.dot(vel)).min(speed)
}

/// The clearance kept from an obstacle moving at `vel` toward a capsule whose outward
/// direction is `n`: `margin` when it comes straight at it at full speed, `passing_fraction`
/// of it when it does not come closer (passes by, stands, or moves away), in proportion
/// between.
pub fn margin(cfg: &SafetyConfig, n: &Vector3<f64>, vel: &Vector3<f64>, speed: f64) -> f64 {
    let closing = if speed > 0.0 { (-n.dot(vel) / speed).clamp(0.0, 1.0) } else { 0.0 };
    let passing = cfg.margin * cfg.passing_fraction;
    passing + (cfg.margin - passing) * closing
}

/// Capsule `k`'s height above the floor (its surface's lowest point) and the gradient of it
/// with respect to the joint angles, m/rad: z . J(p) at its lower end p.
pub fn floor_gradient(frames: &Frames, capsule: &Capsule, k: usize) -> (f64, [f64; JOINTS]) {
    let low = if capsule.a.z <= capsule.b.z { capsule.a } else { capsule.b };
    let jac = frames.point_jacobian(CAPSULE_JOINTS[k], &low);
    (capsule_floor(capsule), std::array::from_fn(|j| jac[j].z))
}

/// The normalised velocities the arm can have at the end of the next step: the bound, what
/// its acceleration limit reaches from its velocity now, and no faster toward a joint limit
/// than reaches it within the step (the actuator stops a joint there).
pub fn reachable(env: &ComauEnv) -> ([f64; JOINTS], [f64; JOINTS]) {
    let e = &env.scene().env;
    let (q, qd) = (env.q(), env.qd());
    let (q_lo, q_hi) = (robot::min_limits(), robot::max_limits());
    let lo = std::array::from_fn(|i| {
        let b = e.velocity_bound[i];
        let to_limit = ((q_lo[i] - q[i]) / e.dt / b).min(0.0);
        let v = ((qd[i] - e.accel_max[i] * e.dt) / b).max(-1.0).max(to_limit);
        v.min(1.0)
    });
    let hi = std::array::from_fn(|i| {
        let b = e.velocity_bound[i];
        let to_limit = ((q_hi[i] - q[i]) / e.dt / b).max(0.0);
        let v = ((qd[i] + e.accel_max[i] * e.dt) / b).min(1.0).min(to_limit);
        v.max(lo[i])
    });
    (lo, hi)
}

/// The barrier rows of `env`'s state (obstacle, then floor); the obstacle's speed bound
/// assumed is its configured one, or its speed now where that is more, and its velocity may
/// change by `safety.turn` from what it was over the last step ([`approach`]).
pub fn rows(env: &ComauEnv, cfg: &SafetyConfig) -> [Row; ROWS] {
    let scene = env.scene();
    let (centre, vel) = env.obstacle_state();
    let speed = scene.obstacle.speed.max(vel.norm());
    let bound = &scene.env.velocity_bound;
    std::array::from_fn(|r| {
        let k = FIRST_FLOOR_CAPSULE + r % MOVING;
        let capsule = &env.capsules()[k];
        let (d, grad, approach, margin) = if r < MOVING {
            let (d, g, n) =
                clearance_and_normal(env.frames(), capsule, k, &centre, scene.obstacle.radius);
            (d, g, approach(&n, &vel, speed, cfg.turn), margin(cfg, &n, &vel, speed))
        } else {
            let (d, g) = floor_gradient(env.frames(), capsule, k);
            (d, g, 0.0, cfg.floor_margin)
        };
        let g = std::array::from_fn(|j| grad[j] * bound[j]);
        Row { g, bound: approach - cfg.rate * (d - margin), clearance: d }
    })
}

/// The command `action` (normalised, as [`ComauEnv::step`] takes it) filtered for `env`'s
/// state: `action` itself where it satisfies every row, else the nearest command that does,
/// inside what the actuators reach in one step.
pub fn filter(env: &ComauEnv, cfg: &SafetyConfig, action: &[f64; JOINTS]) -> [f64; JOINTS] {
    if !env.scene().obstacle.enabled {
        return *action;
    }
    let (lo, hi) = reachable(env);
    let applied = colav_env::as_applied(action);
    let nominal: [f64; JOINTS] = std::array::from_fn(|i| applied[i].clamp(lo[i], hi[i]));
    let mut rows = rows(env, cfg);
    if rows.iter().all(|r| dot(&r.g, &nominal) >= r.bound) {
        return *action;
    }
    for r in &mut rows {
        r.bound = r.bound.min(attainable(&r.g, &lo, &hi));
    }
    project(&nominal, &rows, &lo, &hi)
}

/// What a row asks where the box cannot give it: a little less than the most the box gives
/// (strictly inside, so that the rows together stay feasible more often).
fn attainable(g: &[f64; JOINTS], lo: &[f64; JOINTS], hi: &[f64; JOINTS]) -> f64 {
    let best: f64 = (0..JOINTS).map(|j| (g[j] * lo[j]).max(g[j] * hi[j])).sum();
    best - 0.05 * best.abs()
}

/// Dykstra's projection of `x0` onto the intersection of the rows' half-spaces and the box:
/// the nearest point of it where they intersect; it always ends inside the box.
pub fn project(
    x0: &[f64; JOINTS],
    rows: &[Row; ROWS],
    lo: &[f64; JOINTS],
    hi: &[f64; JOINTS],
) -> [f64; JOINTS] {
    let mut x = *x0;
    let mut incr = [[0.0; JOINTS]; ROWS + 1];
    for _ in 0..SWEEPS {
        let start = x;
        for (r, row) in rows.iter().enumerate() {
            let y: [f64; JOINTS] = std::array::from_fn(|j| x[j] + incr[r][j]);
            x = onto_half_space(&y, row);
            incr[r] = std::array::from_fn(|j| y[j] - x[j]);
        }
        let y: [f64; JOINTS] = std::array::from_fn(|j| x[j] + incr[ROWS][j]);
        x = std::array::from_fn(|j| y[j].clamp(lo[j], hi[j]));
        incr[ROWS] = std::array::from_fn(|j| y[j] - x[j]);
        let moved: f64 = (0..JOINTS).map(|j| (x[j] - start[j]).powi(2)).sum();
        // Dykstra's iterate can stand still for a sweep while its increments still change:
        // it has converged only where it is also feasible.
        let feasible = rows.iter().all(|r| dot(&r.g, &x) >= r.bound - TOLERANCE);
        if moved < TOLERANCE * TOLERANCE && feasible {
            break;
        }
    }
    x
}

fn onto_half_space(y: &[f64; JOINTS], row: &Row) -> [f64; JOINTS] {
    let gg = dot(&row.g, &row.g);
    let gap = row.bound - dot(&row.g, y);
    if gap <= 0.0 || gg < 1e-18 {
        return *y;
    }
    std::array::from_fn(|j| y[j] + row.g[j] * (gap / gg))
}

fn dot(a: &[f64; JOINTS], b: &[f64; JOINTS]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
