//! The WebSocket protocol between the viewer's server and its pages, JSON text frames both
//! ways. The server sends one `hello`, then a `state` frame per control step (also while
//! paused, so a page that joins sees the scene at once), and an `error` frame for a command it
//! refused. A page sends commands; the server owns the simulation, a page only draws and asks.

use colav_config::Behaviour;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Longest command the server reads, bytes: a command is a few dozen; anything longer ends
/// the connection.
pub const MAX_COMMAND_BYTES: usize = 4096;

/// What a page may ask.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "cmd", rename_all = "snake_case", deny_unknown_fields)]
pub enum Command {
    /// Steer the obstacle (manual mode): a world-frame direction, each component in [-1, 1],
    /// as a fraction of the obstacle's speed (its length is cut to 1); zero stops it.
    Steer {
        /// x, y, z.
        dir: [f64; 3],
    },
    /// Drag the obstacle (manual mode): it heads for this point, metres, at up to its speed.
    Goal {
        /// x, y, z.
        pos: [f64; 3],
    },
    /// Who moves the obstacle.
    Mode {
        /// The new mode.
        mode: Mode,
    },
    /// Stop the clock.
    Pause,
    /// Start it again.
    Resume,
    /// One control step (or one trace row), paused or not.
    Step,
    /// Start the current episode again.
    Reset,
    /// The next episode of the evaluation set.
    NewEpisode,
    /// A new random target; the arm goes on from where it is.
    NewTarget,
    /// Hand the arm to another of the hello's pilots.
    Pilot {
        /// Its name.
        name: String,
    },
    /// Clock speed: control steps per step length, in (0, 20].
    Speed {
        /// The factor.
        factor: f64,
    },
    /// Jump to a row of the trace (replay only).
    Seek {
        /// Row index, from 0.
        frame: usize,
    },
}

/// Who moves the obstacle: the person at the page (`manual`), the setting's own motion
/// (`setting`), or one of the scripted behaviours by its name (`adversary`, `pursue-tip`,
/// `loiter`, ...; docs/design.md §2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Mode {
    /// The person at the page.
    Manual,
    /// The setting's own motion.
    Setting,
    /// A scripted behaviour, whatever the setting.
    Behaviour(Behaviour),
}

impl Mode {
    /// Setting v's attacker, whatever the setting.
    pub const ADVERSARY: Mode = Mode::Behaviour(Behaviour::Adversary);

    /// Every mode, in the order the page's menu lists them.
    pub fn all() -> Vec<Mode> {
        let scripted = Behaviour::ALL.into_iter().filter(|b| *b != Behaviour::Setting);
        [Mode::Setting, Mode::Manual].into_iter().chain(scripted.map(Mode::Behaviour)).collect()
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Mode::Manual => f.write_str("manual"),
            Mode::Setting => f.write_str("setting"),
            Mode::Behaviour(b) => f.write_str(b.name()),
        }
    }
}

impl From<Mode> for String {
    fn from(m: Mode) -> String {
        m.to_string()
    }
}

impl TryFrom<String> for Mode {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "manual" => Ok(Mode::Manual),
            "setting" => Ok(Mode::Setting),
            o => o.parse::<Behaviour>().map(Mode::Behaviour).map_err(|_| {
                let names: Vec<String> = Mode::all().iter().map(Mode::to_string).collect();
                format!("unknown mode `{o}`: expected one of {}", names.join(", "))
            }),
        }
    }
}

/// The first frame: what does not change while the page is open.
#[derive(Debug, Clone, Serialize)]
pub struct Hello {
    /// Always "hello".
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// colav's version.
    pub version: &'static str,
    /// "live" (a simulation) or "replay" (a trace).
    pub source: &'static str,
    /// The setting, i..v.
    pub setting: String,
    /// Control step, seconds.
    pub dt: f64,
    /// Steps per episode.
    pub episode_steps: u32,
    /// Within this of the target counts as reached, metres.
    pub reach_radius: f64,
    /// The obstacle's radius and speed bound; `None` without obstacle.
    pub obstacle: Option<ObstacleSpec>,
    /// The box the steered obstacle stays in, metres: [lo, hi].
    pub obstacle_box: [[f64; 3]; 2],
    /// The pilots the page may switch between (live only).
    pub pilots: Vec<String>,
    /// The trace's rows (replay only).
    pub frames: Option<usize>,
    /// The trace file (replay only).
    pub file: Option<String>,
}

/// The obstacle's fixed properties.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ObstacleSpec {
    /// Radius, metres.
    pub radius: f64,
    /// Speed bound, m/s.
    pub speed: f64,
}

/// One capsule of the arm.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CapsuleFrame {
    /// One end of the axis.
    pub a: [f64; 3],
    /// The other end.
    pub b: [f64; 3],
    /// Radius, metres.
    pub r: f64,
}

/// The shortest line between the arm's surface and the obstacle's.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Closest {
    /// On the arm.
    pub arm: [f64; 3],
    /// On the obstacle.
    pub obstacle: [f64; 3],
}

/// The obstacle where it is.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ObstacleFrame {
    /// Centre, metres.
    pub pos: [f64; 3],
    /// Velocity, m/s.
    pub vel: [f64; 3],
}

/// The reward of the step and its terms.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RewardFrame {
    /// Total.
    pub total: f64,
    /// Target term.
    pub target: f64,
    /// Action term.
    pub action: f64,
    /// Obstacle term.
    pub obstacle: f64,
}

/// Who acts, and which weights.
#[derive(Debug, Clone, Serialize)]
pub struct PilotFrame {
    /// Its name.
    pub name: String,
    /// The policy's version (a model's updates; "-" for a controller).
    pub version: String,
}

/// One control step as the page draws it. Distances are in metres; an infinite one (no
/// obstacle) is `null`.
#[derive(Debug, Clone, Serialize)]
pub struct State {
    /// Always "state".
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// Episode number (the evaluation set's index, or the trace's).
    pub episode: u64,
    /// Step within it.
    pub step: u32,
    /// Joint angles, radians.
    pub q: [f64; 6],
    /// The last action.
    pub action: [f64; 6],
    /// The arm's capsules.
    pub capsules: Vec<CapsuleFrame>,
    /// The tool tip.
    pub tip: [f64; 3],
    /// The target.
    pub target: [f64; 3],
    /// The obstacle; `None` without one.
    pub obstacle: Option<ObstacleFrame>,
    /// The shortest line from the arm to the obstacle.
    pub closest: Option<Closest>,
    /// Tip-target distance.
    pub d_target: f64,
    /// Arm-obstacle clearance (negative: overlapping).
    pub clearance: Option<f64>,
    /// Height of the moving links above the floor (not in traces).
    pub d_floor: Option<f64>,
    /// The step's reward.
    pub reward: RewardFrame,
    /// Touching the obstacle or the floor.
    pub collided: bool,
    /// The separation's margin over ISO 10218-2's protective separation distance S_p, metres
    /// (negative: closer than S_p); `None` without an obstacle, and in traces written before it.
    pub sp_margin: Option<f64>,
    /// The arm's fastest joint after the last step, rad/s (live only; 0 in replays).
    pub arm_speed: f64,
    /// The stage of the safety layer that changed the last command: "filter", "gate",
    /// "limits", "evade" (the shield fled), "brake" (the shield braked), or `None` when none
    /// did.
    pub changed_by: Option<&'static str>,
    /// Who acts.
    pub pilot: Option<PilotFrame>,
    /// Who moves the obstacle (live only).
    pub mode: Option<Mode>,
    /// The clock is stopped.
    pub paused: bool,
    /// The clock's speed factor.
    pub speed: f64,
    /// The row shown (replay only).
    pub frame: Option<usize>,
}

/// A refused command.
#[derive(Debug, Clone, Serialize)]
pub struct Error {
    /// Always "error".
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// What was wrong.
    pub message: String,
}

impl Error {
    /// The frame for `message`.
    pub fn json(message: impl Into<String>) -> String {
        let e = Error { kind: "error", message: message.into() };
        serde_json::to_string(&e).expect("an error frame serialises")
    }
}

/// A vector as JSON's three numbers.
pub fn xyz(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Finite or `None` (JSON has no infinity).
pub fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_parse_and_strays_are_refused() {
        let c: Command = serde_json::from_str(r#"{"cmd":"steer","dir":[1,0,-0.5]}"#).unwrap();
        assert_eq!(c, Command::Steer { dir: [1.0, 0.0, -0.5] });
        let c: Command = serde_json::from_str(r#"{"cmd":"mode","mode":"adversary"}"#).unwrap();
        assert_eq!(c, Command::Mode { mode: Mode::ADVERSARY });
        assert_eq!(serde_json::from_str::<Command>(r#"{"cmd":"pause"}"#).unwrap(), Command::Pause);
        for bad in [
            r#"{"cmd":"fly"}"#,
            r#"{"cmd":"steer","dir":[1,0]}"#,
            r#"{"cmd":"steer","dir":[1,0,0],"extra":1}"#,
            r#"{"cmd":"mode","mode":"chaos"}"#,
            r#"{"dir":[1,0,0]}"#,
            r#"not json"#,
        ] {
            assert!(serde_json::from_str::<Command>(bad).is_err(), "{bad} parsed");
        }
    }

    #[test]
    fn every_mode_round_trips_and_the_page_offers_each() {
        let page = include_str!("../web/index.html");
        for m in Mode::all() {
            let text = serde_json::to_string(&m).unwrap();
            assert_eq!(serde_json::from_str::<Mode>(&text).unwrap(), m);
            assert!(page.contains(&format!("<option value=\"{m}\">")), "the menu lacks {m}");
        }
        let e = "chase".parse::<Mode>().unwrap_err();
        assert!(e.contains("pursue-tip") && e.contains("manual"), "{e}");
    }
}
