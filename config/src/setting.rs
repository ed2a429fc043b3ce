//! The paper's settings i-v and how each moves the obstacle.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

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
