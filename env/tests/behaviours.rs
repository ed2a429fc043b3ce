//! The scripted obstacle behaviours: bounded, boxed, reproducible, and doing what their names
//! say.

use colav_config::{Behaviour, Config};
use colav_env::{ACT_DIM, ComauEnv, SimRng};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};

fn config(b: Behaviour) -> Config {
    let mut c = Config::default();
    c.obstacle.behaviour = b;
    c.safety.enabled = false;
    c
}

/// The obstacle's centre at every step of an episode from `seed` with random actions drawn
/// from `action_seed` (all zero: a still arm, when `None`).
fn centres(cfg: &Config, seed: u64, action_seed: Option<u64>, steps: usize) -> Vec<Vector3<f64>> {
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    env.reset(seed);
    let mut rng = action_seed.map(SimRng::seed_from_u64);
    let mut out = vec![env.obstacle().pos];
    for _ in 0..steps {
        let a: [f64; ACT_DIM] = match &mut rng {
            Some(r) => std::array::from_fn(|_| r.random_range(-1.0..1.0)),
            None => [0.0; ACT_DIM],
        };
        env.step(&a);
        out.push(env.obstacle().pos);
    }
    out
}

#[test]
fn every_behaviour_keeps_its_speed_bound_and_its_box() {
    for b in Behaviour::ALL {
        for speed in [0.1, 0.25, 0.6] {
            let mut cfg = config(b);
            cfg.obstacle.speed = speed;
            let (lo, hi) = (cfg.obstacle.adversary_min, cfg.obstacle.adversary_max);
            for seed in 0..6 {
                let c = centres(&cfg, seed, Some(seed + 100), 360);
                for w in c.windows(2) {
                    let step = (w[1] - w[0]).norm();
                    assert!(
                        step <= speed * cfg.env.dt + 1e-12,
                        "{b} at {speed} m/s moved {step} m in a step"
                    );
                }
                // The setting's own motion keeps to its path instead, which may leave the box.
                if b == Behaviour::Setting {
                    continue;
                }
                for p in &c[1..] {
                    for i in 0..3 {
                        assert!(
                            p[i] >= lo[i] - 1e-12 && p[i] <= hi[i] + 1e-12,
                            "{b}: {p:?} outside the box"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn a_behaviour_is_reproducible_from_the_episode_seed() {
    for b in Behaviour::ALL {
        let cfg = config(b);
        assert_eq!(centres(&cfg, 3, Some(9), 200), centres(&cfg, 3, Some(9), 200), "{b}");
    }
    let walk = config(Behaviour::RandomWalk);
    assert_ne!(centres(&walk, 3, None, 200), centres(&walk, 4, None, 200));
}

#[test]
fn the_setting_motion_is_the_same_whatever_the_behaviour_stream() {
    // A behaviour draws from its own stream: the target and the path of an episode do not
    // depend on which behaviour runs.
    for b in Behaviour::ALL {
        let mut env = ComauEnv::new(&config(b).scene()).unwrap();
        let mut plain = ComauEnv::new(&config(Behaviour::Setting).scene()).unwrap();
        env.reset(11);
        plain.reset(11);
        assert_eq!(env.target(), plain.target(), "{b}");
        assert_eq!(env.obstacle().path(), plain.obstacle().path(), "{b}");
    }
}

/// The steps a still arm stays clear of an obstacle of behaviour `b`, in an episode.
fn steps_to_contact(b: Behaviour, seed: u64) -> Option<usize> {
    let mut env = ComauEnv::new(&config(b).scene()).unwrap();
    env.reset(seed);
    (0..360).find(|_| env.step(&[0.0; ACT_DIM]).collided)
}

#[test]
fn the_pursuits_close_on_a_still_arm_and_the_loiter_stays_on_the_target() {
    for b in [
        Behaviour::PursueNearest,
        Behaviour::PursueTip,
        Behaviour::PursueElbow,
        Behaviour::StopAndGo,
        Behaviour::Flank,
        Behaviour::Adversary,
    ] {
        for seed in 0..5 {
            assert!(
                steps_to_contact(b, seed).is_some(),
                "{b} never reached a still arm (episode {seed})"
            );
        }
    }
    // The pursuit of the tip closes on the tip at its full speed until contact.
    let cfg = config(Behaviour::PursueTip);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    env.reset(2);
    let mut gap = (env.obstacle().pos - env.tip()).norm();
    while !env.step(&[0.0; ACT_DIM]).collided {
        let now = (env.obstacle().pos - env.tip()).norm();
        assert!((gap - now - cfg.obstacle.speed * cfg.env.dt).abs() < 1e-9, "{gap} -> {now}");
        gap = now;
    }
    // The loiter goes to the target and stays there.
    for seed in 0..5 {
        let mut env = ComauEnv::new(&config(Behaviour::Loiter).scene()).unwrap();
        env.reset(seed);
        for step in 0..360 {
            env.step(&[0.0; ACT_DIM]);
            if step >= 200 {
                let off = (env.obstacle().pos - env.target()).norm();
                assert!(off < 1e-9, "episode {seed}, step {step}: {off} m off the target");
            }
        }
    }
}

#[test]
fn a_flank_starts_beyond_the_target_and_a_mixture_draws_every_behaviour() {
    let mut env = ComauEnv::new(&config(Behaviour::Flank).scene()).unwrap();
    for seed in 0..5 {
        env.reset(seed);
        let (t, o) = (env.target(), env.obstacle().pos);
        assert!(
            o.xy().norm() > t.xy().norm() + 0.3,
            "episode {seed}: flank at {o:?}, target {t:?}"
        );
    }
    let mut env = ComauEnv::new(&config(Behaviour::Mixture).scene()).unwrap();
    let mut seen = std::collections::BTreeSet::new();
    for seed in 0..200 {
        env.reset(seed);
        assert_ne!(env.scripted(), Behaviour::Mixture);
        seen.insert(env.scripted().name());
    }
    assert_eq!(seen.len(), Behaviour::MIXED.len(), "{seen:?}");
}

#[test]
fn the_viewer_can_hand_the_obstacle_to_a_behaviour_and_back() {
    use colav_env::Drive;
    let cfg = config(Behaviour::Setting);
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    env.reset(1);
    env.set_drive(Drive::Behaviour(Behaviour::Loiter));
    for _ in 0..360 {
        env.step(&[0.0; ACT_DIM]);
    }
    assert!((env.obstacle().pos - env.target()).norm() < 1e-9);
    env.set_drive(Drive::Setting);
    env.step(&[0.0; ACT_DIM]);
    let path = *env.obstacle().path();
    let off = env.obstacle().pos - path.start;
    assert!((off - path.dir * off.dot(&path.dir)).norm() < 1e-9, "back on its path");
}

#[test]
fn a_mixture_draws_only_what_obstacle_mixture_names_as_often_as_it_names_it() {
    let mut cfg = config(Behaviour::Mixture);
    cfg.obstacle.mixture = vec![Behaviour::Setting, Behaviour::RandomWalk, Behaviour::RandomWalk];
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let mut walks = 0;
    for seed in 0..600 {
        env.reset(seed);
        match env.scripted() {
            Behaviour::RandomWalk => walks += 1,
            Behaviour::Setting => {}
            other => panic!("episode {seed} drew {other}"),
        }
    }
    // Two in three: 400 of 600, and outside 340-460 with probability below 1e-4.
    assert!((340..=460).contains(&walks), "{walks} random walks in 600 episodes");
}

#[test]
fn a_persons_moves_do_what_their_names_say_at_a_persons_speed() {
    let person = |b: Behaviour| {
        let mut cfg = config(b);
        cfg.obstacle.speed = colav_config::PERSON_SPEED;
        cfg
    };
    for seed in 0..4 {
        // Walking through: from one side of the workspace to the other.
        let c = centres(&person(Behaviour::WalkThrough), seed, None, 360);
        let (lo, hi) = c.iter().fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p.y), h.max(p.y)));
        assert!(hi - lo > 1.9, "episode {seed}: walked {lo:.2}..{hi:.2} m");
        // Reaching in: to the target and back out beside it (at least halfway to where it
        // started, its rest, which the box may bring nearer than REACH_OFFSET), more than once.
        let mut env = ComauEnv::new(&person(Behaviour::ReachIn).scene()).unwrap();
        env.reset(seed);
        let rest = (env.obstacle().pos - env.target()).norm();
        assert!(rest > 0.3, "episode {seed}: rests {rest:.2} m from the target");
        let (mut reaches, mut out) = (0, true);
        for _ in 0..360 {
            env.step(&[0.0; ACT_DIM]);
            let d = (env.obstacle().pos - env.target()).norm();
            if out && d < 0.02 {
                (reaches, out) = (reaches + 1, false);
            } else if d > 0.5 * rest {
                out = true;
            }
        }
        assert!(reaches >= 2, "episode {seed}: {reaches} reaches");
        // Standing beside the elbow, once there.
        let mut env = ComauEnv::new(&person(Behaviour::StandBeside).scene()).unwrap();
        env.reset(seed);
        for k in 0..360 {
            env.step(&[0.0; ACT_DIM]);
            let d = (env.obstacle().pos - env.frames().elbow()).norm();
            assert!(k < 60 || d < 0.8, "episode {seed}, step {k}: {d:.2} m from the elbow");
        }
        // Darting: onto the still arm and back to a stand-off, again and again.
        let mut env = ComauEnv::new(&person(Behaviour::Dart).scene()).unwrap();
        env.reset(seed);
        let (mut hits, mut away) = (0, true);
        for _ in 0..360 {
            let info = env.step(&[0.0; ACT_DIM]);
            if away && info.collided {
                (hits, away) = (hits + 1, false);
            } else if info.d_obstacle > 0.5 {
                away = true;
            }
        }
        assert!(hits >= 2, "episode {seed}: {hits} darts reached the arm");
    }
    // The person scene draws each move.
    let drawn: std::collections::HashSet<_> = (0..40)
        .map(|seed| {
            let mut env = ComauEnv::new(&person(Behaviour::Person).scene()).unwrap();
            env.reset(seed);
            env.scripted()
        })
        .collect();
    assert_eq!(drawn.len(), Behaviour::PERSON.len());
    assert!(Behaviour::PERSON.iter().all(|b| drawn.contains(b)));
}
