//! Targets and the moving obstacle of settings (i)-(v) (docs/design.md §2).

use crate::SimRng;
use colav_config::{ObstacleMotion, Scene};
use nalgebra::Vector3;
use rand::RngExt;

use crate::geometry::capsule_sphere;
use crate::robot::{CAPSULES, Capsule, FIRST_FLOOR_CAPSULE};

/// Draws the target of an episode: the fixed point, or uniform on the configured region.
pub fn draw_target(cfg: &Scene, rng: &mut SimRng) -> Vector3<f64> {
    if cfg.env.setting.random_target() {
        draw_random_target(cfg, rng)
    } else {
        Vector3::from(cfg.target.fixed)
    }
}

/// A target uniform on the configured random-target region, whatever the setting.
pub fn draw_random_target(cfg: &Scene, rng: &mut SimRng) -> Vector3<f64> {
    let t = &cfg.target;
    let x = uniform(rng, t.random_x[0], t.random_x[1]);
    let y = uniform(rng, t.random_y[0], t.random_y[1]);
    Vector3::new(x, y, t.random_z)
}

fn uniform(rng: &mut SimRng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// The straight path of the obstacle: a horizontal segment above the target's plane,
/// perpendicular to the horizontal base-to-target line, crossing it at a fraction of the way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Path {
    /// One end of the path.
    pub start: Vector3<f64>,
    /// Unit direction from `start` to the other end.
    pub dir: Vector3<f64>,
    /// Length, metres.
    pub length: f64,
}

impl Path {
    /// The path for a target.
    pub fn for_target(cfg: &Scene, target: &Vector3<f64>) -> Self {
        let o = &cfg.obstacle;
        let horizontal = Vector3::new(target.x, target.y, 0.0);
        let h = horizontal.norm();
        let toward = if h > 1e-9 { horizontal / h } else { Vector3::x() };
        let dir = Vector3::new(-toward.y, toward.x, 0.0);
        let crossing = horizontal * o.crossing_fraction
            + Vector3::new(0.0, 0.0, target.z + o.height_above_target);
        Self { start: crossing - dir * (o.path_length / 2.0), dir, length: o.path_length }
    }

    /// The point at arc length `s` from the start.
    pub fn point(&self, s: f64) -> Vector3<f64> {
        self.start + self.dir * s
    }

    /// The midpoint, where the path crosses the base-to-target line.
    pub fn crossing(&self) -> Vector3<f64> {
        self.point(self.length / 2.0)
    }
}

/// `p` moved into the box the adversary (and a steered obstacle) keeps its centre in
/// (`obstacle.adversary_min` / `adversary_max`), axis by axis.
pub fn into_adversary_box(cfg: &Scene, p: Vector3<f64>) -> Vector3<f64> {
    let (lo, hi) = (cfg.obstacle.adversary_min, cfg.obstacle.adversary_max);
    Vector3::from_fn(|i, _| p[i].clamp(lo[i], hi[i]))
}

/// The obstacle's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre of the sphere.
    pub pos: Vector3<f64>,
    /// Its velocity over the coming step (along the path) or the last step (adversary), m/s.
    pub vel: Vector3<f64>,
    path: Path,
    motion: ObstacleMotion,
    /// Arc length along the path.
    s: f64,
    /// +1 toward the path's end, -1 toward its start.
    heading: f64,
    /// Seconds of stop left (random motion).
    stop_left: f64,
}

impl Obstacle {
    /// The obstacle at the start of an episode: at a random point of its path heading either
    /// way (or at the start heading forward when `random_start` is off).
    pub fn reset(cfg: &Scene, path: Path, rng: &mut SimRng) -> Self {
        let (s, heading) = if cfg.obstacle.random_start {
            let s = path.length * rng.random::<f64>();
            (s, if rng.random::<bool>() { 1.0 } else { -1.0 })
        } else {
            (0.0, 1.0)
        };
        let motion = cfg.env.setting.obstacle_motion();
        let mut o = Self {
            pos: path.point(s),
            vel: Vector3::zeros(),
            path,
            motion,
            s,
            heading,
            stop_left: 0.0,
        };
        if motion != ObstacleMotion::Adversarial {
            o.vel = o.path_velocity(cfg.obstacle.speed);
        }
        o
    }

    /// The path it was placed on.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn path_velocity(&self, speed: f64) -> Vector3<f64> {
        if self.stop_left > 0.0 { Vector3::zeros() } else { self.path.dir * (self.heading * speed) }
    }

    /// Advances one control step of `dt` seconds; the adversary needs the arm's capsules.
    pub fn step(&mut self, cfg: &Scene, dt: f64, capsules: &[Capsule; CAPSULES], rng: &mut SimRng) {
        let o = &cfg.obstacle;
        match self.motion {
            ObstacleMotion::Deterministic => self.advance_on_path(o.speed * dt),
            ObstacleMotion::Random => {
                if self.stop_left > 0.0 {
                    self.stop_left = (self.stop_left - dt).max(0.0);
                } else {
                    self.advance_on_path(o.speed * dt);
                    // A Poisson process of events, each a reversal or a stop.
                    let p_event = 1.0 - (-o.event_rate * dt).exp();
                    if rng.random::<f64>() < p_event {
                        if rng.random::<f64>() < o.reverse_probability {
                            self.heading = -self.heading;
                        } else {
                            self.stop_left = uniform(rng, o.stop_min, o.stop_max);
                        }
                    }
                }
            }
            ObstacleMotion::Adversarial => return self.chase(cfg, dt, capsules),
        }
        self.pos = self.path.point(self.s);
        self.vel = self.path_velocity(o.speed);
    }

    /// One step of the adversary: straight at the arm's closest point at the configured
    /// speed, never further than to contact, kept in the configured box
    /// (`obstacle.adversary_min`/`adversary_max`).
    pub fn chase(&mut self, cfg: &Scene, dt: f64, capsules: &[Capsule; CAPSULES]) {
        let o = &cfg.obstacle;
        let (clearance, closest) = closest_arm_point(capsules, &self.pos, o.radius);
        let to = closest - self.pos;
        let dist = to.norm();
        let step = (o.speed * dt).min(clearance.max(0.0));
        let delta = if dist > 1e-12 { to * (step / dist) } else { Vector3::zeros() };
        self.move_by(cfg, delta, dt);
    }

    /// One step steered from outside (a person in the viewer): `velocity`, cut to the
    /// configured speed, kept in the adversary's box. Unlike the adversary it may run into the
    /// arm: contact is what such a test looks for.
    pub fn steer(&mut self, cfg: &Scene, dt: f64, velocity: Vector3<f64>) {
        let speed = velocity.norm();
        let bound = cfg.obstacle.speed;
        let v = if speed > bound { velocity * (bound / speed) } else { velocity };
        self.move_by(cfg, v * dt, dt);
    }

    /// Takes the obstacle back onto its path at the point nearest to where it is (after it
    /// was chased or steered off it), heading as before.
    pub fn rejoin_path(&mut self, cfg: &Scene) {
        let along = (self.pos - self.path.start).dot(&self.path.dir);
        self.s = along.clamp(0.0, self.path.length);
        self.pos = self.path.point(self.s);
        self.vel = self.path_velocity(cfg.obstacle.speed);
    }

    fn move_by(&mut self, cfg: &Scene, delta: Vector3<f64>, dt: f64) {
        let before = self.pos;
        self.pos += delta;
        self.pos = into_adversary_box(cfg, self.pos);
        self.vel = (self.pos - before) / dt;
    }

    /// Moves `ds` along the path in the current heading, reflecting at its ends.
    fn advance_on_path(&mut self, ds: f64) {
        let len = self.path.length;
        if len <= 0.0 {
            return;
        }
        let mut s = self.s + self.heading * ds;
        // A step longer than the path reflects more than once.
        while s > len || s < 0.0 {
            if s > len {
                s = 2.0 * len - s;
                self.heading = -1.0;
            } else {
                s = -s;
                self.heading = 1.0;
            }
        }
        self.s = s;
    }

    /// Whether it is in the setting's motion family (for tests and sanity checks).
    pub fn motion(&self) -> ObstacleMotion {
        self.motion
    }
}

/// The moving arm's surface clearance to a sphere, and the closest point on its capsules' axes
/// (pushed out to the capsule's surface).
pub fn closest_arm_point(
    capsules: &[Capsule; CAPSULES],
    centre: &Vector3<f64>,
    radius: f64,
) -> (f64, Vector3<f64>) {
    let (d, surface, _) = closest_surface(&capsules[FIRST_FLOOR_CAPSULE..], centre, radius);
    (d, surface)
}

/// Of `capsules`, the one nearest a sphere: its surface clearance, the point of its surface
/// nearest the centre (its axis point when the centre lies on the axis), and the unit vector
/// from that axis point toward the centre (z when they coincide). The first of equals wins.
pub fn closest_surface(
    capsules: &[Capsule],
    centre: &Vector3<f64>,
    radius: f64,
) -> (f64, Vector3<f64>, Vector3<f64>) {
    let mut best = (f64::INFINITY, Vector3::zeros(), Vector3::z());
    for c in capsules {
        let (d, axis_point) = capsule_sphere(c, centre, radius);
        if d < best.0 {
            let out = centre - axis_point;
            let n = out.norm();
            best = if n > 1e-12 {
                (d, axis_point + out * (c.radius / n), out / n)
            } else {
                (d, axis_point, Vector3::z())
            };
        }
    }
    best
}

/// The shortest segment between the capsules' surfaces and the sphere's: its end on the
/// capsules, its end on the sphere (what the viewer and the GIFs draw as the clearance).
pub fn closest_line(
    capsules: &[Capsule],
    centre: &Vector3<f64>,
    radius: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let (_, arm, unit) = closest_surface(capsules, centre, radius);
    (arm, centre - unit * radius)
}

/// Checks the scenario against the robot: targets within reach and a path clear of the column.
pub fn check(cfg: &Scene) -> Vec<colav_config::FieldError> {
    use crate::robot::{CAPSULE_RADII, COMAU_SMART3_S2, reach_from_shoulder};
    let mut errors = Vec::new();
    let t = &cfg.target;
    let corners: Vec<Vector3<f64>> = if cfg.env.setting.random_target() {
        let mut v = Vec::new();
        for x in t.random_x {
            for y in t.random_y {
                v.push(Vector3::new(x, y, t.random_z));
            }
        }
        v
    } else {
        vec![Vector3::from(t.fixed)]
    };
    let shoulder_height = COMAU_SMART3_S2[0].d;
    for c in &corners {
        // The shoulder o_1 lies on a circle of radius a1 about the base axis at height d1.
        let horizontal = c.xy().norm();
        let from_shoulder =
            ((horizontal - COMAU_SMART3_S2[0].a).powi(2) + (c.z - shoulder_height).powi(2)).sqrt();
        if from_shoulder > reach_from_shoulder() {
            errors.push(colav_config::FieldError {
                field: if cfg.env.setting.random_target() { "target.random_x".into() } else { "target.fixed".into() },
                value: format!("{:?}", [c.x, c.y, c.z]),
                allowed: format!(
                    "the target must be within the arm's reach ({:.3} m from the shoulder), it is {from_shoulder:.3} m",
                    reach_from_shoulder()
                ),
            });
        }
    }
    if cfg.obstacle.enabled {
        let nearest = corners.iter().map(|c| c.xy().norm()).fold(f64::INFINITY, f64::min);
        let gap = cfg.obstacle.crossing_fraction * nearest - cfg.obstacle.radius - CAPSULE_RADII[0];
        if gap <= 0.0 {
            errors.push(colav_config::FieldError {
                field: "obstacle.crossing_fraction".into(),
                value: cfg.obstacle.crossing_fraction.to_string(),
                allowed: format!(
                    "the obstacle path does not fit: it must pass clear of the robot's column, but overlaps it by {:.3} m",
                    -gap
                ),
            });
        }
    }
    errors
}
