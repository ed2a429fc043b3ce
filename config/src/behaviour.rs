//! Scripted obstacle behaviours (docs/design.md, "Obstacle behaviours"): how a person might
//! move through the workspace, beyond the settings' straight paths, for evaluation (the
//! suite) and for training.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// How the obstacle moves. `setting` is the setting's own motion (its path, or the adversary
/// in setting v); every other behaviour drives the obstacle at `obstacle.speed` inside the
/// adversary's box, and, unlike the adversary, may run into the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Behaviour {
    /// The setting's own motion.
    #[default]
    Setting,
    /// Straight at the arm's nearest surface point.
    PursueNearest,
    /// Straight at the tool tip.
    PursueTip,
    /// Straight at the elbow (joint 3's axis).
    PursueElbow,
    /// Onto the middle of the tip's straight way to the target.
    Intercept,
    /// To the target, and stays on it.
    Loiter,
    /// Full speed in a random direction that turns suddenly (a Poisson process, 1 turn/s).
    RandomWalk,
    /// Pursues the nearest point, stopping and going again at random (0.3-1.5 s each).
    StopAndGo,
    /// Starts beyond the target, outside the field of the training's paths, and pursues the
    /// nearest point from there.
    Flank,
    /// Setting v's adversary: at the nearest point, stopping where it touches.
    Adversary,
    /// A person walking through the workspace in front of the arm, side to side and back.
    WalkThrough,
    /// A person reaching toward the target from beside it and withdrawing, again and again.
    ReachIn,
    /// A person standing beside the arm, swaying, now and then stepping to another spot.
    StandBeside,
    /// A person standing off who darts at the arm's nearest point and steps back.
    Dart,
    /// Each episode one of the person's moves (walk-through, reach-in, stand-beside, dart),
    /// drawn from the episode's seed: the person scene's obstacle (`--person`).
    Person,
    /// Each episode one of the others or the setting's own motion, drawn from the episode's
    /// seed (for training).
    Mixture,
}

impl Behaviour {
    /// Every behaviour, in the order reports list them.
    pub const ALL: [Behaviour; 16] = [
        Behaviour::Setting,
        Behaviour::PursueNearest,
        Behaviour::PursueTip,
        Behaviour::PursueElbow,
        Behaviour::Intercept,
        Behaviour::Loiter,
        Behaviour::RandomWalk,
        Behaviour::StopAndGo,
        Behaviour::Flank,
        Behaviour::Adversary,
        Behaviour::WalkThrough,
        Behaviour::ReachIn,
        Behaviour::StandBeside,
        Behaviour::Dart,
        Behaviour::Person,
        Behaviour::Mixture,
    ];

    /// What a [`Behaviour::Mixture`] episode draws from by default, uniformly: the setting's
    /// own motion and the machine-like behaviours, those before the person's moves (the
    /// mixture as it was before them).
    pub const MIXED: &'static [Behaviour] = Behaviour::ALL.split_at(10).0;

    /// What a [`Behaviour::Person`] episode draws from, uniformly.
    pub const PERSON: [Behaviour; 4] =
        [Behaviour::WalkThrough, Behaviour::ReachIn, Behaviour::StandBeside, Behaviour::Dart];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Behaviour::Setting => "setting",
            Behaviour::PursueNearest => "pursue-nearest",
            Behaviour::PursueTip => "pursue-tip",
            Behaviour::PursueElbow => "pursue-elbow",
            Behaviour::Intercept => "intercept",
            Behaviour::Loiter => "loiter",
            Behaviour::RandomWalk => "random-walk",
            Behaviour::StopAndGo => "stop-and-go",
            Behaviour::Flank => "flank",
            Behaviour::Adversary => "adversary",
            Behaviour::WalkThrough => "walk-through",
            Behaviour::ReachIn => "reach-in",
            Behaviour::StandBeside => "stand-beside",
            Behaviour::Dart => "dart",
            Behaviour::Person => "person",
            Behaviour::Mixture => "mixture",
        }
    }
}

impl fmt::Display for Behaviour {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Behaviour {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim().to_ascii_lowercase();
        Behaviour::ALL.into_iter().find(|b| b.name() == s).ok_or_else(|| {
            let names: Vec<&str> = Behaviour::ALL.iter().map(|b| b.name()).collect();
            format!("unknown obstacle behaviour `{s}`: expected one of {}", names.join(", "))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_choices() {
        for b in Behaviour::ALL {
            assert_eq!(b.name().parse::<Behaviour>(), Ok(b));
            let toml = toml::to_string(&std::collections::BTreeMap::from([("b", b)])).unwrap();
            assert_eq!(toml.trim(), format!("b = \"{}\"", b.name()));
        }
        let e = "chase".parse::<Behaviour>().unwrap_err();
        assert!(e.contains("pursue-nearest") && e.contains("chase"), "{e}");
        assert!(!Behaviour::MIXED.contains(&Behaviour::Mixture));
        assert_eq!(Behaviour::MIXED.last(), Some(&Behaviour::Adversary));
        assert!(Behaviour::PERSON.iter().all(|b| !Behaviour::MIXED.contains(b)));
    }
}
