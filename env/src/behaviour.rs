//! The scripted obstacle behaviours (docs/design.md, "Obstacle behaviours"): each step one of
//! them names the velocity the obstacle wants; [`crate::scenario::Obstacle::steer`]
//! cuts it to the speed bound and keeps the obstacle in the adversary's box.

use colav_config::{Behaviour, Scene};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};

use crate::SimRng;
use crate::robot::{CAPSULES, Capsule, Frames};
use crate::scenario::{closest_arm_point, into_adversary_box};

/// A random walk turns this often, per second (a Poisson process).
pub const TURN_RATE: f64 = 1.0;
/// Stop-and-go's shortest and longest phase, seconds.
pub const PHASE: [f64; 2] = [0.3, 1.5];
/// How far beyond the target, horizontally and away from the base, a flank starts, metres.
pub const FLANK_OFFSET: f64 = 0.45;
/// The stream of `derive_seed(episode seed, .)` a behaviour draws from: apart from the
/// setting's own, so that the setting's episodes are the same whatever behaviour runs.
pub const STREAM: u64 = 0xB0B0;

/// What the arm looks like to a behaviour this step.
pub struct Scenery<'a> {
    /// The arm's capsules.
    pub capsules: &'a [Capsule; CAPSULES],
    /// Its frames.
    pub frames: &'a Frames,
    /// The episode's target.
    pub target: Vector3<f64>,
}

/// A person reaching in waits beside the target this far from it, horizontally, metres.
pub const REACH_OFFSET: f64 = 0.6;
/// A person darting stands off this far from the arm's nearest point, metres.
pub const DART_STANDOFF: f64 = 0.9;

/// A behaviour in an episode: which one, its random stream and its phase.
#[derive(Debug, Clone)]
pub struct Script {
    behaviour: Behaviour,
    rng: SimRng,
    dir: Vector3<f64>,
    moving: bool,
    phase_left: f64,
    /// A person's move: where it heads, the share of the speed bound it goes at, and which
    /// part of its cycle it is in.
    goal: Option<Vector3<f64>>,
    pace: f64,
    stage: Stage,
}

/// The parts of a person's cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// Going to `goal`.
    Going,
    /// Standing (swaying, beside the arm) until the phase ends.
    Waiting,
    /// Reaching or darting in, until the phase ends or the goal is reached.
    Lunging,
}

impl Script {
    /// `behaviour` for an episode seeded from `seed` (a [`Behaviour::Mixture`] draws its
    /// behaviour here, uniformly from `mixture`).
    pub fn start(behaviour: Behaviour, mixture: &[Behaviour], seed: u64) -> Self {
        let mut rng = SimRng::seed_from_u64(seed);
        let behaviour = match behaviour {
            Behaviour::Mixture => mixture[rng.random_range(0..mixture.len())],
            Behaviour::Person => Behaviour::PERSON[rng.random_range(0..Behaviour::PERSON.len())],
            b => b,
        };
        let dir = random_unit(&mut rng);
        let phase_left = uniform(&mut rng, PHASE);
        let stage = Stage::Waiting;
        Self { behaviour, rng, dir, moving: true, phase_left, goal: None, pace: 1.0, stage }
    }

    /// The behaviour it runs (never [`Behaviour::Mixture`]).
    pub fn behaviour(&self) -> Behaviour {
        self.behaviour
    }

    /// Where the obstacle starts: where the setting put it, but for a flank beyond the target,
    /// for a person reaching in beside it, and for a person walking through at one side of
    /// the workspace (who then walks to the other).
    pub fn start_position(
        &mut self,
        cfg: &Scene,
        at: Vector3<f64>,
        target: Vector3<f64>,
    ) -> Vector3<f64> {
        match self.behaviour {
            Behaviour::Flank => into_adversary_box(cfg, target + outward(&target) * FLANK_OFFSET),
            Behaviour::ReachIn => into_adversary_box(cfg, target + outward(&target) * REACH_OFFSET),
            Behaviour::WalkThrough => {
                let (lo, hi) = (cfg.obstacle.adversary_min, cfg.obstacle.adversary_max);
                let x = lo[0] + (hi[0] - lo[0]) * uniform(&mut self.rng, [0.1, 0.6]);
                let z = uniform(&mut self.rng, [0.9, 1.5]).clamp(lo[2], hi[2]);
                let side = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
                let y = |s: f64| if s > 0.0 { hi[1] } else { lo[1] };
                self.goal = Some(Vector3::new(x, y(-side), z));
                self.pace = uniform(&mut self.rng, [0.75, 1.0]);
                self.stage = Stage::Going;
                into_adversary_box(cfg, Vector3::new(x, y(side), z))
            }
            _ => at,
        }
    }

    /// The velocity the obstacle at `pos` wants over the next `dt` seconds, m/s (before the
    /// speed bound).
    pub fn velocity(
        &mut self,
        cfg: &Scene,
        dt: f64,
        pos: Vector3<f64>,
        s: &Scenery,
    ) -> Vector3<f64> {
        let toward = |p: Vector3<f64>| (p - pos) / dt;
        let nearest = || closest_arm_point(s.capsules, &pos, cfg.obstacle.radius).1;
        match self.behaviour {
            Behaviour::PursueNearest | Behaviour::Flank => toward(nearest()),
            Behaviour::PursueTip => toward(s.frames.tip()),
            Behaviour::PursueElbow => toward(s.frames.elbow()),
            Behaviour::Intercept => toward(s.frames.tip() + (s.target - s.frames.tip()) * 0.5),
            Behaviour::Loiter => toward(s.target),
            Behaviour::RandomWalk => self.walk(cfg, dt, pos),
            Behaviour::WalkThrough => self.walk_through(cfg, dt, pos),
            Behaviour::ReachIn => self.reach_in(cfg, dt, pos, s),
            Behaviour::StandBeside => self.stand_beside(cfg, dt, pos, s),
            Behaviour::Dart => {
                let nearest = nearest();
                self.dart(cfg, dt, pos, nearest)
            }
            Behaviour::StopAndGo => {
                self.phase_left -= dt;
                if self.phase_left <= 0.0 {
                    self.moving = !self.moving;
                    self.phase_left = uniform(&mut self.rng, PHASE);
                }
                if self.moving { toward(nearest()) } else { Vector3::zeros() }
            }
            // The setting's own motions and the adversary are the obstacle's; a mixture was
            // resolved at the start.
            Behaviour::Setting | Behaviour::Adversary | Behaviour::Mixture | Behaviour::Person => {
                Vector3::zeros()
            }
        }
    }

    /// Full speed along a direction that turns at random times and bounces off the box.
    fn walk(&mut self, cfg: &Scene, dt: f64, pos: Vector3<f64>) -> Vector3<f64> {
        if self.rng.random::<f64>() < 1.0 - (-TURN_RATE * dt).exp() {
            self.dir = random_unit(&mut self.rng);
        }
        let (lo, hi) = (cfg.obstacle.adversary_min, cfg.obstacle.adversary_max);
        let next = pos + self.dir * (cfg.obstacle.speed * dt);
        for i in 0..3 {
            if (next[i] > hi[i] && self.dir[i] > 0.0) || (next[i] < lo[i] && self.dir[i] < 0.0) {
                self.dir[i] = -self.dir[i];
            }
        }
        self.dir * cfg.obstacle.speed
    }
}

impl Script {
    /// The velocity toward the goal at the pace's share of the speed bound, arriving exactly;
    /// whether it arrives within the step.
    fn go(&self, cfg: &Scene, dt: f64, pos: Vector3<f64>) -> (Vector3<f64>, bool) {
        let Some(goal) = self.goal else { return (Vector3::zeros(), true) };
        let (to, v) = (goal - pos, self.pace * cfg.obstacle.speed);
        let d = to.norm();
        if d <= v * dt || d < 1e-12 { (to / dt, true) } else { (to * (v / d), false) }
    }

    /// [`Script::go`], and on arrival a wait of a length drawn from `wait`, seconds.
    fn go_then_wait(
        &mut self,
        cfg: &Scene,
        dt: f64,
        pos: Vector3<f64>,
        wait: [f64; 2],
    ) -> Vector3<f64> {
        let (v, arrived) = self.go(cfg, dt, pos);
        if arrived {
            self.stage = Stage::Waiting;
            self.phase_left = uniform(&mut self.rng, wait);
        }
        v
    }

    /// Counts the phase down; whether it ended.
    fn tick(&mut self, dt: f64) -> bool {
        self.phase_left -= dt;
        self.phase_left <= 0.0
    }

    /// Across the front of the workspace to its other side, a pause, and back.
    fn walk_through(&mut self, cfg: &Scene, dt: f64, pos: Vector3<f64>) -> Vector3<f64> {
        match self.stage {
            Stage::Going | Stage::Lunging => self.go_then_wait(cfg, dt, pos, [0.5, 1.5]),
            Stage::Waiting => {
                if self.tick(dt) {
                    let (lo, hi) = (cfg.obstacle.adversary_min[1], cfg.obstacle.adversary_max[1]);
                    let y = if pos.y > 0.5 * (lo + hi) { lo } else { hi };
                    self.goal = Some(Vector3::new(pos.x, y, pos.z));
                    self.pace = uniform(&mut self.rng, [0.75, 1.0]);
                    self.stage = Stage::Going;
                }
                Vector3::zeros()
            }
        }
    }

    /// From beside the target, a reach at full speed to it, a moment there, and back.
    fn reach_in(&mut self, cfg: &Scene, dt: f64, pos: Vector3<f64>, s: &Scenery) -> Vector3<f64> {
        let rest = into_adversary_box(cfg, s.target + outward(&s.target) * REACH_OFFSET);
        match self.stage {
            Stage::Waiting => {
                if self.tick(dt) {
                    (self.goal, self.pace, self.stage) = (Some(s.target), 1.0, Stage::Lunging);
                    self.phase_left = uniform(&mut self.rng, [0.2, 0.8]);
                }
                Vector3::zeros()
            }
            Stage::Lunging => {
                let (v, arrived) = self.go(cfg, dt, pos);
                if arrived && self.tick(dt) {
                    (self.goal, self.pace, self.stage) = (Some(rest), 0.7, Stage::Going);
                }
                v
            }
            Stage::Going => self.go_then_wait(cfg, dt, pos, [0.5, 2.0]),
        }
    }

    /// To a spot beside the arm's elbow, swaying there, now and then stepping to another.
    fn stand_beside(
        &mut self,
        cfg: &Scene,
        dt: f64,
        pos: Vector3<f64>,
        s: &Scenery,
    ) -> Vector3<f64> {
        if self.goal.is_none() || (self.stage == Stage::Waiting && self.tick(dt)) {
            let a = std::f64::consts::TAU * self.rng.random::<f64>();
            let r = uniform(&mut self.rng, [0.35, 0.55]);
            let e = s.frames.elbow();
            let z = e.z + uniform(&mut self.rng, [-0.2, 0.2]);
            let spot = Vector3::new(e.x + r * a.cos(), e.y + r * a.sin(), z);
            (self.goal, self.pace, self.stage) =
                (Some(into_adversary_box(cfg, spot)), 0.6, Stage::Going);
        }
        if self.stage == Stage::Going {
            return self.go_then_wait(cfg, dt, pos, [2.0, 5.0]);
        }
        // Swaying: a slow random drift, about 0.1 m/s.
        self.dir = random_unit(&mut self.rng);
        self.dir * (0.1 * uniform(&mut self.rng, [0.5, 1.5])).min(cfg.obstacle.speed)
    }

    /// From a stand-off, a dart at the arm's nearest point at full speed, and back.
    fn dart(
        &mut self,
        cfg: &Scene,
        dt: f64,
        pos: Vector3<f64>,
        nearest: Vector3<f64>,
    ) -> Vector3<f64> {
        match self.stage {
            Stage::Waiting if self.goal.is_none() => {
                let out = pos - nearest;
                let out = if out.norm() > 1e-9 { out.normalize() } else { Vector3::x() };
                let stand = into_adversary_box(cfg, nearest + out * DART_STANDOFF);
                (self.goal, self.pace, self.stage) = (Some(stand), 0.8, Stage::Going);
                self.go(cfg, dt, pos).0
            }
            Stage::Waiting => {
                if self.tick(dt) {
                    (self.pace, self.stage) = (1.0, Stage::Lunging);
                    self.phase_left = uniform(&mut self.rng, [0.25, 0.6]);
                }
                Vector3::zeros()
            }
            Stage::Lunging => {
                if self.tick(dt) {
                    self.goal = None;
                    self.stage = Stage::Waiting;
                }
                let to = nearest - pos;
                if to.norm() > 1e-12 {
                    to * (cfg.obstacle.speed / to.norm())
                } else {
                    Vector3::zeros()
                }
            }
            Stage::Going => self.go_then_wait(cfg, dt, pos, [0.3, 1.2]),
        }
    }
}

/// The horizontal direction from the base's axis out through `p` (x where `p` is on it).
fn outward(p: &Vector3<f64>) -> Vector3<f64> {
    let horizontal = Vector3::new(p.x, p.y, 0.0);
    if horizontal.norm() > 1e-9 { horizontal.normalize() } else { Vector3::x() }
}

fn uniform(rng: &mut SimRng, [lo, hi]: [f64; 2]) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// A direction uniform on the sphere.
fn random_unit(rng: &mut SimRng) -> Vector3<f64> {
    let z = 2.0 * rng.random::<f64>() - 1.0;
    let phi = std::f64::consts::TAU * rng.random::<f64>();
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}
