//! Keep clear, then dash: the potential field until the last W seconds of an episode of
//! setting v, then the straight reacher toward the target. Reach is judged at the
//! episode's end, so this is the simplest timed strategy a policy that knows the time left
//! (comau-3t) could learn under `reward.target_window`: it shows which windows leave time to
//! reach without handing the adversary the arm. Scored on the 100 evaluation episodes of v.
//! Run: `cargo run --release -p colav-research --example dash`

use colav_baselines::Controller;
use colav_config::{Config, Setting};
use colav_env::ComauEnv;

fn main() {
    let mut cfg = Config::default();
    // Its results were made without the safety filter (docs/design.md §3.1).
    cfg.safety.enabled = false;
    cfg.env.setting = Setting::V;
    let (steps, n) = (cfg.env.episode_steps, cfg.run.eval_episodes);
    println!("window s,collision,reach,reach without collision");
    for window in [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0] {
        let window_steps = cfg.env.whole_steps(window);
        let mut actor = colav_eval::StateFeedback(|env: &ComauEnv| {
            let dash = steps - env.steps() <= window_steps;
            if dash { Controller::Straight } else { Controller::PotentialField }.act(env)
        });
        let r = colav_eval::evaluate(&cfg, "dash", n, cfg.run.eval_seed, &mut actor, None).unwrap();
        println!("{window},{:.2},{:.2},{:.2}", r.collision_rate, r.reach_rate, r.clean_reach_rate);
    }
}
