//! The shield's guarantee, tested against its own claim: whatever the commands and however the
//! obstacle moves within its speed bound, the arm never touches it while any joint moves. The
//! world here is finer than the simulator's: contact is looked for at every actuator sub-step,
//! the obstacle moves continuously, and the shield sees it with its latency.

use colav_config::{Config, ShieldMode};
use colav_env::geometry::capsule_sphere;
use colav_env::robot::{self, CAPSULES, Frames, JOINTS};
use colav_env::{CONTACT_TOLERANCE, actuate};
use colav_safety::shield::{self, Actuators, Outcome, Sensed};
use nalgebra::Vector3;
use proptest::prelude::*;
use proptest::test_runner::{Config as RunnerConfig, TestCaseError, TestRunner};
use rand::{RngExt, SeedableRng};

type Rng = rand_pcg::Pcg64Mcg;

/// Control steps per case.
const STEPS: u32 = 200;

/// One case: the arm's start at rest, the obstacle's bounds, and the seed of the commands and
/// of the obstacle's moves.
#[derive(Debug, Clone)]
struct Case {
    q0: [f64; JOINTS],
    /// The share of control steps in which the obstacle heads for the arm at full speed (the
    /// others: a random velocity within the bound, or away from the arm).
    pursuit: f64,
    start: Vector3<f64>,
    speed: f64,
    latency_steps: u32,
    seed: u64,
}

fn case() -> impl Strategy<Value = Case> {
    let (lo, hi) = (robot::min_limits(), robot::max_limits());
    // Poses clear of the floor: in one that is not, the shield never lets the arm move.
    let q = proptest::array::uniform6(0.0..1.0f64)
        .prop_map(move |u| std::array::from_fn(|i| lo[i] + (hi[i] - lo[i]) * u[i]))
        .prop_filter("a pose clear of the floor", |q: &[f64; JOINTS]| {
            let caps = robot::capsules(&Frames::at(q));
            caps[1..].iter().all(|c| colav_env::geometry::capsule_floor(c) > 0.05)
        });
    let start =
        (-1.6..1.6f64, -1.6..1.6f64, 0.1..2.2f64).prop_map(|(x, y, z)| Vector3::new(x, y, z));
    let speed = prop_oneof![Just(2.0), Just(1.6), 0.25..2.5f64];
    (q, 0.0..0.9f64, start, speed, 0..=2u32, any::<u64>()).prop_map(
        |(q0, pursuit, start, speed, latency_steps, seed)| Case {
            q0,
            pursuit,
            start,
            speed,
            latency_steps,
            seed,
        },
    )
}

/// How the shield under test sees the obstacle: the truth (its sensing `steps` control steps
/// old, with that age), or weakened.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Check {
    Sound,
    /// The latency left out: the old position taken as the position now.
    NoLatency,
}

fn clearance(q: &[f64; JOINTS], centre: &Vector3<f64>, radius: f64) -> f64 {
    let caps = robot::capsules(&Frames::at(q));
    (0..CAPSULES).map(|k| capsule_sphere(&caps[k], centre, radius).0).fold(f64::INFINITY, f64::min)
}

/// The nearest point of the arm's axes to `p` (where a pursuer heads).
fn nearest_axis_point(q: &[f64; JOINTS], p: &Vector3<f64>) -> Vector3<f64> {
    let caps = robot::capsules(&Frames::at(q));
    caps.iter()
        .map(|c| colav_env::geometry::closest_on_segment(&c.a, &c.b, p))
        .min_by(|a, b| (a - p).norm().total_cmp(&(b - p).norm()))
        .unwrap()
}

/// Runs a case; Err names the first contact with a moving arm. Also returns the control steps
/// the shield braked and the steps in which the arm moved.
fn run(case: &Case, check: Check) -> Result<(u32, u32), TestCaseError> {
    let scene = Config::default().scene();
    let act = Actuators::of(&scene);
    let (radius, h) = (scene.obstacle.radius, act.dt / act.substeps as f64);
    let mut rng = Rng::seed_from_u64(case.seed);
    let (mut q, mut qd) = (case.q0, [0.0; JOINTS]);
    let mut pos = case.start;
    let mut history = vec![pos; case.latency_steps as usize + 1];
    let mut cmd = [0.0; JOINTS];
    let (mut braked, mut moving_steps) = (0, 0);
    for k in 0..STEPS {
        if k % 8 == 0 {
            cmd = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        }
        let sensed = Sensed {
            centre: history[0],
            age: match check {
                Check::Sound => case.latency_steps as f64 * act.dt,
                Check::NoLatency => 0.0,
            },
            speed: case.speed,
            radius,
            error: 0.0,
        };
        let s = shield::shield(&act, &sensed, ShieldMode::Verified, &q, &qd, &cmd, true);
        braked += u32::from(s.outcome == Outcome::Brake);
        let rad: [f64; JOINTS] = std::array::from_fn(|i| s.command[i] * act.velocity_bound[i]);
        // The obstacle: at the arm at full speed, away from it, or a random velocity.
        let to = nearest_axis_point(&q, &pos) - pos;
        let toward =
            if to.norm() > 1e-9 { to * (case.speed / to.norm()) } else { Vector3::zeros() };
        let vel = if rng.random_bool(case.pursuit) {
            toward
        } else if rng.random_bool(0.3) {
            -toward
        } else {
            let v: Vector3<f64> = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            v * (case.speed * rng.random_range(0.0..1.0f64) / v.norm().max(1e-9))
        };
        let mut moved = false;
        for _ in 0..act.substeps {
            let (before, before_pos) = (q, pos);
            actuate(&mut q, &mut qd, &rad, &act.accel_max, &act.lo, &act.hi, h);
            pos += vel * h;
            if q == before {
                continue;
            }
            moved = true;
            // The sub-step's start and end both belong to the arm's motion.
            for (at, centre) in [(&before, &before_pos), (&q, &pos)] {
                let d = clearance(at, centre, radius);
                prop_assert!(
                    d > CONTACT_TOLERANCE,
                    "step {k}: contact ({d:.4} m) while the arm moves, qd {qd:?}, outcome {:?}",
                    s.outcome
                );
            }
        }
        moving_steps += u32::from(moved);
        history.remove(0);
        history.push(pos);
    }
    Ok((braked, moving_steps))
}

fn runner() -> TestRunner {
    let mut cfg = RunnerConfig::default();
    if std::env::var("PROPTEST_CASES").is_err() {
        cfg.cases = 256;
    }
    cfg.failure_persistence = None;
    TestRunner::new(cfg)
}

#[test]
fn no_contact_while_the_arm_moves_whatever_the_obstacle_does_within_its_bound() {
    let totals = std::cell::Cell::new((0u64, 0u64, 0u64));
    let result = runner().run(&case(), |c| {
        let (b, m) = run(&c, Check::Sound)?;
        let (braked, moving, cases) = totals.get();
        totals.set((braked + b as u64, moving + m as u64, cases + 1));
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (braked, moving, cases) = totals.get();
    eprintln!(
        "{cases} cases, {} control steps ({} sub-steps): the arm moved in {moving}, the shield braked in {braked}",
        cases * STEPS as u64,
        cases * STEPS as u64 * 10
    );
    // The cases must exercise the shield: the arm moves, and the shield also has to brake.
    assert!(moving > cases * STEPS as u64 / 4, "the arm hardly moved: {moving}");
    assert!(braked > cases, "the shield hardly braked: {braked}");
}

#[test]
fn a_shield_that_leaves_out_the_latency_lets_the_obstacle_touch_a_moving_arm() {
    let weakened = case().prop_map(|c| Case { latency_steps: c.latency_steps.max(1), ..c });
    let result = runner().run(&weakened, |c| run(&c, Check::NoLatency).map(|_| ()));
    let err = result.expect_err("the weakened shield was never caught");
    assert!(err.to_string().contains("while the arm moves"), "{err}");
}

/// The arm at home moving at full speed along every joint toward `sign`, and an obstacle
/// sensed at `centre`: the shield's outcome and command for another full-speed step.
fn moving_arm(
    centre: Vector3<f64>,
    speed: f64,
) -> (Actuators, Sensed, [f64; JOINTS], [f64; JOINTS]) {
    let act = Actuators::of(&Config::default().scene());
    let sensed = Sensed { centre, age: act.dt, speed, radius: 0.1, error: 0.0 };
    (act, sensed, robot::HOME, [0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
}

#[test]
fn a_command_whose_braking_enters_the_reachable_set_is_replaced_by_braking() {
    // The tip is at (1.14, -0.11, 1.65) at home; joint 3 at -1 rad/s lifts it. An obstacle
    // sensed 0.5 m in front of the tip at 2 m/s can reach it within the step and the braking.
    let tip = Frames::at(&robot::HOME).tip();
    let near = tip + Vector3::new(0.5, 0.0, 0.0);
    let (act, sensed, q, qd) = moving_arm(near, 2.0);
    let cmd = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0];
    let s = shield::shield(&act, &sensed, ShieldMode::Verified, &q, &qd, &cmd, false);
    assert_eq!(s.outcome, Outcome::Brake, "margin {}", s.margin);
    assert_eq!(s.command, [0.0; JOINTS], "braking: every joint to 0 at its accel_max");
    assert!(s.margin <= 0.0);
    // Braking itself, from the same state, is what the shield verified at the step before
    // (the obstacle was then sensed where it is now, a step younger).
    let before = Sensed { age: 0.0, ..sensed };
    assert!(shield::verify(&act, &before, &q, &qd, &[0.0; JOINTS]).safe());
    // The same command with the obstacle 1.5 m away goes through untouched.
    let (act, far, q, qd) = moving_arm(tip + Vector3::new(1.5, 0.0, 0.0), 2.0);
    let s = shield::shield(&act, &far, ShieldMode::Verified, &q, &qd, &cmd, false);
    assert_eq!((s.outcome, s.command), (Outcome::Pass, cmd));
    assert!(s.margin > 0.0 && s.margin.is_finite());
}

#[test]
fn braking_is_verified_far_from_the_obstacle_and_at_rest_not_while_moving_near_it() {
    let tip = Frames::at(&robot::HOME).tip();
    let moving = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0];
    for (cm, verified) in [(20, false), (25, false), (150, true)] {
        let (act, sensed, q, _) = moving_arm(tip + Vector3::new(cm as f64 / 100.0, 0.0, 0.0), 2.0);
        assert_eq!(shield::braking_verified(&act, &sensed, &q, &moving), verified, "{cm} cm");
        let plain = shield::verify(&act, &sensed, &q, &moving, &[0.0; JOINTS]).safe();
        assert_eq!(plain, verified, "the bound and the simulation disagree at {cm} cm");
    }
    // An arm at rest has nothing to brake: verified however near the obstacle is.
    let (act, sensed, q, _) = moving_arm(tip + Vector3::new(0.25, 0.0, 0.0), 2.0);
    assert!(shield::braking_verified(&act, &sensed, &q, &[0.0; JOINTS]));
}

#[test]
fn at_full_speed_from_any_direction_the_obstacle_finds_the_arm_at_rest() {
    let scene = Config::default().scene();
    let act = Actuators::of(&scene);
    let (radius, speed, h) = (scene.obstacle.radius, 2.0, act.dt / act.substeps as f64);
    let (mut touched, directions) = (0, 96);
    for n in 0..directions {
        // Directions spread over the sphere (a Fibonacci lattice), around the elbow.
        let z = 1.0 - 2.0 * (n as f64 + 0.5) / directions as f64;
        let phi = n as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let d = Vector3::new((1.0 - z * z).sqrt() * phi.cos(), (1.0 - z * z).sqrt() * phi.sin(), z);
        let (mut q, mut qd) = (robot::HOME, [0.0; JOINTS]);
        let mut pos = Frames::at(&q).elbow() + d * 1.5;
        let mut sensed_at = pos;
        let cmd = [0.6, -0.5, 0.8, 1.0, -1.0, 1.0];
        for _ in 0..60 {
            let sensed = Sensed { centre: sensed_at, age: act.dt, speed, radius, error: 0.0 };
            let s = shield::shield(&act, &sensed, ShieldMode::Verified, &q, &qd, &cmd, true);
            let rad: [f64; JOINTS] = std::array::from_fn(|i| s.command[i] * act.velocity_bound[i]);
            sensed_at = pos;
            let to = nearest_axis_point(&q, &pos) - pos;
            let vel = if to.norm() > 1e-9 { to * (speed / to.norm()) } else { Vector3::zeros() };
            for _ in 0..act.substeps {
                let before = q;
                actuate(&mut q, &mut qd, &rad, &act.accel_max, &act.lo, &act.hi, h);
                pos += vel * h;
                // At rest: no joint angle changed over the sub-step (braking may leave a
                // velocity residue of 1e-16 rad/s that moves none).
                if clearance(&q, &pos, radius) <= CONTACT_TOLERANCE {
                    let fastest = qd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    assert!(q == before, "direction {d:?}: hit moving, qd {qd:?}");
                    assert!(colav_env::at_rest(fastest), "direction {d:?}: {fastest} rad/s");
                }
            }
        }
        touched += usize::from(clearance(&q, &pos, radius) <= CONTACT_TOLERANCE);
    }
    // The obstacle does reach the arm: the arm waited for it at rest, it did not outrun it.
    assert!(touched >= directions * 3 / 4, "only {touched} of {directions} reached the arm");
}
