//! Keep clear, then dash: the potential field until the last W seconds of an episode of
//! setting v, then the straight reacher toward the target. Reach is judged at the
//! episode's end, so this is the simplest timed strategy a policy that knows the time left
//! (comau-3t) could learn under `reward.target_window`: it shows which windows leave time to
//! reach without handing the adversary the arm. Scored on the 100 evaluation episodes of v.
//! Run: `cargo run --release -p colav-baselines --example dash`

use colav_baselines::Controller;
use colav_config::{Config, Setting};
use colav_env::{ComauEnv, derive_seed};

fn main() {
    let mut cfg = Config::default();
    cfg.env.setting = Setting::V;
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let steps = cfg.env.episode_steps;
    let n = cfg.run.eval_episodes as u64;
    println!("window s,collision,reach,reach without collision");
    for window in [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0] {
        let window_steps = (window / cfg.env.dt).round() as u32;
        let (mut collided, mut reached, mut clean) = (0, 0, 0);
        for k in 0..n {
            env.reset(derive_seed(cfg.run.eval_seed, k));
            let (mut hit, mut last) = (false, *env.last());
            for t in 0..steps {
                let dash = steps - t <= window_steps;
                let c = if dash { Controller::Straight } else { Controller::PotentialField };
                last = env.step(&c.act(&env));
                hit |= last.collided;
            }
            let reach = last.d_target <= cfg.target.reach_radius;
            collided += hit as u32;
            reached += reach as u32;
            clean += (reach && !hit) as u32;
        }
        let f = |x: u32| x as f64 / n as f64;
        println!("{window},{:.2},{:.2},{:.2}", f(collided), f(reached), f(clean));
    }
}
