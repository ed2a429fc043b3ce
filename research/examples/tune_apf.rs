//! Grid search of the potential field's gains on the evaluation episodes of every setting, to
//! give the baseline its best honest trade-off between reaching and avoiding (chosen on i-iv;
//! setting v, the adversary, is listed to show what other gains do there).
//! Run: `cargo run --release -p colav-research --example tune_apf`

use colav_baselines::{PotentialField, StraightReacher};
use colav_config::{Config, Setting};

fn main() {
    let episodes = 100;
    println!(
        "eta,influence,gain,setting,collision_rate,reach_rate,time_on_target,mean_final_distance"
    );
    for eta in [0.0005, 0.001, 0.002, 0.005, 0.01, 0.02] {
        for influence in [0.05, 0.08, 0.1, 0.15, 0.2, 0.3] {
            for gain in [3.0, 6.0, 10.0] {
                let apf = PotentialField {
                    attract: StraightReacher { gain, ..Default::default() },
                    eta,
                    influence,
                    ..Default::default()
                };
                for s in Setting::ALL {
                    let mut cfg = Config::default();
                    // Its results were made without the safety filter (docs/design.md §3.1).
                    cfg.safety.enabled = false;
                    cfg.env.setting = s;
                    let mut policy = colav_eval::StateFeedback(|e: &colav_env::ComauEnv| {
                        apf.act(&colav_baselines::ArmState::observed(e))
                    });
                    let r = colav_eval::evaluate(
                        &cfg,
                        "apf",
                        episodes,
                        cfg.run.eval_seed,
                        &mut policy,
                        None,
                    )
                    .unwrap();
                    println!("{eta},{influence},{gain},{s},{}", r.headline_csv());
                }
            }
        }
    }
}
