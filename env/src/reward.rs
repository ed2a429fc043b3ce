//! The reward of DESIGN.md §3, with the signs that make it a penalty:
//! r = -(c1 Huber_delta(d_T) + c2 |a|^2 + c3 (d_ref / (d_O + d_ref))^p).

use colav_config::RewardConfig;

/// The three terms of the reward, each already negative (or zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reward {
    /// -c1 Huber_delta(d_T).
    pub target: f64,
    /// -c2 |a|^2 of the normalised action.
    pub action: f64,
    /// -c3 (d_ref / (d_O + d_ref))^p, with d_O clamped at 0 (touching or overlapping).
    pub obstacle: f64,
}

impl Reward {
    /// The sum of the terms.
    pub fn total(&self) -> f64 {
        self.target + self.action + self.obstacle
    }
}

/// The Huber function: x^2 / 2 within delta, delta (|x| - delta / 2) beyond.
pub fn huber(x: f64, delta: f64) -> f64 {
    let a = x.abs();
    if a <= delta { 0.5 * a * a } else { delta * (a - 0.5 * delta) }
}

/// The reward of one step: tip-target distance, normalised action, obstacle clearance
/// (`f64::INFINITY` when there is no obstacle).
pub fn reward(cfg: &RewardConfig, d_target: f64, action: &[f64; 6], d_obstacle: f64) -> Reward {
    let a2: f64 = action.iter().map(|a| a * a).sum();
    let ratio = cfg.d_ref / (d_obstacle.max(0.0) + cfg.d_ref);
    Reward {
        target: -cfg.c1 * huber(d_target, cfg.delta),
        action: -cfg.c2 * a2,
        obstacle: -cfg.c3 * ratio.powf(cfg.p),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * (1.0 + b.abs())
    }

    #[test]
    fn huber_branches() {
        assert!(close(huber(0.05, 0.1), 0.00125));
        assert!(close(huber(-0.05, 0.1), 0.00125));
        assert!(close(huber(0.1, 0.1), 0.005));
        // Beyond delta: 0.1 * (0.5 - 0.05) = 0.045.
        assert!(close(huber(0.5, 0.1), 0.045));
        assert!(close(huber(-2.0, 0.1), 0.195));
    }

    #[test]
    fn components_match_hand_computation() {
        // Table I's weights (the defaults' c2 and d_ref differ).
        let cfg = RewardConfig { c2: 100.0, d_ref: 0.2, ..RewardConfig::default() };
        let a = [0.5, -0.5, 0.0, 0.1, 0.0, -0.2];
        // d_T = 0.3: 1000 * 0.1 * (0.3 - 0.05) = 25. |a|^2 = 0.55: 100 * 0.55 = 55.
        // d_O = 0.2: 60 * (0.2 / 0.4)^8 = 60 / 256 = 0.234375.
        let r = reward(&cfg, 0.3, &a, 0.2);
        assert!(close(r.target, -25.0), "{r:?}");
        assert!(close(r.action, -55.0), "{r:?}");
        assert!(close(r.obstacle, -0.234375), "{r:?}");
        assert!(close(r.total(), -80.234375));
        // Inside the Huber's quadratic branch: d_T = 0.04 -> 1000 * 0.0008 = 0.8.
        let r = reward(&cfg, 0.04, &[0.0; 6], 0.0);
        assert!(close(r.target, -0.8) && r.action == 0.0 && close(r.obstacle, -60.0), "{r:?}");
    }

    #[test]
    fn touching_and_overlap_give_the_full_penalty_and_no_obstacle_none() {
        let cfg = RewardConfig::default();
        assert_eq!(reward(&cfg, 0.0, &[0.0; 6], -0.05).obstacle, -60.0);
        assert_eq!(reward(&cfg, 0.0, &[0.0; 6], f64::INFINITY).obstacle, 0.0);
        assert_eq!(reward(&cfg, 0.0, &[0.0; 6], f64::INFINITY).total(), 0.0);
    }
}
