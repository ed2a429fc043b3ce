//! The COMAU SMART3-S2 reaching task with a moving obstacle (docs/design.md §1–3).
//!
//! [`ComauEnv`] steps the arm by joint target velocities through a bounded-acceleration actuator
//! model, moves the obstacle of the configured setting, and returns the reward with its three
//! components and the step's distances. An episode is a pure function of the configuration, the
//! episode seed and the actions; a step allocates nothing.

pub mod behaviour;
pub mod geometry;
pub mod reward;
pub mod robot;
pub mod scenario;
pub mod separation;

use behaviour::{Scenery, Script};
use colav_config::{Behaviour, ConfigError, FieldError, Scene, StateLayout};
use nalgebra::Vector3;
use rand::SeedableRng;

use geometry::{capsule_floor, capsule_sphere, segment_segment};
use robot::{CAPSULES, Capsule, FIRST_FLOOR_CAPSULE, Frames, JOINTS};
use scenario::{Obstacle, Path};

pub use reward::Reward;

/// The simulator's random number generator: PCG, portable and reproducible across platforms.
pub type SimRng = rand_pcg::Pcg64Mcg;

/// Size of the state vector: q, qdot, tip, target (as its offset from the tip), obstacle centre,
/// obstacle velocity.
pub const OBS_DIM: usize = 24;
/// Names what each entry of the default state (comau-2) means, stored with every model so
/// that a policy is never run on a state it was not trained on. Changed whenever
/// [`ComauEnv::observation`] changes.
pub const STATE_LAYOUT: &str =
    "comau-2: q/pi, qdot/bound, tip, (target - tip)/0.25, obstacle, obstacle velocity/0.5";
/// What the comau-3 state holds (see [`STATE_LAYOUT`]).
pub const STATE_LAYOUT_3: &str = "comau-3: q/pi, qdot/bound, nearness u 0.2/(0.2 + max(d_O, 0)), \
     (target - tip)/0.25, obstacle, obstacle velocity/0.5";

/// What the comau-3t state holds (see [`STATE_LAYOUT`]).
pub const STATE_LAYOUT_3T: &str = "comau-3t: q/pi, qdot/bound, nearness u 0.2/(0.2 + max(d_O, 0)), \
     (target - tip)/0.25, obstacle, time left/episode, min(time left, 6 s)/6 s, obstacle speed/0.5";

/// The description stored with models of a layout.
pub fn state_layout(layout: StateLayout) -> &'static str {
    match layout {
        StateLayout::Comau2 => STATE_LAYOUT,
        StateLayout::Comau3 => STATE_LAYOUT_3,
        StateLayout::Comau3t => STATE_LAYOUT_3T,
    }
}

/// In the comau-3t state, the time left is also given as a fraction of this many seconds, at
/// most 1: a resolution over the last seconds, where a manoeuvre onto the target is timed.
pub const TIME_LEFT_HORIZON: f64 = 6.0;

/// In the comau-3 state, the obstacle's nearness d/(d + d_O) with this d, metres: 1 in
/// contact, 0.5 at 20 cm, a resolution where evading happens.
pub const NEARNESS_SCALE: f64 = 0.2;
/// Size of the action vector: one normalised target velocity per joint.
pub const ACT_DIM: usize = JOINTS;

/// Positions enter the state as (p - POS_CENTRE) / POS_SCALE: the workspace in front of the
/// robot, x in [0, 1.6], z in [0.2, 1.8], maps to about [-1, 1].
pub const POS_CENTRE: [f64; 3] = [0.8, 0.0, 1.0];
/// See [`POS_CENTRE`], metres.
pub const POS_SCALE: f64 = 0.8;
/// The target enters the state as its offset from the tip, (p_t - p_e) / TARGET_OFFSET_SCALE,
/// metres: the same information as p_t, but the quantity the policy must drive to zero, at a
/// resolution where the last centimetres matter (5 cm is 0.2); docs/results/naf-comau.md has
/// what it changed.
pub const TARGET_OFFSET_SCALE: f64 = 0.25;
/// Obstacle velocities enter the state divided by this, m/s (twice the default speed).
pub const OBST_VEL_SCALE: f64 = 0.5;
/// Joint angles enter the state divided by pi; joint velocities by their velocity bound.
pub const ANGLE_SCALE: f64 = std::f64::consts::PI;

/// Surfaces at most this far apart touch, metres. The adversary stops where it touches, and
/// the clearance it leaves there is 0 up to rounding, of either sign (about 1e-16 m): without a
/// tolerance a catch would count as contact or not by its last bit, and a plan that let the
/// adversary rest on the arm would score as clear.
pub const CONTACT_TOLERANCE: f64 = 1e-9;

/// The arm is at rest when no joint is faster than this, rad/s: braking at `accel_max` in
/// sub-steps leaves rounding residues of about 1e-16 rad/s for one more sub-step (1 - 10 x 0.1
/// is not 0 in floating point), under which no joint angle changes at all; a point 2 m from an
/// axis at this speed moves 2 micrometres a second.
pub const STANDSTILL: f64 = 1e-6;

/// Whether an arm whose fastest joint moves at `speed` (rad/s) is at rest.
pub fn at_rest(speed: f64) -> bool {
    speed <= STANDSTILL
}

/// Whether a clearance `d` (metres; negative when overlapping) is contact.
pub fn in_contact(d: f64) -> bool {
    d <= CONTACT_TOLERANCE
}

/// What one step measured, besides the next state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// Total reward.
    pub reward: f64,
    /// Its three terms.
    pub terms: Reward,
    /// Tip-target distance d_T, metres.
    pub d_target: f64,
    /// Minimum distance between the arm's capsules and the obstacle's surface (negative when
    /// overlapping; infinite without obstacle), metres.
    pub d_obstacle: f64,
    /// Minimum height of the moving links' surfaces above the floor, metres.
    pub d_floor: f64,
    /// The arm touches the obstacle or the floor.
    pub collided: bool,
    /// A true terminal (collision with `end_on_collision`): do not bootstrap.
    pub terminal: bool,
    /// The time limit ended the episode: bootstrap as usual.
    pub truncated: bool,
    /// The arm's largest joint speed at the end of the step, rad/s (at rest: [`at_rest`]).
    pub arm_speed: f64,
    /// The normalised command the arm took this step, as it applied it ([`as_applied`]).
    pub command: [f64; ACT_DIM],
    /// Which stage of the safety layer made `command` differ from what was asked.
    pub intervention: Intervention,
    /// The margin of the separation after the step over ISO 10218-2's protective separation
    /// distance S_p for the arm's speed then, metres ([`separation`]; infinite without an
    /// obstacle).
    pub separation_margin: f64,
}

/// Which stage of the safety layer changed a step's command (the last one that did).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum Intervention {
    /// None: the arm took what was asked.
    #[default]
    None = 0,
    /// The safety filter.
    Filter = 1,
    /// The backup's gate.
    Gate = 2,
    /// The shield capped a joint so that it can brake before its limit.
    Limits = 3,
    /// The shield could not verify the command and sent a verified evasion instead.
    Evade = 4,
    /// The shield braked.
    Brake = 5,
}

impl Intervention {
    /// Its number in traces, which hold numbers only: 0 none, 1 filter, 2 gate, 3 limits,
    /// 4 evade, 5 brake.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Intervention::None => "none",
            Intervention::Filter => "filter",
            Intervention::Gate => "gate",
            Intervention::Limits => "limits",
            Intervention::Evade => "evade",
            Intervention::Brake => "brake",
        }
    }
}

impl StepInfo {
    /// The episode is over, for either reason.
    pub fn done(&self) -> bool {
        self.terminal || self.truncated
    }
}

/// Who moves the obstacle. Training and evaluation always use [`Drive::Setting`] (the
/// setting's motion, or the configured `obstacle.behaviour`); the viewer lets a person take
/// over, or picks another behaviour.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Drive {
    /// The setting's own motion (its path, or the adversary in setting v).
    #[default]
    Setting,
    /// This velocity, m/s, cut to the obstacle's configured speed.
    Manual(Vector3<f64>),
    /// This scripted behaviour, whatever the configuration says.
    Behaviour(Behaviour),
}

/// What a state vector says about the world ([`ComauEnv::decode_observation`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decoded {
    /// Joint angles, radians.
    pub q: [f64; JOINTS],
    /// Joint velocities, rad/s.
    pub qd: [f64; JOINTS],
    /// The target, metres.
    pub target: Vector3<f64>,
    /// The obstacle's centre, metres; `None` where the scene has no obstacle.
    pub obstacle: Option<Vector3<f64>>,
    /// The obstacle's velocity, m/s; `None` where the layout holds the time instead (comau-3t).
    pub obstacle_vel: Option<Vector3<f64>>,
}

/// The checks that depend on the robot model: velocity bounds within the joints' speeds,
/// targets within reach, an obstacle path clear of the column.
pub fn check_robot(scene: &Scene) -> Vec<FieldError> {
    let mut errors = Vec::new();
    let max = robot::max_speeds();
    for (i, &v) in scene.env.velocity_bound.iter().enumerate() {
        if v > max[i] {
            errors.push(FieldError {
                field: format!("env.velocity_bound[{i}]"),
                value: format!("{v:?}"),
                allowed: format!(
                    "must not exceed joint {}'s max speed, {:.4} rad/s",
                    i + 1,
                    max[i]
                ),
            });
        }
    }
    errors.extend(scenario::check(scene));
    errors
}

/// A scene's every check: its sections' ranges and the robot's.
pub fn validate(scene: &Scene) -> Result<(), ConfigError> {
    let mut errors = Vec::new();
    scene.check(&mut errors);
    errors.extend(check_robot(scene));
    if errors.is_empty() { Ok(()) } else { Err(ConfigError::Invalid(errors)) }
}

/// The environment: one arm, one target, one obstacle.
#[derive(Debug, Clone)]
pub struct ComauEnv {
    cfg: Scene,
    rng: SimRng,
    lo: [f64; JOINTS],
    hi: [f64; JOINTS],
    q: [f64; JOINTS],
    qd: [f64; JOINTS],
    frames: Frames,
    capsules: [Capsule; CAPSULES],
    target: Vector3<f64>,
    obstacle: Obstacle,
    drive: Drive,
    script: Script,
    seed: u64,
    steps: u32,
    last: StepInfo,
    /// The obstacle's centre at the end of each of the last control steps, the reset's
    /// included (ring indexed by the step count): what a sensor with latency saw.
    history: [Vector3<f64>; HISTORY],
}

/// Obstacle positions kept for the shield's latency: the current one and
/// [`colav_config::MAX_LATENCY_STEPS`] before it.
const HISTORY: usize = colav_config::MAX_LATENCY_STEPS as usize + 1;

impl ComauEnv {
    /// An environment for the scene `cfg` (a configuration's [`colav_config::Config::scene`]),
    /// checked first, reset with episode seed 0.
    pub fn new(cfg: &Scene) -> Result<Self, ConfigError> {
        validate(cfg)?;
        let mut rng = SimRng::seed_from_u64(0);
        let target = scenario::draw_target(cfg, &mut rng);
        let obstacle = Obstacle::reset(cfg, Path::for_target(cfg, &target), &mut rng);
        let frames = Frames::at(&robot::HOME);
        let mut env = Self {
            cfg: cfg.clone(),
            rng,
            lo: robot::min_limits(),
            hi: robot::max_limits(),
            q: robot::HOME,
            qd: [0.0; JOINTS],
            frames,
            capsules: robot::capsules(&frames),
            target,
            obstacle,
            drive: Drive::Setting,
            script: Script::start(Behaviour::Setting, &[], 0),
            seed: 0,
            steps: 0,
            last: StepInfo::default(),
            history: [Vector3::zeros(); HISTORY],
        };
        env.reset(0);
        Ok(env)
    }

    /// Starts an episode from the home pose at rest; the target and the obstacle's motion are
    /// drawn from `seed` alone.
    pub fn reset(&mut self, seed: u64) {
        self.rng = SimRng::seed_from_u64(seed);
        self.q = robot::HOME;
        self.qd = [0.0; JOINTS];
        self.steps = 0;
        self.target = scenario::draw_target(&self.cfg, &mut self.rng);
        self.obstacle =
            Obstacle::reset(&self.cfg, Path::for_target(&self.cfg, &self.target), &mut self.rng);
        self.seed = seed;
        self.start_script();
        let start = self.script.start_position(&self.cfg, self.obstacle.pos, self.target);
        self.obstacle.pos = start;
        // Before the episode the obstacle stood where it starts: nothing older is known, and
        // its start is within speed x age of wherever it was.
        self.history = [start; HISTORY];
        self.update_geometry();
        self.last = self.measure(&[0.0; ACT_DIM]);
    }

    /// The behaviour that moves the obstacle under the current drive: the viewer's choice, or
    /// the configuration's.
    fn behaviour(&self) -> Behaviour {
        match self.drive {
            Drive::Behaviour(b) => b,
            _ => self.cfg.obstacle.behaviour,
        }
    }

    fn start_script(&mut self) {
        let seed = derive_seed(self.seed, behaviour::STREAM);
        self.script = Script::start(self.behaviour(), &self.cfg.obstacle.mixture, seed);
    }

    /// The behaviour the obstacle follows this episode (a mixture's draw), when the setting's
    /// motion is not in charge of it.
    pub fn scripted(&self) -> Behaviour {
        self.script.behaviour()
    }

    /// Applies a normalised action (as [`as_applied`] makes it) for one control step.
    pub fn step(&mut self, action: &[f64; ACT_DIM]) -> StepInfo {
        let a = as_applied(action);
        let bound = &self.cfg.env.velocity_bound;
        let cmd: [f64; JOINTS] = std::array::from_fn(|i| a[i] * bound[i]);
        let h = self.cfg.env.dt / self.cfg.env.substeps as f64;
        for _ in 0..self.cfg.env.substeps {
            actuate(
                &mut self.q,
                &mut self.qd,
                &cmd,
                &self.cfg.env.accel_max,
                &self.lo,
                &self.hi,
                h,
            );
        }
        self.update_geometry();
        if self.cfg.obstacle.enabled {
            let dt = self.cfg.env.dt;
            match (self.drive, self.script.behaviour()) {
                (Drive::Manual(v), _) => self.obstacle.steer(&self.cfg, dt, v),
                (_, Behaviour::Adversary) => self.obstacle.chase(&self.cfg, dt, &self.capsules),
                (_, Behaviour::Setting) => {
                    self.obstacle.step(&self.cfg, dt, &self.capsules, &mut self.rng)
                }
                _ => {
                    let scenery = Scenery {
                        capsules: &self.capsules,
                        frames: &self.frames,
                        target: self.target,
                    };
                    let pos = self.obstacle.pos;
                    let v = self.script.velocity(&self.cfg, dt, pos, &scenery);
                    self.obstacle.steer(&self.cfg, dt, v);
                }
            }
        }
        self.steps += 1;
        self.history[self.steps as usize % HISTORY] = self.obstacle.pos;
        let mut info = self.measure(&a);
        let time_up = self.steps >= self.cfg.env.episode_steps;
        // A state that holds the time left makes the time limit part of the task: nothing
        // follows its last step, so it is not bootstrapped.
        let time_terminal = time_up && self.cfg.env.state.holds_time();
        info.terminal = (self.cfg.env.end_on_collision && info.collided) || time_terminal;
        info.truncated = !info.terminal && time_up;
        self.last = info;
        info
    }

    /// Hands the obstacle's motion to `drive` from the next step on (kept across resets).
    /// Back to [`Drive::Setting`] in a setting with a path, the obstacle rejoins its path at
    /// the nearest point.
    pub fn set_drive(&mut self, drive: Drive) {
        if drive == self.drive {
            return;
        }
        let before = self.behaviour();
        self.drive = drive;
        let path_setting = self.obstacle.motion() != colav_config::ObstacleMotion::Adversarial;
        if drive == Drive::Setting && path_setting && self.behaviour() == Behaviour::Setting {
            self.obstacle.rejoin_path(&self.cfg);
        }
        if self.behaviour() != before {
            self.start_script();
        }
    }

    /// Puts the arm at joint angles `q` (radians, inside the joint limits) moving at `qd`
    /// (rad/s), and the obstacle's centre at `obstacle` moving at `obstacle_velocity`: a state
    /// measured outside the simulator, for the safety layer to decide in. Every earlier
    /// obstacle position a sensor with latency saw is taken as `obstacle`; the episode, its
    /// target and its step count stay.
    pub fn set_measured(
        &mut self,
        q: &[f64; JOINTS],
        qd: &[f64; JOINTS],
        obstacle: Vector3<f64>,
        obstacle_velocity: Vector3<f64>,
    ) {
        self.q = *q;
        self.qd = *qd;
        self.obstacle.pos = obstacle;
        self.obstacle.vel = obstacle_velocity;
        self.history = [obstacle; HISTORY];
        self.update_geometry();
        self.last = self.measure(&[0.0; ACT_DIM]);
    }

    /// Puts the target at `target` (metres, base frame), as a controller outside the
    /// simulator was given it; nothing else changes.
    pub fn set_target(&mut self, target: Vector3<f64>) {
        self.target = target;
        self.last = self.measure(&[0.0; ACT_DIM]);
    }

    /// Who moves the obstacle now.
    pub fn drive(&self) -> Drive {
        self.drive
    }

    /// Moves the target to a new point of the random-target region drawn from `seed` (in any
    /// setting), with the obstacle's path laid out for it; the arm and the step count stay.
    pub fn retarget(&mut self, seed: u64) {
        let mut rng = SimRng::seed_from_u64(seed);
        self.target = scenario::draw_random_target(&self.cfg, &mut rng);
        let path = Path::for_target(&self.cfg, &self.target);
        let pos = self.obstacle.pos;
        self.obstacle = Obstacle::reset(&self.cfg, path, &mut rng);
        if self.drive != Drive::Setting {
            // A person or the adversary holds it: it stays where it is.
            self.obstacle.pos = pos;
        }
        self.last = self.measure(&[0.0; ACT_DIM]);
    }

    fn update_geometry(&mut self) {
        self.frames = Frames::at(&self.q);
        self.capsules = robot::capsules(&self.frames);
    }

    /// Distances and reward of the current state after action `a`.
    fn measure(&self, a: &[f64; ACT_DIM]) -> StepInfo {
        let d_target = (self.frames.tip() - self.target).norm();
        let d_obstacle = self.clearance();
        let d_floor = self.capsules[FIRST_FLOOR_CAPSULE..]
            .iter()
            .map(capsule_floor)
            .fold(f64::INFINITY, f64::min);
        // Only its term needs the path's clearance: without it, none is computed.
        let d_path = if self.cfg.reward.path > 0.0 { self.path_clearance() } else { f64::INFINITY };
        let d = reward::Distances {
            target: d_target,
            obstacle: d_obstacle,
            floor: d_floor,
            path: d_path,
        };
        let mut terms = reward::reward(&self.cfg.reward, &d, a);
        if !self.target_counts() {
            terms.target = 0.0;
        }
        StepInfo {
            reward: terms.total(),
            terms,
            d_target,
            d_obstacle,
            d_floor,
            collided: in_contact(d_obstacle) || in_contact(d_floor),
            terminal: false,
            truncated: false,
            arm_speed: self.qd.iter().fold(0.0, |m, v| m.max(v.abs())),
            command: *a,
            intervention: Intervention::None,
            separation_margin: self.margin_over_sp(d_obstacle),
        }
    }

    /// Whether the tip-target term counts at this step: always, or with `reward.target_window`
    /// only in the episode's last that many seconds (whole control steps).
    fn target_counts(&self) -> bool {
        let window = self.cfg.reward.target_window;
        if window == 0.0 {
            return true;
        }
        self.steps_left() < self.cfg.env.whole_steps(window)
    }

    /// Control steps left in the episode (0 at and after its last).
    fn steps_left(&self) -> u32 {
        self.cfg.env.episode_steps.saturating_sub(self.steps)
    }

    /// Minimum distance between any capsule (column included) and the obstacle's surface.
    pub fn clearance(&self) -> f64 {
        if !self.cfg.obstacle.enabled {
            return f64::INFINITY;
        }
        let r = self.cfg.obstacle.radius;
        self.capsules
            .iter()
            .map(|c| capsule_sphere(c, &self.obstacle.pos, r).0)
            .fold(f64::INFINITY, f64::min)
    }

    /// The margin of the separation now over ISO 10218-2's protective separation distance for
    /// the arm's speed now ([`separation`]); infinite without an obstacle.
    pub fn separation_margin(&self) -> f64 {
        self.margin_over_sp(self.clearance())
    }

    /// [`ComauEnv::separation_margin`] with the clearance now already measured.
    fn margin_over_sp(&self, clearance: f64) -> f64 {
        if !self.cfg.obstacle.enabled {
            return f64::INFINITY;
        }
        clearance - separation::protective_distance(&self.cfg, &self.frames, &self.qd)
    }

    /// Minimum distance between any capsule and the obstacle's path swept by its radius, while
    /// the obstacle moves on it (the setting's own motion in settings i-iv); infinite otherwise.
    pub fn path_clearance(&self) -> f64 {
        let on_path = self.cfg.obstacle.enabled
            && self.drive == Drive::Setting
            && self.script.behaviour() == Behaviour::Setting
            && self.obstacle.motion() != colav_config::ObstacleMotion::Adversarial;
        if !on_path {
            return f64::INFINITY;
        }
        let path = self.obstacle.path();
        let (a, b) = (path.start, path.point(path.length));
        let r = self.cfg.obstacle.radius;
        self.capsules
            .iter()
            .map(|c| segment_segment(&c.a, &c.b, &a, &b) - c.radius - r)
            .fold(f64::INFINITY, f64::min)
    }

    /// The scaled 24-value state (docs/design.md §3) of the configured layout.
    pub fn observation(&self) -> [f64; OBS_DIM] {
        let mut s = [0.0; OBS_DIM];
        let bound = &self.cfg.env.velocity_bound;
        for i in 0..JOINTS {
            s[i] = self.q[i] / ANGLE_SCALE;
            s[JOINTS + i] = self.qd[i] / bound[i];
        }
        let (po, vo) = self.obstacle_state();
        let tip = self.frames.tip();
        let layout = self.cfg.env.state;
        let third = if layout.holds_nearness() {
            self.nearness()
        } else {
            (tip - Vector3::from(POS_CENTRE)) / POS_SCALE
        };
        let last = if layout.holds_time() {
            let [episode, horizon] = self.time_left();
            Vector3::new(episode, horizon, vo.norm() / OBST_VEL_SCALE)
        } else {
            vo / OBST_VEL_SCALE
        };
        for k in 0..3 {
            s[12 + k] = third[k];
            s[15 + k] = (self.target[k] - tip[k]) / TARGET_OFFSET_SCALE;
            s[18 + k] = (po[k] - POS_CENTRE[k]) / POS_SCALE;
            s[21 + k] = last[k];
        }
        s
    }

    /// The time left as comau-3t holds it: as a fraction of the episode, and of
    /// [`TIME_LEFT_HORIZON`] (at most 1).
    fn time_left(&self) -> [f64; 2] {
        let left = self.steps_left() as f64;
        let seconds = left * self.cfg.env.dt;
        [left / self.cfg.env.episode_steps as f64, (seconds / TIME_LEFT_HORIZON).min(1.0)]
    }

    /// Where the obstacle is seen from the arm's nearest surface point (any capsule, as
    /// [`ComauEnv::clearance`]): the unit vector toward its centre times
    /// NEARNESS_SCALE / (NEARNESS_SCALE + max(d_O, 0)); zero without obstacle.
    pub fn nearness(&self) -> Vector3<f64> {
        if !self.cfg.obstacle.enabled {
            return Vector3::zeros();
        }
        let (d, _, unit) =
            scenario::closest_surface(&self.capsules, &self.obstacle.pos, self.cfg.obstacle.radius);
        unit * (NEARNESS_SCALE / (NEARNESS_SCALE + d.max(0.0)))
    }

    /// The physical quantities of a state vector made by [`ComauEnv::observation`] in `scene`:
    /// its inverse, up to rounding (a few ulps), for controllers that act on observations.
    pub fn decode_observation(scene: &Scene, s: &[f64; OBS_DIM]) -> Decoded {
        let bound = &scene.env.velocity_bound;
        let q: [f64; JOINTS] = std::array::from_fn(|i| s[i] * ANGLE_SCALE);
        let qd: [f64; JOINTS] = std::array::from_fn(|i| s[JOINTS + i] * bound[i]);
        // The tip of the decoded pose, not the state's rounded copy: the target offset was
        // measured from the tip of the exact pose.
        let tip = Frames::at(&q).tip();
        let v = |k: usize| Vector3::new(s[k], s[k + 1], s[k + 2]);
        let centre = Vector3::from(POS_CENTRE);
        Decoded {
            q,
            qd,
            target: tip + v(15) * TARGET_OFFSET_SCALE,
            obstacle: scene.obstacle.enabled.then(|| centre + v(18) * POS_SCALE),
            obstacle_vel: (!scene.env.state.holds_time()).then(|| v(21) * OBST_VEL_SCALE),
        }
    }

    /// [`ComauEnv::observation`] as the network's f32 input, into `out` (its first
    /// [`OBS_DIM`] entries).
    pub fn observe(&self, out: &mut [f32]) {
        for (o, v) in out.iter_mut().zip(self.observation()) {
            *o = v as f32;
        }
    }

    /// The obstacle's centre and velocity as the agent sees them; without obstacle, a point
    /// at rest below the floor, far from everything.
    pub fn obstacle_state(&self) -> (Vector3<f64>, Vector3<f64>) {
        if self.cfg.obstacle.enabled {
            (self.obstacle.pos, self.obstacle.vel)
        } else {
            (Vector3::new(0.0, 0.0, -1.0), Vector3::zeros())
        }
    }

    /// The obstacle's centre as a sensor `steps` control steps behind saw it (at most
    /// [`colav_config::MAX_LATENCY_STEPS`]; before the episode, where it started).
    pub fn sensed_obstacle(&self, steps: u32) -> Vector3<f64> {
        let back = (steps as usize).min(HISTORY - 1);
        self.history[(self.steps as usize + HISTORY - back) % HISTORY]
    }

    /// Joint angles, radians.
    pub fn q(&self) -> &[f64; JOINTS] {
        &self.q
    }
    /// Joint velocities, rad/s.
    pub fn qd(&self) -> &[f64; JOINTS] {
        &self.qd
    }
    /// All frames of the current pose.
    pub fn frames(&self) -> &Frames {
        &self.frames
    }
    /// The arm's capsules in the current pose.
    pub fn capsules(&self) -> &[Capsule; CAPSULES] {
        &self.capsules
    }
    /// The tool tip.
    pub fn tip(&self) -> Vector3<f64> {
        self.frames.tip()
    }
    /// The target of this episode.
    pub fn target(&self) -> Vector3<f64> {
        self.target
    }
    /// The obstacle (its path and state).
    pub fn obstacle(&self) -> &Obstacle {
        &self.obstacle
    }
    /// Steps taken in this episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }
    /// What the last step (or the reset) measured.
    pub fn last(&self) -> &StepInfo {
        &self.last
    }
    /// The scene it runs.
    pub fn scene(&self) -> &Scene {
        &self.cfg
    }
}

/// A normalised action as the arm applies it: each entry clipped to [-1, 1], NaN as 0.
pub fn as_applied(action: &[f64; ACT_DIM]) -> [f64; ACT_DIM] {
    action.map(|x| if x.is_nan() { 0.0 } else { x.clamp(-1.0, 1.0) })
}

/// One actuator sub-step of `h` seconds: each joint's velocity moves toward its command by at
/// most a_max h, then the position integrates; at a limit the position is clamped and the
/// velocity zeroed. Returns whether any joint hit its limit (a stop harder than a_max).
pub fn actuate(
    q: &mut [f64; JOINTS],
    qd: &mut [f64; JOINTS],
    cmd: &[f64; JOINTS],
    accel_max: &[f64; JOINTS],
    lo: &[f64; JOINTS],
    hi: &[f64; JOINTS],
    h: f64,
) -> bool {
    let mut hit = false;
    for i in 0..JOINTS {
        hit |= actuate_joint(&mut q[i], &mut qd[i], cmd[i], accel_max[i], lo[i], hi[i], h);
    }
    hit
}

/// [`actuate`] for one joint (the joints are independent).
pub fn actuate_joint(
    q: &mut f64,
    qd: &mut f64,
    cmd: f64,
    accel_max: f64,
    lo: f64,
    hi: f64,
    h: f64,
) -> bool {
    let dv_max = accel_max * h;
    *qd += (cmd - *qd).clamp(-dv_max, dv_max);
    *q += *qd * h;
    let limit = if *q > hi {
        hi
    } else if *q < lo {
        lo
    } else {
        return false;
    };
    *q = limit;
    *qd = 0.0;
    true
}

/// A well-mixed 64-bit seed for item `index` of a stream seeded by `base` (SplitMix64), so
/// that episode seeds of nearby bases do not overlap.
pub fn derive_seed(base: u64, index: u64) -> u64 {
    let mut z = base.wrapping_add(index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
