//! Synchronous training as a user runs it: files of the run, bit-for-bit reproducibility.

mod common;

use colav_config::{Config, EnvKind};
use colav_naf::model::Model;
use colav_train::transfer::Init;
use common::{tiny, train};

#[test]
fn a_run_writes_its_files_and_the_model_loads() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny(EnvKind::Comau);
    let s = train(&cfg, dir.path(), &Init::default()).unwrap();
    assert_eq!((s.episodes, s.steps), (4, 160));
    assert_eq!(s.updates, 160 - 50 + 1, "one update per step once the warm-up is full");
    let back = Config::from_file(&dir.path().join("config.toml")).unwrap();
    assert_eq!(back, cfg);
    let m = Model::load(&dir.path().join("model.safetensors")).unwrap();
    assert_eq!(m.layout, colav_agent::layout_for(&cfg));
    assert_eq!(m.adam.step, s.updates);
    assert_eq!(m.config().unwrap().unwrap(), cfg);
    colav_agent::check_fits(&m, &cfg).unwrap();
    let mut comau3 = cfg.clone();
    comau3.env.state = colav_config::StateLayout::Comau3;
    let err = colav_agent::check_fits(&m, &comau3).unwrap_err().to_string();
    assert!(err.contains("comau-2") && err.contains("comau-3"), "{err}");
    for state in [None, Some("comau-1: q, qdot, tip, target, obstacle, obstacle velocity")] {
        let mut other = m.clone();
        match state {
            Some(s) => other.extra.insert("state".into(), s.into()),
            None => other.extra.remove("state"),
        };
        let err = colav_agent::check_fits(&other, &cfg).unwrap_err().to_string();
        assert!(err.contains("state") && err.contains("retrain"), "{err}");
    }
    let metrics = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    let lines: Vec<&str> = metrics.lines().collect();
    assert_eq!(lines[0], colav_run::metrics::COLUMNS);
    assert_eq!(lines.iter().filter(|l| l.starts_with("episode,")).count(), 4);
    assert_eq!(lines.iter().filter(|l| l.starts_with("learner,")).count(), 4);
    let width = lines[0].split(',').count();
    assert!(lines.iter().all(|l| l.split(',').count() == width));
    let curve = std::fs::read_to_string(dir.path().join("eval_curve.csv")).unwrap();
    assert_eq!(curve.lines().count(), 3, "header and evaluations after episodes 2 and 4");
}

#[test]
fn a_pendulum_run_plots_and_a_nan_in_a_column_its_task_has_is_still_refused() {
    let dir = tempfile::tempdir().unwrap();
    train(&tiny(EnvKind::Pendulum), dir.path(), &Init::default()).unwrap();
    // Pendulum has no target: its distance fields and its curve's arm columns are empty.
    let metrics = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    let row = metrics.lines().find(|l| l.starts_with("episode,")).unwrap();
    assert_eq!(row.split(',').nth(6), Some(""), "final_distance: {row}");
    assert!(!metrics.contains("NaN"), "{metrics}");
    let made = colav_plot::run_plots(dir.path(), dir.path()).unwrap();
    assert_eq!(made.len(), 2, "training.png and eval_curve.png: {made:?}");
    // A NaN where the task has the column is refused, naming the line and the column.
    let mut lines: Vec<String> = metrics.lines().map(String::from).collect();
    let row = lines.iter().position(|l| l.starts_with("episode,")).unwrap();
    let mut fields: Vec<&str> = lines[row].split(',').collect();
    fields[5] = "NaN";
    lines[row] = fields.join(",");
    std::fs::write(dir.path().join("metrics.csv"), lines.join("\n") + "\n").unwrap();
    let row = row + 1;
    let err = colav_plot::run_plots(dir.path(), dir.path()).unwrap_err().to_string();
    assert!(err.contains(&format!("line {row}, column `return`")), "{err}");
}

/// Every parameter and optimiser value, as bits.
fn bits(m: &Model) -> Vec<u32> {
    [&m.online, &m.target, &m.average, &m.adam.m, &m.adam.v]
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()))
        .collect()
}

/// Two runs of one seed write byte-identical model and replay files (their metadata is written
/// in key order; the safetensors crate alone writes it from a HashMap, in no fixed order).
#[test]
fn same_seed_same_file_bytes() {
    let cfg = tiny(EnvKind::Comau);
    let files = || {
        let dir = tempfile::tempdir().unwrap();
        train(&cfg, dir.path(), &Init::default()).unwrap();
        let read = |f: &str| std::fs::read(dir.path().join(f)).unwrap();
        (read("model.safetensors"), read("replay.safetensors"))
    };
    let (a, b) = (files(), files());
    assert!(a.0 == b.0, "model files differ");
    assert!(a.1 == b.1, "replay files differ");
    // And the safetensors reader still takes them.
    safetensors::SafeTensors::deserialize(&a.0).unwrap();
    safetensors::SafeTensors::deserialize(&a.1).unwrap();
}

fn run_bytes(cfg: &Config) -> (Vec<u32>, String) {
    let dir = tempfile::tempdir().unwrap();
    train(cfg, dir.path(), &Init::default()).unwrap();
    let model = bits(&Model::load(&dir.path().join("model.safetensors")).unwrap());
    let metrics = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    // Drop wall-clock columns (time_s, updates/s, inserts/s), which differ between runs.
    let stable: String = metrics
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f.iter()
                .enumerate()
                .filter(|(i, _)| ![1, 14, 16].contains(i))
                .map(|(_, v)| *v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect::<Vec<_>>()
        .join("\n");
    (model, stable)
}

#[test]
fn same_seed_same_bits_other_seed_other_bits() {
    for kind in [EnvKind::Comau, EnvKind::Pendulum] {
        let cfg = tiny(kind);
        let (m1, c1) = run_bytes(&cfg);
        let (m2, c2) = run_bytes(&cfg);
        assert!(m1 == m2, "{kind}: models differ");
        assert_eq!(c1, c2, "{kind}: metrics differ");
        let mut other = cfg.clone();
        other.run.seed = 1;
        assert!(run_bytes(&other).0 != m1, "{kind}: another seed trains another model");
    }
}

#[test]
fn training_reduces_the_pendulum_td_loss() {
    let mut cfg = tiny(EnvKind::Pendulum);
    cfg.env.episode_steps = 200;
    cfg.run.episodes = 10;
    cfg.run.eval_every = 0;
    let dir = tempfile::tempdir().unwrap();
    train(&cfg, dir.path(), &Init::default()).unwrap();
    let metrics = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    let losses: Vec<f64> = metrics
        .lines()
        .filter(|l| l.starts_with("learner,"))
        .map(|l| l.split(',').nth(12).unwrap().parse().unwrap())
        .collect();
    assert_eq!(losses.len(), 10);
    assert!(losses[9] < losses[1], "TD loss {losses:?}");
}

/// A second run into a directory that holds one is refused, and every file stays as it was.
#[test]
fn a_directory_that_holds_a_run_is_refused_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    train(&tiny(EnvKind::Comau), dir.path(), &Init::default()).unwrap();
    let snapshot = || {
        let mut files: Vec<(std::path::PathBuf, Vec<u8>)> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().path())
            .map(|p| (p.clone(), std::fs::read(p).unwrap()))
            .collect();
        files.sort();
        files
    };
    let before = snapshot();
    let mut other = tiny(EnvKind::Comau);
    other.run.seed = 9;
    let err = train(&other, dir.path(), &Init::default()).unwrap_err().to_string();
    assert!(err.contains("already holds a run"), "{err}");
    assert!(before == snapshot(), "a file of the first run changed");
}

/// `run.until_solved` stops at the first learning-curve point whose stop check passes, and
/// runs to the end when it never does.
#[test]
fn until_solved_stops_at_the_first_solved_curve_point_and_only_then() {
    let mut cfg = tiny(EnvKind::Comau);
    cfg.run.episodes = 6;
    cfg.run.until_solved = true;
    cfg.run.stop_episodes = 3;
    cfg.obstacle.enabled = false;
    // Every final tip position counts as reached: solved from the first check on.
    cfg.target.reach_radius = 5.0;
    let dir = tempfile::tempdir().unwrap();
    let s = train(&cfg, dir.path(), &Init::default()).unwrap();
    assert_eq!((s.episodes, s.solved_at_episode), (2, Some(2)), "eval_every is 2");
    let played = s.best_stop_check.unwrap().behaviour_collision_rate;
    assert_eq!(played, Some(0.0), "solved: the stop behaviours were played, with no obstacle");
    assert!(s.solved_at_seconds.is_some());
    let metrics = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().filter(|l| l.starts_with("episode,")).count(), 2);
    let model = Model::load(&dir.path().join("model.safetensors")).unwrap();
    assert_eq!(model.extra["episodes"], "2", "the model counts the episodes it trained");
    // Nothing is reached: the run goes on to its last episode.
    cfg.target.reach_radius = 1e-4;
    let dir = tempfile::tempdir().unwrap();
    let s = train(&cfg, dir.path(), &Init::default()).unwrap();
    assert_eq!((s.episodes, s.solved_at_episode), (6, None));
}

/// A policy that solves the setting's stop episodes but collides under a stop behaviour is
/// not solved: the run goes on, and its checks say why.
#[test]
fn a_stop_behaviour_beyond_its_bound_holds_the_stop_back() {
    let mut cfg = tiny(EnvKind::Comau);
    (cfg.run.episodes, cfg.run.until_solved, cfg.run.stop_episodes) = (4, true, 8);
    cfg.target.reach_radius = 5.0;
    // Setting iii's obstacle runs a fixed path the arm starts clear of; a pursuer of the
    // nearest point at 2 m/s, unfiltered, catches whatever an untrained arm does.
    cfg.env.setting = colav_config::Setting::III;
    cfg.safety.enabled = false;
    cfg.run.stop_behaviours = vec![colav_config::Behaviour::PursueNearest];
    cfg.obstacle.speed = 2.0;
    let dir = tempfile::tempdir().unwrap();
    let s = train(&cfg, dir.path(), &Init::default()).unwrap();
    let best = s.best_stop_check.expect("the checks ran");
    assert_eq!((best.collision_rate, best.reach_rate), (0.0, 1.0), "the setting is solved");
    let caught = best.behaviour_collision_rate.expect("so the behaviour was played");
    assert!(caught > cfg.run.stop_collision, "{best:?}");
    assert_eq!((s.episodes, s.solved_at_episode), (4, None));
    // Allowed that many collisions, the same run stops at its first check.
    cfg.run.stop_collision = 1.0;
    let dir = tempfile::tempdir().unwrap();
    let s = train(&cfg, dir.path(), &Init::default()).unwrap();
    assert_eq!((s.episodes, s.solved_at_episode), (2, Some(2)));
}

/// A run that never solves keeps, as its policy, the averaged weights of its best stop check:
/// the model file's policy plays the stop episodes as that check found, while the checkpoint
/// (what a resume goes on from) keeps the last weights.
#[test]
fn a_run_that_never_solves_keeps_the_policy_of_its_best_stop_check() {
    let mut cfg = tiny(EnvKind::Comau);
    (cfg.run.episodes, cfg.run.eval_every) = (10, 2);
    cfg.run.until_solved = true;
    (cfg.run.stop_episodes, cfg.run.solved_reach) = (16, 1.0);
    // The policy follows the online weights closely, so that the checks see different ones.
    cfg.naf.average_rate = 0.5;
    cfg.target.reach_radius = 0.4;
    // At this seed the checks find their best before the last.
    cfg.run.seed = 2;
    let dir = tempfile::tempdir().unwrap();
    let s = train(&cfg, dir.path(), &Init::default()).unwrap();
    let n = cfg.run.episodes;
    assert_eq!(
        (s.episodes, s.solved_at_episode),
        (n, None),
        "it never reaches in every stop episode"
    );
    let best = s.best_stop_check.expect("the checks ran");
    assert!(best.episode.is_multiple_of(2) && best.episode < n as u64, "{best:?}");
    let model = Model::load(&dir.path().join("model.safetensors")).unwrap();
    assert_eq!(model.extra["policy_from_episode"], best.episode.to_string());
    let mut policy = colav_naf::Policy::new(model.layout.clone(), model.average.clone());
    let seed = colav_env::derive_seed(cfg.run.seed, colav_agent::seeds::STOP);
    let r = colav_eval::evaluate_policy(&cfg, &mut policy, "stop", 16, seed, None).unwrap();
    assert_eq!((r.collision_rate, r.reach_rate), (best.collision_rate, best.reach_rate));
    assert_eq!(best.behaviour_collision_rate, None, "never solved: no behaviour was played");
    let last = colav_train::checkpoint::load::<serde_json::Value>(
        &dir.path().join("checkpoint.safetensors"),
        colav_train::sync::CHECKPOINT_KIND,
    )
    .unwrap()
    .model;
    assert_eq!(last.online, model.online, "the online weights are the last");
    assert_ne!(last.average, model.average, "the policy is the best check's, not the last");
}

#[test]
fn a_threaded_update_trains_the_same_bits_every_time_for_its_thread_count() {
    let serial = tiny(EnvKind::Comau);
    let mut threaded = serial.clone();
    threaded.naf.threads = 2;
    let (m2, c2) = run_bytes(&threaded);
    let (again, c_again) = run_bytes(&threaded);
    assert!(again == m2, "2 threads: models differ");
    assert_eq!(c_again, c2, "2 threads: metrics differ");
    // Another summation order: other bits, though the same maths.
    assert!(run_bytes(&serial).0 != m2, "2 threads sum the gradient in another order");
}
