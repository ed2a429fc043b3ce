//! Where the target is drawn and what counts as reaching it.

use serde::{Deserialize, Serialize};

use crate::Checker;
use crate::rules::*;

/// Where the target lies (docs/design.md §2).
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
    /// Tip within this distance of the target counts as reached (docs/design.md §7), metres.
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

impl TargetConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let t = self;
        check!(c, t.random_x, range);
        check!(c, t.random_y, range);
        check!(c, t.fixed, |f| f.iter().any(|x| !x.is_finite()).then(|| "must be finite".into()));
        c.rule(
            "fixed[2]",
            t.fixed[2],
            t.fixed[2] > 0.0 || !t.fixed[2].is_finite(),
            "must be > 0 m (above the floor)".into(),
        );
        check!(c, t.random_z, |z| positive(z).map(|m| m + " m (above the floor)"));
        check!(c, t.reach_radius, positive);
    }
}
