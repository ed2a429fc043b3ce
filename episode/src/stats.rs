//! What one episode measured (docs/design.md §7), accumulated step by step from the environment's
//! measurements, the reset's included.

use colav_env::{StepInfo, in_contact};
use serde::Serialize;

/// One episode's statistics; the metrics row, the actor's episode payload and the evaluation
/// report are each made from it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeStats {
    /// Steps taken.
    pub steps: u32,
    /// Sum of unscaled rewards.
    pub ret: f64,
    /// Tip-target distance at the end, metres.
    pub final_distance: f64,
    /// Smallest tip-target distance, metres.
    pub min_distance: f64,
    /// Smallest arm-obstacle clearance, metres (negative when overlapping).
    pub min_clearance: f64,
    /// The arm touched the obstacle.
    pub hit_obstacle: bool,
    /// The arm touched the floor.
    pub hit_floor: bool,
    /// Share of steps with the tip within the reach radius.
    pub time_on_target: f64,
    #[serde(skip)]
    on_target: u32,
    #[serde(skip)]
    reach_radius: f64,
}

impl EpisodeStats {
    /// Statistics of an episode that starts in the state `start` measured.
    pub fn start(start: &StepInfo, reach_radius: f64) -> Self {
        Self {
            steps: 0,
            ret: 0.0,
            final_distance: start.d_target,
            min_distance: start.d_target,
            min_clearance: start.d_obstacle,
            hit_obstacle: in_contact(start.d_obstacle),
            hit_floor: in_contact(start.d_floor),
            time_on_target: 0.0,
            on_target: 0,
            reach_radius,
        }
    }

    /// Adds one step.
    pub fn record(&mut self, info: &StepInfo) {
        self.steps += 1;
        self.ret += info.reward;
        self.final_distance = info.d_target;
        self.min_distance = self.min_distance.min(info.d_target);
        self.min_clearance = self.min_clearance.min(info.d_obstacle);
        self.hit_obstacle |= in_contact(info.d_obstacle);
        self.hit_floor |= in_contact(info.d_floor);
        self.on_target += (info.d_target <= self.reach_radius) as u32;
        self.time_on_target = self.on_target as f64 / self.steps as f64;
    }

    /// Any collision, obstacle or floor.
    pub fn collided(&self) -> bool {
        self.hit_obstacle || self.hit_floor
    }

    /// The tip ended within the reach radius.
    pub fn reached(&self) -> bool {
        self.final_distance <= self.reach_radius
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(d_target: f64, d_obstacle: f64, d_floor: f64, reward: f64) -> StepInfo {
        StepInfo { reward, d_target, d_obstacle, d_floor, ..StepInfo::default() }
    }

    #[test]
    fn statistics_follow_the_steps_and_include_the_start() {
        let mut s = EpisodeStats::start(&info(0.5, 0.02, 0.3, 0.0), 0.05);
        assert_eq!((s.min_distance, s.min_clearance), (0.5, 0.02));
        s.record(&info(0.04, 0.10, 0.3, -2.0));
        s.record(&info(0.20, -0.01, 0.3, -3.0));
        s.record(&info(0.03, 0.05, 0.3, -1.0));
        assert_eq!(s.steps, 3);
        assert_eq!(s.ret, -6.0);
        assert_eq!((s.final_distance, s.min_distance, s.min_clearance), (0.03, 0.03, -0.01));
        assert!(s.hit_obstacle && !s.hit_floor && s.collided() && s.reached());
        assert!((s.time_on_target - 2.0 / 3.0).abs() < 1e-15);
        s.record(&info(0.3, 0.1, -0.001, 0.0));
        assert!(s.hit_floor && !s.reached());
    }
}
