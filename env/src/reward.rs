//! The reward of docs/design.md §3, with the signs that make it a penalty:
//! r = -(c1 Huber_delta(d_T) + c2 |a|^2 + c3 (d_ref / (d_O + d_ref))^p), and the terms beyond
//! the paper that the configuration turns on.

use colav_config::RewardConfig;

/// The three terms of the reward, each already negative (or zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reward {
    /// -c1 Huber_delta(d_T) (0 outside `reward.target_window`, which the simulator applies).
    pub target: f64,
    /// -c2 |a|^2 of the normalised action.
    pub action: f64,
    /// -c3 (d_ref / (d_O + d_ref))^p, with d_O clamped at 0 (touching or overlapping); in
    /// contact with the obstacle or the floor also -contact - penetration * depth, for each;
    /// and -path (d_ref / (d_P + d_ref))^p for the clearance d_P to the obstacle's path.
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

/// Where the arm is, as the reward sees it: distances in metres, `f64::INFINITY` for what is
/// not there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distances {
    /// Tip to target.
    pub target: f64,
    /// The arm's clearance to the obstacle.
    pub obstacle: f64,
    /// The moving links' height over the floor (which only the contact and penetration
    /// penalties see).
    pub floor: f64,
    /// The arm's clearance to the obstacle's path (which only `reward.path` sees).
    pub path: f64,
}

/// The reward of one step at `d` after the normalised action `action`.
pub fn reward(cfg: &RewardConfig, d: &Distances, action: &[f64; 6]) -> Reward {
    let a2: f64 = action.iter().map(|a| a * a).sum();
    let near = |clearance: f64| (cfg.d_ref / (clearance.max(0.0) + cfg.d_ref)).powf(cfg.p);
    let mut obstacle = -cfg.c3 * near(d.obstacle);
    if cfg.path > 0.0 {
        obstacle -= cfg.path * near(d.path);
    }
    // A collision is either contact, as the metrics count it: the floor is no hiding place.
    for clearance in [d.obstacle, d.floor] {
        if crate::in_contact(clearance) {
            obstacle -= cfg.contact + cfg.penetration * (-clearance).max(0.0);
        }
    }
    Reward { target: -cfg.c1 * huber(d.target, cfg.delta), action: -cfg.c2 * a2, obstacle }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reward at tip distance `t`, clearance `o` and floor height `f`, no path.
    fn at(cfg: &RewardConfig, t: f64, a: &[f64; 6], o: f64, f: f64) -> Reward {
        reward(cfg, &Distances { target: t, obstacle: o, floor: f, path: f64::INFINITY }, a)
    }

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
        // Table I's weights (the defaults' c1, delta, c2 and d_ref differ).
        let cfg = RewardConfig {
            c1: 1000.0,
            delta: 0.1,
            c2: 100.0,
            d_ref: 0.2,
            ..RewardConfig::default()
        };
        let a = [0.5, -0.5, 0.0, 0.1, 0.0, -0.2];
        // d_T = 0.3: 1000 * 0.1 * (0.3 - 0.05) = 25. |a|^2 = 0.55: 100 * 0.55 = 55.
        // d_O = 0.2: 60 * (0.2 / 0.4)^8 = 60 / 256 = 0.234375.
        let r = at(&cfg, 0.3, &a, 0.2, 1.0);
        assert!(close(r.target, -25.0), "{r:?}");
        assert!(close(r.action, -55.0), "{r:?}");
        assert!(close(r.obstacle, -0.234375), "{r:?}");
        assert!(close(r.total(), -80.234375));
        // Inside the Huber's quadratic branch: d_T = 0.04 -> 1000 * 0.0008 = 0.8.
        let r = at(&cfg, 0.04, &[0.0; 6], 0.0, 1.0);
        assert!(close(r.target, -0.8) && r.action == 0.0 && close(r.obstacle, -60.0), "{r:?}");
    }

    #[test]
    fn touching_and_overlap_give_the_full_penalty_and_no_obstacle_none() {
        let cfg = RewardConfig::default();
        assert_eq!(at(&cfg, 0.0, &[0.0; 6], -0.05, 1.0).obstacle, -60.0);
        assert_eq!(at(&cfg, 0.0, &[0.0; 6], f64::INFINITY, 1.0).obstacle, 0.0);
        assert_eq!(at(&cfg, 0.0, &[0.0; 6], f64::INFINITY, 1.0).total(), 0.0);
    }

    #[test]
    fn contact_and_penetration_cost_only_in_contact() {
        let cfg = RewardConfig { contact: 500.0, penetration: 2000.0, ..RewardConfig::default() };
        let paper = RewardConfig::default();
        // Clear of it by a micron: the paper's term alone.
        let clear = at(&cfg, 0.0, &[0.0; 6], 1e-6, 1.0).obstacle;
        assert_eq!(clear, at(&paper, 0.0, &[0.0; 6], 1e-6, 1.0).obstacle);
        // Touching: c3 + contact, also where rounding leaves the clearance a hair above 0;
        // 3 cm deep: 2000 * 0.03 = 60 more, growing with the depth.
        assert_eq!(at(&cfg, 0.0, &[0.0; 6], 0.0, 1.0).obstacle, -560.0);
        assert!(close(at(&cfg, 0.0, &[0.0; 6], 5.6e-17, 1.0).obstacle, -560.0));
        assert!(close(at(&cfg, 0.0, &[0.0; 6], -0.03, 1.0).obstacle, -620.0));
        assert!(
            at(&cfg, 0.0, &[0.0; 6], -0.04, 1.0).obstacle
                < at(&cfg, 0.0, &[0.0; 6], -0.03, 1.0).obstacle
        );
        // On the floor, 1 cm deep, far from the obstacle: the same penalties; the paper's none.
        assert!(close(
            at(&cfg, 0.0, &[0.0; 6], 1.0, -0.01).obstacle,
            at(&cfg, 0.0, &[0.0; 6], 1.0, 1.0).obstacle - 520.0
        ));
        assert_eq!(at(&paper, 0.0, &[0.0; 6], 1.0, -0.01), at(&paper, 0.0, &[0.0; 6], 1.0, 1.0));
    }

    #[test]
    fn the_path_term_charges_the_clearance_to_the_path_only_when_asked() {
        let paper = RewardConfig::default();
        let cfg = RewardConfig { path: 20.0, ..RewardConfig::default() };
        let d = Distances { target: 0.0, obstacle: 0.3, floor: 1.0, path: 0.05 };
        // 20 * (0.1 / 0.15)^8 = 0.7804 on top of the obstacle's own 60 * (0.1 / 0.4)^8.
        let extra = reward(&cfg, &d, &[0.0; 6]).obstacle - reward(&paper, &d, &[0.0; 6]).obstacle;
        assert!(close(extra, -20.0 * (0.1f64 / 0.15).powi(8)), "{extra}");
        assert_eq!(reward(&paper, &d, &[0.0; 6]), at(&paper, 0.0, &[0.0; 6], 0.3, 1.0));
        // Off its path (no path at all) the term is 0; on it, it grows as the arm comes closer.
        let off = Distances { path: f64::INFINITY, ..d };
        assert_eq!(reward(&cfg, &off, &[0.0; 6]), reward(&paper, &off, &[0.0; 6]));
        let nearer = Distances { path: 0.02, ..d };
        assert!(reward(&cfg, &nearer, &[0.0; 6]).obstacle < reward(&cfg, &d, &[0.0; 6]).obstacle);
    }
}
