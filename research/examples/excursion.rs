//! Setting v: can a controller that knows the time keep clear of the adversary and still end on
//! the target? The potential field all episode (it hides behind the base, where the adversary
//! cannot follow), then for the last `k` steps an excursion to the target: the straight
//! reacher, or the potential field with its repulsion cut tenfold. Scored on the 100
//! evaluation episodes of v (and iv, to see what the switch costs where the obstacle keeps to
//! its path).
//! Run: `cargo run --release -p colav-research --example excursion`

use colav_baselines::{ArmState, PotentialField, StraightReacher};
use colav_config::{Config, Setting};

fn main() {
    let episodes = 100;
    let apf = PotentialField::default();
    let weak = PotentialField { eta: apf.eta / 10.0, ..apf };
    let straight = StraightReacher { gain: 10.0, ..Default::default() };
    println!(
        "last_steps,excursion,setting,collision_rate,reach_rate,time_on_target,mean_final_distance"
    );
    for k in [0u32, 10, 20, 30, 40, 60, 90, 120] {
        for (name, straight_out) in [("straight", true), ("weak-apf", false)] {
            if k == 0 && !straight_out {
                continue;
            }
            for s in [Setting::V, Setting::IV] {
                let mut cfg = Config::default();
                // Its results were made without the safety filter (docs/design.md §3.1).
                cfg.safety.enabled = false;
                cfg.env.setting = s;
                let switch = cfg.env.episode_steps - k;
                let act = move |e: &colav_env::ComauEnv| {
                    let state = ArmState::observed(e);
                    match (e.steps() >= switch, straight_out) {
                        (false, _) => apf.act(&state),
                        (true, true) => straight.act(&state),
                        (true, false) => weak.act(&state),
                    }
                };
                let seed = cfg.run.eval_seed;
                let make = || colav_eval::StateFeedback(act);
                let r = colav_eval::evaluate_parallel(&cfg, name, episodes, seed, make).unwrap();
                println!("{k},{name},{s},{}", r.headline_csv());
            }
        }
    }
}
