//! The escape planner as a teacher: along the planner's own episode it labels every state with
//! the action the planner took there.

use colav_baselines::PotentialField;
use colav_baselines::planner::{Planner, Search, Teacher};
use colav_config::{Config, Setting};
use colav_env::ComauEnv;

#[test]
fn the_teacher_labels_the_planners_own_episode_with_the_planners_actions() {
    let mut cfg = Config::default();
    cfg.env.setting = Setting::V;
    let cfg = colav_episode::validate(cfg).unwrap().into_inner();
    let search = Search { every: 5, margin: 0.01, poses: 16, seed: 7 };
    let mut planner = Planner::new(PotentialField::new(&cfg.controllers), search);
    let mut teacher = Teacher::new(PotentialField::new(&cfg.controllers), search);
    let (mut differ, mut planned) = (Vec::new(), 0);
    let mut actor = colav_eval::StateFeedback(|env: &ComauEnv| {
        let a = planner.act(env);
        if teacher.label(env) != a {
            differ.push(env.steps());
        }
        planned += teacher.planning() as u32;
        a
    });
    // Evaluation episode 9 of v: the planner commits to a lure at step 210 (README, "A planner
    // that looks ahead").
    let seed = cfg.run.eval_seed;
    let ep = colav_eval::run_episodes(&cfg, 9..10, seed, &mut actor, &mut []).unwrap();
    let commit = planner.committed().expect("a plan");
    assert_eq!((commit.step, commit.kind), (210, "one lure"));
    assert!(differ.is_empty(), "labels differ from the planner's actions at steps {differ:?}");
    assert_eq!(planned, cfg.env.episode_steps - 210, "the teacher follows the plan to the end");
    assert!(ep[0].stats.final_distance <= cfg.target.reach_radius);
}
