//! The reward of docs/design.md §3, with the signs that make it a penalty:
//! r = -(c1 Huber_delta(d_T) + c2 |a|^2 + c3 (d_ref / (d_O + d_ref))^p).

use colav_config::RewardConfig;

/// The three terms of the reward, each already negative (or zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reward {
    /// -c1 Huber_delta(d_T) (0 outside `reward.target_window`, which the simulator applies).
    pub target: f64,
    /// -c2 |a|^2 of the normalised action.
    pub action: f64,
    /// -c3 (d_ref / (d_O + d_ref))^p, with d_O clamped at 0 (touching or overlapping); in
    /// contact with the obstacle or the floor also -contact - penetration * depth, for each.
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
/// (`f64::INFINITY` when there is no obstacle) and the moving links' height over the floor
/// (which only the contact and penetration penalties see).
pub fn reward(
    cfg: &RewardConfig,
    d_target: f64,
    action: &[f64; 6],
    d_obstacle: f64,
    d_floor: f64,
) -> Reward {
    let a2: f64 = action.iter().map(|a| a * a).sum();
    let ratio = cfg.d_ref / (d_obstacle.max(0.0) + cfg.d_ref);
    let mut obstacle = -cfg.c3 * ratio.powf(cfg.p);
    // A collision is either contact, as the metrics count it: the floor is no hiding place.
    for d in [d_obstacle, d_floor] {
        if crate::in_contact(d) {
            obstacle -= cfg.contact + cfg.penetration * (-d).max(0.0);
        }
    }
    Reward { target: -cfg.c1 * huber(d_target, cfg.delta), action: -cfg.c2 * a2, obstacle }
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
        let r = reward(&cfg, 0.3, &a, 0.2, 1.0);
        assert!(close(r.target, -25.0), "{r:?}");
        assert!(close(r.action, -55.0), "{r:?}");
        assert!(close(r.obstacle, -0.234375), "{r:?}");
        assert!(close(r.total(), -80.234375));
        // Inside the Huber's quadratic branch: d_T = 0.04 -> 1000 * 0.0008 = 0.8.
        let r = reward(&cfg, 0.04, &[0.0; 6], 0.0, 1.0);
        assert!(close(r.target, -0.8) && r.action == 0.0 && close(r.obstacle, -60.0), "{r:?}");
    }

    #[test]
    fn touching_and_overlap_give_the_full_penalty_and_no_obstacle_none() {
        let cfg = RewardConfig::default();
        assert_eq!(reward(&cfg, 0.0, &[0.0; 6], -0.05, 1.0).obstacle, -60.0);
        assert_eq!(reward(&cfg, 0.0, &[0.0; 6], f64::INFINITY, 1.0).obstacle, 0.0);
        assert_eq!(reward(&cfg, 0.0, &[0.0; 6], f64::INFINITY, 1.0).total(), 0.0);
    }

    #[test]
    fn contact_and_penetration_cost_only_in_contact() {
        let cfg = RewardConfig { contact: 500.0, penetration: 2000.0, ..RewardConfig::default() };
        let paper = RewardConfig::default();
        // Clear of it by a micron: the paper's term alone.
        let clear = reward(&cfg, 0.0, &[0.0; 6], 1e-6, 1.0).obstacle;
        assert_eq!(clear, reward(&paper, 0.0, &[0.0; 6], 1e-6, 1.0).obstacle);
        // Touching: c3 + contact, also where rounding leaves the clearance a hair above 0;
        // 3 cm deep: 2000 * 0.03 = 60 more, growing with the depth.
        assert_eq!(reward(&cfg, 0.0, &[0.0; 6], 0.0, 1.0).obstacle, -560.0);
        assert!(close(reward(&cfg, 0.0, &[0.0; 6], 5.6e-17, 1.0).obstacle, -560.0));
        assert!(close(reward(&cfg, 0.0, &[0.0; 6], -0.03, 1.0).obstacle, -620.0));
        assert!(
            reward(&cfg, 0.0, &[0.0; 6], -0.04, 1.0).obstacle
                < reward(&cfg, 0.0, &[0.0; 6], -0.03, 1.0).obstacle
        );
        // On the floor, 1 cm deep, far from the obstacle: the same penalties; the paper's none.
        assert!(close(
            reward(&cfg, 0.0, &[0.0; 6], 1.0, -0.01).obstacle,
            reward(&cfg, 0.0, &[0.0; 6], 1.0, 1.0).obstacle - 520.0
        ));
        assert_eq!(
            reward(&paper, 0.0, &[0.0; 6], 1.0, -0.01),
            reward(&paper, 0.0, &[0.0; 6], 1.0, 1.0)
        );
    }
}
