//! Nothing is written before everything is checked, and nothing outlives its supervisor:
//! launch.sh and the learner refuse bad transfer files, run ids and resumes before they
//! create or touch a file, and a launch.sh killed outright takes its learner and actors with
//! it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use colav_e2e::{DomainGuard, FAST, RunDir, colav, eventually, processes_with};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn launch(args: &[&str]) -> Output {
    Command::new(root().join("launch.sh"))
        .args(args)
        .env("COLAV_BIN", colav())
        .output()
        .expect("launch.sh runs")
}

/// Every file under `dir` with its bytes (and the directories, empty).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                out.insert(p.clone(), Vec::new());
                todo.push(p);
            } else {
                out.insert(p.clone(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A finished four-episode run with a small network (FAST) in `run`, not evaluated.
fn short_run(run: &Path) {
    let mut args = vec!["--actors", "1", "--episodes", "4", "--no-eval", "--run"];
    args.push(run.to_str().unwrap());
    args.extend_from_slice(FAST);
    let o = launch(&args);
    assert!(o.status.success(), "a short run: {}", stderr(&o));
}

#[test]
fn bad_transfer_files_and_run_ids_are_refused_before_anything_is_made() {
    let dir = RunDir::new("validate-fresh");
    let png = dir.join("picture.png");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\n not a model").unwrap();
    let truncated = dir.join("truncated.safetensors");
    std::fs::write(&truncated, [8u8, 0, 0, 0, 0, 0, 0, 0, b'{']).unwrap();
    // A real model and replay file of a short run with a small network (FAST): another
    // layout than the defaults', and its replay's header with one byte flipped.
    let source = dir.join("source");
    short_run(&source);
    let (model, replay) = (source.join("model.safetensors"), source.join("replay.safetensors"));
    let flipped = dir.join("flipped.safetensors");
    let mut bytes = std::fs::read(&replay).unwrap();
    let at = bytes.iter().position(|&b| b == b'{').unwrap() + 1;
    bytes[at] ^= 0x55;
    std::fs::write(&flipped, bytes).unwrap();
    let before = snapshot(&dir);
    let run = dir.join("run");
    let run = run.to_str().unwrap();
    let path = |p: &Path| p.to_str().unwrap().to_string();
    let (model, replay, png, truncated, flipped) =
        (path(&model), path(&replay), path(&png), path(&truncated), path(&flipped));
    let cases: [(Vec<&str>, &str); 9] = [
        (vec!["--init-replay", "/nonexistent-colav/replay.safetensors"], "replay.safetensors"),
        (vec!["--init-model", "/nonexistent-colav/model.safetensors"], "model.safetensors"),
        (vec!["--init-model", &png], "picture.png"),
        (vec!["--init-model", &truncated], "truncated.safetensors"),
        (vec!["--init-model", &model], "model.safetensors"),
        (vec!["--init-replay", &truncated], "truncated.safetensors"),
        (vec!["--init-replay", &flipped], "flipped.safetensors"),
        // The replay's rewards were computed with the source run's constants.
        (vec!["--init-replay", &replay, "--set", "reward.c1=500"], "reward.c1"),
        (vec!["--init-replay", &replay, "--init-model", &model], "model.safetensors"),
    ];
    for (extra, named) in cases {
        let mut args = vec!["--actors", "1", "--episodes", "4", "--run", run];
        args.extend_from_slice(&extra);
        let o = launch(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(named), "{extra:?} names the file: {}", stderr(&o));
        assert_eq!(snapshot(&dir), before, "{extra:?} left the directory as it was");
    }
    // The learner alone, as the issue found it: a run id that is no name writes nothing.
    let o = Command::new(colav())
        .args(["learner", "--run-id", "../../etc", "--run", run])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("run id"), "{}", stderr(&o));
    assert_eq!(snapshot(&dir), before, "the learner made nothing");
}

#[test]
fn a_resume_that_cannot_go_on_leaves_the_run_byte_identical() {
    let dir = RunDir::new("validate-resume");
    let run = dir.join("run");
    short_run(&run);
    let before = snapshot(&run);
    for episodes in ["4", "2"] {
        let o = launch(&["--resume", run.to_str().unwrap(), "--episodes", episodes]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("--episodes"), "says how to go on: {}", stderr(&o));
        assert_eq!(snapshot(&run), before, "--episodes {episodes}: the run is untouched");
    }
    // And a fresh run into it is refused the same way.
    let mut again = vec!["--actors", "1", "--run", run.to_str().unwrap()];
    again.extend_from_slice(FAST);
    let o = launch(&again);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("already holds a run"), "{}", stderr(&o));
    assert_eq!(snapshot(&run), before);
}

#[test]
fn a_flag_without_its_value_is_named() {
    for args in [&["--actors"][..], &["--actors", "1", "--set"], &["--run"]] {
        let o = launch(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let flag = args.last().unwrap();
        assert!(stderr(&o).contains(&format!("{flag} needs a value")), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn the_learner_and_actors_end_with_a_killed_launch_sh() {
    let dir = RunDir::new("validate-kill");
    let run = dir.join("run");
    let out = dir.join("launch.out");
    let mut args = vec!["--actors", "2", "--episodes", "100000", "--no-eval", "--run"];
    args.push(run.to_str().unwrap());
    args.extend_from_slice(FAST);
    let mut launch = Command::new(root().join("launch.sh"))
        .args(&args)
        .env("COLAV_BIN", colav())
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(dir.join("launch.log")).unwrap())
        .spawn()
        .unwrap();
    let mut id = String::new();
    assert!(eventually(Duration::from_secs(60), || {
        let text = std::fs::read_to_string(&out).unwrap_or_default();
        id = text.lines().next().and_then(|l| l.split_whitespace().nth(1)).unwrap_or("").into();
        !id.is_empty() && processes_with(&id).len() >= 3
    }));
    let _guard = DomainGuard(id.clone());
    launch.kill().unwrap();
    launch.wait().unwrap();
    let t = Instant::now();
    let gone = eventually(Duration::from_secs(15), || processes_with(&id).is_empty());
    let left = processes_with(&id);
    for pid in &left {
        let _ = Command::new("kill").args(["-KILL", &pid.to_string()]).status();
    }
    assert!(gone, "still running {:?} after {:?}", left, t.elapsed());
}
