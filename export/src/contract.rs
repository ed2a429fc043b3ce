//! `contract.json`: what an exported policy's input and outputs mean, so that a controller
//! outside colav builds the state vector colav built and reads the command as colav sent it.
//!
//! It names every entry of the state vector with its quantity, unit, frame and how it is
//! scaled (most are `(x - offset) / scale`; the nearness and time entries have a formula of
//! their own), the action's meaning and bounds, the control step, the robot model, the safety
//! layer the policy was trained and evaluated behind, the whole training configuration, and the
//! SHA-256 of the exported weights.

use colav_config::{Config, StateLayout};
use colav_env::robot::{CAPSULE_NAMES, CAPSULE_RADII, COMAU_SMART3_S2, HOME, JOINTS};
use colav_env::{
    ANGLE_SCALE, NEARNESS_SCALE, OBST_VEL_SCALE, POS_CENTRE, POS_SCALE, TARGET_OFFSET_SCALE,
    TIME_LEFT_HORIZON,
};
use serde::Serialize;

/// The value of the contract's `format` key.
pub const FORMAT: &str = "colav-policy-contract";
/// The contract's version: raised whenever a key changes meaning.
pub const VERSION: u32 = 1;
/// The robot's base frame (docs/design.md §1).
pub const BASE: &str = "base: on the floor under joint 1, z up, x forward (docs/design.md §1)";

/// The contract.
#[derive(Debug, Clone, Serialize)]
pub struct Contract {
    pub format: &'static str,
    pub version: u32,
    /// The model file, its weights and their hash.
    pub model: ModelRef,
    /// How the ONNX graph is called.
    pub onnx: OnnxIo,
    /// The state vector.
    pub observation: Observation,
    /// The command.
    pub action: Action,
    /// Control step, seconds: one command is held for this long.
    pub dt: f64,
    /// The arm the policy was trained on.
    pub robot: Robot,
    /// The safety layer between the policy and the arm in training and evaluation.
    pub safety: Safety,
    /// The whole configuration the model was trained with.
    pub trained_with: serde_json::Value,
}

/// Where the weights come from.
#[derive(Debug, Clone, Serialize)]
pub struct ModelRef {
    /// The ONNX file beside the contract.
    pub file: &'static str,
    /// The colav model file exported.
    pub source: String,
    /// Which of its parameter sets: average (what `colav eval` acts with), online or target.
    pub weights: String,
    /// SHA-256 of the exported parameters, colav's flat f32 vector in little-endian bytes.
    pub weights_sha256: String,
    /// The model file's metadata but its configuration (which is `trained_with`): task,
    /// setting, state layout, updates, ...
    pub metadata: std::collections::BTreeMap<String, String>,
}

/// The graph's names and types.
#[derive(Debug, Clone, Serialize)]
pub struct OnnxIo {
    pub opset: i64,
    pub ir_version: i64,
    /// float32 [batch, observation.size].
    pub input: &'static str,
    /// float32 [batch, action.size]: the normalised command.
    pub action_output: &'static str,
    /// float32 [batch, action.size]: the command in rad/s.
    pub joint_velocity_output: &'static str,
    pub dtype: &'static str,
    /// The name of the first, free dimension.
    pub batch_dimension: &'static str,
}

/// The state vector.
#[derive(Debug, Clone, Serialize)]
pub struct Observation {
    /// Its layout's name (`env.state`).
    pub layout: String,
    /// The layout's description, stored with every model of it.
    pub description: &'static str,
    pub size: usize,
    /// How colav rounds it for the network: f64 to f32, entry by entry.
    pub dtype: &'static str,
    pub entries: Vec<Entry>,
}

/// One entry of the state vector.
#[derive(Debug, Clone, Serialize)]
pub struct Entry {
    pub index: usize,
    pub name: String,
    /// The physical quantity it encodes.
    pub quantity: String,
    /// That quantity's unit.
    pub unit: &'static str,
    pub frame: &'static str,
    /// entry = (quantity - offset) / scale, where `formula` is absent.
    pub offset: f64,
    pub scale: f64,
    /// For an entry that is not an affine function of one quantity, how it is computed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub formula: Option<String>,
}

/// The command.
#[derive(Debug, Clone, Serialize)]
pub struct Action {
    pub size: usize,
    pub meaning: String,
    /// The normalised command's bounds (`action` output): the arm clips to them.
    pub low: f64,
    pub high: f64,
    /// rad/s per unit of normalised command, per joint: `joint_velocity` = `action` x this.
    pub velocity_bound: [f64; JOINTS],
    /// How the arm follows a command (colav's actuator model).
    pub actuator: String,
    /// Per-joint acceleration limits of that model, rad/s^2.
    pub accel_max: [f64; JOINTS],
}

/// The robot model.
#[derive(Debug, Clone, Serialize)]
pub struct Robot {
    pub name: &'static str,
    pub reference: &'static str,
    /// Standard DH (Siciliano: Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha)), joint 1 first;
    /// theta is the joint angle q.
    pub dh: Vec<DhRow>,
    /// The episode's start pose, radians.
    pub home: [f64; JOINTS],
    /// The collision model's capsules, in order (the column is fixed).
    pub capsules: Vec<CapsuleRef>,
}

#[derive(Debug, Clone, Serialize)]
pub struct DhRow {
    pub a_m: f64,
    pub alpha_deg: f64,
    pub d_m: f64,
    pub min_deg: f64,
    pub max_deg: f64,
    pub max_speed_deg_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CapsuleRef {
    pub name: &'static str,
    pub radius_m: f64,
}

/// What stood between the policy and the arm.
#[derive(Debug, Clone, Serialize)]
pub struct Safety {
    pub note: &'static str,
    pub safety: serde_json::Value,
    pub shield: serde_json::Value,
    /// The obstacle's speed bound and radius the layer assumed.
    pub obstacle_speed_bound: f64,
    pub obstacle_radius: f64,
}

impl Contract {
    /// The contract of a policy of `cfg`'s task, exported from `source`'s `weights` with hash
    /// `sha256` and the model file's `metadata`.
    pub fn new(
        cfg: &Config,
        source: String,
        weights: String,
        sha256: String,
        metadata: std::collections::BTreeMap<String, String>,
    ) -> Self {
        let e = &cfg.env;
        let mut metadata = metadata;
        metadata.remove("config");
        let json = |v: serde_json::Result<serde_json::Value>| v.expect("configurations serialise");
        Self {
            format: FORMAT,
            version: VERSION,
            model: ModelRef {
                file: crate::ONNX_FILE,
                source,
                weights,
                weights_sha256: sha256,
                metadata,
            },
            onnx: OnnxIo {
                opset: crate::onnx::OPSET,
                ir_version: crate::onnx::IR_VERSION,
                input: crate::onnx::INPUT,
                action_output: crate::onnx::ACTION,
                joint_velocity_output: crate::onnx::JOINT_VELOCITY,
                dtype: "float32",
                batch_dimension: crate::onnx::BATCH,
            },
            observation: Observation {
                layout: e.state.to_string(),
                description: colav_env::state_layout(e.state),
                size: colav_env::OBS_DIM,
                dtype: "float32",
                entries: entries(cfg),
            },
            action: Action {
                size: colav_env::ACT_DIM,
                meaning: "target joint velocities, joint 1 first, normalised: the arm clips each \
                          to [-1, 1] (NaN as 0) and sends it times velocity_bound"
                    .into(),
                low: -1.0,
                high: 1.0,
                velocity_bound: e.velocity_bound,
                actuator: format!(
                    "each joint's velocity follows its command with |acceleration| <= accel_max, \
                     integrated in {} sub-steps of the {} s control step; at a joint limit the \
                     joint stops (position clamped, velocity 0)",
                    e.substeps, e.dt
                ),
                accel_max: e.accel_max,
            },
            dt: e.dt,
            robot: robot(),
            safety: Safety {
                note: "training and evaluation sent every command through colav's safety layer \
                       with these settings (filter, backup's gate, shield); the policy's \
                       performance was measured behind it, and only the shield's guarantee \
                       (docs/design.md §3.2) holds whatever the policy does",
                safety: json(serde_json::to_value(cfg.safety)),
                shield: json(serde_json::to_value(cfg.shield)),
                obstacle_speed_bound: cfg.obstacle.speed,
                obstacle_radius: cfg.obstacle.radius,
            },
            trained_with: json(serde_json::to_value(cfg)),
        }
    }
}

fn robot() -> Robot {
    Robot {
        name: "COMAU SMART3-S2",
        reference: "docs/design.md §1",
        dh: COMAU_SMART3_S2
            .iter()
            .map(|j| DhRow {
                a_m: j.a,
                alpha_deg: j.alpha_deg,
                d_m: j.d,
                min_deg: j.min_deg,
                max_deg: j.max_deg,
                max_speed_deg_s: j.max_speed_deg,
            })
            .collect(),
        home: HOME,
        capsules: CAPSULE_NAMES
            .iter()
            .zip(CAPSULE_RADII)
            .map(|(&name, radius_m)| CapsuleRef { name, radius_m })
            .collect(),
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// Every entry of `cfg`'s state vector, in order (as [`colav_env::ComauEnv::observation`]).
pub fn entries(cfg: &Config) -> Vec<Entry> {
    let layout = cfg.env.state;
    let mut v = Vec::with_capacity(colav_env::OBS_DIM);
    let mut push = |name: String, quantity: String, unit, frame, offset, scale, formula| {
        let index = v.len();
        v.push(Entry { index, name, quantity, unit, frame, offset, scale, formula });
    };
    for j in 1..=JOINTS {
        push(
            format!("q{j}"),
            format!("joint {j} angle (DH)"),
            "rad",
            "joint",
            0.0,
            ANGLE_SCALE,
            None,
        );
    }
    for j in 1..=JOINTS {
        let b = cfg.env.velocity_bound[j - 1];
        push(format!("qd{j}"), format!("joint {j} velocity"), "rad/s", "joint", 0.0, b, None);
    }
    for (k, axis) in AXES.iter().enumerate() {
        if layout.holds_nearness() {
            let f = format!(
                "u_{axis} * {NEARNESS_SCALE} / ({NEARNESS_SCALE} + max(d_O, 0)): u the unit vector \
                 from the arm's nearest surface point (any capsule) toward the obstacle's centre, \
                 d_O that surface's distance to the obstacle's surface in metres; 0 without an \
                 obstacle"
            );
            push(
                format!("nearness_{axis}"),
                "obstacle nearness".into(),
                "1",
                BASE,
                0.0,
                1.0,
                Some(f),
            );
        } else {
            let q = "tool tip position".to_string();
            push(format!("tip_{axis}"), q, "m", BASE, POS_CENTRE[k], POS_SCALE, None);
        }
    }
    for axis in AXES {
        let q = "target position minus tool tip position".to_string();
        push(format!("target_offset_{axis}"), q, "m", BASE, 0.0, TARGET_OFFSET_SCALE, None);
    }
    for (k, axis) in AXES.iter().enumerate() {
        let q = "obstacle centre (without an obstacle: (0, 0, -1))".to_string();
        push(format!("obstacle_{axis}"), q, "m", BASE, POS_CENTRE[k], POS_SCALE, None);
    }
    last_three(layout, &mut push);
    v
}

type Push<'a> =
    dyn FnMut(String, String, &'static str, &'static str, f64, f64, Option<String>) + 'a;

/// Entries 21-23: the obstacle's velocity, or (comau-3t) the time left and its speed.
fn last_three(layout: StateLayout, push: &mut Push<'_>) {
    if !layout.holds_time() {
        for axis in AXES {
            let q = "obstacle velocity".to_string();
            push(format!("obstacle_velocity_{axis}"), q, "m/s", BASE, 0.0, OBST_VEL_SCALE, None);
        }
        return;
    }
    let episode = "steps left / env.episode_steps".to_string();
    push(
        "time_left_episode".into(),
        "time left in the episode".into(),
        "1",
        "-",
        0.0,
        1.0,
        Some(episode),
    );
    let horizon = format!("min(steps left * dt, {TIME_LEFT_HORIZON}) / {TIME_LEFT_HORIZON}");
    push(
        "time_left_horizon".into(),
        "time left".into(),
        "s",
        "-",
        0.0,
        TIME_LEFT_HORIZON,
        Some(horizon),
    );
    let q = "obstacle speed".to_string();
    push("obstacle_speed".into(), q, "m/s", "-", 0.0, OBST_VEL_SCALE, None);
}
