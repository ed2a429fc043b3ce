//! One typed configuration for every colav process.
//!
//! Defaults are the paper's Table I (Sangiovanni et al., ECC 2018) plus the values of
//! `docs/design.md`, except eight constants measured not to learn the task or not well and two additions
//! the paper does not have, `naf.average_rate` and `noise.min_scale` (`config/table1.toml`
//! restores the paper; docs/results/naf-comau.md says why). A configuration is built from the
//! defaults, then a TOML file (unknown keys are rejected), then `section.key=value` overrides,
//! and is validated as a whole; every error names the field, the bad value and what is allowed.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

mod behaviour;
mod safety;
mod shield;

pub use behaviour::Behaviour;
pub use safety::SafetyConfig;
pub use shield::{MAX_LATENCY_STEPS, ShieldConfig, ShieldMode};

/// A person's approach speed, m/s: ISO 13855's within 0.5 m (1.6 m/s beyond), which ISO
/// 10218-2's speed and separation monitoring takes; the person scene's speed bound (`--person`).
pub const PERSON_SPEED: f64 = 2.0;

/// The resolved configuration of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Simulation and episode settings.
    pub env: EnvConfig,
    /// Where targets are drawn.
    pub target: TargetConfig,
    /// The moving sphere.
    pub obstacle: ObstacleConfig,
    /// Reward weights (Table I).
    pub reward: RewardConfig,
    /// NAF network and learning constants.
    pub naf: NafConfig,
    /// Exploration noise.
    pub noise: NoiseConfig,
    /// Seeds, episode counts and output.
    pub run: RunConfig,
    /// The actor processes of the actor-learner system.
    pub actors: ActorsConfig,
    /// The learner process of the actor-learner system.
    pub learner: LearnerConfig,
    /// Actors on other hosts, over Zenoh.
    pub transport: TransportConfig,
    /// The classic controllers' gains.
    pub controllers: ControllersConfig,
    /// The safety filter between the agent and the arm. A file without this section is one
    /// from before the filter, and has it off.
    #[serde(default = "SafetyConfig::absent")]
    pub safety: SafetyConfig,
    /// The reachability shield after the filter and the gate. A file without this section
    /// has it on: it is judged, not learned, so it guards older models too.
    pub shield: ShieldConfig,
}

/// The gains of the classic controllers wherever they act: `colav baseline`, `colav render
/// --controller`, the viewer and the Python package's controllers, and the controller a
/// residual task corrects. The defaults are the potential field's best trade-off of the grid in
/// research/examples/tune_apf.rs (no collisions, most reaching, in setting iv).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllersConfig {
    /// The straight reacher's gain on the tip-target error, 1/s.
    pub straight_gain: f64,
    /// The potential field's attractive gain on the tip-target error, 1/s.
    pub apf_gain: f64,
    /// Cap on the tip speed both command, m/s.
    pub max_tip_speed: f64,
    /// Damping of both controllers' least-squares inverse, metres.
    pub damping: f64,
    /// Strength of the potential field's repulsion (eta).
    pub apf_eta: f64,
    /// Clearance beyond which the potential field ignores the obstacle (rho0), metres.
    pub apf_influence: f64,
    /// Clearances below this count as this in the repulsion, so that it stays finite, metres.
    pub apf_min_clearance: f64,
}

impl ControllersConfig {
    /// `key value` for each gain that differs from its default, in field order.
    pub fn changed(&self) -> Vec<String> {
        let table = |k: &Self| toml::Value::try_from(k).expect("gains serialise");
        let (mine, default) = (table(self), table(&Self::default()));
        let default = default.as_table().expect("a table");
        let mine = mine.as_table().expect("a table");
        mine.iter()
            .filter(|(k, v)| default.get(*k) != Some(v))
            .map(|(k, v)| format!("{k} {v}"))
            .collect()
    }
}

impl Default for ControllersConfig {
    fn default() -> Self {
        Self {
            straight_gain: 3.0,
            apf_gain: 10.0,
            max_tip_speed: 0.8,
            damping: 0.05,
            apf_eta: 5e-4,
            apf_influence: 0.1,
            apf_min_clearance: 0.01,
        }
    }
}

/// Actors on other hosts (docs/design.md §5): the learner listens on a Zenoh endpoint besides its
/// iceoryx2 services, and remote actors connect to it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransportConfig {
    /// The learner's Zenoh endpoint, `tcp/ADDR:PORT` or `tls/ADDR:PORT` (`colav learner
    /// --listen`); empty: no remote actors.
    pub listen: String,
    /// The learner a remote actor connects to, `tcp/HOST:PORT` or `tls/HOST:PORT` (`colav
    /// actor --connect`); empty: the actor joins the local learner over shared memory.
    pub connect: String,
    /// Transition batches (of 64) a remote actor may have sent beyond what the learner has taken
    /// in: the link's flow control, as `actors.queue_batches` is the local queue's.
    pub window_batches: u32,
    /// Shortest time between two weight broadcasts to remote actors, milliseconds (each is the
    /// whole network, 320 KB at the default size, to every remote actor).
    pub weights_every_ms: u64,
    /// A file of one line `user:password` (launch.sh --listen makes one per run): the learner
    /// admits only Zenoh sessions that prove it, and a remote actor proves it; empty: none. For
    /// a tls/ endpoint, `ca.pem`, `cert.pem` and `key.pem` lie beside it.
    pub credentials: String,
    /// Listen beyond loopback without credentials: anyone who reaches the port can read the
    /// run and send it data. Refused unless this says so.
    pub insecure: bool,
}

impl Default for TransportConfig {
    fn default() -> Self {
        Self {
            listen: String::new(),
            connect: String::new(),
            window_batches: 8,
            weights_every_ms: 50,
            credentials: String::new(),
            insecure: false,
        }
    }
}

/// The actor processes (docs/design.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActorsConfig {
    /// Number of actor processes.
    pub count: u32,
    /// Noise scale of each actor (actor i takes entry i mod len); empty: all use noise.scale.
    pub noise_scales: Vec<f64>,
    /// Longest wait for room in the learner's buffer before a send is retried, milliseconds.
    pub send_wait_ms: u64,
    /// Transition batches (of 64) the learner's queue holds per actor. Small keeps the data
    /// fresh when the replay ratio holds inserts back (docs/results/actor-learner.md has the policy lag at 2 and 8
    /// updates old); large lets a free-running learner (ratio 0) take more steps per second.
    pub queue_batches: u32,
    /// How long an actor waits for a learner that is alive but silent (stopped, or stalled by
    /// a long checkpoint or a busy machine) before it leaves, seconds. A learner whose process
    /// is gone is left within 2 s whatever this says.
    pub learner_patience_seconds: f64,
}

impl Default for ActorsConfig {
    fn default() -> Self {
        Self {
            count: 2,
            noise_scales: Vec::new(),
            send_wait_ms: 200,
            queue_batches: 2,
            learner_patience_seconds: 120.0,
        }
    }
}

/// The learner process (docs/design.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    /// Sampled transitions per inserted transition (Algorithm 1: batch_size); 0 runs free.
    pub replay_ratio: f64,
    /// How far, in sampled transitions, the ratio may drift before inserts or updates wait.
    pub ratio_tolerance: f64,
    /// Broadcast the weights every this many updates.
    pub publish_every: u64,
    /// Write checkpoint.safetensors (and model.safetensors) every this many seconds, and at the
    /// end; train-sync checkpoints between episodes at the same pace.
    pub checkpoint_seconds: f64,
    /// Write a learner row to metrics.csv every this many seconds.
    pub metrics_seconds: f64,
    /// End the run (non-zero) when no actor process has been alive for this many seconds
    /// while episodes remain.
    pub no_actor_seconds: f64,
}

impl Default for LearnerConfig {
    fn default() -> Self {
        Self {
            // One update per transition, as train-sync does (Algorithm 1); docs/results/actor-learner.md, "Actor-
            // learner against train-sync", says what half of that did.
            replay_ratio: 64.0,
            ratio_tolerance: 4096.0,
            publish_every: 10,
            checkpoint_seconds: 30.0,
            metrics_seconds: 1.0,
            no_actor_seconds: 30.0,
        }
    }
}

/// The paper's four scenario settings plus the adversarial one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub enum Setting {
    /// (i) fixed target, deterministic obstacle.
    #[serde(rename = "i")]
    I,
    /// (ii) fixed target, random obstacle.
    #[serde(rename = "ii")]
    II,
    /// (iii) random target, deterministic obstacle.
    #[serde(rename = "iii")]
    III,
    /// (iv) random target, random obstacle.
    #[default]
    #[serde(rename = "iv")]
    IV,
    /// (v) random target, adversarial obstacle that steers toward the arm.
    #[serde(rename = "v")]
    V,
}

impl Setting {
    /// All settings, in order.
    pub const ALL: [Setting; 5] = [Setting::I, Setting::II, Setting::III, Setting::IV, Setting::V];

    /// Whether the target is drawn at random at each reset.
    pub fn random_target(self) -> bool {
        matches!(self, Setting::III | Setting::IV | Setting::V)
    }

    /// How the obstacle moves in this setting.
    pub fn obstacle_motion(self) -> ObstacleMotion {
        match self {
            Setting::I | Setting::III => ObstacleMotion::Deterministic,
            Setting::II | Setting::IV => ObstacleMotion::Random,
            Setting::V => ObstacleMotion::Adversarial,
        }
    }

    /// The roman numeral used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Setting::I => "i",
            Setting::II => "ii",
            Setting::III => "iii",
            Setting::IV => "iv",
            Setting::V => "v",
        }
    }
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Setting {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "i" | "1" => Ok(Setting::I),
            "ii" | "2" => Ok(Setting::II),
            "iii" | "3" => Ok(Setting::III),
            "iv" | "4" => Ok(Setting::IV),
            "v" | "5" => Ok(Setting::V),
            other => Err(format!("unknown setting `{other}`: expected one of i, ii, iii, iv, v")),
        }
    }
}

/// The task to train on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum EnvKind {
    /// The COMAU SMART3-S2 reaching task with a moving obstacle.
    #[default]
    Comau,
    /// Gymnasium's Pendulum-v1, a known benchmark to validate NAF on.
    Pendulum,
}

impl FromStr for EnvKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "comau" => Ok(Self::Comau),
            "pendulum" => Ok(Self::Pendulum),
            other => Err(format!("unknown env `{other}`: expected comau or pendulum")),
        }
    }
}

impl fmt::Display for EnvKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Comau => "comau",
            Self::Pendulum => "pendulum",
        })
    }
}

/// What the COMAU task's state vector holds (docs/design.md §3), stored with every model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum StateLayout {
    /// The paper's state with the target as its offset from the tip: q, qdot, tip, target
    /// offset, obstacle centre, obstacle velocity.
    #[default]
    #[serde(rename = "comau-2")]
    Comau2,
    /// As comau-2, with the tip's position (a function of q) replaced by where the obstacle
    /// is from the arm's nearest point: the direction, weighted by nearness. Against an
    /// obstacle that can come from anywhere (setting v) the network need not learn the
    /// arm's geometry to know which way is out.
    #[serde(rename = "comau-3")]
    Comau3,
    /// As comau-3, with the obstacle's velocity replaced by the time left, so that a policy
    /// can time what it does to the episode's end: against an attacker (setting v) a way onto
    /// the target is a manoeuvre of a few seconds that must end with the episode. The time
    /// limit is then part of the task, and its last step is terminal (Pardo et al. 2018).
    #[serde(rename = "comau-3t")]
    Comau3t,
}

impl StateLayout {
    /// Whether the state holds the time left, which makes the time limit terminal.
    pub fn holds_time(self) -> bool {
        self == Self::Comau3t
    }

    /// Whether the state sees the obstacle from the arm's nearest point (comau-3's nearness).
    pub fn holds_nearness(self) -> bool {
        matches!(self, Self::Comau3 | Self::Comau3t)
    }
}

impl fmt::Display for StateLayout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Comau2 => "comau-2",
            Self::Comau3 => "comau-3",
            Self::Comau3t => "comau-3t",
        })
    }
}

/// What the COMAU task's action is: the joint velocities themselves, or corrections added to a
/// classic controller's (residual reinforcement learning, after Johannink et al. 2019 and
/// Silver et al. 2018: the agent starts from the controller's behaviour and learns what it
/// lacks).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Residual {
    /// The action is the normalised joint velocity (the paper's).
    #[default]
    None,
    /// The action is added to the potential field's (clipped to [-1, 1] after the sum).
    Apf,
    /// The action is added to the straight reacher's.
    Straight,
}

impl fmt::Display for Residual {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::None => "none",
            Self::Apf => "apf",
            Self::Straight => "straight",
        })
    }
}

/// How the obstacle moves along (or off) its path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleMotion {
    /// Constant speed end to end and back.
    Deterministic,
    /// Along the path, reversing or stopping at random times.
    Random,
    /// Steers toward the closest point of the arm at bounded speed.
    Adversarial,
}

/// Simulation and episode settings (docs/design.md §1–2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Which task: the COMAU arm, or Pendulum-v1 to validate the learner.
    pub kind: EnvKind,
    /// Scenario setting, i..v.
    pub setting: Setting,
    /// Control step in seconds (the paper: 50 ms).
    pub dt: f64,
    /// Actuator integration sub-steps per control step (5 ms each by default).
    pub substeps: u32,
    /// Steps per episode (the paper: 360).
    pub episode_steps: u32,
    /// Per-joint bound that scales a normalised action to a target velocity, rad/s.
    pub velocity_bound: [f64; 6],
    /// Per-joint acceleration limit of the actuator model, rad/s^2.
    pub accel_max: [f64; 6],
    /// End the episode (as terminal) on the first collision.
    pub end_on_collision: bool,
    /// A simulated simulator's cost per control step, milliseconds, that actors of the
    /// actor-learner system pay by sleeping (V-REP near real time: 50; MuJoCo-like: 1), so that
    /// the scaling experiment can show what actors are for. train-sync and evaluation ignore it.
    pub step_cost_ms: f64,
    /// What the state vector holds (comau-2, the default, close to the paper's; comau-3 sees
    /// the obstacle from the arm's nearest point; comau-3t also holds the time left).
    pub state: StateLayout,
    /// What an action is: `none` (the joint velocities, the paper's) or a correction added to
    /// a classic controller's, `apf` or `straight`; the environment adds the controller's
    /// action before it steps, so the reward's action term sees the sum.
    pub residual: Residual,
    /// In a residual task, what a correction of 1 adds to the controller's normalised
    /// command: below 1 the agent can only nudge the controller (in (0, 1]).
    pub residual_scale: f64,
    /// In a residual task, a correction whose largest entry (in magnitude) is at most this
    /// counts as none, so the controller acts alone (in [0, 1]; 0, the default, passes every
    /// correction). A student cloned from a teacher that mostly is the controller learns
    /// small corrections everywhere; the gate keeps only the ones it meant.
    pub residual_gate: f64,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            kind: EnvKind::Comau,
            setting: Setting::IV,
            dt: 0.05,
            substeps: 10,
            episode_steps: 360,
            velocity_bound: [1.0; 6],
            accel_max: [8.0, 8.0, 8.0, 20.0, 20.0, 20.0],
            end_on_collision: false,
            step_cost_ms: 0.0,
            state: StateLayout::Comau2,
            residual: Residual::None,
            residual_scale: 1.0,
            residual_gate: 0.0,
        }
    }
}

/// Where the target lies (docs/design.md §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetConfig {
    /// The fixed target of settings (i) and (ii), metres.
    pub fixed: [f64; 3],
    /// Range of x for random targets, metres.
    pub random_x: [f64; 2],
    /// Range of y for random targets, metres.
    pub random_y: [f64; 2],
    /// Height of the plane random targets lie on, metres.
    pub random_z: f64,
    /// Tip within this distance of the target counts as reached (docs/design.md §7), metres.
    pub reach_radius: f64,
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            fixed: [1.20, 0.0, 1.00],
            random_x: [0.95, 1.45],
            random_y: [-0.50, 0.50],
            random_z: 1.00,
            reach_radius: 0.05,
        }
    }
}

/// The moving sphere and its path (docs/design.md §2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObstacleConfig {
    /// False removes the obstacle from the scene (for reach checks).
    pub enabled: bool,
    /// Sphere radius, metres.
    pub radius: f64,
    /// Speed along the path (and the adversary's speed bound), m/s.
    pub speed: f64,
    /// Height of the path plane above the target, metres.
    pub height_above_target: f64,
    /// Where the path crosses the base-to-target line, as a fraction of the way to the target.
    pub crossing_fraction: f64,
    /// Length of the path, metres, centred on the crossing point.
    pub path_length: f64,
    /// Start each episode at a random point of the path moving either way (else at one end).
    pub random_start: bool,
    /// Random motion: mean number of events (reverse or stop) per second.
    pub event_rate: f64,
    /// Random motion: probability that an event is a reversal rather than a stop.
    pub reverse_probability: f64,
    /// Random motion: shortest stop, seconds.
    pub stop_min: f64,
    /// Random motion: longest stop, seconds.
    pub stop_max: f64,
    /// Lower corner of the box the adversary (and a steered obstacle) keeps its centre in,
    /// metres. The default box, x >= 0.3 in front of the robot, leaves the space behind the
    /// base out of its reach: a refuge where an arm is safe from it (docs/results/setting-v.md).
    pub adversary_min: [f64; 3],
    /// Upper corner of that box, metres.
    pub adversary_max: [f64; 3],
    /// Who moves it: `setting`, the setting's own motion, or a scripted behaviour (a pursuit,
    /// an interception, a loiter, ...; `colav eval --suite` runs them all) or `mixture`, one
    /// drawn per episode.
    pub behaviour: Behaviour,
    /// What a `mixture` draws from, uniformly, one per episode (a behaviour named twice is
    /// drawn twice as often); by default every behaviour but `mixture` itself.
    pub mixture: Vec<Behaviour>,
    /// What the training episodes' obstacle does, drawn per episode as `mixture` draws (a
    /// behaviour named twice, twice as often); empty: as `behaviour` says. Only the actors'
    /// and train-sync's episodes: every evaluation (the learning curve, the stop check,
    /// `colav eval`) keeps to `behaviour`.
    pub train_behaviours: Vec<Behaviour>,
}

impl Default for ObstacleConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            radius: 0.10,
            speed: 0.25,
            height_above_target: 0.15,
            crossing_fraction: 0.80,
            path_length: 1.0,
            random_start: true,
            event_rate: 0.5,
            reverse_probability: 0.5,
            stop_min: 0.5,
            stop_max: 2.0,
            adversary_min: [0.3, -1.0, 0.3],
            adversary_max: [1.8, 1.0, 2.2],
            behaviour: Behaviour::Setting,
            mixture: Behaviour::MIXED.to_vec(),
            train_behaviours: Vec::new(),
        }
    }
}

/// Reward weights: r = -(c1 Huber_delta(d_T) + c2 |a|^2 + c3 (d_ref / (d_O + d_ref))^p), plus,
/// off by default, a contact penalty and a penetration penalty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Weight of the tip-target Huber term.
    pub c1: f64,
    /// Weight of the squared normalised action.
    pub c2: f64,
    /// Weight of the obstacle proximity term.
    pub c3: f64,
    /// Huber threshold, metres.
    pub delta: f64,
    /// Exponent of the obstacle term.
    pub p: f64,
    /// Reference distance of the obstacle term, metres.
    pub d_ref: f64,
    /// Factor the learner multiplies rewards by before training.
    pub scale: f64,
    /// Beyond the paper: a penalty per step with the arm touching the obstacle (d_O <= 0),
    /// added to the obstacle term, so that contact costs more than being far from the target.
    /// 0 is the paper's reward.
    pub contact: f64,
    /// Beyond the paper: a penalty per metre of overlap with the obstacle, per step, so that
    /// inside contact the reward points the way out. 0 is the paper's reward.
    pub penetration: f64,
    /// Beyond the paper: c_path (d_ref / (d_P + d_ref))^p per step, added to the obstacle
    /// term, with d_P the arm's clearance to the obstacle's whole path (the segment it moves
    /// on, swept by its radius) while it moves on one (settings i-iv): the arm is charged for
    /// standing where the obstacle will pass, not only where it is. 0 is the paper's reward.
    pub path: f64,
    /// Beyond the paper: the tip-target term counts only in the episode's last this many
    /// seconds (0, the paper's, counts it at every step). Reach is judged at the episode's
    /// end; before the window the arm is free to keep clear wherever it likes. Needs a state
    /// that holds the time left (`env.state = "comau-3t"`), or the reward is not a function of
    /// the state.
    pub target_window: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        // Table I but for c2 (100), d_ref (0.2) and scale (1e-3): with those the agent stalls
        // off the target (docs/results/naf-comau.md); and for delta (0.1) and c1 (1000): the
        // Huber's quadratic bowl ends at 3 cm, not 10, with Table I's slope beyond it (c1 delta
        // = 100 per metre), so that the tip is pulled onto the target and not only within 5 cm
        // of it (docs/results/main-command.md). config/table1.toml restores them all.
        Self {
            c1: 3333.0,
            c2: 50.0,
            c3: 60.0,
            delta: 0.03,
            p: 8.0,
            d_ref: 0.1,
            scale: 0.02,
            contact: 0.0,
            penetration: 0.0,
            path: 0.0,
            target_window: 0.0,
        }
    }
}

/// NAF network and learning constants (docs/design.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NafConfig {
    /// Widths of the hidden ReLU layers of the trunk.
    pub hidden: Vec<usize>,
    /// Minibatch size.
    pub batch_size: usize,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Soft target update rate: theta_T <- tau theta + (1 - tau) theta_T.
    pub tau: f64,
    /// Rate of the running (Polyak) average of the online weights that evaluation and
    /// `colav eval` act with: theta_A <- r theta + (1 - r) theta_A after every update;
    /// 1 makes the average the online weights themselves.
    pub average_rate: f64,
    /// Global gradient-norm clip (0 disables).
    pub grad_clip: f64,
    /// Bound on the log-diagonal of L, so P stays well conditioned.
    pub log_diag_clamp: f64,
    /// Use the Huber loss on the TD error instead of the squared error.
    pub huber_loss: bool,
    /// Replay buffer capacity, transitions.
    pub replay_capacity: usize,
    /// Transitions collected before the first update.
    pub warmup: usize,
    /// Updates per environment step in synchronous training.
    pub updates_per_step: usize,
    /// Threads of one update (data parallel: each a contiguous share of the minibatch, the
    /// gradients summed in a fixed order, so a run is bit-reproducible for a given count);
    /// 0 takes every core the machine has. 1, the default, is the serial update.
    pub threads: usize,
    /// Weight of a penalty on the greedy action's pre-tanh values beyond `mu_bound`,
    /// mu_penalty / 2 (|z| - mu_bound)^2 per entry and sample, added to the TD loss: keeps mu
    /// off tanh's flat tails, where its gradient vanishes (0, the default, is off).
    pub mu_penalty: f64,
    /// Where the penalty starts: |z| = 2 is |mu| = tanh 2 = 0.96.
    pub mu_bound: f64,
    /// Weight of a behaviour-cloning term, bc_weight / 2 |mu(s) - a|^2 per demonstrated
    /// transition (a controller's, from `--init-replay`), added to the TD loss as in DQfD and
    /// DDPGfD: the agent imitates the demonstrations while it learns their values (0, the
    /// default, is off).
    pub bc_weight: f64,
}

impl Default for NafConfig {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256],
            batch_size: 64,
            // Table I: lr 1e-3, tau 1e-3, the squared TD error; see RewardConfig's default.
            learning_rate: 2.5e-4,
            gamma: 0.99,
            tau: 0.005,
            // Not in the paper: the last update's greedy policy is one noisy sample; an
            // average over about the last 10,000 updates is a steadier one to evaluate
            // (docs/results/naf-comau.md has the comparison).
            average_rate: 1e-4,
            grad_clip: 1.0,
            log_diag_clamp: 5.0,
            huber_loss: true,
            replay_capacity: 1_000_000,
            warmup: 1_000,
            updates_per_step: 1,
            threads: 1,
            mu_penalty: 0.0,
            mu_bound: 2.0,
            bc_weight: 0.0,
        }
    }
}

/// Kind of exploration noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NoiseKind {
    /// Ornstein-Uhlenbeck process.
    #[default]
    Ou,
    /// Brownian motion (a random walk).
    Brownian,
    /// No noise.
    None,
}

/// Exploration noise (docs/design.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Process kind.
    pub kind: NoiseKind,
    /// Initial scale (Table I: 1).
    pub scale: f64,
    /// Per-episode decay factor of the scale (Table I: 0.01).
    pub decay: f64,
    /// Floor under the decayed scale (Table I: none, 0): keeps some exploration in long runs.
    pub min_scale: f64,
    /// OU mean-reversion rate.
    pub theta: f64,
    /// OU / Brownian step standard deviation.
    pub sigma: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            kind: NoiseKind::Ou,
            scale: 1.0,
            decay: 0.01,
            // Not in Table I: a floor keeps some exploration once the decay (1 % per episode)
            // would have all but stopped it, from about episode 230 (docs/results/naf-comau.md,
            // has the seeds with and without it).
            min_scale: 0.1,
            theta: 0.15,
            sigma: 0.2,
        }
    }
}

/// Seeds, episode counts and output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Master seed of the run.
    pub seed: u64,
    /// Training episodes, the most a run trains: the paper's 650 times 1.5 by default, the time
    /// a run that `until_solved` has not stopped by the paper's budget may go on for
    /// (docs/results/main-command.md).
    pub episodes: u32,
    /// Episodes of an evaluation (docs/design.md §7).
    pub eval_episodes: u32,
    /// Seed of the fixed evaluation episodes, shared by every evaluation and baseline.
    pub eval_seed: u64,
    /// Evaluate the greedy policy every this many training episodes into `eval_curve.csv`
    /// (0: only at the end).
    pub eval_every: u32,
    /// Episodes of each of those evaluations.
    pub eval_curve_episodes: u32,
    /// train-sync and the learner stop early once the averaged policy solves the task on
    /// episodes of its own (checked every `eval_every` episodes): no collision and reach >=
    /// `solved_reach`. On by default: the policy a run ends with has passed a check of its
    /// own, or has had every episode of the budget (comau only; a pendulum run never stops).
    pub until_solved: bool,
    /// Episodes of that check: their own seed stream, never the evaluation or held-out ones.
    /// 1,000, so that a policy short of `solved_reach` seldom passes by luck (at 200, a
    /// policy that then reached 0.94 on the held-out episodes had passed at 0.98:
    /// docs/results/main-command.md); a check costs about a third of a second.
    pub stop_episodes: u32,
    /// Reach rate on the stop episodes that counts as solved: above setting iv's goal (0.95),
    /// since the 100 evaluation episodes that judge the stop measure reach only to about
    /// +-0.02 (at 0.95 on 100 stop episodes, 2 of 3 stops were wrong: docs/results/until-solved.md).
    pub solved_reach: f64,
    /// Obstacle behaviours the stop check plays besides the setting's own motion, each on the
    /// same `stop_episodes` (by a check that nearly solved the setting's own,
    /// `stop_behaviours_reach`): solved also needs a collision rate of at most `stop_collision`
    /// under every one of them. By default setting v's adversary, which catches the policies
    /// that keep clear of setting iv's paths but not of an obstacle that comes at the arm
    /// (docs/results/main-command.md). Empty: the setting alone.
    pub stop_behaviours: Vec<Behaviour>,
    /// The collision rate allowed under each of `stop_behaviours` on the stop episodes (the
    /// potential field's under the adversary: 0.05-0.06).
    pub stop_collision: f64,
    /// Reach rate on the stop episodes (with no collision) from which a check plays
    /// `stop_behaviours`, at most `solved_reach`: below it, so that a run that never solves
    /// still has checks to choose its policy from by how it keeps clear of them
    /// (docs/results/main-command.md).
    pub stop_behaviours_reach: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            episodes: 975,
            eval_episodes: 100,
            eval_seed: 1_000_000,
            eval_every: 50,
            eval_curve_episodes: 20,
            until_solved: true,
            stop_episodes: 1000,
            solved_reach: 0.98,
            stop_behaviours: vec![Behaviour::Adversary, Behaviour::PursueElbow],
            stop_collision: 0.03,
            stop_behaviours_reach: 0.975,
        }
    }
}

/// One invalid field.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// Dotted path of the field, e.g. `naf.gamma`.
    pub field: String,
    /// The value found.
    pub value: String,
    /// What is allowed.
    pub allowed: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}` = {} is invalid: {}", self.field, self.value, self.allowed)
    }
}

/// Why a configuration could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML did not parse or did not match the schema.
    #[error("invalid config {origin}: {message}")]
    Parse {
        /// Where the text came from.
        origin: String,
        /// The parser's message (names the key and line).
        message: String,
    },
    /// A key asked for (`colav config --get`) that the configuration does not have.
    #[error("`{0}` is no key of the configuration (section.key, as in `colav config`'s output)")]
    NoKey(String),
    /// A `--set` override was malformed or named an unknown key.
    #[error("invalid override `{text}`: {message}")]
    Override {
        /// The override as given.
        text: String,
        /// What is wrong.
        message: String,
    },
    /// One or more fields hold values outside their range.
    #[error("invalid configuration:\n{}", list(.0))]
    Invalid(Vec<FieldError>),
}

fn list(errors: &[FieldError]) -> String {
    errors.iter().map(|e| format!("  - {e}")).collect::<Vec<_>>().join("\n")
}

impl Config {
    /// The defaults for a task: [`Config::default`] for the COMAU arm; for Pendulum-v1 the
    /// learning constants it was validated with (Table I's lr and tau, squared TD error, the
    /// online weights evaluated, no noise floor), its 200-step episodes, rewards scaled by 0.1
    /// (they lie in [-16.3, 0]) and 250 episodes.
    pub fn preset(kind: EnvKind) -> Self {
        let mut c = Self::default();
        c.env.kind = kind;
        if kind == EnvKind::Pendulum {
            c.env.episode_steps = 200;
            c.reward.scale = 0.1;
            c.naf.learning_rate = 1e-3;
            c.naf.tau = 1e-3;
            c.naf.huber_loss = false;
            // Its figures were measured with the online weights; a 10,000-update average
            // would lag its learning curve, which is evaluated every 5,000 steps.
            c.naf.average_rate = 1.0;
            c.noise.min_scale = 0.0;
            c.run.episodes = 250;
            // Nothing solves Pendulum-v1 (its return has no goal to meet): every episode trains.
            c.run.until_solved = false;
            c.run.eval_episodes = 20;
            c.run.eval_every = 25;
            c.run.eval_curve_episodes = 10;
        }
        c
    }

    /// Parses TOML text; unspecified keys take their defaults, unknown keys are errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text)
            .map_err(|e| ConfigError::Parse { origin: origin.to_string(), message: e.to_string() })
    }

    /// Reads a TOML file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Io { path: path.display().to_string(), source })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The full configuration as TOML that loads back unchanged.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a Config always serialises")
    }

    /// The value of `section.key`, as `--set` takes it: a string bare, anything else as TOML
    /// (for scripts, which then need not read TOML themselves).
    pub fn value(&self, path: &str) -> Result<String, ConfigError> {
        let root = toml::Value::try_from(self).expect("a Config always serialises");
        let value = path.split_once('.').and_then(|(section, key)| root.get(section)?.get(key));
        match value.ok_or_else(|| ConfigError::NoKey(path.to_string()))? {
            toml::Value::String(s) => Ok(s.clone()),
            v => Ok(v.to_string()),
        }
    }

    /// Applies one `section.key=value` override; `value` is TOML (a bare word is a string).
    pub fn apply_override(&mut self, text: &str) -> Result<(), ConfigError> {
        let err = |message: String| ConfigError::Override { text: text.to_string(), message };
        let (path, raw) =
            text.split_once('=').ok_or_else(|| err("expected section.key=value".into()))?;
        let path = path.trim();
        let keys: Vec<&str> = path.split('.').collect();
        if keys.len() != 2 || keys.iter().any(|k| k.is_empty()) {
            return Err(err(format!("`{path}` is not of the form section.key")));
        }
        let value = parse_toml_value(raw.trim());
        let mut root = toml::Value::try_from(&*self).expect("a Config always serialises");
        let table = root.as_table_mut().expect("a Config is a table");
        let Some(section) = table.get_mut(keys[0]).and_then(|s| s.as_table_mut()) else {
            let sections: Vec<&String> = table.keys().collect();
            return Err(err(format!("unknown section `{}`; sections: {sections:?}", keys[0])));
        };
        if !section.contains_key(keys[1]) {
            let known: Vec<&String> = section.keys().collect();
            return Err(err(format!(
                "unknown key `{}` in [{}]; keys: {known:?}",
                keys[1], keys[0]
            )));
        }
        section.insert(keys[1].to_string(), value);
        *self = root.try_into().map_err(|e: toml::de::Error| err(e.message().to_string()))?;
        Ok(())
    }

    /// Validates the whole configuration, each section and then `task_checks` (the checks of
    /// the task it names, e.g. the robot's reach), and returns it as a [`Valid`] one, the only
    /// kind the runners take. `colav_episode::validate` is the entry point that picks the
    /// task's checks.
    pub fn validated(
        self,
        task_checks: impl FnOnce(&Config) -> Vec<FieldError>,
    ) -> Result<Valid, ConfigError> {
        let mut errors = self.check();
        errors.extend(task_checks(&self));
        if errors.is_empty() { Ok(Valid(self)) } else { Err(ConfigError::Invalid(errors)) }
    }

    /// The errors of every section and of the rules that span sections.
    fn check(&self) -> Vec<FieldError> {
        let mut errors = Vec::new();
        self.scene().check(&mut errors);
        self.naf.check(&mut Checker::new("naf", &mut errors));
        self.noise.check(&mut Checker::new("noise", &mut errors));
        self.run.check(&mut Checker::new("run", &mut errors));
        self.actors.check(&mut Checker::new("actors", &mut errors));
        self.learner.check(&mut Checker::new("learner", &mut errors));
        self.transport.check(&mut Checker::new("transport", &mut errors));
        errors
    }

    /// The sections the simulator runs on.
    pub fn scene(&self) -> Scene {
        Scene {
            env: self.env.clone(),
            target: self.target.clone(),
            obstacle: self.obstacle.clone(),
            reward: self.reward.clone(),
            controllers: self.controllers,
            safety: self.safety,
            shield: self.shield,
        }
    }

    /// This configuration as its policy learns and is judged while it learns (the training's
    /// episodes, its learning curve, its stop checks): without the safety layer's backup gate
    /// (`safety.backup_steps`), a runtime monitor over the policy learned, whose rollouts
    /// would cost the actors and the checks some twentyfold (docs/results/main-command.md);
    /// and without the shield unless `shield.train` asks for it.
    pub fn as_trained(&self) -> Config {
        let mut c = self.clone();
        c.safety.backup_steps = 0;
        c.shield.enabled &= c.shield.train;
        c
    }

    /// The sections the training episodes run on: [`Config::as_trained`]'s scene, with the
    /// obstacle drawing its behaviour from `obstacle.train_behaviours` where that names any.
    pub fn training_scene(&self) -> Scene {
        let mut s = self.as_trained().scene();
        if !self.obstacle.train_behaviours.is_empty() {
            s.obstacle.behaviour = Behaviour::Mixture;
            s.obstacle.mixture = self.obstacle.train_behaviours.clone();
        }
        s
    }
}

/// A configuration that passed every check of its task; made only by [`Config::validated`].
#[derive(Debug, Clone, PartialEq)]
pub struct Valid(Config);

impl Valid {
    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.0
    }

    /// Back to a plain configuration (to change it, then validate again).
    pub fn into_inner(self) -> Config {
        self.0
    }
}

impl std::ops::Deref for Valid {
    type Target = Config;
    fn deref(&self) -> &Config {
        &self.0
    }
}

/// The sections that describe the task the arm faces: all the simulator needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Simulation and episode settings.
    pub env: EnvConfig,
    /// Where targets are drawn.
    pub target: TargetConfig,
    /// The moving sphere.
    pub obstacle: ObstacleConfig,
    /// Reward weights.
    pub reward: RewardConfig,
    /// The classic controllers' gains (they act in the scene: a residual task's base).
    pub controllers: ControllersConfig,
    /// The safety filter on the agent's commands.
    pub safety: SafetyConfig,
    /// The reachability shield, the last stage before the arm.
    pub shield: ShieldConfig,
}

impl Scene {
    /// The errors of its sections and of the rules between them (the obstacle above the floor).
    pub fn check(&self, errors: &mut Vec<FieldError>) {
        self.env.check(&mut Checker::new("env", errors));
        self.target.check(&mut Checker::new("target", errors));
        self.obstacle.check(&mut Checker::new("obstacle", errors));
        self.reward.check(&mut Checker::new("reward", errors));
        self.controllers.check(&mut Checker::new("controllers", errors));
        self.safety.check(&mut Checker::new("safety", errors));
        self.shield.check(&mut Checker::new("shield", errors), self.env.dt);
        Checker::new("reward", errors).rule(
            "target_window",
            self.reward.target_window,
            self.reward.target_window <= 0.0 || self.env.state.holds_time(),
            format!(
                "a window needs a state that holds the time left (env.state = \"comau-3t\"), not {}",
                self.env.state
            ),
        );
        let (window, dt) = (self.reward.target_window, self.env.dt);
        // An invalid dt has its own error; the window is not judged against it.
        let dt_checked = dt.is_finite() && dt > 0.0;
        Checker::new("reward", errors).rule(
            "target_window",
            window,
            window <= 0.0 || !dt_checked || self.env.whole_steps(window) >= 1,
            format!(
                "a window counts whole control steps, so it must be 0 (off) or at least half of env.dt ({:.3} s): a shorter one would never count the tip term",
                dt / 2.0
            ),
        );
        let (t, o) = (&self.target, &self.obstacle);
        let lowest_target = if self.env.setting.random_target() { t.random_z } else { t.fixed[2] };
        let bottom = lowest_target + o.height_above_target - o.radius;
        // A radius out of its own bounds is its own error, not the path's.
        let radius_ok = rules::obstacle_radius(&o.radius).is_none();
        Checker::new("obstacle", errors).rule(
            "height_above_target",
            o.height_above_target,
            !o.enabled || !radius_ok || bottom > 0.0,
            format!("the obstacle path does not fit: the sphere must stay above the floor, but its bottom would be at z = {bottom:.3} m"),
        );
    }
}

/// Collects the errors of one section; each check names its field once.
pub struct Checker<'a> {
    section: &'static str,
    errors: &'a mut Vec<FieldError>,
}

/// A check of one value: None when it holds, else what is allowed.
type Rule<T> = fn(&T) -> Option<String>;

/// `check!(c, section_struct.field, rule)`: checks one field, naming it by its own identifier.
macro_rules! check {
    ($c:expr, $s:ident . $f:ident, $rule:expr) => {
        $c.field(stringify!($f), &$s.$f, $rule)
    };
}

impl<'a> Checker<'a> {
    /// A checker for `section` that adds to `errors`.
    pub fn new(section: &'static str, errors: &'a mut Vec<FieldError>) -> Self {
        Self { section, errors }
    }

    /// `name` = `value` must satisfy `rule`.
    pub fn field<T: fmt::Debug>(&mut self, name: &str, value: &T, rule: Rule<T>) {
        if let Some(allowed) = rule(value) {
            self.push(name, format!("{value:?}"), allowed);
        }
    }

    /// `name` = `value` must satisfy `ok`, else `allowed` says what is.
    pub fn rule(&mut self, name: &str, value: impl fmt::Debug, ok: bool, allowed: String) {
        if !ok {
            self.push(name, format!("{value:?}"), allowed);
        }
    }

    /// Each entry of an array field, as `name[i]`.
    pub fn each(&mut self, name: &str, values: &[f64], rule: Rule<f64>) {
        for (i, v) in values.iter().enumerate() {
            if let Some(allowed) = rule(v) {
                self.push(&format!("{name}[{i}]"), format!("{v:?}"), allowed);
            }
        }
    }

    fn push(&mut self, name: &str, value: String, allowed: String) {
        let field = format!("{}.{name}", self.section);
        self.errors.push(FieldError { field, value, allowed });
    }
}

/// The rules, each with the message of what is allowed. Non-finite values (inf, NaN) are
/// named as such, not as out of range.
mod rules {
    fn finite(x: f64) -> Option<String> {
        (!x.is_finite()).then(|| "must be a finite number".to_string())
    }
    pub fn positive(x: &f64) -> Option<String> {
        finite(*x).or_else(|| (*x <= 0.0).then(|| "must be > 0".into()))
    }
    pub fn non_negative(x: &f64) -> Option<String> {
        finite(*x).or_else(|| (*x < 0.0).then(|| "must be >= 0".into()))
    }
    pub fn any_finite(x: &f64) -> Option<String> {
        finite(*x)
    }
    pub fn unit(x: &f64) -> Option<String> {
        finite(*x).or_else(|| (!(0.0..=1.0).contains(x)).then(|| "must be in [0, 1]".into()))
    }
    pub fn rate(x: &f64) -> Option<String> {
        finite(*x).or_else(|| (*x <= 0.0 || *x > 1.0).then(|| "must be in (0, 1]".into()))
    }
    pub fn open_unit(x: &f64) -> Option<String> {
        finite(*x).or_else(|| {
            (*x <= 0.0 || *x >= 1.0)
                .then(|| "must be in (0, 1): the path lies between robot and target".into())
        })
    }
    pub fn decay(x: &f64) -> Option<String> {
        finite(*x).or_else(|| (!(0.0..1.0).contains(x)).then(|| "must be in [0, 1)".into()))
    }
    pub fn range(r: &[f64; 2]) -> Option<String> {
        (!(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]))
            .then(|| "must be a finite [low, high] with low <= high".into())
    }
    /// The longest wait a configuration may name: a week. Beyond it a value is a typo, and
    /// past about 5.8e11 years it no longer converts to a `Duration` at all.
    pub const MAX_SECONDS: f64 = 7.0 * 24.0 * 3600.0;
    /// A wait in seconds: finite, > 0 and at most [`MAX_SECONDS`].
    pub fn seconds(x: &f64) -> Option<String> {
        positive(x).or_else(|| {
            (*x > MAX_SECONDS).then(|| format!("must be at most {MAX_SECONDS} (a week)"))
        })
    }
    pub fn at_least_one<T: PartialOrd + From<u8>>(x: &T) -> Option<String> {
        (*x < T::from(1)).then(|| "must be >= 1".into())
    }
    /// The widest hidden layer and the most layers: beyond these a network is a typo, and
    /// would allocate gigabytes (and size shared memory) before failing.
    pub const MAX_WIDTH: usize = 4096;
    /// See [`MAX_WIDTH`].
    pub const MAX_LAYERS: usize = 8;
    // A rule takes `&T` of the field's own type, here `Vec<usize>`.
    #[allow(clippy::ptr_arg)]
    pub fn hidden(h: &Vec<usize>) -> Option<String> {
        (h.is_empty() || h.len() > MAX_LAYERS || h.iter().any(|w| !(1..=MAX_WIDTH).contains(w)))
            .then(|| format!("must list 1 to {MAX_LAYERS} layers, each of width 1 to {MAX_WIDTH}"))
    }
    /// Transitions: 20 M of the COMAU task's take about 4.5 GB.
    pub const MAX_REPLAY: usize = 20_000_000;
    pub fn replay_capacity(n: &usize) -> Option<String> {
        (*n > MAX_REPLAY).then(|| format!("must be at most {MAX_REPLAY} transitions"))
    }
    /// A Zenoh TCP or TLS endpoint, or empty for none.
    #[allow(clippy::ptr_arg)]
    pub fn endpoint(e: &String) -> Option<String> {
        let ok = e.is_empty()
            || e.strip_prefix("tcp/")
                .or_else(|| e.strip_prefix("tls/"))
                .and_then(|a| a.rsplit_once(':'))
                .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
        (!ok).then(|| "must be empty or a Zenoh endpoint, tcp/HOST:PORT or tls/HOST:PORT".into())
    }
    /// The longest control step: a control loop's period, not a pause (an arm's runs at
    /// 1-50 ms); far beyond it the obstacle's and the arm's motion over one step leave the
    /// workspace.
    pub const MAX_DT: f64 = 1.0;
    pub fn dt(x: &f64) -> Option<String> {
        positive(x).or_else(|| (*x > MAX_DT).then(|| format!("must be at most {MAX_DT} s")))
    }
    /// The fastest obstacle: five times ISO 13855's 2.0 m/s for a person's approach.
    pub const MAX_OBSTACLE_SPEED: f64 = 10.0;
    pub fn obstacle_speed(x: &f64) -> Option<String> {
        non_negative(x).or_else(|| {
            (*x > MAX_OBSTACLE_SPEED).then(|| {
                format!("must be at most {MAX_OBSTACLE_SPEED} m/s (five times a person's 2.0)")
            })
        })
    }
    /// The largest obstacle: a ball wider than the arm is long is no obstacle near it.
    pub const MAX_OBSTACLE_RADIUS: f64 = 1.0;
    pub fn obstacle_radius(x: &f64) -> Option<String> {
        positive(x).or_else(|| {
            (*x > MAX_OBSTACLE_RADIUS).then(|| format!("must be at most {MAX_OBSTACLE_RADIUS} m"))
        })
    }
    /// The most updates per inserted transition: beyond it a learner does nothing but update
    /// and its actors stall.
    pub const MAX_REPLAY_RATIO: f64 = 1024.0;
    pub fn replay_ratio(x: &f64) -> Option<String> {
        non_negative(x).map(|m| m + " (0 runs free)").or_else(|| {
            (*x > MAX_REPLAY_RATIO)
                .then(|| format!("must be at most {MAX_REPLAY_RATIO} (0 runs free)"))
        })
    }
    /// Adam's step: beyond 1 the first update already throws the weights out of any range
    /// a network trains in.
    pub fn learning_rate(x: &f64) -> Option<String> {
        positive(x).or_else(|| (*x > 1.0).then(|| "must be at most 1".into()))
    }
    /// The reward scale shrinks rewards for the network; one that grows them is a typo and,
    /// large, makes the first TD target overflow.
    pub fn reward_scale(x: &f64) -> Option<String> {
        positive(x)
            .or_else(|| (*x > 1.0).then(|| "must be at most 1 (it shrinks the rewards)".into()))
    }
    pub fn batch_size(n: &usize) -> Option<String> {
        (*n < 1 || *n > 65_536).then(|| "must be in 1..=65536".into())
    }
}

use rules::*;

impl EnvConfig {
    /// `seconds` as whole control steps, rounded to the nearest (a `reward.target_window`, say).
    pub fn whole_steps(&self, seconds: f64) -> u32 {
        (seconds / self.dt).round() as u32
    }

    fn check(&self, c: &mut Checker) {
        let e = self;
        check!(c, e.dt, dt);
        check!(c, e.substeps, at_least_one);
        check!(c, e.episode_steps, at_least_one);
        c.each("velocity_bound", &e.velocity_bound, positive);
        c.each("accel_max", &e.accel_max, positive);
        check!(c, e.residual_scale, rate);
        check!(c, e.residual_gate, |x| non_negative(x).or_else(
            || (*x > 1.0).then(|| "must be at most 1 (a correction's largest entry)".into())
        ));
        check!(c, e.step_cost_ms, |x| non_negative(x)
            .or_else(|| (*x > 10_000.0).then(|| "must be at most 10000 (10 s a step)".into())));
    }
}

impl ControllersConfig {
    fn check(&self, c: &mut Checker) {
        let k = self;
        check!(c, k.straight_gain, positive);
        check!(c, k.apf_gain, positive);
        check!(c, k.max_tip_speed, positive);
        check!(c, k.damping, positive);
        check!(c, k.apf_eta, non_negative);
        check!(c, k.apf_influence, positive);
        check!(c, k.apf_min_clearance, positive);
        c.rule(
            "apf_min_clearance",
            k.apf_min_clearance,
            k.apf_min_clearance < k.apf_influence,
            format!("must be below apf_influence ({})", k.apf_influence),
        );
    }
}

impl TargetConfig {
    fn check(&self, c: &mut Checker) {
        let t = self;
        check!(c, t.random_x, range);
        check!(c, t.random_y, range);
        check!(c, t.fixed, |f| f.iter().any(|x| !x.is_finite()).then(|| "must be finite".into()));
        c.rule(
            "fixed[2]",
            t.fixed[2],
            t.fixed[2] > 0.0 || !t.fixed[2].is_finite(),
            "must be > 0 m (above the floor)".into(),
        );
        check!(c, t.random_z, |z| positive(z).map(|m| m + " m (above the floor)"));
        check!(c, t.reach_radius, positive);
    }
}

impl ObstacleConfig {
    fn check(&self, c: &mut Checker) {
        let o = self;
        check!(c, o.radius, obstacle_radius);
        check!(c, o.speed, obstacle_speed);
        check!(c, o.path_length, non_negative);
        check!(c, o.crossing_fraction, open_unit);
        check!(c, o.height_above_target, any_finite);
        check!(c, o.event_rate, non_negative);
        check!(c, o.reverse_probability, unit);
        check!(c, o.stop_min, non_negative);
        c.rule(
            "stop_max",
            o.stop_max,
            o.stop_max.is_finite() && o.stop_max >= o.stop_min,
            "must be >= obstacle.stop_min".into(),
        );
        c.each("adversary_min", &o.adversary_min, any_finite);
        c.each("adversary_max", &o.adversary_max, any_finite);
        for i in 0..3 {
            c.rule(
                &format!("adversary_max[{i}]"),
                o.adversary_max[i],
                o.adversary_max[i] > o.adversary_min[i]
                    || o.adversary_max[i].is_nan()
                    || o.adversary_min[i].is_nan(),
                format!("must be > obstacle.adversary_min[{i}]"),
            );
        }
        c.rule(
            "mixture",
            &o.mixture,
            !o.mixture.is_empty() && !o.mixture.contains(&Behaviour::Mixture),
            "must name at least one behaviour, and not mixture".into(),
        );
        c.rule(
            "train_behaviours",
            &o.train_behaviours,
            !o.train_behaviours.contains(&Behaviour::Mixture),
            "must not name mixture (name the behaviours to draw from)".into(),
        );
    }
}

impl RewardConfig {
    fn check(&self, c: &mut Checker) {
        let r = self;
        check!(c, r.c1, non_negative);
        check!(c, r.c2, non_negative);
        check!(c, r.c3, non_negative);
        check!(c, r.delta, positive);
        check!(c, r.p, positive);
        check!(c, r.d_ref, positive);
        check!(c, r.scale, reward_scale);
        check!(c, r.contact, non_negative);
        check!(c, r.penetration, non_negative);
        check!(c, r.path, non_negative);
        check!(c, r.target_window, non_negative);
    }
}

impl NafConfig {
    /// The threads an update runs on: `threads`, or every core for 0.
    pub fn update_threads(&self) -> usize {
        match self.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        }
    }

    fn check(&self, c: &mut Checker) {
        let n = self;
        check!(c, n.hidden, hidden);
        check!(c, n.batch_size, batch_size);
        check!(c, n.learning_rate, learning_rate);
        check!(c, n.gamma, unit);
        check!(c, n.tau, rate);
        check!(c, n.average_rate, |x| rate(x).map(|m| m + " (1: evaluate the online weights)"));
        check!(c, n.grad_clip, |x| non_negative(x).map(|m| m + " (0 disables)"));
        check!(c, n.log_diag_clamp, positive);
        check!(c, n.mu_penalty, |x| non_negative(x).map(|m| m + " (0 disables)"));
        check!(c, n.mu_bound, positive);
        check!(c, n.bc_weight, |x| non_negative(x).map(|m| m + " (0 disables)"));
        check!(c, n.replay_capacity, replay_capacity);
        c.rule(
            "replay_capacity",
            n.replay_capacity,
            n.replay_capacity >= n.batch_size,
            "must be >= naf.batch_size".into(),
        );
        check!(c, n.updates_per_step, at_least_one);
    }
}

impl NoiseConfig {
    fn check(&self, c: &mut Checker) {
        let z = self;
        check!(c, z.scale, non_negative);
        check!(c, z.decay, decay);
        check!(c, z.min_scale, non_negative);
        check!(c, z.theta, non_negative);
        check!(c, z.sigma, non_negative);
    }
}

impl RunConfig {
    fn check(&self, c: &mut Checker) {
        let u = self;
        check!(c, u.episodes, at_least_one);
        check!(c, u.eval_episodes, at_least_one);
        check!(c, u.stop_episodes, at_least_one);
        check!(c, u.solved_reach, rate);
        check!(c, u.stop_collision, unit);
        check!(c, u.stop_behaviours_reach, rate);
        c.rule(
            "stop_behaviours_reach",
            u.stop_behaviours_reach,
            u.stop_behaviours_reach <= u.solved_reach,
            format!(
                "must be at most run.solved_reach ({}): a check that passes plays them",
                u.solved_reach
            ),
        );
        c.rule(
            "stop_behaviours",
            &u.stop_behaviours,
            !u.stop_behaviours.contains(&Behaviour::Mixture),
            "must not name mixture (name the behaviours to check)".into(),
        );
        let checked = !u.until_solved || u.eval_every >= 1;
        c.rule("until_solved", u.until_solved, checked, "needs run.eval_every >= 1".into());
    }
}

impl ActorsConfig {
    fn check(&self, c: &mut Checker) {
        let a = self;
        check!(c, a.count, |n| (!(1..=64).contains(n)).then(|| "must be in 1..=64".into()));
        check!(c, a.noise_scales, |v| v
            .iter()
            .any(|x| non_negative(x).is_some())
            .then(|| "must all be finite and >= 0".into()));
        check!(c, a.send_wait_ms, |n| (!(1..=60_000).contains(n))
            .then(|| "must be in 1..=60000".into()));
        check!(c, a.queue_batches, |n| (!(1..=1024).contains(n))
            .then(|| "must be in 1..=1024".into()));
        check!(c, a.learner_patience_seconds, seconds);
    }
}

impl TransportConfig {
    fn check(&self, c: &mut Checker) {
        let t = self;
        check!(c, t.listen, endpoint);
        check!(c, t.connect, endpoint);
        check!(c, t.window_batches, |n| (!(1..=1024).contains(n))
            .then(|| "must be in 1..=1024".into()));
        check!(c, t.weights_every_ms, |n| (*n > 60_000).then(|| "must be at most 60000".into()));
        let valid = endpoint(&t.listen).is_none();
        let tls = t.listen.starts_with("tls/");
        let open = !t.listen.is_empty()
            && valid
            && !is_loopback(&t.listen)
            && (t.credentials.is_empty() || !tls);
        c.rule(
            "insecure",
            t.insecure,
            !open || t.insecure,
            "must be true to listen beyond this machine (transport.listen) without both transport.credentials and a tls/ endpoint: launch.sh --listen makes the credentials and the TLS certificates; or say --insecure".into(),
        );
        for (name, e) in [("listen", &t.listen), ("connect", &t.connect)] {
            c.rule(
                "credentials",
                &t.credentials,
                !e.starts_with("tls/") || !t.credentials.is_empty(),
                format!("must name the credentials file (with ca.pem, cert.pem and key.pem beside it) for the tls/ endpoint transport.{name}"),
            );
        }
    }
}

impl LearnerConfig {
    fn check(&self, c: &mut Checker) {
        let l = self;
        check!(c, l.replay_ratio, replay_ratio);
        check!(c, l.ratio_tolerance, positive);
        check!(c, l.publish_every, at_least_one);
        check!(c, l.checkpoint_seconds, seconds);
        check!(c, l.metrics_seconds, seconds);
        check!(c, l.no_actor_seconds, seconds);
    }
}

/// Whether a Zenoh endpoint `tcp/HOST:PORT` listens on this machine only.
pub fn is_loopback(endpoint: &str) -> bool {
    let host = endpoint
        .strip_prefix("tcp/")
        .or_else(|| endpoint.strip_prefix("tls/"))
        .and_then(|a| a.rsplit_once(':'))
        .map_or("", |(h, _)| h.trim_start_matches('[').trim_end_matches(']'));
    host == "localhost" || host.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// Reads a value as TOML; anything that is not TOML is taken as a bare string.
fn parse_toml_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t.remove("v").expect("parsed table has v"),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn loopback_endpoints_are_told_apart() {
        for e in ["tcp/127.0.0.1:7447", "tcp/localhost:1", "tcp/[::1]:7447", "tcp/127.3.2.1:9"] {
            assert!(is_loopback(e), "{e}");
        }
        for e in ["tcp/0.0.0.0:7447", "tcp/10.0.0.2:7447", "tcp/example.com:7447", "tcp/[::]:1"] {
            assert!(!is_loopback(e), "{e}");
        }
    }

    use super::*;

    /// The section checks alone (the robot's come from colav-env).
    fn validate(cfg: &Config) -> Result<Valid, ConfigError> {
        cfg.clone().validated(|_| Vec::new())
    }

    fn invalid_fields(cfg: &Config) -> Vec<String> {
        match validate(cfg) {
            Err(ConfigError::Invalid(v)) => v.into_iter().map(|e| e.field).collect(),
            Err(e) => panic!("unexpected error {e}"),
            Ok(_) => vec![],
        }
    }

    #[test]
    fn defaults_are_table_one_and_valid() {
        let c = Config::default();
        validate(&c).unwrap();
        assert_eq!((c.reward.c3, c.reward.p), (60.0, 8.0));
        let slope = c.reward.c1 * c.reward.delta;
        assert!((slope - 100.0).abs() < 0.02, "Table I's slope beyond the Huber's bowl: {slope}");
        assert_eq!(c.naf.gamma, 0.99);
        assert_eq!((c.noise.scale, c.noise.decay), (1.0, 0.01));
        assert_eq!((c.env.dt, c.env.episode_steps), (0.05, 360));
    }

    #[test]
    fn table1_file_restores_the_paper_where_defaults_depart() {
        let c = Config::from_toml_str(include_str!("../table1.toml"), "table1.toml").unwrap();
        validate(&c).unwrap();
        assert_eq!((c.reward.c2, c.reward.d_ref, c.reward.scale), (100.0, 0.2, 1e-3));
        assert_eq!((c.reward.c1, c.reward.delta), (1000.0, 0.1));
        assert_eq!((c.naf.learning_rate, c.naf.tau, c.naf.huber_loss), (1e-3, 1e-3, false));
        assert_eq!(c.naf.average_rate, 1.0, "the paper acts with the online weights");
        let d = Config::default();
        assert_ne!((d.reward.d_ref, d.reward.scale), (c.reward.d_ref, c.reward.scale));
        assert_eq!(c.noise.min_scale, 0.0, "Table I's noise decays without a floor");
        assert!(!c.safety.enabled, "the paper's agent drives the arm without a safety filter");
        let (reward, naf, noise) = (d.reward.clone(), d.naf.clone(), d.noise.clone());
        assert_eq!(Config { reward, naf, noise, safety: d.safety, ..c.clone() }, d);
    }

    #[test]
    fn a_file_without_a_safety_section_predates_the_filter() {
        assert!(Config::default().safety.enabled);
        let old = Config::from_toml_str("[env]\nsetting = \"iv\"\n", "old").unwrap();
        assert!(
            !old.safety.enabled,
            "models and runs from before the filter keep acting without it"
        );
        let on = Config::from_toml_str("[safety]\nrate = 2.0\n", "new").unwrap();
        assert!(on.safety.enabled && on.safety.rate == 2.0);
        let mut c = Config::default();
        c.apply_override("obstacle.behaviour=pursue-tip").unwrap();
        assert_eq!(c.obstacle.behaviour, Behaviour::PursueTip);
        let e = c.apply_override("obstacle.behaviour=chase").unwrap_err().to_string();
        assert!(e.contains("obstacle.behaviour"), "{e}");
        for (text, field) in [
            ("safety.rate=0", "safety.rate"),
            ("safety.margin=-0.1", "safety.margin"),
            ("safety.rate=inf", "safety.rate"),
        ] {
            let mut c = Config::default();
            c.apply_override(text).unwrap();
            let errors = c.check();
            assert!(errors.iter().any(|e| e.field == field), "{text}: {errors:?}");
        }
    }

    #[test]
    fn defaults_round_trip_through_toml() {
        let c = Config::default();
        let back = Config::from_toml_str(&c.to_toml(), "test").unwrap();
        assert_eq!(c, back);
    }

    #[test]
    fn modified_config_round_trips() {
        let mut c = Config::default();
        c.apply_override("env.setting=ii").unwrap();
        c.apply_override("naf.hidden=[64, 32]").unwrap();
        c.apply_override("noise.kind=brownian").unwrap();
        c.apply_override("obstacle.speed=0.3125").unwrap();
        assert_eq!(c.env.setting, Setting::II);
        assert_eq!(c.naf.hidden, vec![64, 32]);
        assert_eq!(c.noise.kind, NoiseKind::Brownian);
        assert_eq!(c.obstacle.speed, 0.3125);
        assert_eq!(Config::from_toml_str(&c.to_toml(), "test").unwrap(), c);
    }

    #[test]
    fn partial_file_takes_defaults() {
        let c = Config::from_toml_str("[naf]\ngamma = 0.95\n", "test").unwrap();
        assert_eq!(c.naf.gamma, 0.95);
        assert_eq!(c.naf.tau, NafConfig::default().tau);
        assert_eq!(c.env, EnvConfig::default());
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let e = Config::from_toml_str("[naf]\ngama = 0.95\n", "test").unwrap_err();
        assert!(e.to_string().contains("gama"), "{e}");
        let e = Config::from_toml_str("[nafs]\ngamma = 0.95\n", "test").unwrap_err();
        assert!(e.to_string().contains("nafs"), "{e}");
        let mut c = Config::default();
        let e = c.apply_override("naf.gama=0.9").unwrap_err();
        assert!(e.to_string().contains("gama"), "{e}");
        let e = c.apply_override("nothing").unwrap_err();
        assert!(e.to_string().contains("section.key=value"), "{e}");
    }

    #[test]
    fn wrong_types_are_rejected_naming_the_field() {
        let mut c = Config::default();
        let e = c.apply_override("naf.batch_size=big").unwrap_err();
        assert!(e.to_string().contains("batch_size"), "{e}");
        assert_eq!(c, Config::default(), "a failed override changes nothing");
        let e = Config::from_toml_str("[env]\ndt = \"fast\"\n", "f.toml").unwrap_err();
        assert!(e.to_string().contains("dt"), "{e}");
    }

    #[test]
    fn only_the_training_scene_takes_the_training_behaviours() {
        let mut c = Config::default();
        let mut ungated = c.scene();
        ungated.safety.backup_steps = 0;
        ungated.shield.enabled = false;
        assert!(c.scene().safety.backup_steps > 0, "evaluations run the backup's gate");
        assert!(c.scene().shield.enabled, "and the shield");
        assert_eq!(c.training_scene(), ungated, "none named: the training runs the scene, ungated");
        c.shield.train = true;
        assert!(c.training_scene().shield.enabled, "shield.train: the training runs the shield");
        c.shield.train = false;
        c.apply_override(r#"obstacle.train_behaviours=["setting","random-walk"]"#).unwrap();
        let train = c.training_scene().obstacle;
        assert_eq!(train.behaviour, Behaviour::Mixture);
        assert_eq!(train.mixture, [Behaviour::Setting, Behaviour::RandomWalk]);
        assert_eq!(c.scene().obstacle.behaviour, Behaviour::Setting, "evaluations keep it");
        c.apply_override(r#"obstacle.train_behaviours=["mixture"]"#).unwrap();
        assert_eq!(invalid_fields(&c), ["obstacle.train_behaviours"]);
    }

    #[test]
    fn each_bad_value_is_named() {
        let cases: &[(&str, &str)] = &[
            ("naf.gamma=1.5", "naf.gamma"),
            ("naf.gamma=-0.1", "naf.gamma"),
            ("env.dt=0.0", "env.dt"),
            ("env.dt=-0.05", "env.dt"),
            ("env.substeps=0", "env.substeps"),
            ("naf.tau=0.0", "naf.tau"),
            ("naf.tau=1.5", "naf.tau"),
            ("naf.average_rate=0.0", "naf.average_rate"),
            ("naf.average_rate=2.0", "naf.average_rate"),
            ("naf.learning_rate=-1e-3", "naf.learning_rate"),
            ("naf.hidden=[]", "naf.hidden"),
            ("naf.batch_size=0", "naf.batch_size"),
            ("obstacle.crossing_fraction=1.2", "obstacle.crossing_fraction"),
            ("obstacle.height_above_target=-1.5", "obstacle.height_above_target"),
            ("obstacle.radius=0.0", "obstacle.radius"),
            ("obstacle.stop_min=3.0", "obstacle.stop_max"),
            ("reward.delta=0.0", "reward.delta"),
            ("reward.c1=-1.0", "reward.c1"),
            ("run.stop_collision=1.5", "run.stop_collision"),
            ("run.stop_collision=-0.1", "run.stop_collision"),
            ("run.stop_behaviours_reach=0.99", "run.stop_behaviours_reach"),
            ("safety.backup_gain=0", "safety.backup_gain"),
            ("safety.backup_distance=-0.1", "safety.backup_distance"),
            ("safety.backup_turn=-1", "safety.backup_turn"),
            ("shield.latency=-0.01", "shield.latency"),
            ("shield.latency=0.8", "shield.latency"),
            ("shield.sensing_error=-0.01", "shield.sensing_error"),
            ("shield.sensing_error=inf", "shield.sensing_error"),
            ("run.stop_behaviours_reach=-0.5", "run.stop_behaviours_reach"),
            (r#"run.stop_behaviours=["adversary","mixture"]"#, "run.stop_behaviours"),
            ("noise.decay=1.0", "noise.decay"),
            ("actors.queue_batches=0", "actors.queue_batches"),
            ("noise.min_scale=-1", "noise.min_scale"),
            ("target.random_x=[1.5, 1.0]", "target.random_x"),
            ("env.velocity_bound=[1.0, 1.0, 0.0, 1.0, 1.0, 1.0]", "env.velocity_bound[2]"),
            ("obstacle.adversary_min=[0.3, 2.0, 0.3]", "obstacle.adversary_max[1]"),
        ];
        for (ov, field) in cases {
            let mut c = Config::default();
            c.apply_override(ov).unwrap();
            let fields = invalid_fields(&c);
            assert_eq!(fields, vec![field.to_string()], "override {ov}");
            let msg = validate(&c).unwrap_err().to_string();
            assert!(msg.contains(field) && msg.contains("must"), "{msg}");
        }
    }

    #[test]
    fn a_state_layout_is_named_or_refused_with_the_known_ones() {
        let mut c = Config::default();
        c.apply_override("env.state=\"comau-3\"").unwrap();
        assert_eq!(c.env.state, StateLayout::Comau3);
        c.apply_override("env.state=comau-2").unwrap();
        assert_eq!(c.env.state, StateLayout::Comau2);
        c.apply_override("env.state=comau-3t").unwrap();
        assert_eq!(c.env.state, StateLayout::Comau3t);
        let msg = c.apply_override("env.state=comau-9").unwrap_err().to_string();
        assert!(msg.contains("comau-9") && msg.contains("comau-3t"), "{msg}");
    }

    #[test]
    fn a_residual_names_a_controller_or_is_refused_with_the_known_ones() {
        let mut c = Config::default();
        assert_eq!(c.env.residual, Residual::None);
        c.apply_override("env.residual=apf").unwrap();
        assert_eq!(c.env.residual, Residual::Apf);
        let msg = c.apply_override("env.residual=pid").unwrap_err().to_string();
        assert!(msg.contains("pid") && msg.contains("straight"), "{msg}");
    }

    #[test]
    fn the_new_bounds_are_refused_naming_the_field() {
        let cases: &[(&str, &str, &str)] = &[
            ("naf.hidden=[100000]", "naf.hidden", "width 1 to 4096"),
            ("naf.hidden=[8, 8, 8, 8, 8, 8, 8, 8, 8]", "naf.hidden", "1 to 8 layers"),
            ("naf.hidden=[0, 8]", "naf.hidden", "width 1 to 4096"),
            ("naf.replay_capacity=1000000000", "naf.replay_capacity", "at most"),
            ("naf.batch_size=1000000", "naf.batch_size", "1..=65536"),
            ("env.dt=inf", "env.dt", "finite"),
            ("naf.learning_rate=nan", "naf.learning_rate", "finite"),
            ("obstacle.speed=-inf", "obstacle.speed", "finite"),
            ("reward.c1=inf", "reward.c1", "finite"),
            ("actors.learner_patience_seconds=0", "actors.learner_patience_seconds", "> 0"),
            ("learner.no_actor_seconds=-1", "learner.no_actor_seconds", "> 0"),
            ("actors.learner_patience_seconds=1e300", "actors.learner_patience_seconds", "a week"),
            ("learner.checkpoint_seconds=1e12", "learner.checkpoint_seconds", "a week"),
            ("actors.send_wait_ms=100000", "actors.send_wait_ms", "1..=60000"),
            ("transport.listen=tcp/0.0.0.0:7447", "transport.insecure", "--insecure"),
            ("transport.connect=tls/10.0.0.1:7447", "transport.credentials", "tls/"),
            ("env.step_cost_ms=-1", "env.step_cost_ms", ">= 0"),
            ("env.residual_scale=0", "env.residual_scale", "(0, 1]"),
            ("env.residual_scale=1.5", "env.residual_scale", "(0, 1]"),
            ("env.residual_gate=-0.1", "env.residual_gate", ">= 0"),
            ("env.residual_gate=2", "env.residual_gate", "at most 1"),
            ("reward.target_window=-1", "reward.target_window", ">= 0"),
            ("reward.target_window=2", "reward.target_window", "comau-3t"),
            ("controllers.apf_gain=0", "controllers.apf_gain", "> 0"),
            ("controllers.apf_eta=-1", "controllers.apf_eta", ">= 0"),
            (
                "controllers.apf_min_clearance=0.2",
                "controllers.apf_min_clearance",
                "below apf_influence (0.1)",
            ),
            ("transport.listen=\"udp/1.2.3.4:5\"", "transport.listen", "tcp/HOST:PORT"),
            ("transport.connect=\"tcp/host\"", "transport.connect", "tcp/HOST:PORT"),
            ("transport.connect=\"tcp/:80\"", "transport.connect", "tcp/HOST:PORT"),
            ("transport.window_batches=0", "transport.window_batches", "1..=1024"),
            ("env.dt=1e300", "env.dt", "at most 1 s"),
            ("obstacle.speed=1e300", "obstacle.speed", "at most 10 m/s"),
            ("obstacle.radius=1e300", "obstacle.radius", "at most 1 m"),
            ("learner.replay_ratio=1e300", "learner.replay_ratio", "at most 1024"),
            ("reward.scale=1e300", "reward.scale", "at most 1"),
            ("naf.learning_rate=1e300", "naf.learning_rate", "at most 1"),
        ];
        for (ov, field, says) in cases {
            let mut c = Config::default();
            c.apply_override(ov).unwrap();
            assert_eq!(invalid_fields(&c), vec![field.to_string()], "override {ov}");
            let msg = validate(&c).unwrap_err().to_string();
            assert!(msg.contains(field) && msg.contains(says), "{ov}: {msg}");
        }
    }

    #[test]
    fn a_target_window_shorter_than_half_a_step_is_refused() {
        let mut c = Config::default();
        c.apply_override("env.state=comau-3t").unwrap();
        c.apply_override("reward.target_window=0.02").unwrap();
        assert_eq!(invalid_fields(&c), vec!["reward.target_window"]);
        let msg = validate(&c).unwrap_err().to_string();
        assert!(msg.contains("half of env.dt (0.025 s)"), "{msg}");
        c.apply_override("reward.target_window=0.025").unwrap();
        assert!(invalid_fields(&c).is_empty(), "half a step rounds to one");
    }

    #[test]
    fn every_error_is_listed_at_once() {
        let mut c = Config::default();
        for ov in ["naf.gamma=2", "env.dt=0", "actors.count=0"] {
            c.apply_override(ov).unwrap();
        }
        assert_eq!(invalid_fields(&c), vec!["env.dt", "naf.gamma", "actors.count"]);
    }

    #[test]
    fn setting_parses_roman_and_arabic() {
        assert_eq!("iv".parse::<Setting>().unwrap(), Setting::IV);
        assert_eq!("3".parse::<Setting>().unwrap(), Setting::III);
        assert!("vi".parse::<Setting>().is_err());
        for s in Setting::ALL {
            assert_eq!(s.name().parse::<Setting>().unwrap(), s);
        }
    }
}
