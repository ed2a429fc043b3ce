//! Stopping a run and surviving a slow learner, with real processes: SIGTERM to launch.sh, a
//! learner that ignores it, a learner that fails early, a learner stopped for 5 s (SIGSTOP)
//! and continued.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use colav_e2e::{
    DomainGuard, FAST, Proc, RunDir, actor, colav, eventually, learner, learner_summary,
    processes_with, run_id,
};

fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill").args([sig, &pid.to_string()]).status().unwrap().success();
    assert!(ok, "kill {sig} {pid}");
}

fn episodes_recorded(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .map(|m| m.lines().filter(|l| l.starts_with("episode,")).count())
        .unwrap_or(0)
}

fn launch(dir: &Path, extra: &[&str]) -> std::process::Child {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut args =
        vec!["--actors", "2", "--episodes", "100000", "--no-eval", "--run", dir.to_str().unwrap()];
    args.extend_from_slice(FAST);
    args.extend_from_slice(extra);
    Command::new(root.join("launch.sh"))
        .args(&args)
        .env("COLAV_BIN", colav())
        .stdout(std::fs::File::create(dir.with_extension("launch.out")).unwrap())
        .stderr(std::fs::File::create(dir.with_extension("launch.log")).unwrap())
        .spawn()
        .expect("launch.sh starts")
}

/// The run id launch.sh printed ("run <id> in <dir> ...").
fn launched_run_id(run: &Path) -> String {
    let out = run.with_extension("launch.out");
    let mut id = None;
    let found = eventually(Duration::from_secs(60), || {
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        id = text.lines().next().and_then(|l| l.split_whitespace().nth(1)).map(String::from);
        id.is_some()
    });
    assert!(found, "launch.sh printed no run id");
    id.unwrap()
}

#[test]
fn sigterm_to_launch_sh_stops_everything_within_a_second() {
    let dir = RunDir::new("launch-stop");
    let run = dir.join("run");
    let mut launch = launch(&run, &[]);
    let id = launched_run_id(&run);
    let _guard = DomainGuard(id.clone());
    assert!(eventually(Duration::from_secs(60), || episodes_recorded(&run) >= 4), "training runs");
    assert!(processes_with(&id).len() >= 3, "learner and two actors: {:?}", processes_with(&id));
    signal(launch.id(), "-TERM");
    let t = Instant::now();
    let status = loop {
        if let Some(s) = launch.try_wait().unwrap() {
            break s;
        }
        assert!(t.elapsed() < Duration::from_secs(10), "launch.sh did not stop");
        std::thread::sleep(Duration::from_millis(5));
    };
    let took = t.elapsed();
    assert_eq!(status.code(), Some(130));
    assert!(processes_with(&id).is_empty(), "still running: {:?}", processes_with(&id));
    assert!(took < Duration::from_secs(1), "took {took:?}");
    let s = learner_summary(&run);
    assert_eq!(s["stop"], "interrupted");
    for key in ["0.0", "1.0"] {
        assert_eq!(s["delivery"][key]["goodbye"], true, "actor {key} said goodbye");
    }
    colav_naf::model::Model::load(&run.join("model.safetensors")).expect("the model is saved");
    assert!(!run.join("eval.json").exists(), "an interrupted run is not evaluated");
    assert!(
        colav_shm_types::domain_files(&id).is_empty(),
        "left: {:?}",
        colav_shm_types::domain_files(&id)
    );
}

/// A learner that ignores SIGTERM (hung, or spinning on a value the checks let by): launch.sh,
/// stopped, ends it with SIGKILL after its grace period and leaves nothing running.
#[test]
fn a_learner_that_ignores_sigterm_is_killed_after_the_grace_period() {
    let dir = RunDir::new("launch-deaf");
    let run = dir.join("run");
    // The real binary for every command but the learner's run, which ignores SIGTERM (an
    // ignored signal stays ignored across exec) and records its pid.
    let pid_file = dir.join("learner.pid");
    let fake = dir.join("colav");
    let script = format!(
        "#!/bin/sh\nif [ \"$1\" = learner ] && ! printf '%s\\n' \"$@\" | grep -qx -- --check; then\n  trap '' TERM\n  echo $$ > {}\n  exec sleep 300\nfi\nexec {} \"$@\"\n",
        pid_file.display(),
        colav().display()
    );
    std::fs::write(&fake, script).unwrap();
    Command::new("chmod").arg("755").arg(&fake).status().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut launch = Command::new(root.join("launch.sh"))
        .args(["--actors", "1", "--no-eval", "--run", run.to_str().unwrap()])
        .args(FAST)
        .env("COLAV_BIN", &fake)
        .stdout(std::fs::File::create(dir.join("launch.out")).unwrap())
        .stderr(std::fs::File::create(dir.join("launch.log")).unwrap())
        .spawn()
        .unwrap();
    let started = eventually(Duration::from_secs(60), || pid_file.exists());
    assert!(started, "the learner started: {:?}", std::fs::read_to_string(dir.join("launch.log")));
    std::thread::sleep(Duration::from_millis(300));
    let pid: u32 = std::fs::read_to_string(&pid_file).unwrap().trim().parse().unwrap();
    let alive = |pid: u32| Path::new(&format!("/proc/{pid}")).exists() && !zombie(pid);
    assert!(alive(pid));
    signal(launch.id(), "-TERM");
    let t = Instant::now();
    let status = loop {
        if let Some(s) = launch.try_wait().unwrap() {
            break s;
        }
        assert!(t.elapsed() < Duration::from_secs(30), "launch.sh did not stop");
        std::thread::sleep(Duration::from_millis(20));
    };
    eprintln!("launch.sh ended {:?} after SIGTERM", t.elapsed());
    assert_eq!(status.code(), Some(130));
    let gone = eventually(Duration::from_secs(2), || !alive(pid));
    if !gone {
        signal(pid, "-KILL");
    }
    assert!(gone, "the learner that ignored SIGTERM was left running");
}

/// Whether process `pid` has ended and waits for its parent to reap it.
fn zombie(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .is_ok_and(|s| s.rsplit(')').next().is_some_and(|r| r.trim_start().starts_with('Z')))
}

#[test]
fn a_learner_that_fails_early_leaves_no_iceoryx2_file_at_any_depth() {
    let dir = RunDir::new("launch-fail");
    let run = dir.join("run");
    // metrics.csv a link into a folder that does not exist: launch.sh sees no run there, the
    // learner fails creating the file, after the actors have started.
    std::fs::create_dir_all(&run).unwrap();
    std::os::unix::fs::symlink("/nonexistent-colav-test/metrics.csv", run.join("metrics.csv"))
        .unwrap();
    let mut launch = launch(&run, &[]);
    let id = launched_run_id(&run);
    let _guard = DomainGuard(id.clone());
    let t = Instant::now();
    let status = loop {
        if let Some(s) = launch.try_wait().unwrap() {
            break s;
        }
        assert!(t.elapsed() < Duration::from_secs(30), "launch.sh did not end");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_ne!(status.code(), Some(0), "a failed learner fails the run");
    let log = std::fs::read_to_string(run.with_extension("launch.log")).unwrap();
    assert!(log.contains("metrics.csv"), "the error names the file: {log}");
    assert!(processes_with(&id).is_empty(), "still running: {:?}", processes_with(&id));
    assert!(
        colav_shm_types::domain_files(&id).is_empty(),
        "left: {:?}",
        colav_shm_types::domain_files(&id)
    );
}

#[test]
fn a_learner_stopped_for_five_seconds_is_waited_for_and_nothing_is_lost() {
    let dir = RunDir::new("stall");
    let id = run_id("stall");
    let _guard = DomainGuard(id.clone());
    // Four updates per transition: the run lasts seconds, long enough to be stalled mid-way.
    let ratio = ["--set", "learner.replay_ratio=256"];
    let mut l = learner(&id, &dir, 2, 200, &ratio);
    let mut actors: Vec<Proc> = (0..2).map(|i| actor(&id, &dir, (i, 0), None, &ratio)).collect();
    assert!(eventually(Duration::from_secs(60), || episodes_recorded(&dir) >= 4), "training runs");
    signal(l.child.id(), "-STOP");
    std::thread::sleep(Duration::from_secs(5));
    for a in actors.iter_mut() {
        assert!(
            a.child.try_wait().unwrap().is_none(),
            "an actor left a learner that was only slow"
        );
    }
    signal(l.child.id(), "-CONT");
    let reports: Vec<serde_json::Value> = actors
        .iter_mut()
        .map(|a| {
            let (code, out) = a.wait_for(Duration::from_secs(120)).expect("the actor ends");
            assert_eq!(code, 0, "told to stop at the end");
            serde_json::from_str(out.trim()).unwrap()
        })
        .collect();
    let (code, _) = l.wait_for(Duration::from_secs(60)).expect("the learner ends");
    assert_eq!(code, 0);
    let s = learner_summary(&dir);
    assert_eq!(s["stop"], "episodes_done");
    assert!(episodes_recorded(&dir) == 200, "the run completed after the stall");
    for (i, r) in reports.iter().enumerate() {
        let d = &s["delivery"][format!("{i}.0")];
        assert_eq!(d["transitions"], r["transitions"], "actor {i}: every transition exactly once");
        assert_eq!((d["duplicates"].as_u64(), d["gaps"].as_u64()), (Some(0), Some(0)));
    }
    let actor_logs = std::fs::read_to_string(dir.join("actor-0-0.log")).unwrap();
    assert!(actor_logs.contains("alive but silent"), "the wait is logged: {actor_logs}");
}

#[test]
fn a_learner_left_without_actors_ends_the_run_non_zero() {
    let dir = RunDir::new("no-actors");
    let id = run_id("noactors");
    let _guard = DomainGuard(id.clone());
    let mut l = learner(&id, &dir, 2, 650, &["--set", "learner.no_actor_seconds=1"]);
    let (code, _) = l.wait_for(Duration::from_secs(30)).expect("the learner gives up");
    assert_ne!(code, 0, "a run that no actor serves must not look finished");
    assert_eq!(learner_summary(&dir)["stop"], "no_actors");
    let log = std::fs::read_to_string(dir.join("learner.log")).unwrap();
    assert!(log.contains("no actor process"), "{log}");
}

#[test]
fn launch_sh_refuses_a_directory_that_holds_a_run_and_changes_nothing() {
    let dir = RunDir::new("launch-exists");
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    for (f, text) in [
        ("config.toml", "[naf]\ngamma = 0.5\n"),
        ("metrics.csv", "kind\n"),
        ("model.safetensors", "x"),
    ] {
        std::fs::write(run.join(f), text).unwrap();
    }
    let before: Vec<(String, Vec<u8>)> = ["config.toml", "metrics.csv", "model.safetensors"]
        .iter()
        .map(|f| (f.to_string(), std::fs::read(run.join(f)).unwrap()))
        .collect();
    let status = launch(&run, &[]).wait().unwrap();
    assert_eq!(status.code(), Some(2));
    let log = std::fs::read_to_string(run.with_extension("launch.log")).unwrap();
    assert!(log.contains("already holds a run"), "{log}");
    for (f, bytes) in before {
        assert_eq!(std::fs::read(run.join(&f)).unwrap(), bytes, "{f} changed");
    }
    assert_eq!(std::fs::read_dir(&run).unwrap().count(), 3, "nothing was added");
}

#[test]
fn an_actor_given_sigterm_says_goodbye_and_exits_130() {
    let dir = RunDir::new("actor-term");
    let id = run_id("actorterm");
    let _guard = DomainGuard(id.clone());
    let mut l = learner(&id, &dir, 2, 650, &[]);
    let mut a = actor(&id, &dir, (0, 0), None, &[]);
    assert!(eventually(Duration::from_secs(60), || episodes_recorded(&dir) >= 3), "training runs");
    signal(a.child.id(), "-TERM");
    let (code, out) = a.wait_for(Duration::from_secs(2)).expect("the actor leaves at once");
    assert_eq!(code, 130);
    let report: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(report["reason"], "Signal");
    l.interrupt();
    l.wait_for(Duration::from_secs(30)).expect("the learner ends");
    let d = &learner_summary(&dir)["delivery"]["0.0"];
    assert_eq!(d["goodbye"], true, "the actor said goodbye");
    assert_eq!(d["transitions"], report["transitions"], "all it sent arrived");
}

#[test]
fn an_actor_waiting_for_a_learner_leaves_on_sigterm() {
    let dir = RunDir::new("actor-wait-term");
    let id = run_id("actorwait");
    let _guard = DomainGuard(id.clone());
    let mut a = actor(&id, &dir, (0, 0), None, &[]);
    std::thread::sleep(Duration::from_millis(500));
    signal(a.child.id(), "-TERM");
    let (code, _) = a.wait_for(Duration::from_secs(2)).expect("the actor leaves at once");
    assert_eq!(code, 130);
    // A node's global management segment outlives it by design; the run's one cleanup takes it.
    let ok = Command::new(colav()).args(["cleanup", "--run-id", &id]).status().unwrap().success();
    let left = colav_shm_types::domain_files(&id);
    assert!(ok && left.is_empty(), "left: {left:?}");
}

fn launch_sh(args: &[&str], log: &Path) -> std::process::Child {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    Command::new(root.join("launch.sh"))
        .args(args)
        .env("COLAV_BIN", colav())
        .stdout(std::fs::File::create(log.with_extension("out")).unwrap())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .expect("launch.sh starts")
}

#[test]
fn launch_sh_resumes_an_interrupted_run_to_its_episode_count() {
    let dir = RunDir::new("launch-resume");
    let run = dir.join("run");
    let mut first = launch(&run, &[]);
    let id = launched_run_id(&run);
    let _guard = DomainGuard(id.clone());
    assert!(eventually(Duration::from_secs(60), || episodes_recorded(&run) >= 6), "training runs");
    signal(first.id(), "-TERM");
    assert_eq!(first.wait().unwrap().code(), Some(130));
    let done = learner_summary(&run)["episodes"].as_u64().unwrap();
    let r = run.to_str().unwrap();

    // Only what a resumed run may change goes with --resume; a directory without a checkpoint
    // has nothing to resume.
    for (args, needle) in [
        (vec!["--resume", r, "--setting", "iv"], "own configuration"),
        (vec!["--resume", dir.to_str().unwrap()], "holds no checkpoint"),
    ] {
        let log = dir.join("refused.log");
        assert_eq!(launch_sh(&args, &log).wait().unwrap().code(), Some(2), "{args:?}");
        let text = std::fs::read_to_string(&log).unwrap();
        assert!(text.contains(needle), "{args:?}: {text}");
    }

    let target = (done + 8).to_string();
    let log = dir.join("resume.log");
    let status =
        launch_sh(&["--resume", r, "--episodes", &target, "--no-eval"], &log).wait().unwrap();
    assert_eq!(status.code(), Some(0), "{}", std::fs::read_to_string(&log).unwrap());
    let s = learner_summary(&run);
    assert_eq!(
        (s["stop"].as_str(), s["episodes"].as_u64()),
        (Some("episodes_done"), Some(done + 8))
    );
    assert_eq!(s["resumed_at"].as_u64(), Some(done));
    assert_eq!(episodes_recorded(&run), (done + 8) as usize, "every episode once");
    assert!(run.join("training.png").exists(), "launch.sh draws the run's plots at the end");
}

/// launch.sh into `run` with `extra`, waited for (two minutes at most) and asserted to exit 0;
/// its learner's summary.
fn launch_to_its_end(run: &Path, extra: &[&str]) -> serde_json::Value {
    let mut child = launch(run, extra);
    let id = launched_run_id(run);
    let _guard = DomainGuard(id);
    let ended = eventually(Duration::from_secs(120), || child.try_wait().unwrap().is_some());
    if !ended {
        child.kill().ok();
    }
    assert!(ended, "the run did not end");
    assert_eq!(child.wait().unwrap().code(), Some(0));
    learner_summary(run)
}

#[test]
fn launch_sh_until_solved_stops_at_the_first_check_that_passes() {
    // Without the obstacle and with a reach radius wider than the workspace, the first stop
    // check passes (the barely moving initial arm touches nothing), so the run ends there,
    // long before its 100,000 episodes.
    let dir = RunDir::new("launch-until-solved");
    let run = dir.join("run");
    let extra = [
        "--until-solved",
        "--set",
        "obstacle.enabled=false",
        "--set",
        "target.reach_radius=10",
        "--set",
        "run.eval_every=4",
        "--set",
        "run.stop_episodes=3",
    ];
    let s = launch_to_its_end(&run, &extra);
    assert_eq!(s["stop"].as_str(), Some("solved"), "{s}");
    let at = s["solved_at_episode"].as_u64().expect("the episode it was solved at");
    assert!((4..1000).contains(&at), "solved at episode {at}");
    assert!(s["solved_at_seconds"].as_f64().unwrap() > 0.0, "{s}");
    let out = std::fs::read_to_string(run.with_extension("launch.out")).unwrap();
    assert!(out.contains(&format!("solved on the stop episodes after episode {at}")), "{out}");
}

#[test]
fn launch_sh_until_solved_that_never_solves_keeps_the_best_checked_policy() {
    // A reach radius of a micrometre is never met: every stop check fails, and the run ends
    // after its episodes with the policy of its best check (the last, checked at the end, on a
    // tie of no reach at all) named in the model, learner.json and what launch.sh prints.
    let dir = RunDir::new("launch-never-solved");
    let run = dir.join("run");
    let extra = [
        "--episodes",
        "12",
        "--until-solved",
        "--set",
        "target.reach_radius=1e-6",
        "--set",
        "run.eval_every=4",
        "--set",
        "run.stop_episodes=2",
    ];
    let s = launch_to_its_end(&run, &extra);
    assert_eq!(s["stop"].as_str(), Some("episodes_done"), "{s}");
    let best = &s["best_stop_check"];
    assert_eq!(best["reach_rate"].as_f64(), Some(0.0), "{s}");
    let at = best["episode"].as_u64().expect("the best check's episode");
    assert_eq!(at, s["episodes"].as_u64().unwrap(), "a tie goes to the last check: {s}");
    let model = colav_naf::model::Model::load(&run.join("model.safetensors")).unwrap();
    assert_eq!(model.extra["policy_from_episode"], at.to_string());
    let out = std::fs::read_to_string(run.with_extension("launch.out")).unwrap();
    assert!(out.contains(&format!("the best the stop checks saw, after episode {at}")), "{out}");
}

/// A run that listens for a remote actor (which never comes), stopped and resumed: the resumed
/// launch.sh starts its one local actor, not one for the remote actor's id as well, and the
/// learner listens again.
#[test]
fn a_resumed_listening_run_starts_only_its_local_actors() {
    let dir = RunDir::new("launch-resume-listen");
    let run = dir.join("run");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut args = vec!["--actors", "1", "--listen", &listen, "--remote-actors", "1"];
    args.extend_from_slice(&["--episodes", "100000", "--no-eval", "--run", run.to_str().unwrap()]);
    args.extend_from_slice(FAST);
    let start = |args: &[&str], out: &str| {
        Command::new(root.join("launch.sh"))
            .args(args)
            .env("COLAV_BIN", colav())
            .stdout(std::fs::File::create(dir.join(out)).unwrap())
            .stderr(std::fs::File::create(dir.join(format!("{out}.log"))).unwrap())
            .spawn()
            .expect("launch.sh starts")
    };
    // Stops a launch.sh once its learner and `local` actors run and it has trained a little.
    let train_then_stop = |mut launch: std::process::Child, out: &str, local: usize| {
        let mut id = None;
        let printed = eventually(Duration::from_secs(120), || {
            let text = std::fs::read_to_string(dir.join(out)).unwrap_or_default();
            id = text
                .lines()
                .find(|l| l.starts_with("run "))
                .and_then(|l| l.split_whitespace().nth(1))
                .map(String::from);
            id.is_some()
        });
        assert!(printed, "launch.sh printed no run id: {}", dir.join(out).display());
        let id = id.unwrap();
        let _guard = DomainGuard(id.clone());
        let before = episodes_recorded(&run);
        assert!(eventually(Duration::from_secs(120), || episodes_recorded(&run) >= before + 4));
        let actors = processes_with(&format!("actor\0--die-with-parent\0{}\0", launch.id()));
        assert_eq!(actors.len(), local, "local actors: {actors:?}");
        signal(launch.id(), "-TERM");
        let status = launch.wait().unwrap();
        assert_eq!(status.code(), Some(130), "stopped");
    };
    train_then_stop(start(&args, "first.out"), "first.out", 1);
    assert!(run.join("remote/actor-1").is_dir() && run.join(colav_run::CHECKPOINT).exists());

    train_then_stop(start(&["--resume", run.to_str().unwrap()], "resumed.out"), "resumed.out", 1);
    let said = std::fs::read_to_string(dir.join("resumed.out")).unwrap();
    assert!(said.contains("(1 actors)"), "{said}");
    let cfg = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(cfg.contains("count = 2"), "the remote actor's id stays the run's: {cfg}");
}
