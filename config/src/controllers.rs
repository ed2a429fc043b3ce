//! The classic controllers' settings: the potential field and the straight line.

use serde::{Deserialize, Serialize};

use crate::Checker;
use crate::rules::*;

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

impl ControllersConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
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
