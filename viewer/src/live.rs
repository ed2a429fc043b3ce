//! The live simulation the viewer owns: one environment, the pilot that acts in it, who moves
//! the obstacle, and the trace it records.

use colav_baselines::Controller;
use colav_config::Config;
use colav_env::robot::{CAPSULES, Capsule};
use colav_env::{ACT_DIM, ComauEnv, Drive, Intervention, OBS_DIM, StepInfo, derive_seed};
use colav_eval::Trace;
use colav_naf::Policy;
use nalgebra::Vector3;

use crate::protocol::{self, Command, Mode, PilotFrame, State, finite, xyz};

/// Who acts in the arm.
pub enum Pilot {
    /// A network's greedy policy.
    Naf {
        /// What the page calls it.
        name: String,
        /// The policy; `None` while a followed run has written no weights yet.
        policy: Option<Box<Policy>>,
        /// The weights' version (the model's updates).
        version: String,
    },
    /// A classic controller.
    Controller(Controller),
}

impl Pilot {
    /// What the page calls it.
    pub fn name(&self) -> String {
        match self {
            Pilot::Naf { name, .. } => name.clone(),
            Pilot::Controller(c) => c.name().to_string(),
        }
    }

    fn act(&mut self, env: &ComauEnv, obs: &mut [f32; OBS_DIM], out: &mut [f64; ACT_DIM]) {
        match self {
            Pilot::Naf { policy: Some(p), .. } => {
                let mut mu = [0.0f32; ACT_DIM];
                env.observe(obs);
                p.mu(obs, &mut mu);
                *out = mu.map(f64::from);
            }
            // Waiting for a run's first weights: the arm holds still.
            Pilot::Naf { policy: None, .. } => *out = [0.0; ACT_DIM],
            Pilot::Controller(c) => *out = c.act(env),
        }
    }

    /// The joint command its action `a` stands for: a network's action is the task's
    /// (a correction to a controller's in a residual task, `env.residual`), a controller's is
    /// the command itself.
    fn command(&self, env: &ComauEnv, a: &[f64; ACT_DIM]) -> colav_safety::Decision {
        match self {
            Pilot::Naf { .. } => colav_episode::task::decide(env, a),
            Pilot::Controller(_) => colav_safety::Decision {
                command: *a,
                intervention: Intervention::None,
                shield_margin: f64::INFINITY,
            },
        }
    }

    fn frame(&self) -> PilotFrame {
        let version = match self {
            Pilot::Naf { policy: None, .. } => "waiting for weights".into(),
            Pilot::Naf { version, .. } => version.clone(),
            Pilot::Controller(_) => "-".into(),
        };
        PilotFrame { name: self.name(), version }
    }
}

/// New weights for a followed run's pilot.
pub struct Weights {
    /// Index of the pilot they replace.
    pub pilot: usize,
    /// The policy.
    pub policy: Policy,
    /// Its version.
    pub version: String,
}

/// The simulation and what steers it.
pub struct Live {
    env: ComauEnv,
    cfg: Config,
    pilots: Vec<Pilot>,
    current: usize,
    mode: Mode,
    steer: Vector3<f64>,
    goal: Option<Vector3<f64>>,
    /// Episode k of the evaluation set (seeded as `colav eval`'s episode k).
    episode: u64,
    retargets: u64,
    action: [f64; ACT_DIM],
    obs: [f32; OBS_DIM],
    record: Option<Trace>,
    /// The stage of the safety layer that changed the last step's command.
    intervention: Intervention,
    /// Set when a command changed the scene, so that it is shown without waiting for a step.
    pub changed: bool,
}

impl Live {
    /// A simulation of `cfg` at evaluation episode `episode`, flown by `pilots[0]`.
    pub fn new(
        cfg: &Config,
        pilots: Vec<Pilot>,
        episode: u64,
        mode: Mode,
        record: Option<Trace>,
    ) -> Result<Self, colav_config::ConfigError> {
        assert!(!pilots.is_empty(), "the viewer needs a pilot");
        let mut live = Live {
            env: ComauEnv::new(&cfg.scene())?,
            cfg: cfg.clone(),
            pilots,
            current: 0,
            mode,
            steer: Vector3::zeros(),
            goal: None,
            episode,
            retargets: 0,
            action: [0.0; ACT_DIM],
            obs: [0.0; OBS_DIM],
            record,
            intervention: Intervention::None,
            changed: false,
        };
        live.start_episode();
        Ok(live)
    }

    /// The pilots' names, in order.
    pub fn pilot_names(&self) -> Vec<String> {
        self.pilots.iter().map(Pilot::name).collect()
    }

    /// The configuration it runs.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    fn start_episode(&mut self) {
        self.env.reset(derive_seed(self.cfg.run.eval_seed, self.episode));
        self.action = [0.0; ACT_DIM];
        self.goal = None;
        self.apply_drive();
    }

    fn apply_drive(&mut self) {
        let drive = match self.mode {
            Mode::Setting => Drive::Setting,
            Mode::Behaviour(b) => Drive::Behaviour(b),
            Mode::Manual => Drive::Manual(self.manual_velocity()),
        };
        self.env.set_drive(drive);
    }

    /// The steered velocity: toward the dragged-to point, or along the held keys.
    fn manual_velocity(&self) -> Vector3<f64> {
        let speed = self.cfg.obstacle.speed;
        match self.goal {
            Some(g) => (g - self.env.obstacle().pos) / self.cfg.env.dt,
            None => {
                let n = self.steer.norm();
                if n > 1.0 { self.steer * (speed / n) } else { self.steer * speed }
            }
        }
    }

    /// One control step; at the episode's time limit the next episode begins.
    pub fn step(&mut self) -> std::io::Result<()> {
        self.apply_drive();
        let mut a = [0.0; ACT_DIM];
        self.pilots[self.current].act(&self.env, &mut self.obs, &mut a);
        let decision = self.pilots[self.current].command(&self.env, &a);
        let mut info = self.env.step(&decision.command);
        info.intervention = decision.intervention;
        self.intervention = decision.intervention;
        self.action = a;
        if let Some(t) = &mut self.record {
            t.row(self.episode as u32, &self.env, &a, &info)?;
        }
        if info.done() {
            if let Some(t) = &mut self.record {
                t.flush()?;
            }
            self.episode += 1;
            self.start_episode();
        }
        Ok(())
    }

    /// Flushes the recorded trace.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.record.as_mut().map_or(Ok(()), Trace::flush)
    }

    /// Carries out a command that changes the scene; clock commands are the server's.
    pub fn command(&mut self, cmd: &Command) -> Result<(), String> {
        self.changed = true;
        match cmd {
            Command::Steer { dir } => {
                if !dir.iter().all(|x| x.is_finite() && x.abs() <= 1.0) {
                    return Err(format!(
                        "steer: each of dir's components must be in [-1, 1], got {dir:?}"
                    ));
                }
                self.steer = Vector3::from(*dir);
                self.goal = None;
            }
            Command::Goal { pos } => {
                if !pos.iter().all(|x| x.is_finite()) {
                    return Err(format!("goal: pos must be finite, got {pos:?}"));
                }
                let goal = Vector3::from(*pos);
                self.goal = Some(colav_env::scenario::into_adversary_box(self.env.scene(), goal));
            }
            Command::Mode { mode } => {
                self.mode = *mode;
                self.steer = Vector3::zeros();
                self.goal = None;
                self.apply_drive();
            }
            Command::Reset => self.start_episode(),
            Command::NewEpisode => {
                self.episode += 1;
                self.start_episode();
            }
            Command::NewTarget => {
                self.retargets += 1;
                let seed =
                    derive_seed(derive_seed(self.cfg.run.eval_seed, self.episode), self.retargets);
                self.env.retarget(seed);
            }
            Command::Pilot { name } => {
                let Some(i) = self.pilots.iter().position(|p| &p.name() == name) else {
                    return Err(format!(
                        "no pilot `{name}`: the pilots are {:?}",
                        self.pilot_names()
                    ));
                };
                self.current = i;
            }
            other => return Err(format!("{other:?} is not a command of the live view")),
        }
        Ok(())
    }

    /// A followed run wrote new weights.
    pub fn new_weights(&mut self, w: Weights) {
        if let Some(Pilot::Naf { policy, version, .. }) = self.pilots.get_mut(w.pilot) {
            *policy = Some(Box::new(w.policy));
            *version = w.version;
        }
    }

    /// What the page draws now.
    pub fn state(&self, paused: bool, speed: f64) -> State {
        let env = &self.env;
        let info: &StepInfo = env.last();
        let obstacle = self.cfg.obstacle.enabled.then(|| env.obstacle_state());
        let mut s = scene_state(
            env.capsules(),
            env.tip(),
            env.target(),
            obstacle,
            self.cfg.obstacle.radius,
        );
        s.episode = self.episode;
        s.step = env.steps();
        s.q = *env.q();
        s.action = self.action;
        s.d_target = info.d_target;
        s.clearance = finite(info.d_obstacle);
        s.d_floor = finite(info.d_floor);
        s.reward = protocol::RewardFrame {
            total: info.reward,
            target: info.terms.target,
            action: info.terms.action,
            obstacle: info.terms.obstacle,
        };
        s.collided = info.collided;
        s.sp_margin = finite(info.separation_margin);
        s.arm_speed = info.arm_speed;
        s.changed_by = changed_by(self.intervention);
        s.pilot = Some(self.pilots[self.current].frame());
        s.mode = Some(self.mode);
        s.paused = paused;
        s.speed = speed;
        s
    }

    /// The environment (for tests).
    pub fn env(&self) -> &ComauEnv {
        &self.env
    }
}

/// What a frame says of the stage that changed a command.
pub fn changed_by(i: Intervention) -> Option<&'static str> {
    (i != Intervention::None).then(|| i.name())
}

/// A state frame's geometry: capsules, tip, target, obstacle and the shortest line between
/// arm and obstacle; the other fields zero, for the caller to fill.
pub fn scene_state(
    capsules: &[Capsule; CAPSULES],
    tip: Vector3<f64>,
    target: Vector3<f64>,
    obstacle: Option<(Vector3<f64>, Vector3<f64>)>,
    radius: f64,
) -> State {
    State {
        kind: "state",
        episode: 0,
        step: 0,
        q: [0.0; 6],
        action: [0.0; 6],
        capsules: capsules
            .iter()
            .map(|c| protocol::CapsuleFrame { a: xyz(&c.a), b: xyz(&c.b), r: c.radius })
            .collect(),
        tip: xyz(&tip),
        target: xyz(&target),
        obstacle: obstacle.map(|(p, v)| protocol::ObstacleFrame { pos: xyz(&p), vel: xyz(&v) }),
        closest: obstacle.map(|(p, _)| closest(capsules, &p, radius)),
        d_target: 0.0,
        clearance: None,
        d_floor: None,
        reward: protocol::RewardFrame { total: 0.0, target: 0.0, action: 0.0, obstacle: 0.0 },
        collided: false,
        sp_margin: None,
        arm_speed: 0.0,
        changed_by: None,
        pilot: None,
        mode: None,
        paused: false,
        speed: 1.0,
        frame: None,
    }
}

/// The shortest line between the capsules' surfaces (the column's included, as the clearance
/// counts it) and the sphere's.
fn closest(
    capsules: &[Capsule; CAPSULES],
    centre: &Vector3<f64>,
    radius: f64,
) -> protocol::Closest {
    let (arm, obstacle) = colav_env::scenario::closest_line(capsules, centre, radius);
    protocol::Closest { arm: xyz(&arm), obstacle: xyz(&obstacle) }
}
