//! The safety layer as a component decides as `Task::step` does, given what the simulator
//! measured, and acts on what it is told of the obstacle's track.

use colav_baselines::Controller;
use colav_config::Config;
use colav_env::{ComauEnv, Intervention};
use colav_episode::Task;
use colav_safety::{Measured, SafetyLayer, Track};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};

/// Setting v with the obstacle's `behaviour` at `speed` m/s, the shield's latency 0 (so that
/// the sensed centre is the obstacle's centre now, what the component is told), the gate and
/// the shield on.
fn scene(behaviour: &str, speed: f64) -> Config {
    let mut cfg = Config::default();
    let (b, s) = (format!("obstacle.behaviour={behaviour}"), format!("obstacle.speed={speed}"));
    for o in ["env.setting=v", "shield.latency=0", &b, &s] {
        cfg.apply_override(o).unwrap();
    }
    cfg
}

fn measured(env: &ComauEnv) -> Measured {
    let (position, velocity) = env.obstacle_state();
    let track = Track { position, velocity: Some(velocity), age: 0.0 };
    Measured { q: *env.q(), qd: *env.qd(), obstacle: Some(track) }
}

#[test]
fn the_component_sends_what_task_step_sends_bit_for_bit() {
    let mut seen = std::collections::BTreeMap::<&str, u32>::new();
    for (behaviour, speed) in [("adversary", 0.25), ("pursue-nearest", 2.0), ("setting", 1.6)] {
        let cfg = scene(behaviour, speed);
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        let mut layer = SafetyLayer::new(&cfg.scene()).unwrap();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        for episode in 0..3 {
            env.reset(episode);
            for step in 0..120 {
                // The potential field, with random pushes toward the obstacle now and then.
                let mut a = Controller::PotentialField.act(&env);
                if step % 3 == 0 {
                    a = std::array::from_fn(|_| rng.random_range(-1.5..1.5));
                }
                let safe = layer.decide(&measured(&env), &a).unwrap();
                let info = Task::step(&mut env, &a);
                assert_eq!(safe.command, info.command, "{behaviour} episode {episode} step {step}");
                assert_eq!(safe.intervention, info.intervention);
                *seen.entry(info.intervention.name()).or_default() += 1;
                if info.done() {
                    break;
                }
            }
        }
    }
    // Every stage had its say somewhere in these episodes.
    for stage in ["none", "filter", "gate", "brake"] {
        assert!(seen.get(stage).copied().unwrap_or(0) > 0, "{stage} never acted: {seen:?}");
    }
}

#[test]
fn an_older_track_brakes_where_a_fresh_one_lets_the_command_through() {
    let cfg = Config::default();
    let mut layer = SafetyLayer::new(&cfg.scene()).unwrap();
    let home = colav_env::robot::HOME;
    // 45 cm in front of the tool, which the command drives toward it.
    let position = Vector3::new(1.59, -0.11, 1.65);
    let cmd = [0.0, -0.5, 0.0, 0.0, 0.0, 0.0];
    let state = |age| Measured {
        q: home,
        qd: [0.0, -0.4, 0.0, 0.0, 0.0, 0.0],
        obstacle: Some(Track { position, velocity: None, age }),
    };
    let fresh = layer.decide(&state(0.0), &cmd).unwrap();
    assert_ne!(fresh.intervention, Intervention::Brake, "{fresh:?}");
    let old = layer.decide(&state(1.5), &cmd).unwrap();
    assert_eq!(old.intervention, Intervention::Brake, "{old:?}");
    assert_eq!(old.command, [0.0; 6]);
    assert!(old.shield_margin < fresh.shield_margin);
}

#[test]
fn a_lost_track_brakes_and_bad_input_is_refused_by_name() {
    let cfg = Config::default();
    let mut layer = SafetyLayer::new(&cfg.scene()).unwrap();
    let home = colav_env::robot::HOME;
    let lost = Measured { q: home, qd: [0.3; 6], obstacle: None };
    let safe = layer.decide(&lost, &[0.5; 6]).unwrap();
    assert_eq!((safe.command, safe.intervention), ([0.0; 6], Intervention::Brake));
    assert_eq!(safe.joint_velocity, [0.0; 6]);

    let track = Track { position: Vector3::new(2.0, 1.0, 1.0), velocity: None, age: 0.05 };
    let ok = Measured { q: home, qd: [0.0; 6], obstacle: Some(track) };
    let fine = layer.decide(&ok, &[0.5, 0.0, 0.0, 0.0, 0.0, 2.0]).unwrap();
    assert_eq!(fine.command, [0.5, 0.0, 0.0, 0.0, 0.0, 1.0], "clipped as the arm clips");
    assert_eq!(fine.joint_velocity[0], 0.5 * cfg.env.velocity_bound[0]);
    let refused = |m: Measured| layer.clone().decide(&m, &[0.0; 6]).unwrap_err().to_string();
    let mut q = home;
    q[2] = 4.0;
    assert!(refused(Measured { q, ..ok }).contains("q3 = 4 rad is outside joint 3's limits"));
    let mut qd = [0.0; 6];
    qd[4] = f64::NAN;
    assert!(refused(Measured { qd, ..ok }).contains("qd5 = NaN"));
    let stale = Track { age: -0.1, ..track };
    assert!(refused(Measured { obstacle: Some(stale), ..ok }).contains("age -0.1 s"));
    let nowhere = Track { position: Vector3::new(f64::INFINITY, 0.0, 0.0), ..track };
    assert!(refused(Measured { obstacle: Some(nowhere), ..ok }).contains("position"));
}
