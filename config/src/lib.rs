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

use serde::{Deserialize, Serialize};

/// `check!(c, section_struct.field, rule)`: checks one field, naming it by its own identifier.
macro_rules! check {
    ($c:expr, $s:ident . $f:ident, $rule:expr) => {
        $c.field(stringify!($f), &$s.$f, $rule)
    };
}

mod actors;
mod behaviour;
mod checker;
mod controllers;
mod env;
mod learner;
mod naf;
mod noise;
mod obstacle;
mod reward;
mod rules;
mod run;
mod safety;
mod setting;
mod shield;
mod target;
#[cfg(test)]
mod tests;
mod transport;

pub use actors::ActorsConfig;
pub use behaviour::Behaviour;
pub use checker::Checker;
pub use controllers::ControllersConfig;
pub use env::{EnvConfig, EnvKind, Residual, StateLayout};
pub use learner::LearnerConfig;
pub use naf::NafConfig;
pub use noise::{NoiseConfig, NoiseKind};
pub use obstacle::ObstacleConfig;
pub use reward::RewardConfig;
pub use run::RunConfig;
pub use safety::SafetyConfig;
pub use setting::{ObstacleMotion, Setting};
pub use shield::{MAX_LATENCY_STEPS, ShieldConfig, ShieldMode};
pub use target::TargetConfig;
pub use transport::{TransportConfig, is_loopback};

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

/// Reads a value as TOML; anything that is not TOML is taken as a bare string.
fn parse_toml_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t.remove("v").expect("parsed table has v"),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}
