//! Whole-episode properties of the environment: actuator bounds, determinism, scenario shape.

use colav_config::{Config, ObstacleMotion, Setting, StateLayout};
use colav_env::robot::{self, JOINTS};
use colav_env::{ACT_DIM, ComauEnv, SimRng, actuate};

use rand::{RngExt, SeedableRng};

fn config(setting: Setting) -> Config {
    let mut c = Config::default();
    c.env.setting = setting;
    c
}

fn random_action(rng: &mut SimRng) -> [f64; ACT_DIM] {
    std::array::from_fn(|_| rng.random_range(-1.5..1.5))
}

#[test]
fn actuator_respects_velocity_acceleration_and_position_limits() {
    let cfg = Config::default();
    let (lo, hi) = (robot::min_limits(), robot::max_limits());
    let bound = cfg.env.velocity_bound;
    let h = cfg.env.dt / cfg.env.substeps as f64;
    let mut rng = SimRng::seed_from_u64(3);
    let mut q = robot::HOME;
    let mut qd = [0.0; JOINTS];
    let mut limit_hits = 0;
    let mut a = [0.0; ACT_DIM];
    for step in 0..40_000 {
        // Hold each random command for 2 s, so joints also run into their limits.
        if step % 400 == 0 {
            a = random_action(&mut rng);
        }
        let cmd: [f64; JOINTS] = std::array::from_fn(|i| a[i].clamp(-1.0, 1.0) * bound[i]);
        let before = qd;
        actuate(&mut q, &mut qd, &cmd, &cfg.env.accel_max, &lo, &hi, h);
        for i in 0..JOINTS {
            assert!(q[i] >= lo[i] && q[i] <= hi[i], "joint {i} left its limits");
            assert!(qd[i].abs() <= bound[i] + 1e-12, "joint {i} exceeds its velocity bound");
            let at_limit = q[i] == lo[i] || q[i] == hi[i];
            if at_limit && qd[i] == 0.0 {
                limit_hits += 1;
            } else {
                let acc = (qd[i] - before[i]).abs() / h;
                assert!(acc <= cfg.env.accel_max[i] * (1.0 + 1e-9), "joint {i}: |acc| {acc}");
            }
        }
    }
    assert!(limit_hits > 0, "the test must also exercise the joint limits");
}

#[test]
fn env_velocities_never_exceed_the_commanded_bound() {
    let mut cfg = config(Setting::IV);
    cfg.env.velocity_bound = [0.5, 0.8, 1.0, 1.2, 0.3, 2.0];
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let mut rng = SimRng::seed_from_u64(11);
    for ep in 0..5 {
        env.reset(ep);
        for _ in 0..360 {
            env.step(&random_action(&mut rng));
            for i in 0..JOINTS {
                assert!(env.qd()[i].abs() <= cfg.env.velocity_bound[i] + 1e-12);
            }
        }
    }
}

fn trajectory(cfg: &Config, seed: u64) -> Vec<u64> {
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    env.reset(seed);
    let mut rng = SimRng::seed_from_u64(99);
    let mut bits = Vec::new();
    for _ in 0..360 {
        let info = env.step(&random_action(&mut rng));
        bits.extend(env.observation().iter().map(|x| x.to_bits()));
        bits.push(info.reward.to_bits());
    }
    bits
}

#[test]
fn same_seed_is_bit_identical_and_different_seeds_differ() {
    for s in Setting::ALL {
        let cfg = config(s);
        let a = trajectory(&cfg, 5);
        assert_eq!(a, trajectory(&cfg, 5), "setting {s}: same seed, same bits");
        assert_ne!(a, trajectory(&cfg, 6), "setting {s}: another seed, another episode");
    }
}

#[test]
fn obstacle_stays_on_its_path_in_settings_one_to_four() {
    for s in [Setting::I, Setting::II, Setting::III, Setting::IV] {
        let cfg = config(s);
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        let mut rng = SimRng::seed_from_u64(1);
        let mut stops = 0;
        let mut reversals = 0;
        for ep in 0..20 {
            env.reset(ep);
            let path = *env.obstacle().path();
            let mut last_vel = env.obstacle().vel;
            for _ in 0..360 {
                env.step(&random_action(&mut rng));
                let o = env.obstacle();
                let rel = o.pos - path.start;
                let along = rel.dot(&path.dir);
                let off = (rel - path.dir * along).norm();
                assert!(off < 1e-9, "setting {s}: {off} m off the path");
                assert!(
                    (-1e-9..=path.length + 1e-9).contains(&along),
                    "setting {s}: beyond the ends"
                );
                assert!(o.vel.norm() <= cfg.obstacle.speed + 1e-12);
                if o.vel.norm() == 0.0 {
                    stops += 1;
                }
                if o.vel.dot(&last_vel) < 0.0 {
                    reversals += 1;
                }
                last_vel = o.vel;
            }
            // The path is horizontal, above the target, perpendicular to base -> target.
            let t = env.target();
            assert!((path.start.z - (t.z + cfg.obstacle.height_above_target)).abs() < 1e-12);
            assert!(
                path.dir.z == 0.0
                    && path.dir.dot(&nalgebra::Vector3::new(t.x, t.y, 0.0)).abs() < 1e-9
            );
        }
        match s.obstacle_motion() {
            ObstacleMotion::Deterministic => assert_eq!(stops, 0, "setting {s} never stops"),
            ObstacleMotion::Random => assert!(stops > 0, "setting {s} stops sometimes"),
            ObstacleMotion::Adversarial => unreachable!(),
        }
        assert!(reversals > 0, "setting {s} turns around");
    }
}

#[test]
fn the_path_clearance_is_the_nearest_the_obstacle_can_come_on_its_path() {
    let mut cfg = config(Setting::IV);
    cfg.reward.path = 20.0;
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let mut rng = SimRng::seed_from_u64(3);
    let mut paper = ComauEnv::new(&config(Setting::IV).scene()).unwrap();
    for ep in 0..5 {
        env.reset(ep);
        paper.reset(ep);
        let mut least_seen = f64::INFINITY;
        for _ in 0..360 {
            let a = random_action(&mut rng);
            let (info, plain) = (env.step(&a), paper.step(&a));
            let d_path = env.path_clearance();
            // The obstacle is on its path, so it is never nearer than the path; placed at the
            // path's point nearest the arm (sampled), it would be no farther than the path.
            assert!(d_path <= env.clearance() + 1e-12, "{d_path} > {}", env.clearance());
            let path = *env.obstacle().path();
            let sampled = (0..=1000)
                .map(|i| {
                    let c = path.point(path.length * i as f64 / 1000.0);
                    robot::capsules(&robot::Frames::at(env.q()))
                        .iter()
                        .map(|k| colav_env::geometry::capsule_sphere(k, &c, cfg.obstacle.radius).0)
                        .fold(f64::INFINITY, f64::min)
                })
                .fold(f64::INFINITY, f64::min);
            assert!(sampled >= d_path - 1e-9 && sampled - d_path < 1.5e-3, "{sampled} {d_path}");
            least_seen = least_seen.min(d_path);
            // The term is charged on top of the paper's obstacle term, and nothing else changes.
            let extra = cfg.reward.path * (0.1 / (d_path.max(0.0) + 0.1)).powf(8.0);
            assert!((info.terms.obstacle - (plain.terms.obstacle - extra)).abs() < 1e-9);
            assert_eq!(
                (info.terms.target, info.terms.action),
                (plain.terms.target, plain.terms.action)
            );
        }
        assert!(least_seen.is_finite());
    }
    // Where the obstacle is on no path (a behaviour, or setting v's adversary), there is none.
    env.set_drive(colav_env::Drive::Behaviour(colav_config::Behaviour::PursueTip));
    env.step(&[0.0; ACT_DIM]);
    assert_eq!(env.path_clearance(), f64::INFINITY);
    let mut cfg = config(Setting::V);
    cfg.reward.path = 20.0;
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    env.reset(0);
    env.step(&[0.0; ACT_DIM]);
    assert_eq!(env.path_clearance(), f64::INFINITY);
}

#[test]
fn adversary_closes_in_on_a_still_arm() {
    let cfg = config(Setting::V);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    env.reset(3);
    let start = env.last().d_obstacle;
    let mut collided = false;
    for _ in 0..360 {
        let info = env.step(&[0.0; 6]);
        assert!(env.obstacle().vel.norm() <= cfg.obstacle.speed + 1e-9);
        collided |= info.collided;
    }
    assert!(start > 0.2, "starts clear of the arm");
    assert!(collided, "an adversary at 0.25 m/s reaches an arm that does not move in 18 s");
}

/// The adversary stops where it touches, so the clearance it leaves is 0 up to rounding (either
/// sign, about 1e-16 m): a catch must count as contact whatever the last bit says.
#[test]
fn an_arm_the_adversary_has_caught_is_in_contact_at_every_step_after() {
    let cfg = config(Setting::V);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let mut caught = 0;
    for seed in 0..40 {
        env.reset(seed);
        let mut since = None;
        for step in 0..360 {
            let info = env.step(&[0.0; 6]);
            if since.is_none() && info.d_obstacle.abs() < 1e-6 {
                since = Some(step);
            }
            if let Some(s) = since {
                assert!(
                    info.collided,
                    "seed {seed}: caught at step {s}, at step {step} clearance {:e} counts as clear",
                    info.d_obstacle
                );
            }
        }
        caught += since.is_some() as u32;
    }
    assert!(caught >= 30, "the adversary catches a still arm in most episodes ({caught} of 40)");
}

#[test]
fn random_targets_stay_in_their_region_and_fixed_ones_fixed() {
    let cfg = config(Setting::III);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let mut xs = Vec::new();
    for ep in 0..500 {
        env.reset(ep);
        let t = env.target();
        assert!((0.95..=1.45).contains(&t.x) && (-0.5..=0.5).contains(&t.y) && t.z == 1.0, "{t:?}");
        xs.push(t.x);
    }
    let spread =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 0.4, "targets cover the region");
    let mut env = ComauEnv::new(&config(Setting::II).scene()).unwrap();
    for ep in 0..10 {
        env.reset(ep);
        assert_eq!(env.target(), nalgebra::Vector3::new(1.2, 0.0, 1.0));
    }
}

#[test]
fn episode_starts_at_home_at_rest_and_ends_by_time_limit() {
    let cfg = config(Setting::I);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    env.reset(1);
    assert_eq!(env.q(), &robot::HOME);
    assert_eq!(env.qd(), &[0.0; 6]);
    let obs = env.observation();
    // The target's offset from the tip is finely scaled (0.25 m per unit): 0.67 m away at home.
    let (offset, rest): (Vec<_>, Vec<_>) =
        obs.iter().enumerate().partition(|(i, _)| (15..18).contains(i));
    assert!(
        rest.iter().all(|(_, x)| x.abs() <= 2.0),
        "state is scaled to about unit range: {obs:?}"
    );
    assert!(offset.iter().all(|(_, x)| x.abs() <= 3.0), "target offset: {obs:?}");
    let target = env.target() - env.tip();
    assert!((obs[15] * colav_env::TARGET_OFFSET_SCALE - target.x).abs() < 1e-12);
    for k in 1..=360 {
        let info = env.step(&[0.1; 6]);
        assert_eq!(info.truncated, k == 360);
        assert!(!info.terminal);
    }
}

#[test]
fn collision_ends_the_episode_only_when_configured() {
    let mut cfg = config(Setting::V);
    cfg.env.end_on_collision = true;
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    env.reset(3);
    let mut ended = None;
    for k in 0..360 {
        let info = env.step(&[0.0; 6]);
        if info.terminal {
            assert!(info.collided && !info.truncated);
            ended = Some(k);
            break;
        }
    }
    assert!(ended.is_some());
}

#[test]
fn robot_dependent_validation_names_fields() {
    let mut cfg = Config::default();
    cfg.env.velocity_bound[0] = 5.0;
    let e = ComauEnv::new(&cfg.scene()).unwrap_err().to_string();
    assert!(e.contains("env.velocity_bound[0]") && e.contains("max speed"), "{e}");
    let mut cfg = Config::default();
    cfg.target.random_x = [2.5, 3.0];
    let e = ComauEnv::new(&cfg.scene()).unwrap_err().to_string();
    assert!(e.contains("target.random_x") && e.contains("reach"), "{e}");
    let mut cfg = Config::default();
    cfg.obstacle.crossing_fraction = 0.2;
    let e = ComauEnv::new(&cfg.scene()).unwrap_err().to_string();
    assert!(e.contains("obstacle.crossing_fraction") && e.contains("column"), "{e}");
}

#[test]
fn a_decoded_observation_is_the_state_it_was_made_from() {
    let mut rng = SimRng::seed_from_u64(11);
    let cases = [(Setting::IV, true), (Setting::V, true), (Setting::III, false)];
    for ((setting, obstacle), layout) in cases.into_iter().flat_map(|c| {
        [(c, StateLayout::Comau2), (c, StateLayout::Comau3), (c, StateLayout::Comau3t)]
    }) {
        let mut cfg = config(setting);
        cfg.obstacle.enabled = obstacle;
        cfg.env.state = layout;
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        env.reset(3);
        for _ in 0..120 {
            env.step(&random_action(&mut rng));
            let d = ComauEnv::decode_observation(&cfg.scene(), &env.observation());
            for j in 0..JOINTS {
                assert!((d.q[j] - env.q()[j]).abs() < 1e-14, "q{j}");
                assert!((d.qd[j] - env.qd()[j]).abs() < 1e-14, "qd{j}");
            }
            assert!((d.target - env.target()).norm() < 1e-14);
            let (centre, vel) = env.obstacle_state();
            match d.obstacle {
                Some(c) => assert!((c - centre).norm() < 1e-14 && obstacle),
                None => assert!(!obstacle),
            }
            match d.obstacle_vel {
                Some(v) => assert!((v - vel).norm() < 1e-14 && !layout.holds_time()),
                None => assert!(layout.holds_time()),
            }
        }
    }
}

#[test]
fn a_steered_obstacle_moves_as_told_no_faster_than_its_speed() {
    use colav_env::Drive;
    use nalgebra::Vector3;
    let cfg = config(Setting::IV);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    env.reset(4);
    let (dt, speed) = (cfg.env.dt, cfg.obstacle.speed);
    // Slower than the bound: exactly that velocity; far faster: cut to the bound, same way.
    for (v, expect) in [
        (Vector3::new(0.0, 0.1, 0.0), Vector3::new(0.0, 0.1, 0.0)),
        (Vector3::new(0.0, 0.0, -30.0), Vector3::new(0.0, 0.0, -speed)),
    ] {
        env.set_drive(Drive::Manual(v));
        let before = env.obstacle().pos;
        env.step(&[0.0; ACT_DIM]);
        let moved = env.obstacle().pos - before;
        assert!((moved - expect * dt).norm() < 1e-12, "moved {moved:?}, expected {expect:?}");
        assert!((env.obstacle().vel - expect).norm() < 1e-9);
    }
    // Held against the box's floor, it stops there.
    for _ in 0..400 {
        env.step(&[0.0; ACT_DIM]);
    }
    assert_eq!(env.obstacle().pos.z, cfg.obstacle.adversary_min[2]);
    // Handed back, it rejoins its path and follows it again.
    env.set_drive(Drive::Setting);
    env.step(&[0.0; ACT_DIM]);
    let path = *env.obstacle().path();
    let off = env.obstacle().pos - path.start;
    assert!((off - path.dir * off.dot(&path.dir)).norm() < 1e-9, "off the path by {off:?}");
}

#[test]
fn the_adversary_drive_chases_the_arm_in_a_path_setting() {
    use colav_env::Drive;
    let mut env = ComauEnv::new(&config(Setting::III).scene()).unwrap();
    env.reset(2);
    env.set_drive(Drive::Behaviour(colav_config::Behaviour::Adversary));
    let start = env.clearance();
    for _ in 0..40 {
        env.step(&[0.0; ACT_DIM]);
    }
    assert!(env.clearance() < start - 0.1, "clearance {start} -> {}", env.clearance());
}

#[test]
fn retargeting_keeps_the_arm_and_moves_the_target() {
    let mut env = ComauEnv::new(&config(Setting::I).scene()).unwrap();
    env.reset(1);
    for _ in 0..20 {
        env.step(&[0.5; ACT_DIM]);
    }
    let (q, target, steps) = (*env.q(), env.target(), env.steps());
    env.retarget(77);
    assert_eq!((*env.q(), env.steps()), (q, steps));
    assert_ne!(env.target(), target);
    assert_eq!(env.last().d_target, (env.tip() - env.target()).norm());
    let mut again = env.clone();
    again.retarget(77);
    assert_eq!(again.target(), env.target(), "a seed draws one target");
}

#[test]
fn the_closest_line_spans_the_clearance_between_the_surfaces() {
    use colav_env::scenario::closest_line;
    let cfg = config(Setting::IV);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let mut rng = SimRng::seed_from_u64(5);
    let r = cfg.obstacle.radius;
    let mut checked = 0;
    for episode in 0..5 {
        env.reset(episode);
        for _ in 0..360 {
            env.step(&random_action(&mut rng));
            let (arm, on_sphere) = closest_line(env.capsules(), &env.obstacle().pos, r);
            let d = env.clearance();
            if d > 1e-6 {
                assert!(
                    ((arm - on_sphere).norm() - d).abs() < 1e-9,
                    "length {} vs clearance {d}",
                    (arm - on_sphere).norm()
                );
                assert!(((on_sphere - env.obstacle().pos).norm() - r).abs() < 1e-12);
                checked += 1;
            }
        }
    }
    assert!(checked > 1000, "{checked}");
}

#[test]
fn the_comau_3_state_points_from_the_arm_to_the_obstacle_by_nearness() {
    let mut cfg = config(Setting::V);
    cfg.env.state = StateLayout::Comau3;
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let mut rng = SimRng::seed_from_u64(5);
    env.reset(7);
    let (mut far, mut near) = (false, false);
    for _ in 0..360 {
        env.step(&random_action(&mut rng));
        let s = env.observation();
        let n = nalgebra::Vector3::new(s[12], s[13], s[14]);
        let d = env.clearance();
        let want = colav_env::NEARNESS_SCALE / (colav_env::NEARNESS_SCALE + d.max(0.0));
        assert!((n.norm() - want).abs() < 1e-12, "|n| {} against {want} at d_O {d}", n.norm());
        if d > 1e-3 {
            // Moving the obstacle a little along n moves it away from the arm.
            let (centre, _) = env.obstacle_state();
            let moved = centre + n.normalize() * 1e-3;
            let r = cfg.obstacle.radius;
            let after = colav_env::scenario::closest_surface(env.capsules(), &moved, r).0;
            assert!((after - d - 1e-3).abs() < 1e-6, "clearance {d} -> {after} along n");
        }
        far |= d > 0.3;
        near |= d < 0.05;
    }
    assert!(far && near, "the episode saw the obstacle both far and near");
}

#[test]
fn the_adversary_box_is_the_configured_one() {
    use colav_env::Drive;
    for x_min in [0.3, -1.0] {
        let mut cfg = config(Setting::V);
        cfg.obstacle.adversary_min[0] = x_min;
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        env.reset(2);
        env.set_drive(Drive::Manual(nalgebra::Vector3::new(-1.0, 0.0, 0.0)));
        for _ in 0..400 {
            env.step(&[0.0; ACT_DIM]);
        }
        assert_eq!(env.obstacle().pos.x, x_min, "held against the box's back wall");
    }
}

#[test]
fn the_comau_3t_state_counts_the_time_down_and_ends_the_episode_as_terminal() {
    for setting in [Setting::IV, Setting::V] {
        let mut cfg = config(setting);
        let mut with_time = cfg.clone();
        cfg.env.state = StateLayout::Comau3;
        with_time.env.state = StateLayout::Comau3t;
        let (mut plain, mut timed) =
            (ComauEnv::new(&cfg.scene()).unwrap(), ComauEnv::new(&with_time.scene()).unwrap());
        plain.reset(4);
        timed.reset(4);
        let steps = cfg.env.episode_steps;
        let mut rng = SimRng::seed_from_u64(9);
        for k in 0..steps {
            let (s, t) = (plain.observation(), timed.observation());
            assert_eq!(s[..21], t[..21], "comau-3t is comau-3 up to the last three entries");
            let left = (steps - k) as f64;
            assert!((t[21] - left / steps as f64).abs() < 1e-12, "step {k}: {}", t[21]);
            let horizon = (left * cfg.env.dt / colav_env::TIME_LEFT_HORIZON).min(1.0);
            assert!((t[22] - horizon).abs() < 1e-12, "step {k}: {}", t[22]);
            let speed = nalgebra::Vector3::new(s[21], s[22], s[23]).norm();
            assert!((t[23] - speed).abs() < 1e-12, "step {k}: speed {} against {speed}", t[23]);
            let a = random_action(&mut rng);
            let (i, j) = (plain.step(&a), timed.step(&a));
            let last = k + 1 == steps;
            assert_eq!((i.truncated, i.terminal), (last, false), "comau-3, step {k}");
            assert_eq!((j.truncated, j.terminal), (false, last), "comau-3t, step {k}");
        }
        let t = timed.observation();
        assert_eq!((t[21], t[22]), (0.0, 0.0), "no time is left at the end");
    }
}

#[test]
fn a_target_window_counts_the_tip_term_only_in_the_episodes_last_seconds() {
    let mut cfg = config(Setting::V);
    cfg.env.state = StateLayout::Comau3t;
    let mut windowed = cfg.clone();
    windowed.reward.target_window = 1.5;
    let (mut every, mut last) =
        (ComauEnv::new(&cfg.scene()).unwrap(), ComauEnv::new(&windowed.scene()).unwrap());
    every.reset(6);
    last.reset(6);
    let steps = cfg.env.episode_steps;
    let mut rng = SimRng::seed_from_u64(3);
    for k in 0..steps {
        let a = random_action(&mut rng);
        let (e, w) = (every.step(&a), last.step(&a));
        assert_eq!((e.d_target, e.d_obstacle, e.collided), (w.d_target, w.d_obstacle, w.collided));
        assert_eq!((e.terms.action, e.terms.obstacle), (w.terms.action, w.terms.obstacle));
        // 1.5 s at 50 ms: the last 30 steps, those that end with at most 29 steps left.
        if steps - (k + 1) < 30 {
            assert_eq!(w.terms.target, e.terms.target, "step {k}");
            assert!(e.terms.target < 0.0, "step {k}: the tip is off the target");
        } else {
            assert_eq!(w.terms.target, 0.0, "step {k}");
        }
        assert_eq!(w.reward, w.terms.total(), "step {k}");
    }
}
