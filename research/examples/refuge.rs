//! Setting v: the arm turned away and held. Each row servos to the home pose turned to one base
//! angle from the first step and holds it to the end ([`Base::refuge`]); where that pose lies
//! behind the base, out of reach of the adversary's box, the adversary never touches the arm.
//! Scored on the 100 evaluation episodes of v: collision rate and the episodes' least
//! clearance, against the potential field, which retreats to about the same place.
//! Run: `cargo run --release -p colav-research --example refuge`

use colav_baselines::Controller;
use colav_config::{Config, Setting};
use colav_env::ComauEnv;
use colav_research::planner::Base;

fn main() {
    let mut cfg = Config::default();
    // Its results were made without the safety filter (docs/design.md §3.1).
    cfg.safety.enabled = false;
    cfg.env.setting = Setting::V;
    let (n, seed) = (cfg.run.eval_episodes, cfg.run.eval_seed);
    println!("controller,collision,reach,least clearance min cm,median cm");
    let row = |name: &str, r: colav_eval::Report| {
        let c = &r.min_clearance;
        println!(
            "{name},{:.2},{:.2},{:.1},{:.1}",
            r.collision_rate,
            r.reach_rate,
            100.0 * c.min,
            100.0 * c.median
        );
    };
    let mut field = colav_eval::StateFeedback(|env: &ComauEnv| Controller::PotentialField.act(env));
    row("potential field", colav_eval::evaluate(&cfg, "apf", n, seed, &mut field, None).unwrap());
    for angle in [-2.9, -2.6, -2.0, -1.4, -0.8, -0.3, 0.3, 0.8, 1.4, 2.0, 2.6, 2.9] {
        let base = Base::refuge(angle);
        let mut hold = colav_eval::StateFeedback(|env: &ComauEnv| base.act(env));
        let name = format!("home turned to {angle} rad, held");
        row(&name, colav_eval::evaluate(&cfg, &name, n, seed, &mut hold, None).unwrap());
    }
}
