//! The actor-learner system as real processes.

use std::path::Path;
use std::time::{Duration, Instant};

use colav_e2e::{DomainGuard, Proc, RunDir, eventually, learner_summary, run_id};

fn learner(id: &str, dir: &Path, episodes: u32, extra: &[&str]) -> Proc {
    colav_e2e::learner(id, dir, 1, episodes, extra)
}

fn learner_of(id: &str, dir: &Path, actors: u32, episodes: u32, extra: &[&str]) -> Proc {
    colav_e2e::learner(id, dir, actors, episodes, extra)
}

fn actor(id: &str, dir: &Path, actor_id: u32, generation: u64) -> Proc {
    colav_e2e::actor(id, dir, (actor_id, generation), None, &[])
}

fn actor_for(id: &str, dir: &Path, actor_id: u32, generation: u64, episodes: Option<u64>) -> Proc {
    colav_e2e::actor(id, dir, (actor_id, generation), episodes, &[])
}

fn report(out: &str) -> serde_json::Value {
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("actor report `{out}`: {e}"))
}

#[test]
fn every_transition_arrives_exactly_once_with_rising_policy_versions() {
    let dir = RunDir::new("once");
    let id = run_id("once");
    let _guard = DomainGuard(id.clone());
    let mut l = learner(&id, &dir, 12, &[]);
    let mut a = actor(&id, &dir, 0, 0);
    let (code, out) =
        a.wait_for(Duration::from_secs(120)).expect("the actor stops when the learner is done");
    assert_eq!(code, 0);
    let (code, _) = l.wait_for(Duration::from_secs(60)).expect("the learner ends");
    assert_eq!(code, 0, "learner: {}", std::fs::read_to_string(dir.join("learner.log")).unwrap());
    let r = report(&out);
    let s = learner_summary(&dir);
    let d = &s["delivery"]["0.0"];
    assert_eq!(
        d["transitions"], r["transitions"],
        "every transition the actor sent is in the replay buffer"
    );
    assert_eq!(s["inserted"], r["transitions"]);
    assert_eq!(d["duplicates"], 0);
    assert_eq!(d["gaps"], 0);
    assert!(r["transitions"].as_u64().unwrap() >= 12 * 60);
    assert_eq!(s["episodes"], 12, "a run asked for 12 episodes records 12");
    assert_eq!(metrics_episodes(&dir), 12);
    let (lo, hi) = (d["versions"][0].as_u64().unwrap(), d["versions"][1].as_u64().unwrap());
    // How many broadcasts the actor saw depends on scheduling; that it saw them rise does not.
    assert!(lo >= 1 && hi > lo, "the actor acted with rising versions: {lo}..{hi}");
    assert!(
        s["versions"].as_u64().unwrap() >= 10,
        "the replay ratio forces updates, hence broadcasts"
    );
    // The run directory's files are valid.
    let cfg = colav_config::Config::from_file(&dir.join("config.toml")).unwrap();
    assert_eq!(cfg.env.episode_steps, 60);
    let m = colav_naf::model::Model::load(&dir.join("model.safetensors")).unwrap();
    assert_eq!(m.layout.hidden, vec![32, 32]);
    assert_eq!(m.extra["updates"], s["updates"].to_string());
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert!(metrics.lines().filter(|l| l.starts_with("episode,")).count() >= 12);
    assert!(metrics.lines().any(|l| l.starts_with("learner,")));
    // Every learner row's rate covers the time since the row before it, the last one too.
    let total = s["updates"].as_f64().unwrap() / s["seconds"].as_f64().unwrap();
    for row in metrics.lines().filter(|l| l.starts_with("learner,")) {
        let ups: f64 = row.split(',').nth(14).unwrap().parse().unwrap();
        assert!(ups.is_finite() && ups < 100.0 * total, "updates/s {ups} in `{row}`");
    }
    let replay = colav_agent::replay::file::load(&dir.join("replay.safetensors"), 1).unwrap();
    assert_eq!(
        replay.len() as u64,
        s["inserted"].as_u64().unwrap(),
        "the exported experience holds them all"
    );
    let ratio = s["replay_ratio"].as_f64().unwrap();
    assert!(ratio > 4.0 && ratio < 12.0, "replay ratio {ratio} kept near 8");
    assert!(
        colav_shm_types::domain_files(&id).is_empty(),
        "left behind: {:?}",
        colav_shm_types::domain_files(&id)
    );
}

#[test]
fn two_actors_held_back_by_the_replay_ratio_both_get_through() {
    let dir = RunDir::new("two");
    let id = run_id("two");
    let _guard = DomainGuard(id.clone());
    // Four updates per transition: the learner, not the actors, sets the pace, so inserts wait.
    // 48 episodes are enough for unfair service to show: a learner that took one batch per
    // allowed insert fed on one actor (5, 9 and 5 of 48 episodes for the other in three runs);
    // taking the whole queue gives each 23-30.
    let mut l = learner_of(&id, &dir, 2, 48, &["--set", "learner.replay_ratio=256"]);
    let mut a = actor(&id, &dir, 0, 0);
    let mut b = actor(&id, &dir, 1, 0);
    let (_, out_a) = a.wait_for(Duration::from_secs(180)).expect("actor 0 ends");
    let (_, out_b) = b.wait_for(Duration::from_secs(180)).expect("actor 1 ends");
    let (code, _) = l.wait_for(Duration::from_secs(60)).expect("the learner ends");
    assert_eq!(code, 0);
    let (ra, rb) = (report(&out_a), report(&out_b));
    let s = learner_summary(&dir);
    let sent = |r: &serde_json::Value| r["transitions"].as_u64().unwrap();
    for (key, r) in [("0.0", &ra), ("1.0", &rb)] {
        let d = &s["delivery"][key];
        assert_eq!(d["transitions"].as_u64(), Some(sent(r)), "{key}: all it sent arrived");
        assert_eq!((d["duplicates"].as_u64(), d["gaps"].as_u64()), (Some(0), Some(0)));
    }
    let (ea, eb) = (ra["episodes"].as_u64().unwrap(), rb["episodes"].as_u64().unwrap());
    assert!(ea >= 12 && eb >= 12, "both actors take turns: {ea} and {eb} of 48 episodes");
    assert!(ea + eb >= 48, "the actors ran the budget: {ea} + {eb}");
    assert_eq!(s["episodes"].as_u64(), Some(48), "the run records the 48 episodes asked for");
    assert_eq!(metrics_episodes(&dir), 48, "one metrics row per recorded episode");
    let reported: u64 =
        ["0.0", "1.0"].iter().map(|k| s["delivery"][k]["episodes"].as_u64().unwrap()).sum();
    assert_eq!(
        reported,
        ea + eb,
        "every finished episode reported once, goodbyes not: {s} {ra} {rb}"
    );
    assert_eq!(
        (s["delivery"]["0.0"]["goodbye"].as_bool(), s["delivery"]["1.0"]["goodbye"].as_bool()),
        (Some(true), Some(true))
    );
}

#[test]
fn a_killed_actor_is_replaced_and_gets_the_latest_weights_at_once() {
    let dir = RunDir::new("kill-actor");
    let id = run_id("killactor");
    let _guard = DomainGuard(id.clone());
    let mut l = learner(&id, &dir, 100_000, &[]);
    let mut a = actor(&id, &dir, 0, 0);
    // Let it train a while, then SIGKILL the actor mid-episode.
    assert!(eventually(Duration::from_secs(60), || metrics_episodes(&dir) >= 5));
    a.kill();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(l.child.try_wait().unwrap().is_none(), "the learner keeps running without actors");
    let mut b = actor_for(&id, &dir, 0, 1, Some(10));
    let (code, out) =
        b.wait_for(Duration::from_secs(120)).expect("the restarted actor runs its episodes");
    assert_eq!(code, 0);
    assert_eq!(report(&out)["reason"], "Done");
    // Ctrl-C: the learner stops cleanly, taking in everything already sent.
    l.interrupt();
    let (code, _) = l.wait_for(Duration::from_secs(60)).expect("the learner ends on SIGINT");
    assert_eq!(code, 130, "an interrupted run says so");
    assert_eq!(learner_summary(&dir)["stop"], "interrupted");
    let s = learner_summary(&dir);
    let first = &s["delivery"]["0.0"];
    let second = &s["delivery"]["0.1"];
    assert_eq!(
        second["transitions"],
        report(&out)["transitions"],
        "nothing of the new actor is lost"
    );
    assert_eq!(second["duplicates"], 0);
    // At once: its first batch acted with weights at least as new as any the dead one used.
    assert!(
        second["versions"][0].as_u64().unwrap() >= first["versions"][1].as_u64().unwrap(),
        "restarted actor started from {} but the dead one had reached {}",
        second["versions"][0],
        first["versions"][1]
    );
    assert!(
        colav_shm_types::domain_files(&id).is_empty(),
        "left behind: {:?}",
        colav_shm_types::domain_files(&id)
    );
}

#[test]
fn an_actor_exits_by_itself_within_two_seconds_of_the_learner_dying() {
    let dir = RunDir::new("kill-learner");
    let id = run_id("killlearner");
    let _guard = DomainGuard(id.clone());
    let mut l = learner(&id, &dir, 100_000, &[]);
    let mut a = actor(&id, &dir, 0, 0);
    assert!(eventually(Duration::from_secs(60), || metrics_episodes(&dir) >= 2));
    l.kill();
    let t = Instant::now();
    let (code, out) = a.wait_for(Duration::from_secs(5)).expect("the actor exits by itself");
    let waited = t.elapsed();
    assert_eq!(code, 3, "an actor that lost its learner exits non-zero, so launch.sh restarts it");
    assert_eq!(report(&out)["reason"], "LearnerGone");
    assert!(waited < Duration::from_secs(2), "took {waited:?}");
}

#[test]
fn two_runs_side_by_side_exchange_nothing() {
    let (da, db) = (RunDir::new("side-a"), RunDir::new("side-b"));
    let (ia, ib) = (run_id("sidea"), run_id("sideb"));
    let _ga = DomainGuard(ia.clone());
    let _gb = DomainGuard(ib.clone());
    let mut la = learner(&ia, &da, 8, &[]);
    // Run b's only actor is id 7 (of 8 ids), so that a mix-up would show in the ids.
    let mut lb = learner_of(&ib, &db, 8, 8, &[]);
    let mut aa = actor(&ia, &da, 0, 0);
    let mut ab = actor_for(&ib, &db, 7, 0, None);
    let (_, out_a) = aa.wait_for(Duration::from_secs(120)).expect("actor a ends");
    let (_, out_b) = ab.wait_for(Duration::from_secs(120)).expect("actor b ends");
    la.wait_for(Duration::from_secs(60)).expect("learner a ends");
    lb.wait_for(Duration::from_secs(60)).expect("learner b ends");
    let (sa, sb) = (learner_summary(&da), learner_summary(&db));
    let keys = |s: &serde_json::Value| {
        s["delivery"].as_object().unwrap().keys().cloned().collect::<Vec<_>>()
    };
    assert_eq!(keys(&sa), vec!["0.0"], "run a saw only its own actor");
    assert_eq!(keys(&sb), vec!["7.0"], "run b saw only its own actor");
    assert_eq!(sa["inserted"], report(&out_a)["transitions"]);
    assert_eq!(sb["inserted"], report(&out_b)["transitions"]);
}

fn metrics_episodes(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .map(|m| m.lines().filter(|l| l.starts_with("episode,")).count())
        .unwrap_or(0)
}
