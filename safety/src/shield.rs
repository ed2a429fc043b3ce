//! The reachability shield (docs/design.md §3.2), the last stage before the arm: a command goes
//! through only where, from the state it leads to, the arm can brake to rest without touching
//! any place the obstacle can have reached by then; otherwise the arm brakes.
//!
//! The obstacle was sensed at `centre`, `age` seconds before the decision, within `error` of
//! where it was, and moves at most `speed`. At time τ after the decision its centre lies in
//! the ball around `centre` of radius `error + speed (age + τ)`, so its surface cannot touch a
//! point further than ρ(τ) = radius + error + speed (age + τ) from `centre`.
//!
//! The trajectory checked is the simulator's own: one control step of the command through the
//! actuator model ([`colav_env::actuate`], `substeps` sub-steps of h = dt / substeps), then the
//! command 0, under which every joint decelerates at its `accel_max` to rest, sub-step by
//! sub-step until every joint is at rest. Between two sub-steps the arm moves on the straight
//! line in joint space from q_a to q_b (a real arm's interpolation; the simulator knows only the
//! ends). Every axis point of capsule k then moves at most L_k(Δq) = Σ_j R_kj |Δq_j| from its
//! place at either end ([`lipschitz`]: rotating about joint j's axis by δ moves a point at most
//! δ times its distance from the axis, and R_kj bounds that distance for every pose), so on the
//! whole segment the distance from capsule k's surface to `centre` is at least
//!
//!   (d_k(q_a) + d_k(q_b) - L_k(q_b - q_a)) / 2,
//!
//! the larger of the two ends' bounds d - L s and d - L (1 - s) at their worst s. The segment is
//! verified when that exceeds ρ(τ_b), the reachable radius at its end (ρ grows with τ), for every
//! capsule, the column's included, and when the moving capsules' heights above the floor bound
//! the same way stay above 0. Segments in which the arm does not move need no check: contact
//! with an arm at rest is what the shield allows. The check is conservative in continuous time.
//!
//! Invariant (by induction, design.md §3.2): every state the arm is in has a verified braking
//! trajectory. At rest it has (nothing moves). If the command's trajectory is verified, the
//! arm takes it and its end state's braking is part of what was verified; if not, the arm
//! brakes — it plays the braking verified at the step before, which the command 0 continues
//! exactly, and the reachable sets it was verified against only grow from that sensing on.

use colav_config::{Scene, ShieldMode};
use colav_env::geometry::{capsule_floor, capsule_sphere};
use colav_env::robot::{
    self, CAPSULE_JOINTS, CAPSULES, COMAU_SMART3_S2, Capsule, FIRST_FLOOR_CAPSULE, Frames, JOINTS,
};
use colav_env::{CONTACT_TOLERANCE, actuate_joint};
use nalgebra::Vector3;
use std::sync::LazyLock;

/// The arm's actuators, as the simulator models them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuators {
    /// Control step, seconds.
    pub dt: f64,
    /// Sub-steps per control step.
    pub substeps: u32,
    /// Joint acceleration limits, rad/s^2: the braking deceleration too.
    pub accel_max: [f64; JOINTS],
    /// Joint velocity bounds, rad/s: a normalised command of 1 is this.
    pub velocity_bound: [f64; JOINTS],
    /// Lower joint limits, radians.
    pub lo: [f64; JOINTS],
    /// Upper joint limits, radians.
    pub hi: [f64; JOINTS],
}

impl Actuators {
    /// The actuators of `scene`'s arm.
    pub fn of(scene: &Scene) -> Self {
        let e = &scene.env;
        Self {
            dt: e.dt,
            substeps: e.substeps,
            accel_max: e.accel_max,
            velocity_bound: e.velocity_bound,
            lo: robot::min_limits(),
            hi: robot::max_limits(),
        }
    }

    fn h(&self) -> f64 {
        self.dt / self.substeps as f64
    }

    /// Seconds the arm needs to brake to rest from joint velocities `qd`.
    pub fn stopping_time(&self, qd: &[f64; JOINTS]) -> f64 {
        colav_env::separation::stopping_time(&self.accel_max, qd)
    }
}

/// What the shield knows of the obstacle: where it was sensed, how long ago, and its bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// The sensed centre, metres.
    pub centre: Vector3<f64>,
    /// Seconds from the sensing to the decision.
    pub age: f64,
    /// Its speed bound, m/s.
    pub speed: f64,
    /// Its radius, metres.
    pub radius: f64,
    /// How far the sensed centre may be from the true one, metres.
    pub error: f64,
}

impl Sensed {
    /// The radius around `centre` the obstacle's surface can reach by `tau` seconds after the
    /// decision.
    pub fn reach(&self, tau: f64) -> f64 {
        self.radius + self.error + self.speed * (self.age + tau)
    }
}

/// The shield's word on a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// The smallest margin of the command's trajectory over the reachable set (and over the
    /// floor), metres; infinite where the arm does not move.
    pub margin: f64,
    /// A joint would have to stop at its limit, harder than `accel_max`.
    pub hits_limit: bool,
}

impl Verdict {
    /// The command's trajectory is verified.
    pub fn safe(&self) -> bool {
        self.margin > CONTACT_TOLERANCE && !self.hits_limit
    }
}

/// The sub-steps at most a checked trajectory has beyond the command's step: braking from any
/// speed the bounds allow is far shorter (1 rad/s at 8 rad/s^2 is 25 sub-steps of 5 ms).
const MAX_BRAKING_SUBSTEPS: u32 = 100_000;

/// The shield's verdict on joint velocities `cmd` (rad/s) from joint state (`q`, `qd`): one
/// control step of it, then braking to rest, against `obstacle`'s reachable set.
pub fn verify(
    act: &Actuators,
    obstacle: &Sensed,
    q: &[f64; JOINTS],
    qd: &[f64; JOINTS],
    cmd: &[f64; JOINTS],
) -> Verdict {
    trajectory(act, obstacle, Sample::at(q, &obstacle.centre), qd, cmd, 1, f64::NEG_INFINITY)
}

/// [`verify`]'s trajectory from `start`'s pose, its margin bounded over segments of
/// `stride` sub-steps (each joint moved by the sum of its sub-steps' moves, which bounds its
/// path; the reachable radius at the segment's end), stopping at the first segment whose margin
/// is at most `enough_below`.
fn trajectory(
    act: &Actuators,
    obstacle: &Sensed,
    start: Sample,
    qd: &[f64; JOINTS],
    cmd: &[f64; JOINTS],
    stride: u32,
    enough_below: f64,
) -> Verdict {
    let h = act.h();
    let (mut q, mut qd, mut prev) = (start.q, *qd, start);
    let mut verdict = Verdict { margin: f64::INFINITY, hits_limit: false };
    let (mut moved, mut pending) = ([0.0; JOINTS], 0);
    for step in 1..=act.substeps + MAX_BRAKING_SUBSTEPS {
        let braking = step > act.substeps;
        let before = q;
        for i in 0..JOINTS {
            let c = if braking { 0.0 } else { cmd[i] };
            let (lo, hi) = (act.lo[i], act.hi[i]);
            verdict.hits_limit |=
                actuate_joint(&mut q[i], &mut qd[i], c, act.accel_max[i], lo, hi, h);
            moved[i] += (q[i] - before[i]).abs();
        }
        let at_rest = braking && qd.iter().all(|v| *v == 0.0);
        if q != before || pending > 0 {
            pending += 1;
        }
        if pending > 0 && (pending == stride || at_rest || step == act.substeps) {
            let next = Sample::at(&q, &obstacle.centre);
            let reach = obstacle.reach(step as f64 * h);
            verdict.margin = verdict.margin.min(segment_margin(&prev, &next, &moved, reach));
            (prev, moved, pending) = (next, [0.0; JOINTS], 0);
            if verdict.margin <= enough_below {
                return verdict;
            }
        }
        if at_rest {
            return verdict;
        }
    }
    // Never at rest within the bound: not verified.
    Verdict { margin: f64::NEG_INFINITY, ..verdict }
}

/// Whether braking now from joint state (`q`, `qd`) is verified ([`verify`] of the command 0),
/// decided first by a bound that needs no simulation: braking joint j from `qd_j` at
/// `accel_max_j` turns it `qd_j^2 / (2 accel_max_j)`, so no point of capsule k travels further
/// than Σ_j R_kj of that ([`LIPSCHITZ`]) before the arm is at rest, at the stopping time T at
/// the latest; a capsule further than that travel from ρ(T) and from the floor stays clear.
/// Only where the bound does not settle it is the braking simulated, its margin bounded over
/// segments of [`BRAKING_STRIDE`] sub-steps: a coarser bound than [`verify`]'s, never above
/// it (the surface's distance is 1-Lipschitz along the path, and ρ only grows), so what this
/// verifies, [`verify`] verifies too.
pub fn braking_verified(
    act: &Actuators,
    obstacle: &Sensed,
    q: &[f64; JOINTS],
    qd: &[f64; JOINTS],
) -> bool {
    let at = Sample::at(q, &obstacle.centre);
    if braking_bound_clears(act, obstacle, &at, qd) {
        return true;
    }
    let zero = [0.0; JOINTS];
    trajectory(act, obstacle, at, qd, &zero, BRAKING_STRIDE, CONTACT_TOLERANCE).safe()
}

/// Sub-steps per segment where [`braking_verified`] simulates the braking: coarser than the
/// shield's own check of a command (so more conservative), and as sound.
const BRAKING_STRIDE: u32 = 5;

/// The bound of [`braking_verified`] for the arm at `at` moving at `qd`: every capsule further
/// from ρ(T) and from the floor than its points can travel while the arm brakes.
fn braking_bound_clears(
    act: &Actuators,
    obstacle: &Sensed,
    at: &Sample,
    qd: &[f64; JOINTS],
) -> bool {
    let turn: [f64; JOINTS] = std::array::from_fn(|j| qd[j] * qd[j] / (2.0 * act.accel_max[j]));
    let reach = obstacle.reach(act.stopping_time(qd));
    (0..CAPSULES).all(|k| {
        let travel: f64 = (0..JOINTS).map(|j| LIPSCHITZ[k][j] * turn[j]).sum();
        let floor = k < FIRST_FLOOR_CAPSULE || at.floor[k] - travel > CONTACT_TOLERANCE;
        at.centre[k] - travel - reach > CONTACT_TOLERANCE && floor
    })
}

/// The smallest margin of a joint-space segment between samples `a` and `b` (joints moved by
/// `moved`) over a reachable radius `reach` and over the floor.
fn segment_margin(a: &Sample, b: &Sample, moved: &[f64; JOINTS], reach: f64) -> f64 {
    let mut margin = f64::INFINITY;
    for k in 0..CAPSULES {
        let lip: f64 = (0..JOINTS).map(|j| LIPSCHITZ[k][j] * moved[j]).sum();
        margin = margin.min((a.centre[k] + b.centre[k] - lip) / 2.0 - reach);
        if k >= FIRST_FLOOR_CAPSULE {
            margin = margin.min((a.floor[k] + b.floor[k] - lip) / 2.0);
        }
    }
    margin
}

/// Per capsule at pose `q`: its surface's distance to the sensed centre and height above the
/// floor.
struct Sample {
    q: [f64; JOINTS],
    centre: [f64; CAPSULES],
    floor: [f64; CAPSULES],
}

impl Sample {
    fn at(q: &[f64; JOINTS], centre: &Vector3<f64>) -> Self {
        let caps: [Capsule; CAPSULES] = robot::capsules(&Frames::at(q));
        Self {
            q: *q,
            centre: caps.map(|c| capsule_sphere(&c, centre, 0.0).0),
            floor: caps.map(|c| capsule_floor(&c)),
        }
    }
}

/// R_kj: an upper bound, for every pose, on the distance from joint j's axis to any point of
/// capsule k's axis, metres (0 for the joints that do not move it). A point of the chain beyond
/// frame j is at most the summed lengths of the DH steps between from frame j's origin, which
/// lies on joint j's axis (triangle inequality); a point of a segment is no further than the
/// further of its ends.
static LIPSCHITZ: LazyLock<[[f64; JOINTS]; CAPSULES]> = LazyLock::new(lipschitz);

fn lipschitz() -> [[f64; JOINTS]; CAPSULES] {
    let step = |i: usize| COMAU_SMART3_S2[i].a.hypot(COMAU_SMART3_S2[i].d);
    // From frame j's origin to the end of `steps` whole DH steps, plus `extra` beyond.
    let bound = |j: usize, (steps, extra): (usize, f64)| extra + (j..steps).map(step).sum::<f64>();
    // Each capsule's ends as (whole DH steps from the base, offset beyond): the column and
    // the shoulder's base on the base's axis, the elbow's corner d3 beyond o_2.
    let (d1, d3) = (COMAU_SMART3_S2[0].d, COMAU_SMART3_S2[2].d.abs());
    let ends: [[(usize, f64); 2]; CAPSULES] = [
        [(0, 0.0), (0, d1)],
        [(0, d1), (1, 0.0)],
        [(1, 0.0), (2, 0.0)],
        [(2, 0.0), (2, d3)],
        [(2, d3), (3, 0.0)],
        [(3, 0.0), (4, 0.0)],
        [(5, 0.0), (6, 0.0)],
    ];
    std::array::from_fn(|k| {
        std::array::from_fn(|j| {
            if j < CAPSULE_JOINTS[k] { bound(j, ends[k][0]).max(bound(j, ends[k][1])) } else { 0.0 }
        })
    })
}

/// The shield on a normalised command `cmd` (as the arm applies it) from joint state (`q`,
/// `qd`): each joint first capped where it would otherwise have to stop at its limit, then the
/// command if its trajectory is verified; else, with `evade` (in `verified` mode: plain
/// separation monitoring only stops), the first of the [`retreats`] (capped the same way) whose
/// trajectory is verified; else braking (the command 0). Any verified command keeps the
/// invariant: an evasion only lets the arm flee where braking would have been safe too. The
/// retreats are computed only where the command fails.
pub fn shield(
    act: &Actuators,
    obstacle: &Sensed,
    mode: ShieldMode,
    q: &[f64; JOINTS],
    qd: &[f64; JOINTS],
    cmd: &[f64; JOINTS],
    evade: bool,
) -> Shielded {
    let (capped, verdict) = judge(act, obstacle, mode, q, qd, cmd);
    if verdict.safe() {
        let outcome = if capped != *cmd { Outcome::Limits } else { Outcome::Pass };
        return Shielded { command: capped, outcome, margin: verdict.margin };
    }
    if evade && mode == ShieldMode::Verified {
        for e in &retreats(act, q, obstacle) {
            let (command, v) = judge(act, obstacle, mode, q, qd, e);
            if v.safe() {
                return Shielded { command, outcome: Outcome::Evade, margin: v.margin };
            }
        }
    }
    Shielded { command: [0.0; JOINTS], outcome: Outcome::Brake, margin: verdict.margin }
}

/// `cmd` capped for the joint limits, and the verdict on it.
fn judge(
    act: &Actuators,
    obstacle: &Sensed,
    mode: ShieldMode,
    q: &[f64; JOINTS],
    qd: &[f64; JOINTS],
    cmd: &[f64; JOINTS],
) -> ([f64; JOINTS], Verdict) {
    let capped = within_limits(act, q, qd, cmd);
    let rad: [f64; JOINTS] = std::array::from_fn(|i| capped[i] * act.velocity_bound[i]);
    let verdict = match mode {
        ShieldMode::Verified => verify(act, obstacle, q, qd, &rad),
        ShieldMode::Separation => separation(act, obstacle, q, qd, &rad),
    };
    (capped, verdict)
}

/// The shield's evasions: away from the sensed obstacle along the
/// clearance gradient of the moving capsule nearest it, at full speed and at half (normalised,
/// the largest joint at 1 and 0.5), so that where the command cannot be verified the arm flees
/// rather than stops when fleeing can be verified.
pub fn retreats(act: &Actuators, q: &[f64; JOINTS], obstacle: &Sensed) -> [[f64; JOINTS]; 2] {
    let frames = Frames::at(q);
    let caps = robot::capsules(&frames);
    let (mut best, mut grad) = (f64::INFINITY, [0.0; JOINTS]);
    for (k, c) in caps.iter().enumerate().skip(FIRST_FLOOR_CAPSULE) {
        let (d, g) = crate::filter::clearance_gradient(&frames, c, k, &obstacle.centre, 0.0);
        if d < best {
            (best, grad) = (d, g);
        }
    }
    let u: [f64; JOINTS] = std::array::from_fn(|j| grad[j] * act.velocity_bound[j]);
    let top = u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if top < 1e-12 {
        return [[0.0; JOINTS]; 2];
    }
    [u.map(|x| x / top), u.map(|x| 0.5 * x / top)]
}

/// What the shield did with a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shielded {
    /// The command to send, normalised.
    pub command: [f64; JOINTS],
    /// What became of the command asked.
    pub outcome: Outcome,
    /// The margin of the command's trajectory over the reachable set, metres (see
    /// [`Verdict::margin`]; in separation mode, over S_p).
    pub margin: f64,
}

/// What became of a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Verified: sent as asked.
    Pass,
    /// Verified once a joint was capped so that it can brake before its limit.
    Limits,
    /// Not verified; an evasion was, and is sent instead.
    Evade,
    /// Not verified: the arm brakes.
    Brake,
}

/// `cmd` with each joint capped, toward the command 0, so that one control step of it and
/// braking stop that joint inside its limits at `accel_max` (the joints move independently,
/// and how far one goes grows with its command: bisection finds the largest share that does).
pub fn within_limits(
    act: &Actuators,
    q: &[f64; JOINTS],
    qd: &[f64; JOINTS],
    cmd: &[f64; JOINTS],
) -> [f64; JOINTS] {
    std::array::from_fn(|i| {
        let c = cmd[i];
        if !joint_hits_limit(act, i, q[i], qd[i], c) {
            return c;
        }
        let (mut ok, mut bad) = (0.0, 1.0);
        for _ in 0..40 {
            let mid = 0.5 * (ok + bad);
            if joint_hits_limit(act, i, q[i], qd[i], c * mid) { bad = mid } else { ok = mid }
        }
        c * ok
    })
}

/// Whether joint `i`, commanded `cmd` (normalised) for a control step and then braked, stops
/// at its limit.
fn joint_hits_limit(act: &Actuators, i: usize, q: f64, qd: f64, cmd: f64) -> bool {
    let (mut q, mut qd, h) = (q, qd, act.h());
    let (a, lo, hi) = (act.accel_max[i], act.lo[i], act.hi[i]);
    let v = cmd * act.velocity_bound[i];
    for step in 1..=act.substeps + MAX_BRAKING_SUBSTEPS {
        let braking = step > act.substeps;
        if braking && qd == 0.0 {
            return false;
        }
        if actuate_joint(&mut q, &mut qd, if braking { 0.0 } else { v }, a, lo, hi, h) {
            return true;
        }
    }
    true
}

/// The arm's separation from the sensed obstacle's surface, metres.
pub fn separation_now(q: &[f64; JOINTS], obstacle: &Sensed) -> f64 {
    let s = Sample::at(q, &obstacle.centre);
    s.centre.iter().fold(f64::INFINITY, |m, d| m.min(*d)) - obstacle.radius
}

/// Plain speed and separation monitoring: the margin of the separation from the sensed
/// obstacle now over S_p ([`colav_env::separation`]: the reaction time T_r is the sensing's
/// true age and the control step over which `cmd` is sent before the next decision can brake),
/// for the faster of the arm's speed now and the speed `cmd` (rad/s) takes it to within the
/// step (the standard's v_r is the robot's speed during the reaction); the arm moves on while
/// the margin is positive and brakes otherwise.
fn separation(
    act: &Actuators,
    obstacle: &Sensed,
    q: &[f64; JOINTS],
    qd: &[f64; JOINTS],
    cmd: &[f64; JOINTS],
) -> Verdict {
    let (mut q1, mut qd1, h) = (*q, *qd, act.h());
    for _ in 0..act.substeps {
        colav_env::actuate(&mut q1, &mut qd1, cmd, &act.accel_max, &act.lo, &act.hi, h);
    }
    let fastest = |q: &[f64; JOINTS], qd: &[f64; JOINTS]| {
        colav_env::separation::fastest_point(&Frames::at(q), qd)
    };
    let v_r = fastest(q, qd).max(fastest(&q1, &qd1));
    let t_s = act.stopping_time(qd).max(act.stopping_time(&qd1));
    let t_r = obstacle.age + act.dt;
    let sp = colav_env::separation::s_p(obstacle.speed, t_r, t_s, v_r, obstacle.error);
    Verdict { margin: separation_now(q, obstacle) - sp, hits_limit: false }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_braking_bound_clears_only_what_the_simulated_braking_verifies() {
        use rand::{RngExt, SeedableRng};
        let act = Actuators::of(&colav_config::Config::default().scene());
        let mut rng = colav_env::SimRng::seed_from_u64(11);
        let (mut cleared, mut both) = (0, 0);
        for _ in 0..4000 {
            let q: [f64; JOINTS] = std::array::from_fn(|i| {
                let (lo, hi) = (act.lo[i], act.hi[i]);
                rng.random_range(lo + 0.3 * (hi - lo)..hi - 0.3 * (hi - lo))
            });
            let qd: [f64; JOINTS] =
                std::array::from_fn(|i| act.velocity_bound[i] * rng.random_range(-1.0..1.0));
            let tip = Frames::at(&q).tip();
            let off = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), 0.0);
            let speed = rng.random_range(0.25..2.5);
            let obstacle = Sensed { centre: tip + off, age: 0.05, speed, radius: 0.1, error: 0.0 };
            let verified = verify(&act, &obstacle, &q, &qd, &[0.0; JOINTS]).safe();
            if braking_bound_clears(&act, &obstacle, &Sample::at(&q, &obstacle.centre), &qd) {
                cleared += 1;
                both += usize::from(verified);
            }
            if braking_verified(&act, &obstacle, &q, &qd) {
                assert!(verified, "the strided braking verified what verify rejects");
            }
        }
        assert_eq!(cleared, both, "the bound cleared a braking the simulation rejects");
        assert!(cleared > 400, "the bound should settle many states: {cleared}");
    }

    #[test]
    fn the_lipschitz_bounds_cover_every_joints_reach() {
        // The tool tip from joint 1's axis: at most the whole chain's length.
        let chain: f64 = COMAU_SMART3_S2.iter().map(|j| j.a.hypot(j.d)).sum();
        assert!(LIPSCHITZ[6][0] <= chain + 1e-12 && LIPSCHITZ[6][0] > 1.5);
        // Joints beyond a capsule's do not move it; the column moves with none.
        assert_eq!(LIPSCHITZ[0], [0.0; JOINTS]);
        assert!(LIPSCHITZ[2][2..].iter().all(|r| *r == 0.0));
        assert!(LIPSCHITZ[2][1] >= 0.65, "the upper arm is 0.65 m from joint 2's axis");
    }
}
