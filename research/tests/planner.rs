//! The escape planner as a teacher: along the planner's own episode it labels every state with
//! the action the planner took there; and what its escapes and its refuge do in setting v.

use colav_baselines::{Controller, PotentialField};
use colav_config::{Config, Setting};
use colav_env::ComauEnv;
use colav_episode::EpisodeStats;
use colav_research::planner::{Base, Planner, Search, Teacher};

fn setting_v() -> Config {
    let mut cfg = Config::default();
    cfg.env.setting = Setting::V;
    // The planner's findings were made without the safety filter, which would change its
    // base controller's episodes.
    cfg.safety.enabled = false;
    colav_episode::validate(cfg).unwrap().into_inner()
}

/// Runs the planner on evaluation episode `k` of v with a teacher beside it; asserts that the
/// teacher labels every state with the planner's action, and gives the episode's statistics,
/// the planner and how many labels came from a plan.
fn beside_a_teacher(
    cfg: &Config,
    base: Base,
    search: Search,
    k: u32,
) -> (EpisodeStats, Planner, u32) {
    let mut planner = Planner::new(base, search);
    let mut teacher = Teacher::new(base, search);
    let (mut differ, mut planned) = (Vec::new(), 0);
    let mut actor = colav_eval::StateFeedback(|env: &ComauEnv| {
        let a = planner.act(env);
        if teacher.label(env) != a {
            differ.push(env.steps());
        }
        planned += teacher.planning() as u32;
        a
    });
    let seed = cfg.run.eval_seed;
    let ep = colav_eval::run_episodes(cfg, k..k + 1, seed, &mut actor, &mut []).unwrap();
    assert!(differ.is_empty(), "labels differ from the planner's actions at steps {differ:?}");
    (ep[0].stats, planner, planned)
}

fn search(escape: bool) -> Search {
    Search { every: 5, margin: 0.01, poses: 16, seed: 7, escape }
}

#[test]
fn the_teacher_labels_the_planners_own_episode_with_the_planners_actions() {
    let cfg = setting_v();
    let field = Base::Field(PotentialField::new(&cfg.controllers));
    // Evaluation episode 9 of v: the planner commits to a lure at step 210 (docs/results/setting-v.md, "A planner
    // that looks ahead").
    let (ep, planner, planned) = beside_a_teacher(&cfg, field, search(false), 9);
    let commit = planner.committed().expect("a plan");
    assert_eq!((commit.step, commit.kind), (210, "one lure"));
    assert_eq!(planned, cfg.env.episode_steps - 210, "the teacher follows the plan to the end");
    assert!(ep.final_distance <= cfg.target.reach_radius);
}

#[test]
fn where_the_field_is_caught_the_planner_escapes_and_keeps_clear_to_the_end() {
    let cfg = setting_v();
    let field = Base::Field(PotentialField::new(&cfg.controllers));
    // Evaluation episode 16 of v: one of the potential field's collisions, with no plan onto the
    // target from any state the planner searches.
    let mut alone = colav_eval::StateFeedback(|env: &ComauEnv| Controller::PotentialField.act(env));
    let seed = cfg.run.eval_seed;
    let caught = colav_eval::run_episodes(&cfg, 16..17, seed, &mut alone, &mut []).unwrap();
    assert!(caught[0].stats.collided(), "the field alone is caught in episode 16");
    let (ep, planner, planned) = beside_a_teacher(&cfg, field, search(true), 16);
    let escape = planner.escaped().expect("an escape");
    assert_eq!(escape.step, 0, "the field's future is known from the start");
    assert!(escape.kind.starts_with("escape"), "{}", escape.kind);
    assert!(!ep.collided() && ep.min_clearance >= 0.01, "{ep:?}");
    assert_eq!(planned, cfg.env.episode_steps, "the teacher follows the escape throughout");
    // Without escapes the same planner is caught as the field is.
    let (ep, planner, _) = beside_a_teacher(&cfg, field, search(false), 16);
    assert!(ep.collided() && planner.escaped().is_none());
}

#[test]
fn from_the_refuge_behind_the_base_the_planner_lures_onto_the_target_clear() {
    let cfg = setting_v();
    // Evaluation episode 1 of v: held at the refuge the arm is never reached; two lures from it
    // end on the target.
    let (ep, planner, planned) = beside_a_teacher(&cfg, Base::refuge(-2.6), search(false), 1);
    let commit = planner.committed().expect("a plan");
    assert_eq!(commit.kind, "two lures");
    assert_eq!(planned, cfg.env.episode_steps - commit.step);
    assert!(ep.final_distance <= cfg.target.reach_radius, "{ep:?}");
    assert!(!ep.collided() && ep.min_clearance >= 0.01, "{ep:?}");
}
