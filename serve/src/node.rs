//! What the node decides, apart from the transport: the policy's command for a measured state,
//! behind the safety layer, or a brake with its reason.

use colav_config::{Config, Residual};
use colav_env::{ACT_DIM, ComauEnv, Intervention, OBS_DIM};
use colav_naf::Policy;
use colav_safety::{Measured, SafetyLayer};
use nalgebra::Vector3;

use crate::ServeError;
use crate::wire::{Command, State, finite};

/// A policy behind colav's safety layer, for states measured on an arm.
pub struct Node {
    policy: Policy,
    layer: SafetyLayer,
    /// The simulator, only to build the state vector as colav builds it.
    env: ComauEnv,
    obs: [f32; OBS_DIM],
    mu: [f32; ACT_DIM],
}

impl Node {
    /// The node of `policy`, a policy of `cfg`'s task, with `cfg`'s safety layer.
    pub fn new(cfg: &Config, policy: Policy) -> Result<Self, ServeError> {
        let refuse = |m: String| Err(ServeError::Unsupported(m));
        let (o, a) = (policy.layout().obs_dim, policy.layout().act_dim);
        if (o, a) != (OBS_DIM, ACT_DIM) {
            return refuse(format!(
                "the policy maps {o} values to {a}, not the arm's {OBS_DIM} to {ACT_DIM}"
            ));
        }
        if cfg.env.state.holds_time() {
            return refuse(format!(
                "the model's state ({}) holds the episode's time left, which an arm's loop \
                 does not have; serve a model of comau-2 or comau-3",
                cfg.env.state
            ));
        }
        if cfg.env.residual != Residual::None {
            let r = cfg.env.residual;
            return refuse(format!("the model corrects the {r} controller (env.residual = {r})"));
        }
        let scene = cfg.scene();
        let layer = SafetyLayer::new(&scene).map_err(|e| ServeError::Config(e.to_string()))?;
        let env = ComauEnv::new(&scene).map_err(|e| ServeError::Config(e.to_string()))?;
        Ok(Self { policy, layer, env, obs: [0.0; OBS_DIM], mu: [0.0; ACT_DIM] })
    }

    /// The command for state `s`; a brake, with the reason, for a state that is no measurement.
    pub fn answer(&mut self, s: &State) -> Command {
        match self.decide(s) {
            Ok(c) => c,
            Err(reason) => brake(s.seq, reason),
        }
    }

    fn decide(&mut self, s: &State) -> Result<Command, String> {
        if !s.target.iter().all(|x| x.is_finite()) {
            return Err(format!("the target {:?} is not finite", s.target));
        }
        let track = s.obstacle.map(|t| colav_safety::Track {
            position: Vector3::from(t.position),
            velocity: t.velocity.map(Vector3::from),
            age: t.age,
        });
        if track.is_none() && self.watching() {
            return Err("no obstacle track".into());
        }
        let (position, velocity) = match track {
            Some(t) => (t.position, t.velocity.unwrap_or_else(Vector3::zeros)),
            None => self.env.obstacle_state(),
        };
        self.env.set_measured(&s.q, &s.qd, position, velocity);
        self.env.set_target(Vector3::from(s.target));
        self.env.observe(&mut self.obs);
        self.policy.mu(&self.obs, &mut self.mu);
        let asked = self.mu.map(|m| m as f64);
        // The layer refuses a state that is no measurement (then the arm brakes).
        let measured = Measured { q: s.q, qd: s.qd, obstacle: track };
        let safe = self.layer.decide(&measured, &asked).map_err(|e| e.to_string())?;
        Ok(Command {
            seq: s.seq,
            command: safe.command,
            joint_velocity: safe.joint_velocity,
            asked,
            intervention: safe.intervention.name().into(),
            shield_margin: finite(safe.shield_margin),
            separation_margin: finite(safe.separation_margin),
            reason: None,
        })
    }

    /// Whether the scene has an obstacle to keep clear of.
    fn watching(&self) -> bool {
        let scene = self.layer.scene();
        scene.safety.enabled && scene.obstacle.enabled
    }
}

/// The command 0, the arm braking at its `accel_max`, for `reason`.
pub fn brake(seq: u64, reason: String) -> Command {
    Command {
        seq,
        command: [0.0; ACT_DIM],
        joint_velocity: [0.0; ACT_DIM],
        asked: [0.0; ACT_DIM],
        intervention: Intervention::Brake.name().into(),
        shield_margin: None,
        separation_margin: None,
        reason: Some(reason),
    }
}
