//! The safety layer as a component: the filter, the backup's gate and the shield on a state
//! measured outside the simulator, for any controller (a colav policy, its ONNX export, the
//! potential field, a hand-written one).
//!
//! One call takes the arm's measured joint positions and velocities, the obstacle's track (its
//! sensed centre, its velocity if the tracker knows it, and the time since it was sensed) and
//! a command; it returns the command to send and why it differs. The shield checks against the
//! ball around the sensed centre that grows from the sensing on at the scene's
//! `obstacle.speed` (docs/design.md §3.2), so the track's age is what makes it sound: give the
//! time from the sensing to when the command takes effect. The filter and the gate, which keep
//! the arm clear and at work but guarantee nothing, take the sensed centre as where the
//! obstacle is. Without a track (`obstacle: None`) while the scene has an obstacle, the arm
//! brakes: the braking verified at the step before stays verified, since the reachable set it
//! was checked against only grows.
//!
//! ```
//! use colav_safety::{Measured, SafetyLayer, Track};
//! use nalgebra::Vector3;
//!
//! let cfg = colav_config::Config::default();
//! let mut layer = SafetyLayer::new(&cfg.scene())?;
//! let home = colav_env::robot::HOME;
//! let far = Track { position: Vector3::new(2.5, 1.5, 0.5), velocity: None, age: 0.05 };
//! let state = Measured { q: home, qd: [0.0; 6], obstacle: Some(far) };
//! let safe = layer.decide(&state, &[0.2, 0.0, 0.0, 0.0, 0.0, 0.0])?;
//! assert_eq!(safe.command, [0.2, 0.0, 0.0, 0.0, 0.0, 0.0]);
//! // The same command with the obstacle touching the tool: the shield brakes the arm.
//! let near = Track { position: Vector3::new(1.14, -0.11, 1.65), ..far };
//! let safe = layer.decide(&Measured { obstacle: Some(near), ..state }, &[0.2; 6])?;
//! assert_eq!(safe.intervention, colav_env::Intervention::Brake);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use colav_config::{ConfigError, Scene};
use colav_env::robot::{self, JOINTS};
use colav_env::{ACT_DIM, ComauEnv, Intervention};
use nalgebra::Vector3;

use crate::Sensed;

/// The obstacle as a tracker reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// Its centre when sensed, metres, in the robot's base frame (docs/design.md §1).
    pub position: Vector3<f64>,
    /// Its velocity, m/s, if known: the filter leans on it; unknown is taken as at rest.
    pub velocity: Option<Vector3<f64>>,
    /// Seconds from the sensing to when the command takes effect.
    pub age: f64,
}

/// A state measured on the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// Joint angles (DH), radians, inside the joint limits.
    pub q: [f64; JOINTS],
    /// Joint velocities, rad/s.
    pub qd: [f64; JOINTS],
    /// The obstacle's track; `None` when it is lost.
    pub obstacle: Option<Track>,
}

/// What the layer made of a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeCommand {
    /// The command to send, normalised: joint j's velocity target is this times
    /// `env.velocity_bound[j]`.
    pub command: [f64; ACT_DIM],
    /// The same in rad/s.
    pub joint_velocity: [f64; JOINTS],
    /// The last stage that changed it (`None`: sent as asked, clipped to [-1, 1]).
    pub intervention: Intervention,
    /// The shield's margin over the obstacle's reachable set, metres ([`crate::Decision`]).
    pub shield_margin: f64,
    /// The separation now over ISO 10218-2's protective separation distance S_p for the
    /// measured speeds, metres (docs/design.md §7); infinite without an obstacle.
    pub separation_margin: f64,
}

/// Why the layer refused to decide.
#[derive(Debug, thiserror::Error)]
pub enum LayerError {
    /// The configuration is not valid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An input is not a measurement the layer can act on.
    #[error("{0}")]
    Input(String),
}

/// The safety layer of a scene (its `[safety]`, `[shield]`, `[obstacle]` and `[env]` sections).
#[derive(Debug, Clone)]
pub struct SafetyLayer {
    env: ComauEnv,
}

impl SafetyLayer {
    /// The layer with `scene`'s settings, checked first.
    pub fn new(scene: &Scene) -> Result<Self, LayerError> {
        Ok(Self { env: ComauEnv::new(scene)? })
    }

    /// The scene it decides with.
    pub fn scene(&self) -> &Scene {
        self.env.scene()
    }

    /// The command to send for `command` (normalised, as colav's policies act: NaN entries as
    /// 0, each clipped to [-1, 1]) in the measured `state`.
    pub fn decide(
        &mut self,
        state: &Measured,
        command: &[f64; ACT_DIM],
    ) -> Result<SafeCommand, LayerError> {
        check(state)?;
        let scene = self.env.scene();
        let watching = scene.safety.enabled && scene.obstacle.enabled;
        let (position, velocity) = match state.obstacle {
            Some(t) => (t.position, t.velocity.unwrap_or_else(Vector3::zeros)),
            None if watching => return Ok(brake(command)),
            // Nothing to sense: the simulator's stand-in, far below the floor.
            None => self.env.obstacle_state(),
        };
        self.env.set_measured(&state.q, &state.qd, position, velocity);
        let d = match state.obstacle {
            Some(t) => crate::decide_sensed(&self.env, command, || self.sensed(&t)),
            None => crate::decide(&self.env, command),
        };
        Ok(self.output(d))
    }

    /// What the shield knows of a track: its centre, its age and the scene's bounds.
    fn sensed(&self, t: &Track) -> Sensed {
        let scene = self.env.scene();
        Sensed {
            centre: t.position,
            age: t.age,
            speed: scene.obstacle.speed,
            radius: scene.obstacle.radius,
            error: scene.shield.sensing_error,
        }
    }

    fn output(&self, d: crate::Decision) -> SafeCommand {
        let command = colav_env::as_applied(&d.command);
        let bound = &self.env.scene().env.velocity_bound;
        SafeCommand {
            command,
            joint_velocity: std::array::from_fn(|j| command[j] * bound[j]),
            intervention: d.intervention,
            shield_margin: d.shield_margin,
            separation_margin: self.env.separation_margin(),
        }
    }
}

/// The command 0 for `command`, the track lost: the arm brakes (nothing is known of the
/// margins).
fn brake(command: &[f64; ACT_DIM]) -> SafeCommand {
    let asked = colav_env::as_applied(command) != [0.0; ACT_DIM];
    SafeCommand {
        command: [0.0; ACT_DIM],
        joint_velocity: [0.0; JOINTS],
        intervention: if asked { Intervention::Brake } else { Intervention::None },
        shield_margin: f64::NEG_INFINITY,
        separation_margin: f64::NEG_INFINITY,
    }
}

/// Refuses a state that is no measurement: a non-finite value, a joint beyond its limits, a
/// negative age.
fn check(s: &Measured) -> Result<(), LayerError> {
    let (lo, hi) = (robot::min_limits(), robot::max_limits());
    for j in 0..JOINTS {
        let n = j + 1;
        if !(lo[j]..=hi[j]).contains(&s.q[j]) {
            let (q, lo, hi) = (s.q[j], lo[j], hi[j]);
            return Err(input(format!(
                "q{n} = {q} rad is outside joint {n}'s limits [{lo}, {hi}]"
            )));
        }
        if !s.qd[j].is_finite() {
            return Err(input(format!("qd{n} = {} is not a finite velocity", s.qd[j])));
        }
    }
    if let Some(t) = &s.obstacle {
        if !t.position.iter().all(|x| x.is_finite()) {
            return Err(input(format!("the obstacle's position {:?} is not finite", t.position)));
        }
        if t.velocity.is_some_and(|v| !v.iter().all(|x| x.is_finite())) {
            return Err(input(format!("the obstacle's velocity {:?} is not finite", t.velocity)));
        }
        if !(t.age >= 0.0 && t.age.is_finite()) {
            return Err(input(format!("the track's age {} s is not a time since sensing", t.age)));
        }
    }
    Ok(())
}

fn input(message: String) -> LayerError {
    LayerError::Input(message)
}
