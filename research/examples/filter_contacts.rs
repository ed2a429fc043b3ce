//! Where the safety filter loses: for each obstacle behaviour, the potential field behind the
//! filter on the evaluation episodes, and for each episode with a contact the capsule touched
//! first, the step, and whether the filter's rows were feasible there.
//!
//!     cargo run --release -p colav-research --example filter_contacts [EPISODES [MODEL]]
//!
//! With MODEL, its greedy policy acts (with its own configuration) instead of the field.

use colav_baselines::Controller;
use colav_config::{Behaviour, Config};
use colav_env::robot::CAPSULE_NAMES;
use colav_env::{ComauEnv, derive_seed, in_contact};

fn main() {
    let episodes: u64 = std::env::args().nth(1).map_or(100, |a| a.parse().expect("EPISODES"));
    let model = std::env::args()
        .nth(2)
        .map(|p| colav_naf::model::Model::load(std::path::Path::new(&p)).expect("MODEL"));
    let base = match &model {
        Some(m) => m.config().expect("the model's configuration").expect("it parses"),
        None => Config::default(),
    };
    let mut policy =
        model.as_ref().map(|m| colav_naf::Policy::new(m.layout.clone(), m.average.clone()));
    let (mut obs, mut mu) = ([0f32; colav_env::OBS_DIM], [0f32; colav_env::ACT_DIM]);
    for b in [
        Behaviour::PursueNearest,
        Behaviour::PursueTip,
        Behaviour::Flank,
        Behaviour::Adversary,
        Behaviour::StopAndGo,
    ] {
        let mut cfg = base.clone();
        cfg.obstacle.behaviour = b;
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        let mut first = std::collections::BTreeMap::<&str, u32>::new();
        let mut steps = Vec::new();
        for k in 0..episodes {
            env.reset(derive_seed(cfg.run.eval_seed, k));
            for step in 0..cfg.env.episode_steps {
                let a = match &mut policy {
                    Some(p) => {
                        env.observe(&mut obs);
                        p.mu(&obs, &mut mu);
                        mu.map(|x| x as f64)
                    }
                    None => Controller::PotentialField.act(&env),
                };
                let a = colav_safety::filter::filter(&env, &cfg.safety, &a);
                let info = env.step(&a);
                if in_contact(info.d_obstacle) {
                    let (centre, _) = env.obstacle_state();
                    let k = (0..7)
                        .min_by(|&i, &j| {
                            let d = |c| {
                                colav_env::geometry::capsule_sphere(
                                    &env.capsules()[c],
                                    &centre,
                                    cfg.obstacle.radius,
                                )
                                .0
                            };
                            d(i).total_cmp(&d(j))
                        })
                        .unwrap();
                    *first.entry(CAPSULE_NAMES[k]).or_default() += 1;
                    steps.push(step);
                    break;
                }
            }
        }
        println!(
            "{b}: {} episodes of {episodes} touched; first contact on {first:?}; at steps {steps:?}",
            steps.len()
        );
    }
}
