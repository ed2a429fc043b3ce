//! The obstacle: its size, speed, path and the adversary's box.

use serde::{Deserialize, Serialize};

use crate::rules::*;
use crate::{Behaviour, Checker};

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

impl ObstacleConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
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
