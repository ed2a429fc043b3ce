//! Two classic controllers that see the true state of the environment, so that a learned
//! policy has honest baselines (docs/design.md §7).
//!
//! - [`StraightReacher`]: resolved-rate control of the tip toward the target through the
//!   tip's Jacobian, damped least squares, blind to the obstacle.
//! - [`PotentialField`]: the same attraction plus, after Khatib (1986), a repulsive velocity
//!   on the point of each link closest to the obstacle, mapped to the joints through that
//!   point's Jacobian.
//!
//! Both act on an [`ArmState`], the one the state vector encodes
//! ([`ArmState::from_observation`]): the baselines see what an agent sees, and a caller that
//! holds only observations (the Python package) gets exactly the actions `colav baseline`
//! takes. Decoding rounds by a few ulps, and that is not nothing: the closed loop of the
//! potential field amplifies 1e-16 to millimetres in some episodes ([`ArmState::of`], the
//! simulator's exact state, and the decoded one end up to 2.4 mm apart in 2 of 100 episodes of
//! setting iv), so one path is used everywhere.

use colav_config::{ControllersConfig, Scene};
use colav_env::geometry::capsule_sphere;
use colav_env::robot::{
    CAPSULE_JOINTS, CAPSULES, Capsule, FIRST_FLOOR_CAPSULE, Frames, JOINTS, capsules,
};
use colav_env::{ACT_DIM, ComauEnv, OBS_DIM};
use nalgebra::{Matrix3, Vector3};

/// What the controllers see: the arm's pose, the target and the obstacle.
#[derive(Debug, Clone)]
pub struct ArmState {
    /// The frames of the pose.
    pub frames: Frames,
    /// The arm's capsules in that pose.
    pub capsules: [Capsule; CAPSULES],
    /// The target, metres.
    pub target: Vector3<f64>,
    /// The obstacle's centre and radius; `None` without obstacle.
    pub obstacle: Option<(Vector3<f64>, f64)>,
    /// Each joint's velocity bound (what action 1 commands), rad/s.
    pub velocity_bound: [f64; JOINTS],
    /// The controllers' gains the scene configures.
    pub gains: ControllersConfig,
}

impl ArmState {
    /// The state `env`'s observation encodes (what [`Controller::act`] acts on).
    pub fn observed(env: &ComauEnv) -> Self {
        Self::from_observation(env.scene(), &env.observation())
    }

    /// The simulator's exact state.
    pub fn of(env: &ComauEnv) -> Self {
        let scene = env.scene();
        let obstacle =
            scene.obstacle.enabled.then(|| (env.obstacle_state().0, scene.obstacle.radius));
        Self {
            frames: *env.frames(),
            capsules: *env.capsules(),
            target: env.target(),
            obstacle,
            velocity_bound: scene.env.velocity_bound,
            gains: scene.controllers,
        }
    }

    /// The state that observation `s` of `scene` encodes (equal to the simulator's to a few
    /// ulps, so actions agree to about 1e-15).
    pub fn from_observation(scene: &Scene, s: &[f64; OBS_DIM]) -> Self {
        let d = ComauEnv::decode_observation(scene, s);
        let frames = Frames::at(&d.q);
        Self {
            capsules: capsules(&frames),
            frames,
            target: d.target,
            obstacle: d.obstacle.map(|c| (c, scene.obstacle.radius)),
            velocity_bound: scene.env.velocity_bound,
            gains: scene.controllers,
        }
    }
}

/// Which baseline controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Controller {
    /// Reaches straight for the target, ignoring the obstacle.
    Straight,
    /// Attractive to the target, repulsive from the obstacle.
    PotentialField,
}

impl std::str::FromStr for Controller {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "straight" => Ok(Self::Straight),
            "apf" | "potential-field" => Ok(Self::PotentialField),
            other => Err(format!("unknown controller `{other}`: expected straight or apf")),
        }
    }
}

impl Controller {
    /// The action of this controller with the gains of `env`'s scene, on the state `env` shows.
    pub fn act(self, env: &ComauEnv) -> [f64; ACT_DIM] {
        self.act_on(&ArmState::observed(env))
    }

    /// The same, on a state that need not be a simulator's, with its gains.
    pub fn act_on(self, s: &ArmState) -> [f64; ACT_DIM] {
        match self {
            Self::Straight => StraightReacher::new(&s.gains).act(s),
            Self::PotentialField => PotentialField::new(&s.gains).act(s),
        }
    }

    /// Name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Straight => "straight",
            Self::PotentialField => "apf",
        }
    }
}

/// Resolved-rate reacher: v_tip = k (p_t - p_e) capped in speed, qdot = J^T (J J^T + l^2 I)^-1 v.
#[derive(Debug, Clone, Copy)]
pub struct StraightReacher {
    /// Proportional gain on the tip-target error, 1/s.
    pub gain: f64,
    /// Cap on the commanded tip speed, m/s.
    pub max_tip_speed: f64,
    /// Damping of the least-squares inverse, metres.
    pub damping: f64,
}

impl Default for StraightReacher {
    fn default() -> Self {
        Self::new(&ControllersConfig::default())
    }
}

impl StraightReacher {
    /// The reacher with the configured gains.
    pub fn new(k: &ControllersConfig) -> Self {
        Self { gain: k.straight_gain, max_tip_speed: k.max_tip_speed, damping: k.damping }
    }

    /// Joint velocities (rad/s) that move the tip toward the target.
    pub fn joint_velocities(&self, s: &ArmState) -> [f64; JOINTS] {
        let f = &s.frames;
        let tip = f.tip();
        let mut v = (s.target - tip) * self.gain;
        let speed = v.norm();
        if speed > self.max_tip_speed {
            v *= self.max_tip_speed / speed;
        }
        let jac = f.point_jacobian(JOINTS, &tip);
        damped_least_squares(&jac, &v, self.damping)
    }

    /// The normalised action.
    pub fn act(&self, s: &ArmState) -> [f64; ACT_DIM] {
        normalise(&self.joint_velocities(s), &s.velocity_bound)
    }
}

/// Potential field: the reacher's joint velocities plus, for every link whose clearance is
/// below `influence`, J_c^T of a repulsive velocity eta (1/d - 1/rho0) / d^2 pushing the link's
/// closest point away from the obstacle.
#[derive(Debug, Clone, Copy)]
pub struct PotentialField {
    /// The attractive part.
    pub attract: StraightReacher,
    /// Strength of the repulsion.
    pub eta: f64,
    /// Clearance beyond which the obstacle is ignored (rho0), metres.
    pub influence: f64,
    /// Clearances below this are treated as this, so the repulsion stays finite, metres.
    pub min_clearance: f64,
}

impl Default for PotentialField {
    fn default() -> Self {
        Self::new(&ControllersConfig::default())
    }
}

impl PotentialField {
    /// The field with the configured gains.
    pub fn new(k: &ControllersConfig) -> Self {
        Self {
            attract: StraightReacher { gain: k.apf_gain, ..StraightReacher::new(k) },
            eta: k.apf_eta,
            influence: k.apf_influence,
            min_clearance: k.apf_min_clearance,
        }
    }

    /// Joint velocities (rad/s).
    pub fn joint_velocities(&self, s: &ArmState) -> [f64; JOINTS] {
        let mut qd = self.attract.joint_velocities(s);
        if let Some((centre, radius)) = s.obstacle {
            let push = self.repulsion(&s.frames, &s.capsules, &centre, radius);
            for j in 0..JOINTS {
                qd[j] += push[j];
            }
        }
        qd
    }

    /// The repulsive joint velocities from a sphere at `centre` of radius `radius`.
    pub fn repulsion(
        &self,
        f: &Frames,
        caps: &[Capsule; CAPSULES],
        centre: &Vector3<f64>,
        radius: f64,
    ) -> [f64; JOINTS] {
        let mut qd = [0.0; JOINTS];
        for k in FIRST_FLOOR_CAPSULE..CAPSULES {
            let (d, axis_point) = capsule_sphere(&caps[k], centre, radius);
            let away = axis_point - centre;
            let n = away.norm();
            if d >= self.influence || n < 1e-12 {
                continue;
            }
            let dir = away / n;
            let surface = axis_point - dir * caps[k].radius;
            let d = d.max(self.min_clearance);
            let push = dir * (self.eta * (1.0 / d - 1.0 / self.influence) / (d * d));
            let jac = f.point_jacobian(CAPSULE_JOINTS[k], &surface);
            for j in 0..JOINTS {
                qd[j] += jac[j].dot(&push);
            }
        }
        qd
    }

    /// The normalised action.
    pub fn act(&self, s: &ArmState) -> [f64; ACT_DIM] {
        normalise(&self.joint_velocities(s), &s.velocity_bound)
    }
}

/// qdot = J^T (J J^T + l^2 I)^-1 v for a 3 x 6 Jacobian given by columns.
pub fn damped_least_squares(
    jac: &[Vector3<f64>; JOINTS],
    v: &Vector3<f64>,
    damping: f64,
) -> [f64; JOINTS] {
    // J J^T summed column by column: owned 3 x 3 values only (no strided views, nalgebra#1616).
    let mut jjt = Matrix3::identity() * (damping * damping);
    for c in jac {
        for r in 0..3 {
            for s in 0..3 {
                jjt[(r, s)] += c[r] * c[s];
            }
        }
    }
    let w = jjt.cholesky().map(|ch| ch.solve(v)).unwrap_or_else(Vector3::zeros);
    std::array::from_fn(|j| jac[j].dot(&w))
}

/// Inverse kinematics by damped least-squares steps from `q`, kept within the joint limits,
/// until the tip is within 0.1 mm of `target` or `iterations` steps are spent; the pose it
/// ends at (the tip may be off the target where that is out of reach from `q`).
pub fn inverse_kinematics(
    q: &[f64; JOINTS],
    target: &Vector3<f64>,
    iterations: u32,
) -> [f64; JOINTS] {
    let (lo, hi) = (colav_env::robot::min_limits(), colav_env::robot::max_limits());
    let mut q = *q;
    for _ in 0..iterations {
        let f = Frames::at(&q);
        let v = target - f.tip();
        if v.norm() < 1e-4 {
            break;
        }
        let dq = damped_least_squares(&f.point_jacobian(JOINTS, &f.tip()), &v, 0.05);
        q = std::array::from_fn(|i| (q[i] + dq[i]).clamp(lo[i], hi[i]));
    }
    q
}

/// Scales joint velocities by the action bounds, shrinking the whole vector (so its direction
/// is kept) when any entry would leave [-1, 1].
pub fn normalise(qd: &[f64; JOINTS], bound: &[f64; JOINTS]) -> [f64; ACT_DIM] {
    let a: [f64; ACT_DIM] = std::array::from_fn(|i| qd[i] / bound[i]);
    let peak = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if peak > 1.0 { a.map(|x| x / peak) } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use colav_config::{Config, Setting};

    #[test]
    fn dls_moves_the_tip_along_the_request() {
        let mut cfg = Config::default();
        cfg.env.setting = Setting::I;
        let env = ComauEnv::new(&cfg.scene()).unwrap();
        let f = env.frames();
        let jac = f.point_jacobian(JOINTS, &f.tip());
        let v = Vector3::new(0.1, -0.2, -0.3);
        let qd = damped_least_squares(&jac, &v, 1e-4);
        let achieved: Vector3<f64> = (0..JOINTS).map(|j| jac[j] * qd[j]).sum();
        assert!((achieved - v).norm() < 1e-5, "{achieved:?}");
    }

    #[test]
    fn inverse_kinematics_puts_the_tip_on_a_reachable_target_within_the_limits() {
        let target = Vector3::new(1.2, -0.3, 1.0);
        let q = inverse_kinematics(&colav_env::robot::HOME, &target, 200);
        assert!((Frames::at(&q).tip() - target).norm() < 1e-3);
        let (lo, hi) = (colav_env::robot::min_limits(), colav_env::robot::max_limits());
        assert!((0..JOINTS).all(|i| lo[i] <= q[i] && q[i] <= hi[i]));
        // Out of reach, it stops where it can, still within the limits.
        let far = inverse_kinematics(&colav_env::robot::HOME, &Vector3::new(5.0, 0.0, 1.0), 200);
        assert!((Frames::at(&far).tip() - Vector3::new(5.0, 0.0, 1.0)).norm() > 2.0);
    }

    #[test]
    fn normalise_keeps_direction() {
        let a = normalise(&[2.0, -1.0, 0.5, 0.0, 0.0, 0.0], &[1.0; 6]);
        assert_eq!(a, [1.0, -0.5, 0.25, 0.0, 0.0, 0.0]);
        let b = normalise(&[0.2, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.5; 6]);
        assert_eq!(b[0], 0.4);
    }

    #[test]
    fn straight_reacher_reaches_without_obstacle() {
        let mut cfg = Config::default();
        cfg.env.setting = Setting::III;
        cfg.obstacle.enabled = false;
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        for ep in 0..10 {
            env.reset(ep);
            for _ in 0..360 {
                let a = Controller::Straight.act(&env);
                env.step(&a);
            }
            assert!(env.last().d_target < 0.05, "episode {ep}: {}", env.last().d_target);
        }
    }

    #[test]
    fn controllers_act_alike_on_the_simulator_and_on_its_observation() {
        for setting in [Setting::IV, Setting::V] {
            let mut cfg = Config::default();
            cfg.env.setting = setting;
            let mut env = ComauEnv::new(&cfg.scene()).unwrap();
            env.reset(7);
            let mut worst = 0.0f64;
            let mut repelled = 0;
            for _ in 0..360 {
                let exact = ArmState::of(&env);
                for c in [Controller::Straight, Controller::PotentialField] {
                    let (a, b) = (c.act_on(&exact), c.act(&env));
                    worst = (0..ACT_DIM).fold(worst, |m, i| m.max((a[i] - b[i]).abs()));
                }
                let apf = Controller::PotentialField.act(&env);
                repelled += usize::from(apf != Controller::Straight.act(&env));
                env.step(&apf);
            }
            assert!(worst < 1e-9, "{setting:?}: actions differ by {worst}");
            assert!(repelled > 0, "{setting:?}: the obstacle never came near");
        }
    }

    #[test]
    fn repulsion_pushes_the_closest_link_away() {
        use colav_env::robot::{HOME, capsules};
        let apf = PotentialField::default();
        let clearance = |q: &[f64; 6], centre: &Vector3<f64>| {
            capsules(&Frames::at(q))
                .iter()
                .map(|c| capsule_sphere(c, centre, 0.1).0)
                .fold(f64::INFINITY, f64::min)
        };
        let mut pushed = 0;
        for (k, t) in [(2usize, 0.5), (4, 0.6), (5, 0.5), (3, 0.5)] {
            let f = Frames::at(&HOME);
            let caps = capsules(&f);
            // An obstacle 5 cm off link k, in front of it or below it.
            let c = &caps[k];
            let u = (c.b - c.a).normalize();
            let side = Vector3::x() - u * u.x;
            let side = if side.norm() > 0.5 { side.normalize() } else { -Vector3::z() };
            let centre = c.a + (c.b - c.a) * t + side * (c.radius + 0.1 + 0.05);
            let before = clearance(&HOME, &centre);
            let qd = apf.repulsion(&f, &caps, &centre, 0.1);
            assert!(qd.iter().any(|v| *v != 0.0), "link {k} is pushed");
            let q: [f64; 6] = std::array::from_fn(|j| HOME[j] + qd[j] * 1e-3);
            let after = clearance(&q, &centre);
            assert!(after > before, "link {k}: clearance {before} -> {after}");
            pushed += 1;
        }
        assert_eq!(pushed, 4);
    }
}
