//! The safety filter: its gradients against finite differences, its projection, its bounds,
//! and what it does against an obstacle that pursues the arm.

use colav_config::{Behaviour, Config, SafetyConfig};
use colav_env::robot::{self, CAPSULES, FIRST_FLOOR_CAPSULE, Frames, JOINTS};
use colav_env::{ACT_DIM, ComauEnv, SimRng};
use colav_safety::filter::{self as safety, ROWS, Row};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};

fn random_pose(rng: &mut SimRng) -> [f64; JOINTS] {
    let (lo, hi) = (robot::min_limits(), robot::max_limits());
    std::array::from_fn(|i| rng.random_range(lo[i] * 0.9..hi[i] * 0.9))
}

/// d value / d q_j at `q` by central differences (step 1e-6 rad); `value` sees the pose's frames
/// and capsules.
fn central_difference(
    q: &[f64; JOINTS],
    j: usize,
    value: impl Fn(&Frames, &[robot::Capsule; CAPSULES]) -> f64,
) -> f64 {
    let h = 1e-6;
    let at = |s: f64| {
        let mut q2 = *q;
        q2[j] += s;
        let f2 = Frames::at(&q2);
        value(&f2, &robot::capsules(&f2))
    };
    (at(h) - at(-h)) / (2.0 * h)
}

#[test]
fn the_clearance_gradient_matches_finite_differences() {
    let mut rng = SimRng::seed_from_u64(5);
    let mut checked = 0;
    for _ in 0..300 {
        let q = random_pose(&mut rng);
        let centre = Vector3::new(
            rng.random_range(0.3..1.6),
            rng.random_range(-0.8..0.8),
            rng.random_range(0.3..1.8),
        );
        let f = Frames::at(&q);
        let caps = robot::capsules(&f);
        for k in FIRST_FLOOR_CAPSULE..CAPSULES {
            let (d, g) = safety::clearance_gradient(&f, &caps[k], k, &centre, 0.1);
            for j in 0..JOINTS {
                let fd = central_difference(&q, j, |f, caps| {
                    safety::clearance_gradient(f, &caps[k], k, &centre, 0.1).0
                });
                // Where the nearest axis point jumps between an end and the interior the
                // distance has a kink; away from kinks the two agree to the FD's precision.
                assert!(
                    (fd - g[j]).abs() < 1e-5 * (1.0 + g[j].abs()),
                    "capsule {k}, joint {j}: {fd} vs {} (d {d})",
                    g[j]
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 300 * (CAPSULES - FIRST_FLOOR_CAPSULE) * JOINTS);
}

#[test]
fn the_floor_gradient_matches_finite_differences() {
    let mut rng = SimRng::seed_from_u64(6);
    let mut checked = 0;
    for _ in 0..300 {
        let q = random_pose(&mut rng);
        let f = Frames::at(&q);
        let caps = robot::capsules(&f);
        for k in FIRST_FLOOR_CAPSULE..CAPSULES {
            let (h0, g) = safety::floor_gradient(&f, &caps[k], k);
            assert_eq!(h0, colav_env::geometry::capsule_floor(&caps[k]));
            // The lower end switches where both ends are level: a kink, skipped.
            if (caps[k].a.z - caps[k].b.z).abs() < 1e-4 {
                continue;
            }
            for j in 0..JOINTS {
                let fd =
                    central_difference(&q, j, |f, caps| safety::floor_gradient(f, &caps[k], k).0);
                assert!(
                    (fd - g[j]).abs() < 1e-6 * (1.0 + g[j].abs()),
                    "capsule {k}, joint {j}: {fd} vs {}",
                    g[j]
                );
                checked += 1;
            }
        }
    }
    // The shoulder offset is level in every pose: its ends tie, and its height is constant.
    assert!(checked > 300 * (CAPSULES - FIRST_FLOOR_CAPSULE) * JOINTS / 2, "{checked}");
}

/// Random rows that `feasible` satisfies with room to spare.
fn rows_through(feasible: &[f64; JOINTS], rng: &mut SimRng) -> [Row; ROWS] {
    std::array::from_fn(|_| {
        let g: [f64; JOINTS] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let at: f64 = g.iter().zip(feasible).map(|(a, b)| a * b).sum();
        Row { g, bound: at - rng.random_range(0.0..0.3), clearance: 0.0 }
    })
}

#[test]
fn the_projection_is_feasible_and_no_feasible_point_is_nearer() {
    let mut rng = SimRng::seed_from_u64(8);
    let (lo, hi) = ([-1.0; JOINTS], [1.0; JOINTS]);
    for case in 0..200 {
        let inside: [f64; JOINTS] = std::array::from_fn(|_| rng.random_range(-0.9..0.9));
        let rows = rows_through(&inside, &mut rng);
        let x0: [f64; JOINTS] = std::array::from_fn(|_| rng.random_range(-1.5..1.5));
        let x = safety::project(&x0, &rows, &lo, &hi);
        let dot =
            |g: &[f64; JOINTS], v: &[f64; JOINTS]| g.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
        for r in &rows {
            assert!(dot(&r.g, &x) >= r.bound - 1e-6, "case {case}: a row is violated");
        }
        assert!(x.iter().all(|v| (-1.0..=1.0).contains(v)), "case {case}: {x:?} leaves the box");
        let dist = |v: &[f64; JOINTS]| v.iter().zip(&x0).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
        // Any feasible point, the segment from it to x included, is no nearer to x0.
        for _ in 0..200 {
            let y: [f64; JOINTS] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            if rows.iter().all(|r| dot(&r.g, &y) >= r.bound) {
                assert!(dist(&y) >= dist(&x) - 1e-6, "case {case}: a feasible point is nearer");
            }
        }
        let mid: [f64; JOINTS] = std::array::from_fn(|j| 0.5 * (x[j] + inside[j]));
        assert!(dist(&mid) >= dist(&x) - 1e-6, "case {case}");
    }
}

fn filtered(b: Behaviour, enabled: bool) -> Config {
    let mut c = Config::default();
    c.obstacle.behaviour = b;
    c.safety = SafetyConfig { enabled, ..SafetyConfig::default() };
    c
}

#[test]
fn the_filter_keeps_the_action_bounds_and_leaves_a_clear_arm_alone() {
    let cfg = filtered(Behaviour::PursueNearest, true);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let mut rng = SimRng::seed_from_u64(1);
    let (mut changed, mut unchanged) = (0, 0);
    for seed in 0..10 {
        env.reset(seed);
        for _ in 0..200 {
            let a: [f64; ACT_DIM] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let out = safety::filter(&env, &cfg.safety, &a);
            assert!(out.iter().all(|v| (-1.0..=1.0).contains(v)), "{out:?}");
            let rows = safety::rows(&env, &cfg.safety);
            if out == a {
                unchanged += 1;
            } else {
                changed += 1;
                // What it changed is what the actuators reach within the step.
                let (lo, hi) = safety::reachable(&env);
                assert!((0..JOINTS).all(|j| out[j] >= lo[j] - 1e-12 && out[j] <= hi[j] + 1e-12));
            }
            let (lo, hi) = safety::reachable(&env);
            let nominal: [f64; JOINTS] = std::array::from_fn(|j| a[j].clamp(lo[j], hi[j]));
            let holds =
                |r: &Row| r.g.iter().zip(&nominal).map(|(g, u)| g * u).sum::<f64>() >= r.bound;
            if rows.iter().all(holds) {
                assert_eq!(out, a, "where the command keeps every barrier the filter does nothing");
            }
            env.step(&out);
        }
    }
    assert!(changed > 0 && unchanged > 0, "changed {changed}, unchanged {unchanged}");
}

/// Episodes of 10 with a collision when an arm that would stay still faces `b`, filtered or
/// not.
fn collisions(b: Behaviour, enabled: bool) -> usize {
    let cfg = filtered(b, enabled);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    (0..10)
        .filter(|&seed| {
            env.reset(seed);
            (0..360).any(|_| {
                let a = if enabled {
                    safety::filter(&env, &cfg.safety, &[0.0; ACT_DIM])
                } else {
                    [0.0; ACT_DIM]
                };
                env.step(&a).collided
            })
        })
        .count()
}

#[test]
fn a_still_arm_behind_the_filter_escapes_the_pursuits_it_cannot_escape_alone() {
    for b in [Behaviour::PursueNearest, Behaviour::PursueTip, Behaviour::PursueElbow] {
        let (alone, behind) = (collisions(b, false), collisions(b, true));
        assert!(behind < alone, "{b}: {alone} collisions of 10 alone, {behind} behind the filter");
    }
}

#[test]
fn the_margin_is_whole_for_an_obstacle_closing_at_full_speed_and_a_fraction_for_one_that_passes() {
    let cfg = SafetyConfig { margin: 0.08, passing_fraction: 0.35, ..SafetyConfig::default() };
    // n points from the capsule to the obstacle: a velocity along -n closes on it.
    let n = Vector3::new(1.0, 0.0, 0.0);
    let m = |c: &SafetyConfig, v: [f64; 3]| safety::margin(c, &n, &Vector3::from(v), 0.25);
    let near = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(near(m(&cfg, [-0.25, 0.0, 0.0]), 0.08), "straight at it at full speed");
    assert!(near(m(&cfg, [-0.125, 0.0, 0.0]), 0.028 + 0.5 * 0.052), "at half speed");
    assert!(near(m(&cfg, [-0.5, 0.0, 0.0]), 0.08), "faster than the bound: still the margin");
    for v in [[0.0, 0.25, 0.0], [0.25, 0.0, 0.0], [0.0; 3]] {
        assert!(near(m(&cfg, v), 0.028), "passing, receding or still: {v:?}");
    }
    let whole = SafetyConfig { passing_fraction: 1.0, ..cfg };
    assert_eq!(m(&whole, [0.0, 0.25, 0.0]), 0.08, "a fraction of 1 is the filter before it");
}
