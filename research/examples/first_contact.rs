//! Where the potential field's contacts in setting v begin: with the arm, or with the robot's
//! column (the adversary steers at the arm's closest point and does not go around the column),
//! for the default adversary box and for one over the whole workspace (no refuge behind the
//! base). Run: `cargo run --release -p colav-research --example first_contact`

use colav_baselines::{ArmState, PotentialField};
use colav_config::{Config, Setting};
use colav_env::geometry::capsule_sphere;
use colav_env::robot::FIRST_FLOOR_CAPSULE;
use colav_env::{ComauEnv, derive_seed, in_contact};

fn main() {
    let apf = PotentialField::default();
    let boxes =
        [("default box", None), ("whole workspace", Some(([-1.8, -1.8, 0.3], [1.8, 1.8, 2.2])))];
    for (name, bounds) in boxes {
        let mut cfg = Config::default();
        // Its results were made without the safety filter (docs/design.md §3.1).
        cfg.safety.enabled = false;
        cfg.env.setting = Setting::V;
        if let Some((lo, hi)) = bounds {
            (cfg.obstacle.adversary_min, cfg.obstacle.adversary_max) = (lo, hi);
        }
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        let (mut column, mut arm) = (0, 0);
        let n = cfg.run.eval_episodes as u64;
        for k in 0..n {
            env.reset(derive_seed(cfg.run.eval_seed, k));
            for _ in 0..cfg.env.episode_steps {
                if !in_contact(env.step(&apf.act(&ArmState::observed(&env))).d_obstacle) {
                    continue;
                }
                let centre = env.obstacle_state().0;
                let hits_column = env.capsules()[..FIRST_FLOOR_CAPSULE]
                    .iter()
                    .any(|c| in_contact(capsule_sphere(c, &centre, cfg.obstacle.radius).0));
                if hits_column {
                    column += 1
                } else {
                    arm += 1
                }
                break;
            }
        }
        println!(
            "{name}: {} of {n} episodes touch; first with the column {column}, with the arm {arm}",
            column + arm
        );
    }
}
