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

/// A behaviour in an episode: which one, its random stream and its phase.
#[derive(Debug, Clone)]
pub struct Script {
    behaviour: Behaviour,
    rng: SimRng,
    dir: Vector3<f64>,
    moving: bool,
    phase_left: f64,
}

impl Script {
    /// `behaviour` for an episode seeded from `seed` (a [`Behaviour::Mixture`] draws its
    /// behaviour here, uniformly from `mixture`).
    pub fn start(behaviour: Behaviour, mixture: &[Behaviour], seed: u64) -> Self {
        let mut rng = SimRng::seed_from_u64(seed);
        let behaviour = match behaviour {
            Behaviour::Mixture => mixture[rng.random_range(0..mixture.len())],
            b => b,
        };
        let dir = random_unit(&mut rng);
        let phase_left = uniform(&mut rng, PHASE);
        Self { behaviour, rng, dir, moving: true, phase_left }
    }

    /// The behaviour it runs (never [`Behaviour::Mixture`]).
    pub fn behaviour(&self) -> Behaviour {
        self.behaviour
    }

    /// Where the obstacle starts: where the setting put it, but for a flank, beyond the
    /// target.
    pub fn start_position(
        &self,
        cfg: &Scene,
        at: Vector3<f64>,
        target: Vector3<f64>,
    ) -> Vector3<f64> {
        if self.behaviour != Behaviour::Flank {
            return at;
        }
        let horizontal = Vector3::new(target.x, target.y, 0.0);
        let out = if horizontal.norm() > 1e-9 { horizontal.normalize() } else { Vector3::x() };
        into_adversary_box(cfg, target + out * FLANK_OFFSET)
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
            Behaviour::Setting | Behaviour::Adversary | Behaviour::Mixture => Vector3::zeros(),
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
