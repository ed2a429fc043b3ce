//! The `colav` binary as a user runs it.

use std::process::Command;

fn colav(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_colav")).args(args).output().expect("colav runs")
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("colav-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn config_prints_toml_that_loads_back_unchanged() {
    let out = colav(&[
        "config",
        "--set",
        "naf.gamma=0.95",
        "--setting",
        "ii",
        "--set",
        "naf.hidden=[64,64]",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("gamma = 0.95") && text.contains("setting = \"ii\""), "{text}");
    let dir = tmp("config");
    let file = dir.join("c.toml");
    std::fs::write(&file, &text).unwrap();
    let again = colav(&["config", "--config", file.to_str().unwrap()]);
    assert!(again.status.success());
    assert_eq!(String::from_utf8(again.stdout).unwrap(), text);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_values_fail_with_the_field_named() {
    let out = colav(&["config", "--set", "naf.gamma=2"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("naf.gamma") && err.contains("[0, 1]"), "{err}");
    let out = colav(&["baseline", "--set", "env.dt=-1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("env.dt"));
    let out = colav(&["baseline", "--setting", "vii"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("vii"));
    // A residual task's actions are corrections: a controller run alone in it would be added
    // to its own command.
    let out = colav(&["baseline", "--set", "env.residual=apf", "--episodes", "1"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("env.residual = apf") && err.contains("none"), "{err}");
    let dir = tmp("render-residual");
    let gif = dir.join("e.gif");
    let out = colav(&[
        "render",
        "--controller",
        "apf",
        "--set",
        "env.residual=apf",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("colav render") && err.contains("env.residual = apf"), "{err}");
    assert!(!gif.exists() && !gif.with_extension("csv").exists());
    std::fs::remove_dir_all(dir).unwrap();
    let out = colav(&["train-sync", "--until-solved", "--set", "run.eval_every=0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("run.until_solved") && err.contains("eval_every"), "{err}");
}

#[test]
fn baseline_json_and_trace() {
    let dir = tmp("baseline");
    let trace = dir.join("t.csv");
    let out = colav(&[
        "baseline",
        "--controller",
        "apf",
        "--setting",
        "iii",
        "--episodes",
        "3",
        "--seed",
        "5",
        "--json",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["episodes"], 3);
    for key in ["collision_rate", "reach_rate", "time_on_target", "mean_final_distance"] {
        let x = v[key].as_f64().unwrap_or_else(|| panic!("{key} missing"));
        assert!(x >= 0.0, "{key} = {x}");
    }
    assert!(v["min_clearance"]["median"].is_number());
    let csv = std::fs::read_to_string(&trace).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("episode,step,q1,")
            && header.ends_with("reward,collided,c1,c2,c3,c4,c5,c6,changed_by,arm_speed,sp_margin"),
        "{header}"
    );
    assert_eq!(lines.count(), 3 * 360);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn baseline_acts_with_the_configured_gains() {
    let run = |gains: &[&str]| {
        let mut args = vec!["baseline", "--controller", "apf", "--setting", "v"];
        args.extend(["--episodes", "2", "--seed", "5", "--json"]);
        args.extend(gains);
        let out = colav(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["min_clearance"].to_string()
    };
    let default = run(&[]);
    assert_eq!(default, run(&["--set", "controllers.apf_eta=0.0005"]));
    let tuned =
        run(&["--set", "controllers.apf_eta=0.002", "--set", "controllers.apf_influence=0.3"]);
    assert_ne!(default, tuned);
    let out = colav(&["baseline", "--set", "controllers.apf_influence=0.005"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("controllers.apf_min_clearance") && err.contains("below"), "{err}");
}

/// `colav eval` of a tiny model trained for two short episodes, with the given weights.
fn eval_json(model: &std::path::Path, weights: &str) -> String {
    let out = colav(&[
        "eval",
        "--model",
        model.to_str().unwrap(),
        "--weights",
        weights,
        "--episodes",
        "2",
        "--json",
        "--per-episode",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["policy"] = serde_json::Value::Null;
    v.to_string()
}

#[test]
fn eval_acts_with_the_averaged_weights_unless_told_otherwise() {
    let dir = tmp("weights");
    let train = |name: &str, rate: &str| {
        let run = dir.join(name);
        let out = colav(&[
            "train-sync",
            "--episodes",
            "2",
            "--run",
            run.to_str().unwrap(),
            "--no-eval",
            "-q",
            "--set",
            "env.episode_steps=80",
            "--set",
            "naf.hidden=[16, 16]",
            "--set",
            "naf.warmup=64",
            "--set",
            &format!("naf.average_rate={rate}"),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        run.join("model.safetensors")
    };
    let slow = train("slow", "0.01");
    let default = eval_json(&slow, "average");
    assert_eq!(default, eval_json(&slow, "average"), "evaluation is deterministic");
    assert_ne!(default, eval_json(&slow, "online"), "the average is not the online weights");
    let out = colav(&["eval", "--model", slow.to_str().unwrap(), "--weights", "best"]);
    assert!(!out.status.success());
    // Rate 1: the average is the online weights, so both evaluate alike.
    let same = train("same", "1");
    assert_eq!(eval_json(&same, "average"), eval_json(&same, "online"));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_absurd_network_is_refused_before_anything_is_made() {
    let dir = tmp("absurd");
    let run = dir.join("run");
    let id = format!("absurd-{}", std::process::id());
    for cmd in [
        vec!["learner", "--run-id", &id, "--run", run.to_str().unwrap()],
        vec!["train-sync", "--run", run.to_str().unwrap()],
        vec!["actor", "--run-id", &id, "--actor-id", "0"],
    ] {
        let mut args = cmd.clone();
        args.extend_from_slice(&["--set", "naf.hidden=[100000000, 64]"]);
        let out = colav(&args);
        assert!(!out.status.success(), "{cmd:?} accepted it");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("naf.hidden") && err.contains("4096"), "{cmd:?}: {err}");
        assert!(!run.exists(), "{cmd:?} made the run directory");
        assert!(colav_shm_types::domain_files(&id).is_empty(), "{cmd:?} made shared memory");
    }
    let out = colav(&[
        "learner",
        "--run-id",
        &id,
        "--run",
        run.to_str().unwrap(),
        "--max-seconds",
        "inf",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--max-seconds"));
    assert!(!run.exists(), "the learner checked --max-seconds after making its directory");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn errors_name_the_file_and_say_the_os_error_once() {
    let dir = tmp("oserr");
    let trace = dir.join("missing").join("t.csv");
    let out = colav(&["baseline", "--episodes", "1", "--trace", trace.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(trace.to_str().unwrap()), "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_controller_s_demonstrations_become_a_replay_file_that_training_takes() {
    let dir = tmp("demos");
    let file = dir.join("apf.safetensors");
    let short = ["--setting", "iv", "--set", "env.episode_steps=30"];
    let mut args = vec!["baseline", "--controller", "apf", "--episodes", "3", "--json"];
    args.extend_from_slice(&short);
    args.extend_from_slice(&["--export-replay", file.to_str().unwrap()]);
    let out = colav(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Not the evaluation episodes: those judge what is learnt from the demonstrations.
    let eval_seed = colav_config::Config::default().run.eval_seed;
    assert_ne!(report["seed"].as_u64(), Some(eval_seed));
    let (img, meta) = colav_agent::replay::file::read(&file).unwrap();
    assert_eq!(img.len(), 90);
    assert!(img.act.iter().all(|a| (-1.0..=1.0).contains(a)), "actions as the arm applies them");
    assert_eq!(meta["env"], "comau");
    assert!(meta["state"].starts_with("comau-2"), "{}", meta["state"]);
    assert!(meta["source"].contains("apf"));
    // The same returns as the report: rewards stored scaled by reward.scale.
    let scale = colav_config::Config::default().reward.scale;
    let stored: f64 = img.reward.iter().map(|&r| r as f64).sum::<f64>() / scale;
    let reported = report["mean_return"].as_f64().unwrap() * 3.0;
    assert!((stored - reported).abs() < 1e-3 * reported.abs(), "{stored} vs {reported}");

    let run = dir.join("run");
    let mut args = vec!["train-sync", "--episodes", "1", "--no-eval", "-q"];
    args.extend_from_slice(&short);
    args.extend_from_slice(&["--set", "naf.hidden=[16]", "--set", "naf.warmup=80"]);
    args.extend_from_slice(&[
        "--init-replay",
        file.to_str().unwrap(),
        "--run",
        run.to_str().unwrap(),
    ]);
    let out = colav(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("train.json")).unwrap()).unwrap();
    assert_eq!(summary["updates"], 30, "90 demonstrations fill the warm-up of 80");
    std::fs::remove_dir_all(dir).unwrap();
}

/// Width and height from a PNG's header.
fn png_size(path: &std::path::Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    let be = |i: usize| u32::from_be_bytes(b[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn training_draws_its_plots_and_colav_plot_compares_runs() {
    let dir = tmp("plots");
    let short =
        ["--episodes", "4", "--set", "env.episode_steps=30", "--set", "naf.hidden=[16]", "-q"];
    let runs: Vec<std::path::PathBuf> = (0..2).map(|s| dir.join(format!("a-s{s}"))).collect();
    for (s, run) in runs.iter().enumerate() {
        let seed = s.to_string();
        let mut args =
            vec!["train-sync", "--no-eval", "--seed", &seed, "--run", run.to_str().unwrap()];
        args.extend_from_slice(&short);
        args.extend_from_slice(&[
            "--set",
            "run.eval_every=2",
            "--set",
            "run.eval_curve_episodes=2",
        ]);
        let out = colav(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        for f in ["training.png", "eval_curve.png"] {
            assert_eq!(png_size(&run.join(f)), (1200, 900), "{f}");
        }
    }
    let out_dir = dir.join("out");
    let out = colav(&[
        "plot",
        runs[0].to_str().unwrap(),
        runs[1].to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let listed = String::from_utf8_lossy(&out.stdout);
    assert!(listed.lines().any(|l| l.ends_with("compare.png")), "{listed}");
    assert_eq!(png_size(&out_dir.join("compare.png")), (1200, 900));
    let out = colav(&["plot", dir.join("nothing").to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("metrics.csv"));
    std::fs::remove_dir_all(dir).unwrap();
}

/// Frames and size of a GIF.
fn gif_frames(path: &std::path::Path) -> (usize, (u16, u16)) {
    let mut d = gif::DecodeOptions::new().read_info(std::fs::File::open(path).unwrap()).unwrap();
    let size = (d.width(), d.height());
    let mut n = 0;
    while d.read_next_frame().unwrap().is_some() {
        n += 1;
    }
    (n, size)
}

#[test]
fn render_draws_an_episode_of_a_controller_a_model_or_a_trace() {
    let dir = tmp("render");
    let p = |f: &str| dir.join(f).to_str().unwrap().to_string();
    let short = ["--set", "env.episode_steps=20", "--setting", "iv"];
    let apf_gif = p("apf.gif");
    let mut args = vec!["render", "--controller", "apf", "--episode", "4", "--every", "5"];
    args.extend_from_slice(&["--out", &apf_gif]);
    args.extend_from_slice(&short);
    let out = colav(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(gif_frames(&dir.join("apf.gif")), (5, (1000, 580)), "steps 0, 5, 10, 15 and 19");
    // The trace written beside it is episode 4 of colav baseline's evaluation set.
    let base = p("base.csv");
    let mut args = vec!["baseline", "--controller", "apf", "--episodes", "5", "--trace", &base];
    args.extend_from_slice(&short);
    assert!(colav(&args).status.success());
    let ep4: Vec<String> = std::fs::read_to_string(&base)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("4,"))
        .map(String::from)
        .collect();
    let mine: Vec<String> = std::fs::read_to_string(dir.join("apf.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(String::from)
        .collect();
    assert_eq!(mine, ep4);
    // That trace renders again (the title names the file, so the bytes differ).
    let out = colav(&[
        "render",
        "--trace",
        &p("apf.csv"),
        "--every",
        "5",
        "--out",
        &p("again.gif"),
        "--setting",
        "iv",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(gif_frames(&dir.join("again.gif")), (5, (1000, 580)));
    // A model's episode.
    let run = p("run");
    let out = colav(&[
        "train-sync",
        "--no-eval",
        "--episodes",
        "2",
        "-q",
        "--run",
        &run,
        "--set",
        "env.episode_steps=20",
        "--set",
        "naf.hidden=[16]",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let model = format!("{run}/model.safetensors");
    let out = colav(&["render", "--model", &model, "--every", "10", "--out", &p("naf.gif")]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(gif_frames(&dir.join("naf.gif")).0, 3);
    // Errors name what is wrong.
    let out = colav(&["render", "--out", &p("x.gif")]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--trace") && err.contains("--controller"), "{err}");
    let out = colav(&["render", "--trace", &p("apf.csv"), "--episode", "9", "--out", &p("x.gif")]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("no episode 9") && err.contains("apf.csv"),
        "{err}"
    );
    assert!(!dir.join("x.gif").exists() && !dir.join("x.gif.tmp").exists());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn view_refuses_what_it_cannot_serve_and_says_why() {
    let err = |args: &[&str]| {
        let out = colav(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8(out.stderr).unwrap()
    };
    assert!(err(&["view", "--speed", "0"]).contains("--speed must be in (0, 20]"));
    let missing = tmp("view").join("no-such-trace.csv");
    let e = err(&["view", "--trace", missing.to_str().unwrap()]);
    assert!(e.contains("cannot read") && e.contains("no-such-trace.csv"), "{e}");
    assert!(err(&["view", "--run", missing.to_str().unwrap()]).contains("no such run directory"));
    assert!(
        err(&["view", "--model", "m.safetensors", "--controller", "apf"])
            .contains("cannot be used with")
    );
    assert!(
        err(&["view", "--mode", "chaos"])
            .contains("expected one of setting, manual, pursue-nearest")
    );
    // A port already taken.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    assert!(
        err(&["view", "--port", &port]).contains(&format!("cannot listen on 127.0.0.1:{port}"))
    );
}
