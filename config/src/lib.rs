//! One typed configuration for every colav process.
//!
//! Defaults are the paper's Table I (Sangiovanni et al., ECC 2018) plus the values of
//! `shared/DESIGN.md`, except six constants measured not to learn the task and two additions
//! the paper does not have, `naf.average_rate` and `noise.min_scale` (`config/table1.toml`
//! restores the paper; README says why). A configuration is built from the
//! defaults, then a TOML file (unknown keys are rejected), then `section.key=value` overrides,
//! and is validated as a whole; every error names the field, the bad value and what is allowed.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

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
}

/// The actor processes (DESIGN.md §5).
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
    /// fresh when the replay ratio holds inserts back (at 8, actors acted with weights ~1,000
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

/// The learner process (DESIGN.md §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    /// Sampled transitions per inserted transition (Algorithm 1: batch_size); 0 runs free.
    pub replay_ratio: f64,
    /// How far, in sampled transitions, the ratio may drift before inserts or updates wait.
    pub ratio_tolerance: f64,
    /// Broadcast the weights every this many updates.
    pub publish_every: u64,
    /// Write model.safetensors every this many seconds (and at the end).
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
            // One update per transition, as train-sync does (Algorithm 1): at 32 the learner
            // did half the updates and, at the default learning rate, ended at reach 0.11
            // against 0.88 (setting iv, `./launch.sh --actors 2`, while one actor starved).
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

/// Simulation and episode settings (DESIGN.md §1–2).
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
        }
    }
}

/// Where the target lies (DESIGN.md §2).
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
    /// Tip within this distance of the target counts as reached (DESIGN.md §7), metres.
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

/// The moving sphere and its path (DESIGN.md §2).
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
        }
    }
}

/// Reward weights: r = -(c1 Huber_delta(d_T) + c2 |a|^2 + c3 (d_ref / (d_O + d_ref))^p).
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
}

impl Default for RewardConfig {
    fn default() -> Self {
        // Table I but for c2 (100), d_ref (0.2) and scale (1e-3): with those the agent stalls
        // off the target (README, "NAF on the COMAU task"; config/table1.toml restores them).
        Self { c1: 1000.0, c2: 50.0, c3: 60.0, delta: 0.1, p: 8.0, d_ref: 0.1, scale: 0.02 }
    }
}

/// NAF network and learning constants (DESIGN.md §4).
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
            // Not in the paper: over ~10,000 updates (28 episodes) the average's greedy policy
            // reaches more targets than the last online weights (README, COMAU section).
            average_rate: 1e-4,
            grad_clip: 1.0,
            log_diag_clamp: 5.0,
            huber_loss: true,
            replay_capacity: 1_000_000,
            warmup: 1_000,
            updates_per_step: 1,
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

/// Exploration noise (DESIGN.md §4).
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
            // Not in Table I: with the averaged weights, a floor of 0.1 (reached at episode
            // ~230) raised setting iv's reach at seeds 0-5 from 0.94 to 0.96 on average, and
            // from 0.93 to 0.96 on held-out episodes (README, COMAU section).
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
    /// Training episodes (the paper: 650).
    pub episodes: u32,
    /// Episodes of an evaluation (DESIGN.md §7).
    pub eval_episodes: u32,
    /// Seed of the fixed evaluation episodes, shared by every evaluation and baseline.
    pub eval_seed: u64,
    /// Evaluate the greedy policy every this many training episodes into `eval_curve.csv`
    /// (0: only at the end).
    pub eval_every: u32,
    /// Episodes of each of those evaluations.
    pub eval_curve_episodes: u32,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            episodes: 650,
            eval_episodes: 100,
            eval_seed: 1_000_000,
            eval_every: 50,
            eval_curve_episodes: 20,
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
    #[error("cannot read config file {path}: {source}")]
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

    /// Checks every range that does not depend on the robot model.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let mut errors = Vec::new();
        let mut check = |ok: bool, field: &str, value: String, allowed: &str| {
            if !ok {
                errors.push(FieldError {
                    field: field.to_string(),
                    value,
                    allowed: allowed.to_string(),
                });
            }
        };
        let pos = |x: f64| x.is_finite() && x > 0.0;
        let nonneg = |x: f64| x.is_finite() && x >= 0.0;
        let unit = |x: f64| x.is_finite() && (0.0..=1.0).contains(&x);
        let rate = |x: f64| pos(x) && x <= 1.0;

        let e = &self.env;
        check(pos(e.dt), "env.dt", e.dt.to_string(), "must be > 0 seconds");
        check(e.substeps >= 1, "env.substeps", e.substeps.to_string(), "must be >= 1");
        check(
            e.episode_steps >= 1,
            "env.episode_steps",
            e.episode_steps.to_string(),
            "must be >= 1",
        );
        for (i, &v) in e.velocity_bound.iter().enumerate() {
            check(pos(v), &format!("env.velocity_bound[{i}]"), v.to_string(), "must be > 0 rad/s");
        }
        for (i, &v) in e.accel_max.iter().enumerate() {
            check(pos(v), &format!("env.accel_max[{i}]"), v.to_string(), "must be > 0 rad/s^2");
        }

        let t = &self.target;
        for (name, r) in [("target.random_x", t.random_x), ("target.random_y", t.random_y)] {
            check(
                r[0].is_finite() && r[1].is_finite() && r[0] <= r[1],
                name,
                format!("{r:?}"),
                "must be a finite [low, high] with low <= high",
            );
        }
        check(
            t.fixed.iter().all(|x| x.is_finite()),
            "target.fixed",
            format!("{:?}", t.fixed),
            "must be finite",
        );
        check(
            pos(t.random_z),
            "target.random_z",
            t.random_z.to_string(),
            "must be > 0 m (above the floor)",
        );
        check(
            pos(t.fixed[2]),
            "target.fixed[2]",
            t.fixed[2].to_string(),
            "must be > 0 m (above the floor)",
        );
        check(
            pos(t.reach_radius),
            "target.reach_radius",
            t.reach_radius.to_string(),
            "must be > 0 m",
        );

        let o = &self.obstacle;
        check(pos(o.radius), "obstacle.radius", o.radius.to_string(), "must be > 0 m");
        check(nonneg(o.speed), "obstacle.speed", o.speed.to_string(), "must be >= 0 m/s");
        check(
            nonneg(o.path_length),
            "obstacle.path_length",
            o.path_length.to_string(),
            "must be >= 0 m",
        );
        check(
            o.crossing_fraction.is_finite()
                && o.crossing_fraction > 0.0
                && o.crossing_fraction < 1.0,
            "obstacle.crossing_fraction",
            o.crossing_fraction.to_string(),
            "must be in (0, 1): the path lies between robot and target",
        );
        check(
            o.height_above_target.is_finite(),
            "obstacle.height_above_target",
            o.height_above_target.to_string(),
            "must be finite",
        );
        let lowest_target = if self.env.setting.random_target() { t.random_z } else { t.fixed[2] };
        let bottom = lowest_target + o.height_above_target - o.radius;
        check(
            !o.enabled || bottom > 0.0,
            "obstacle.height_above_target",
            o.height_above_target.to_string(),
            &format!(
                "the obstacle path does not fit: the sphere must stay above the floor, but its bottom would be at z = {bottom:.3} m"
            ),
        );
        check(
            nonneg(o.event_rate),
            "obstacle.event_rate",
            o.event_rate.to_string(),
            "must be >= 0 per second",
        );
        check(
            unit(o.reverse_probability),
            "obstacle.reverse_probability",
            o.reverse_probability.to_string(),
            "must be in [0, 1]",
        );
        check(nonneg(o.stop_min), "obstacle.stop_min", o.stop_min.to_string(), "must be >= 0 s");
        check(
            o.stop_max.is_finite() && o.stop_max >= o.stop_min,
            "obstacle.stop_max",
            o.stop_max.to_string(),
            "must be >= obstacle.stop_min",
        );

        let r = &self.reward;
        for (name, v) in [("reward.c1", r.c1), ("reward.c2", r.c2), ("reward.c3", r.c3)] {
            check(nonneg(v), name, v.to_string(), "must be >= 0");
        }
        check(pos(r.delta), "reward.delta", r.delta.to_string(), "must be > 0 m");
        check(pos(r.p), "reward.p", r.p.to_string(), "must be > 0");
        check(pos(r.d_ref), "reward.d_ref", r.d_ref.to_string(), "must be > 0 m");
        check(pos(r.scale), "reward.scale", r.scale.to_string(), "must be > 0");

        let n = &self.naf;
        check(
            !n.hidden.is_empty() && n.hidden.iter().all(|&h| h >= 1),
            "naf.hidden",
            format!("{:?}", n.hidden),
            "must list at least one layer, each of width >= 1",
        );
        check(n.batch_size >= 1, "naf.batch_size", n.batch_size.to_string(), "must be >= 1");
        check(
            pos(n.learning_rate),
            "naf.learning_rate",
            n.learning_rate.to_string(),
            "must be > 0",
        );
        check(unit(n.gamma), "naf.gamma", n.gamma.to_string(), "must be in [0, 1]");
        check(rate(n.tau), "naf.tau", n.tau.to_string(), "must be in (0, 1]");
        check(
            rate(n.average_rate),
            "naf.average_rate",
            n.average_rate.to_string(),
            "must be in (0, 1] (1: evaluate the online weights)",
        );
        check(
            nonneg(n.grad_clip),
            "naf.grad_clip",
            n.grad_clip.to_string(),
            "must be >= 0 (0 disables)",
        );
        check(
            pos(n.log_diag_clamp),
            "naf.log_diag_clamp",
            n.log_diag_clamp.to_string(),
            "must be > 0",
        );
        check(
            n.replay_capacity >= n.batch_size,
            "naf.replay_capacity",
            n.replay_capacity.to_string(),
            "must be >= naf.batch_size",
        );
        check(
            n.updates_per_step >= 1,
            "naf.updates_per_step",
            n.updates_per_step.to_string(),
            "must be >= 1",
        );

        let z = &self.noise;
        check(nonneg(z.scale), "noise.scale", z.scale.to_string(), "must be >= 0");
        check(
            z.decay.is_finite() && (0.0..1.0).contains(&z.decay),
            "noise.decay",
            z.decay.to_string(),
            "must be in [0, 1)",
        );
        check(nonneg(z.min_scale), "noise.min_scale", z.min_scale.to_string(), "must be >= 0");
        check(nonneg(z.theta), "noise.theta", z.theta.to_string(), "must be >= 0");
        check(nonneg(z.sigma), "noise.sigma", z.sigma.to_string(), "must be >= 0");

        let u = &self.run;
        check(u.episodes >= 1, "run.episodes", u.episodes.to_string(), "must be >= 1");
        check(
            u.eval_episodes >= 1,
            "run.eval_episodes",
            u.eval_episodes.to_string(),
            "must be >= 1",
        );

        let a = &self.actors;
        check(
            a.count >= 1 && a.count <= 64,
            "actors.count",
            a.count.to_string(),
            "must be in 1..=64",
        );
        check(
            a.noise_scales.iter().all(|&x| nonneg(x)),
            "actors.noise_scales",
            format!("{:?}", a.noise_scales),
            "must all be >= 0",
        );
        check(
            a.send_wait_ms >= 1,
            "actors.send_wait_ms",
            a.send_wait_ms.to_string(),
            "must be >= 1",
        );
        check(
            (1..=1024).contains(&a.queue_batches),
            "actors.queue_batches",
            a.queue_batches.to_string(),
            "must be in 1..=1024",
        );
        let l = &self.learner;
        check(
            nonneg(l.replay_ratio),
            "learner.replay_ratio",
            l.replay_ratio.to_string(),
            "must be >= 0 (0 runs free)",
        );
        check(
            pos(l.ratio_tolerance),
            "learner.ratio_tolerance",
            l.ratio_tolerance.to_string(),
            "must be > 0",
        );
        check(
            l.publish_every >= 1,
            "learner.publish_every",
            l.publish_every.to_string(),
            "must be >= 1",
        );
        check(
            pos(l.checkpoint_seconds),
            "learner.checkpoint_seconds",
            l.checkpoint_seconds.to_string(),
            "must be > 0",
        );
        check(
            pos(l.metrics_seconds),
            "learner.metrics_seconds",
            l.metrics_seconds.to_string(),
            "must be > 0",
        );

        if errors.is_empty() { Ok(()) } else { Err(ConfigError::Invalid(errors)) }
    }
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
    use super::*;

    fn invalid_fields(cfg: &Config) -> Vec<String> {
        match cfg.validate() {
            Err(ConfigError::Invalid(v)) => v.into_iter().map(|e| e.field).collect(),
            Err(e) => panic!("unexpected error {e}"),
            Ok(()) => vec![],
        }
    }

    #[test]
    fn defaults_are_table_one_and_valid() {
        let c = Config::default();
        c.validate().unwrap();
        assert_eq!((c.reward.c1, c.reward.c3), (1000.0, 60.0));
        assert_eq!((c.reward.delta, c.reward.p), (0.1, 8.0));
        assert_eq!(c.naf.gamma, 0.99);
        assert_eq!((c.noise.scale, c.noise.decay), (1.0, 0.01));
        assert_eq!((c.env.dt, c.env.episode_steps), (0.05, 360));
    }

    #[test]
    fn table1_file_restores_the_paper_where_defaults_depart() {
        let c = Config::from_toml_str(include_str!("../table1.toml"), "table1.toml").unwrap();
        c.validate().unwrap();
        assert_eq!((c.reward.c2, c.reward.d_ref, c.reward.scale), (100.0, 0.2, 1e-3));
        assert_eq!((c.naf.learning_rate, c.naf.tau, c.naf.huber_loss), (1e-3, 1e-3, false));
        assert_eq!(c.naf.average_rate, 1.0, "the paper acts with the online weights");
        let d = Config::default();
        assert_ne!((d.reward.d_ref, d.reward.scale), (c.reward.d_ref, c.reward.scale));
        assert_eq!(c.noise.min_scale, 0.0, "Table I's noise decays without a floor");
        let (reward, naf, noise) = (d.reward.clone(), d.naf.clone(), d.noise.clone());
        assert_eq!(Config { reward, naf, noise, ..c.clone() }, d);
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
            ("noise.decay=1.0", "noise.decay"),
            ("actors.queue_batches=0", "actors.queue_batches"),
            ("noise.min_scale=-1", "noise.min_scale"),
            ("target.random_x=[1.5, 1.0]", "target.random_x"),
            ("env.velocity_bound=[1.0, 1.0, 0.0, 1.0, 1.0, 1.0]", "env.velocity_bound[2]"),
        ];
        for (ov, field) in cases {
            let mut c = Config::default();
            c.apply_override(ov).unwrap();
            let fields = invalid_fields(&c);
            assert_eq!(fields, vec![field.to_string()], "override {ov}");
            let msg = c.validate().unwrap_err().to_string();
            assert!(msg.contains(field) && msg.contains("must"), "{msg}");
        }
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
