//! What one episode measured (docs/design.md §7), accumulated step by step from the environment's
//! measurements, the reset's included.

use colav_env::{Intervention, StepInfo, at_rest, in_contact};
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
    /// Steps that ended with the arm touching the obstacle while a joint moved.
    pub contacts_moving: u32,
    /// Steps that ended with the arm touching the obstacle at rest ([`colav_env::at_rest`]).
    pub contacts_at_rest: u32,
    /// The arm's largest joint speed at any contact with the obstacle, rad/s (0 without one).
    pub contact_speed: f64,
    /// The smallest margin of the separation over ISO 10218-2's S_p, metres (design.md §3.2).
    pub min_separation_margin: f64,
    /// Share of steps in which the shield braked.
    pub braking_share: f64,
    #[serde(skip)]
    braked: u32,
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
            contacts_moving: 0,
            contacts_at_rest: u32::from(in_contact(start.d_obstacle)),
            contact_speed: 0.0,
            min_separation_margin: start.separation_margin,
            braking_share: 0.0,
            braked: 0,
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
        if in_contact(info.d_obstacle) {
            if !at_rest(info.arm_speed) {
                self.contacts_moving += 1;
            } else {
                self.contacts_at_rest += 1;
            }
            self.contact_speed = self.contact_speed.max(info.arm_speed);
        }
        self.min_separation_margin = self.min_separation_margin.min(info.separation_margin);
        self.braked += u32::from(info.intervention == Intervention::Brake);
        self.braking_share = self.braked as f64 / self.steps as f64;
    }

    /// The arm touched the obstacle while it moved.
    pub fn hit_moving(&self) -> bool {
        self.contacts_moving > 0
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
        StepInfo {
            reward,
            d_target,
            d_obstacle,
            d_floor,
            separation_margin: f64::INFINITY,
            ..StepInfo::default()
        }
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

    #[test]
    fn contacts_are_counted_moving_or_at_rest_with_the_speed_and_the_braking() {
        let mut s = EpisodeStats::start(&info(0.5, 0.3, 0.3, 0.0), 0.05);
        let step = |d: f64, speed: f64, margin: f64, by: Intervention| StepInfo {
            arm_speed: speed,
            separation_margin: margin,
            intervention: by,
            ..info(0.5, d, 0.3, 0.0)
        };
        s.record(&step(0.2, 0.8, 0.05, Intervention::None));
        s.record(&step(0.1, 0.4, -0.1, Intervention::Brake));
        s.record(&step(0.0, 1e-16, -0.2, Intervention::Brake));
        assert_eq!((s.contacts_moving, s.contacts_at_rest), (0, 1), "a rounding residue rests");
        assert!(s.hit_obstacle && !s.hit_moving());
        s.record(&step(-0.01, 0.3, -0.3, Intervention::Filter));
        assert_eq!((s.contacts_moving, s.contacts_at_rest, s.contact_speed), (1, 1, 0.3));
        s.record(&step(-0.01, 2e-6, -0.3, Intervention::Brake));
        assert_eq!(s.contacts_moving, 2, "2e-6 rad/s is moving");
        assert_eq!(s.min_separation_margin, -0.3);
        assert_eq!(s.braking_share, 3.0 / 5.0);
    }
}
