//! Interrupted runs go on from their checkpoint: train-sync to the same bits, the actor-learner
//! system with its counters; a checkpoint write that fails keeps the previous checkpoint.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use colav_e2e::{
    DomainGuard, Proc, RunDir, actor, colav, eventually, learner, learner_summary, run_id,
};
use colav_train::checkpoint::{self, LEARNER_KIND};

/// A train-sync run of seconds that checkpoints after every episode.
const SYNC: &[&str] = &[
    "--setting",
    "iv",
    "--set",
    "env.episode_steps=40",
    "--set",
    "naf.hidden=[32, 32]",
    "--set",
    "naf.batch_size=16",
    "--set",
    "naf.warmup=50",
    "--set",
    "naf.replay_capacity=700",
    "--set",
    "run.eval_every=5",
    "--set",
    "run.eval_curve_episodes=2",
    "--set",
    "learner.checkpoint_seconds=0.000001",
    "--no-eval",
    "-q",
];

fn train_sync(dir: &Path, episodes: u32, extra: &[&str]) -> Proc {
    let ep = episodes.to_string();
    let mut args = vec!["train-sync", "--episodes", &ep];
    args.extend_from_slice(SYNC);
    args.extend_from_slice(extra);
    Proc::start(&args, &dir.with_extension("log"))
}

fn checkpoint_episode(dir: &Path) -> Option<u64> {
    let state: serde_json::Value =
        checkpoint::read_state(&dir.join(colav_run::CHECKPOINT), "train-sync").ok()?;
    state["episode"].as_u64()
}

#[test]
fn train_sync_killed_after_a_checkpoint_resumes_to_the_same_bits() {
    let root = RunDir::new("resume-sync");
    let (whole, cut) = (root.join("whole"), root.join("cut"));
    let mut p = train_sync(&whole, 40, &["--run", whole.to_str().unwrap()]);
    assert_eq!(p.wait_for(Duration::from_secs(120)).map(|r| r.0), Some(0), "uninterrupted run");

    let mut p = train_sync(&cut, 40, &["--run", cut.to_str().unwrap()]);
    assert!(
        eventually(Duration::from_secs(60), || checkpoint_episode(&cut).is_some_and(|e| e >= 8)),
        "no checkpoint"
    );
    p.kill();
    let at = checkpoint_episode(&cut).expect("the checkpoint survives the kill");
    assert!(at < 40, "the run had finished before the kill ({at})");
    let mut p = Proc::start(
        &["train-sync", "--resume", cut.to_str().unwrap(), "--no-eval", "-q"],
        &root.join("resumed.log"),
    );
    assert_eq!(p.wait_for(Duration::from_secs(120)).map(|r| r.0), Some(0), "resumed run");
    for f in ["model.safetensors", "replay.safetensors"] {
        let (a, b) = (std::fs::read(whole.join(f)).unwrap(), std::fs::read(cut.join(f)).unwrap());
        assert!(a == b, "{f} differs after resuming at episode {at}");
    }
    // The rows written after the checkpoint were cut: every episode appears once, in order.
    let episodes: Vec<u64> = std::fs::read_to_string(cut.join("metrics.csv"))
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("episode,"))
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect();
    assert_eq!(episodes, (0..40).collect::<Vec<_>>());
    let curve = |d: &Path| -> Vec<String> {
        let text = std::fs::read_to_string(d.join("eval_curve.csv")).unwrap();
        // Without the wall-clock column.
        text.lines()
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(i, _)| *i != 3)
                    .map(|(_, f)| f)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    assert_eq!(curve(&whole), curve(&cut));

    // Resuming is only for what it was made for.
    let out = Command::new(colav())
        .args(["train-sync", "--resume", cut.to_str().unwrap(), "--no-eval"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--episodes"), "a finished run");
    let out = Command::new(colav())
        .args(["train-sync", "--resume", cut.to_str().unwrap(), "--set", "naf.gamma=0.9"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("own configuration"));
}

/// The episode rows of `metrics.csv` as (actor, episode).
fn episode_rows(dir: &Path) -> Vec<(u64, u64)> {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("episode,"))
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[2].parse().unwrap(), f[3].parse().unwrap())
        })
        .collect()
}

/// (updates, replay size) of the learner rows of `metrics.csv`.
fn learner_rows(dir: &Path) -> Vec<(u64, u64)> {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("learner,"))
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[11].parse().unwrap(), f[15].parse().unwrap())
        })
        .collect()
}

#[test]
fn a_resumed_actor_learner_run_goes_on_with_its_counters() {
    let id = run_id("resume");
    let _guard = DomainGuard(id.clone());
    let dir = RunDir::new("resume-al");
    // Updates at the pace of the default network, one per transition after a warm-up of 3000.
    let warm = [
        "--set",
        "naf.warmup=3000",
        "--set",
        "naf.hidden=[256, 256]",
        "--set",
        "learner.replay_ratio=64",
        "--set",
        "learner.checkpoint_seconds=0.3",
    ];
    let mut l = learner(&id, &dir, 2, 100, &warm);
    let actors: Vec<Proc> = (0..2).map(|a| actor(&id, &dir, (a, 0), None, &warm)).collect();
    let ck = dir.join(colav_run::CHECKPOINT);
    let at = |min: u64| {
        checkpoint::read_state::<serde_json::Value>(&ck, LEARNER_KIND).ok().is_some_and(|s| {
            s["episodes"].as_u64().unwrap() >= min && s["sgd"]["updates"].as_u64().unwrap() > 0
        })
    };
    assert!(eventually(Duration::from_secs(60), || at(55)), "no checkpoint with updates");
    l.interrupt();
    assert_eq!(l.wait_for(Duration::from_secs(20)).map(|r| r.0), Some(130));
    drop(actors);
    let before = learner_summary(&dir);
    let (ep0, up0, ins0) = (
        before["episodes"].as_u64().unwrap(),
        before["updates"].as_u64().unwrap(),
        before["inserted"].as_u64().unwrap(),
    );
    assert!(ep0 < 100, "it finished before the interruption");
    let rows_before = learner_rows(&dir).len();

    let id2 = run_id("resumed");
    let _guard2 = DomainGuard(id2.clone());
    let mut l = learner(&id2, &dir, 2, 100, &[&warm[..], &["--resume"]].concat());
    let ck_arg = ck.to_str().unwrap();
    let _actors: Vec<Proc> = (0..2)
        .map(|a| actor(&id2, &dir, (a, 0), None, &[&warm[..], &["--resume-from", ck_arg]].concat()))
        .collect();
    assert_eq!(l.wait_for(Duration::from_secs(90)).map(|r| r.0), Some(0), "resumed learner");
    let after = learner_summary(&dir);
    assert_eq!(after["episodes"], 100, "{after}");
    assert_eq!(after["resumed_at"].as_u64(), Some(ep0));
    assert!(after["updates"].as_u64().unwrap() > up0 && after["inserted"].as_u64().unwrap() > ins0);
    // The resumed actors run as new generations.
    let procs: Vec<&String> = after["delivery"].as_object().unwrap().keys().collect();
    assert!(procs.iter().all(|p| !p.ends_with(".0")), "{procs:?}");

    // Episodes are counted once: 100 rows, no (actor, episode) twice.
    let rows = episode_rows(&dir);
    assert_eq!(rows.len(), 100);
    let mut seen = std::collections::BTreeSet::new();
    assert!(rows.iter().all(|r| seen.insert(*r)), "an episode twice: {rows:?}");
    // No second warm-up: the resumed learner updates on before 3000 new transitions arrive.
    let (u1, r1) = learner_rows(&dir)[rows_before..]
        .iter()
        .copied()
        .find(|&(u, _)| u > up0)
        .expect("the resumed learner updated");
    assert!(r1 < ins0 + 3000, "updates resumed only after a new warm-up: {u1} at replay {r1}");
}

/// Whether this process may make a mount namespace with a tmpfs (root, as CI runs).
fn can_mount() -> bool {
    Command::new("unshare")
        .args(["-m", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Arguments as single-quoted shell words.
fn quoted(args: &[&str]) -> String {
    args.iter().map(|a| format!("'{a}'")).collect::<Vec<_>>().join(" ")
}

/// Runs `script` (which writes `root/status`, `root/stderr` and copies its run to `root/run`)
/// in a mount namespace, checks that the full disk ended it non-zero with the checkpoint named
/// and no temporary file left, and returns the copied run directory.
fn ends_on_a_full_disk(root: &Path, script: &str) -> std::path::PathBuf {
    let ok = Command::new("unshare").args(["-m", "sh", "-c", script]).status().unwrap();
    assert!(ok.success(), "the script ran");
    let status = std::fs::read_to_string(root.join("status")).unwrap();
    let err = std::fs::read_to_string(root.join("stderr")).unwrap();
    assert_ne!(status.trim(), "0", "the full disk went unnoticed: {err}");
    assert!(err.contains("checkpoint.safetensors") && err.contains("No space left"), "{err}");
    let run = root.join("run");
    assert!(!run.join("checkpoint.safetensors.tmp").exists(), "the temporary file stayed");
    run
}

#[test]
fn a_failed_checkpoint_write_keeps_the_last_good_one() {
    if !can_mount() {
        eprintln!("SKIPPED: needs a mount namespace with a tmpfs (run as root)");
        return;
    }
    let root = RunDir::new("full-disk");
    // A 1 MiB disk holds the run until its checkpoint outgrows half of it (old and new).
    let script = format!(
        "set -u; mount -t tmpfs -o size=1m tmpfs /mnt && \
         {bin} train-sync --episodes 100 {args} --run /mnt/run --set naf.replay_capacity=100000 \
         2> {out}/stderr; echo $? > {out}/status; cp -r /mnt/run {out}/run",
        bin = colav().display(),
        args = quoted(SYNC),
        out = root.display(),
    );
    let run = ends_on_a_full_disk(&root, &script);
    let done = checkpoint_episode(&run).expect("the last good checkpoint is there and reads");
    assert!((1..100).contains(&done), "{done}");
    let ck = checkpoint::load::<serde_json::Value>(&run.join(colav_run::CHECKPOINT), "train-sync")
        .expect("the last good checkpoint loads whole");
    assert!(!ck.replay.is_empty());
}

#[test]
fn a_learner_whose_checkpoint_does_not_fit_ends_non_zero_and_keeps_the_last_one() {
    if !can_mount() {
        eprintln!("SKIPPED: needs a mount namespace with a tmpfs (run as root)");
        return;
    }
    let root = RunDir::new("full-disk-learner");
    let id = run_id("fulldisk");
    let _guard = DomainGuard(id.clone());
    let fast = quoted(colav_e2e::FAST);
    // The learner's background writer fills a 1 MiB disk as the buffer grows; the actors stay
    // outside it (their shared memory is the host's /dev/shm, the namespace only adds /mnt).
    // They start 0.5 s after the learner, whose checkpoints of an empty buffer (every 0.05 s)
    // fit by then: started at once, they could fill the buffer past 1 MiB before the first.
    let script = format!(
        "set -u; mount -t tmpfs -o size=1m tmpfs /mnt && \
         {bin} learner --run-id {id} --run /mnt/run --actors 2 --episodes 100000 -q {fast} \
           --set learner.checkpoint_seconds=0.05 2> {out}/stderr & l=$!; sleep 0.5; \
         for a in 0 1; do {bin} actor --run-id {id} --actor-id $a {fast} > /dev/null 2>&1 & done; \
         wait $l; echo $? > {out}/status; cp -r /mnt/run {out}/run; wait",
        bin = colav().display(),
        out = root.display(),
    );
    let run = ends_on_a_full_disk(&root, &script);
    // The last checkpoint that fitted (an early one, perhaps before any transition) is whole.
    checkpoint::load::<serde_json::Value>(&run.join(colav_run::CHECKPOINT), LEARNER_KIND)
        .expect("the last good checkpoint loads whole");
}
