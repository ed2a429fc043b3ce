//! Remote actors over Zenoh, across two network namespaces joined by a veth pair: the learner
//! on one side, actors on the other, each with its own /dev/shm (`colav_e2e::Hosts`).

use std::path::Path;
use std::time::{Duration, Instant};

use colav_e2e::{
    Hosts, Proc, RunDir, actor_args, actor_log, colav, learner_args, learner_summary, run_id,
};

const PORT: u16 = 7447;

/// A TLS endpoint: runs that listen beyond loopback do so over TLS.
fn endpoint(ip: &str, port: u16) -> String {
    format!("tls/{ip}:{port}")
}

/// The run's credentials file in `dir` for `side` ("learner" or "actor-K"), with its TLS files
/// beside it: made for actors 0 to `actors - 1` on first use by scripts/remote-credentials.sh,
/// as launch.sh makes them, the learner's certificate naming its address and the relay's (the
/// actors' side) that the slow-link test reaches it by.
fn creds(dir: &Path, side: &str, actors: u32) -> String {
    let access = dir.join("remote");
    if !access.exists() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let ok = std::process::Command::new(root.join("scripts/remote-credentials.sh"))
            .arg(&access)
            .args(["--actors", &actors.to_string(), Hosts::LEARNER_IP, Hosts::ACTORS_IP])
            .status()
            .expect("scripts/remote-credentials.sh runs")
            .success();
        assert!(ok, "scripts/remote-credentials.sh made the run's credentials");
    }
    access.join(side).join("credentials").to_str().unwrap().to_string()
}

/// Actor `id`'s credentials file, made with the learner's.
fn actor_creds(dir: &Path, id: u32) -> String {
    let path = creds(dir, &format!("actor-{id}"), 0);
    assert!(Path::new(&path).exists(), "the learner's credentials were made first");
    path
}

/// The learner of run `id` in the learner's namespace, listening on `port` with the run's
/// credentials.
fn remote_learner(
    h: &Hosts,
    id: &str,
    dir: &Path,
    actors: u32,
    episodes: u32,
    port: u16,
    extra: &[&str],
) -> Proc {
    let listen = endpoint(Hosts::LEARNER_IP, port);
    let secret = format!("transport.credentials={}", creds(dir, "learner", actors));
    let mut more = vec!["--listen", &listen, "--set", &secret];
    more.extend_from_slice(extra);
    let args = learner_args(id, dir, actors, episodes, &more);
    Proc::spawn(h.command(&h.learner, &colav(), &args), &dir.join("learner.log"))
}

/// Actor `actor_id` of run `id` in the actors' namespace, connecting to `to` with the run's
/// credentials.
fn remote_actor(h: &Hosts, id: &str, dir: &Path, actor_id: u32, to: &str, extra: &[&str]) -> Proc {
    let secret = actor_creds(dir, actor_id);
    let mut more = vec!["--connect", to, "--credentials", &secret];
    more.extend_from_slice(extra);
    let args = actor_args(id, (actor_id, 0), None, &more);
    Proc::spawn(h.command(&h.actors, &colav(), &args), &actor_log(dir, (actor_id, 0)))
}

fn report(out: &str) -> serde_json::Value {
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("actor report `{out}`: {e}"))
}

fn log(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_default()
}

/// Waits for the actors and the learner; asserts that each actor's every transition is in the
/// replay buffer once, and returns the learner's summary.
fn all_delivered(
    dir: &Path,
    actors: &mut [Proc],
    learner: &mut Proc,
    episodes: u64,
) -> serde_json::Value {
    let mut sent = Vec::new();
    for (i, a) in actors.iter_mut().enumerate() {
        let (code, out) = a
            .wait_for(Duration::from_secs(120))
            .unwrap_or_else(|| panic!("actor {i} ends: {}", log(dir, &format!("actor-{i}-0.log"))));
        assert_eq!(code, 0, "actor {i}: {}", log(dir, &format!("actor-{i}-0.log")));
        sent.push(report(&out)["transitions"].as_u64().unwrap());
    }
    let (code, _) = learner.wait_for(Duration::from_secs(60)).expect("the learner ends");
    assert_eq!(code, 0, "learner: {}", log(dir, "learner.log"));
    let s = learner_summary(dir);
    for (i, n) in sent.iter().enumerate() {
        let d = &s["delivery"][format!("{i}.0")];
        assert_eq!(d["transitions"].as_u64(), Some(*n), "actor {i}: all it sent arrived, once");
        assert_eq!((d["duplicates"].as_u64(), d["gaps"].as_u64()), (Some(0), Some(0)), "actor {i}");
        assert_eq!(d["goodbye"], true, "actor {i} said goodbye");
        assert!(*n > 0, "actor {i} sent transitions");
    }
    assert_eq!(s["inserted"].as_u64(), Some(sent.iter().sum()), "nothing else was inserted");
    assert_eq!(s["episodes"].as_u64(), Some(episodes));
    s
}

/// Steps that cost 2 ms, so that the run outlasts the outage.
const SLOW: &[&str] = &["--set", "env.step_cost_ms=2"];

/// Longer than Zenoh's default lease of 10 s, which ended such sessions (remote/src/lib.rs).
const OUTAGE: Duration = Duration::from_secs(12);

#[test]
fn remote_actors_deliver_every_transition_once_through_a_twelve_second_outage() {
    let Some(h) = Hosts::new("outage") else { return };
    let dir = RunDir::new("remote-outage");
    let id = run_id("outage");
    let mut l = remote_learner(&h, &id, &dir, 2, 100, PORT, SLOW);
    let to = endpoint(Hosts::LEARNER_IP, PORT);
    let mut actors: Vec<Proc> = (0..2).map(|i| remote_actor(&h, &id, &dir, i, &to, SLOW)).collect();
    // Mid-run: both actors are sending by then.
    let started = colav_e2e::eventually(Duration::from_secs(30), || {
        log(&dir, "learner.log").matches("a remote actor joined").count() == 2
    });
    assert!(started, "both actors joined: {}", log(&dir, "learner.log"));
    std::thread::sleep(Duration::from_millis(1500));
    h.link(false);
    std::thread::sleep(OUTAGE);
    h.link(true);
    let s = all_delivered(&dir, &mut actors, &mut l, 100);
    assert_eq!(s["stop"], "episodes_done");
    // The outage fell mid-run: inserts stopped for seconds, then went on.
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let col = column(&metrics, "inserts_per_s");
    let rates: Vec<f64> = metrics
        .lines()
        .filter(|l| l.starts_with("learner,"))
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    let first = rates.iter().position(|&r| r > 0.0).expect("inserts");
    let last = rates.iter().rposition(|&r| r > 0.0).unwrap();
    let longest_stall =
        rates[first..=last].split(|&r| r > 0.0).map(|run| run.len()).max().unwrap_or(0);
    assert!(longest_stall >= 15, "a stall of >= 3 s between inserts: {rates:?}");
}

#[test]
fn remote_actors_over_a_slow_link_complete_and_report_their_policy_lag() {
    let Some(h) = Hosts::new("delay") else { return };
    let dir = RunDir::new("remote-delay");
    let id = run_id("delay");
    let mut l = remote_learner(&h, &id, &dir, 1, 30, PORT, &[]);
    // 50 ms each way, by a relay in the actors' namespace.
    let relay_at = format!("{}:{}", Hosts::ACTORS_IP, PORT + 1);
    let upstream = format!("{}:{PORT}", Hosts::LEARNER_IP);
    let relay_args = [relay_at.clone(), upstream, "50".to_string()];
    let relay_bin = Path::new(env!("CARGO_BIN_EXE_delay-relay"));
    let _relay = Proc::spawn(h.command(&h.actors, relay_bin, &relay_args), &dir.join("relay.log"));
    let to = format!("tls/{relay_at}");
    let t = Instant::now();
    // No configuration of its own: it acts as the learner's says (FAST's small network, which
    // the defaults would not fit).
    let secret = actor_creds(&dir, 0);
    let args: Vec<String> =
        ["actor", "--run-id", &id, "--actor-id", "0", "--connect", &to, "--credentials", &secret]
            .map(String::from)
            .into();
    let a = Proc::spawn(h.command(&h.actors, &colav(), &args), &actor_log(&dir, (0, 0)));
    let mut actors = vec![a];
    let s = all_delivered(&dir, &mut actors, &mut l, 30);
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header = metrics.lines().find(|l| l.starts_with("learner,") || l.starts_with("kind,"));
    let lags: Vec<f64> = metrics
        .lines()
        .filter(|l| l.starts_with("learner,"))
        .filter_map(|l| {
            l.split(',').nth(column(&metrics, "policy_lag")).and_then(|v| v.parse().ok())
        })
        .collect();
    assert!(!lags.is_empty(), "learner rows with a policy lag: {header:?}");
    let mean = lags.iter().sum::<f64>() / lags.len() as f64;
    eprintln!(
        "50 ms each way: {} transitions in {:.1} s, policy lag {mean:.1} versions (mean of {} rows)",
        s["inserted"],
        t.elapsed().as_secs_f64(),
        lags.len()
    );
    assert!(mean.is_finite() && mean >= 0.0);
}

/// The index of column `name` in metrics.csv.
fn column(metrics: &str, name: &str) -> usize {
    let header = metrics.lines().next().expect("a header");
    header.split(',').position(|c| c == name).unwrap_or_else(|| panic!("no column {name}"))
}

#[test]
fn a_remote_actor_exits_within_two_seconds_of_the_learner_dying() {
    let Some(h) = Hosts::new("death") else { return };
    let dir = RunDir::new("remote-death");
    let id = run_id("death");
    let mut l = remote_learner(&h, &id, &dir, 1, 100_000, PORT, &[]);
    let to = endpoint(Hosts::LEARNER_IP, PORT);
    let mut a = remote_actor(&h, &id, &dir, 0, &to, &[]);
    let acting = colav_e2e::eventually(Duration::from_secs(30), || {
        log(&dir, "actor-0-0.log").contains("first weights received")
    });
    assert!(acting, "the actor acts: {}", log(&dir, "actor-0-0.log"));
    std::thread::sleep(Duration::from_millis(500));
    l.kill();
    let t = Instant::now();
    let (code, _) = a.wait_for(Duration::from_secs(10)).expect("the actor exits by itself");
    let took = t.elapsed();
    eprintln!("the remote actor left {took:?} after the learner was killed");
    assert_eq!(code, 3, "it exits saying the learner is gone: {}", log(&dir, "actor-0-0.log"));
    assert!(took < Duration::from_secs(2), "it took {took:?}");
}

#[test]
fn two_remote_runs_side_by_side_exchange_nothing() {
    let Some(h) = Hosts::new("apart") else { return };
    let (da, db) = (RunDir::new("remote-apart-a"), RunDir::new("remote-apart-b"));
    let (ia, ib) = (run_id("apart-a"), run_id("apart-b"));
    // Run a lasts some seconds (2 ms steps), so that its router is up while the stray looks.
    let mut la = remote_learner(&h, &ia, &da, 1, 60, PORT, SLOW);
    let mut lb = remote_learner(&h, &ib, &db, 1, 20, PORT + 2, &[]);
    // Run b's actor connects to run a's router: the run ids keep them apart even there.
    let to_a = endpoint(Hosts::LEARNER_IP, PORT);
    let mut aa = vec![remote_actor(&h, &ia, &da, 0, &to_a, SLOW)];
    let joined = colav_e2e::eventually(Duration::from_secs(30), || {
        log(&da, "learner.log").contains("a remote actor joined")
    });
    assert!(joined, "run a's actor joined: {}", log(&da, "learner.log"));
    let mut stray = remote_actor(&h, &ib, &db, 0, &to_a, &[]);
    // Run a's own id, without its credentials or TLS (plain TCP to its TLS port): no session
    // opens, nothing is read.
    let plain = format!("tcp/{}:{PORT}", Hosts::LEARNER_IP);
    let bare: Vec<String> =
        ["actor", "--run-id", &ia, "--actor-id", "0", "--connect", &plain, "--generation", "9"]
            .map(String::from)
            .into();
    let mut stranger = Proc::spawn(h.command(&h.actors, &colav(), &bare), &da.join("stranger.log"));
    let sa = all_delivered(&da, &mut aa, &mut la, 60);
    assert_eq!(sa["delivery"].as_object().unwrap().len(), 1, "run a heard only its own actor");
    // It waits 30 s for a learner of its run to answer, as a local actor waits for its own.
    let (code, out) = stray.wait_for(Duration::from_secs(60)).expect("the stray actor leaves");
    let said = log(&db, "actor-0-0.log");
    assert_eq!(code, 3, "it found no learner of its run: {said}");
    assert!(said.contains("no learner"), "{said}");
    assert!(out.trim().is_empty(), "it sent nothing: {out}");
    let (code, out) = stranger.wait_for(Duration::from_secs(60)).expect("the stranger leaves");
    assert_eq!(code, 3, "no session without the credentials: {}", log(&da, "stranger.log"));
    assert!(out.trim().is_empty(), "the stranger got nothing: {out}");
    lb.kill();
    let b_log = log(&db, "learner.log");
    assert!(!b_log.contains("a remote actor joined"), "run b heard nobody: {b_log}");
}

#[test]
fn a_remote_actor_started_again_takes_a_new_generation_from_the_learner() {
    let Some(h) = Hosts::new("again") else { return };
    let dir = RunDir::new("remote-again");
    let id = run_id("again");
    let mut l = remote_learner(&h, &id, &dir, 1, 12, PORT, &[]);
    let to = endpoint(Hosts::LEARNER_IP, PORT);
    // The same command twice, as a user restarting it would type it: --generation left out.
    let secret = actor_creds(&dir, 0);
    let start = |log: &str| {
        let args: Vec<String> = [
            "actor",
            "--run-id",
            &id,
            "--actor-id",
            "0",
            "--connect",
            &to,
            "--max-episodes",
            "4",
            "--credentials",
            &secret,
        ]
        .map(String::from)
        .into();
        Proc::spawn(h.command(&h.actors, &colav(), &args), &dir.join(log))
    };
    let mut first = start("first.log");
    let (code, _) = first.wait_for(Duration::from_secs(60)).expect("the first actor ends");
    assert_eq!(code, 0, "{}", log(&dir, "first.log"));
    // The learner's record of its actors is renewed with its metrics rows (every 0.2 s here).
    std::thread::sleep(Duration::from_millis(600));
    let mut second = start("second.log");
    let (code, _) = second.wait_for(Duration::from_secs(60)).expect("the second actor ends");
    assert_eq!(code, 0, "{}", log(&dir, "second.log"));
    std::thread::sleep(Duration::from_millis(600));
    let mut third = start("third.log");
    let (code, _) = third.wait_for(Duration::from_secs(60)).expect("the third actor ends");
    let (lcode, _) = l.wait_for(Duration::from_secs(60)).expect("the learner ends");
    assert_eq!((code, lcode), (0, 0), "{}", log(&dir, "learner.log"));
    let s = learner_summary(&dir);
    let delivery = s["delivery"].as_object().unwrap();
    let keys: Vec<&String> = delivery.keys().collect();
    assert_eq!(keys, ["0.0", "0.1", "0.2"], "each start a generation of its own");
    for (k, d) in delivery {
        assert_eq!((d["duplicates"].as_u64(), d["gaps"].as_u64()), (Some(0), Some(0)), "{k}");
    }
}

#[test]
fn launch_sh_with_remote_actors_from_another_host_runs_to_the_end() {
    let Some(h) = Hosts::new("launch") else { return };
    let dir = RunDir::new("remote-launch");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf();
    let run = dir.join("run");
    let listen = endpoint(Hosts::LEARNER_IP, PORT);
    let args: Vec<String> = ["--actors", "1", "--listen", &listen, "--remote-actors", "1"]
        .into_iter()
        .chain(["--episodes", "40", "--no-eval", "--run", run.to_str().unwrap()])
        .chain(colav_e2e::FAST.iter().copied())
        .chain(SLOW.iter().copied())
        .map(String::from)
        .collect();
    let mut cmd = h.command(&h.learner, &root.join("launch.sh"), &args);
    cmd.env("COLAV_BIN", colav());
    let mut launch = Proc::spawn(cmd, &dir.join("launch.log"));
    // launch.sh prints the command for the other hosts; run it there as a user would.
    let out = launch.child.stdout.take().unwrap();
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(out));
    let line = lines
        .find_map(|l| {
            l.ok()
                .and_then(|l| l.split_once("scripts/remote-actors.sh").map(|(_, r)| r.to_string()))
        })
        .expect("launch.sh prints the remote actors' command");
    let logs = dir.join("remote-logs");
    let remote_args: Vec<String> = line
        .replace("THIS_HOST", Hosts::LEARNER_IP)
        .split_whitespace()
        .map(String::from)
        .chain(["--logs".to_string(), logs.to_str().unwrap().to_string()])
        .collect();
    let mut cmd = h.command(&h.actors, &root.join("scripts/remote-actors.sh"), &remote_args);
    cmd.env("COLAV_BIN", colav()).current_dir(&*dir);
    let mut remote = Proc::spawn(cmd, &dir.join("remote-actors.log"));
    let (code, _) = remote.wait_for(Duration::from_secs(120)).expect("remote-actors.sh ends");
    assert_eq!(code, 0, "{}", log(&dir, "remote-actors.log"));
    let (code, _) = launch.wait_for(Duration::from_secs(60)).expect("launch.sh ends");
    assert_eq!(code, 0, "{}", log(&dir, "launch.log"));
    let s = learner_summary(&run);
    assert_eq!(s["episodes"], 40);
    for key in ["0.0", "1.0"] {
        let d = &s["delivery"][key];
        assert!(d["transitions"].as_u64().unwrap() > 0, "{key} delivered: {s}");
        assert_eq!((d["duplicates"].as_u64(), d["gaps"].as_u64()), (Some(0), Some(0)), "{key}");
        assert_eq!(d["goodbye"], true, "{key}");
    }
}

/// NaN weights and undecodable control, put where only the learner should (a loopback
/// learner needs no credentials, so nothing stops the forger): the real remote actor refuses
/// them, keeps acting on the learner's weights, and delivers everything once.
#[test]
fn a_remote_actor_sent_nan_weights_and_garbage_control_goes_on_and_delivers_all() {
    use zenoh::Wait;
    let dir = RunDir::new("remote-distrust");
    let id = run_id("distrust");
    // A port the kernel had free just now.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let at = format!("tcp/127.0.0.1:{port}");
    let listen = ["--listen", at.as_str()];
    let mut l = colav_e2e::learner(&id, &dir, 1, 30, &[&listen[..], SLOW].concat());
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"client\"".to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("connect/endpoints", format!("[\"{at}\"]")),
        ("connect/timeout_ms", "30000".into()),
    ] {
        c.insert_json5(k, &v).unwrap();
    }
    let forger = zenoh::open(c).wait().unwrap();
    let weights = forger.declare_subscriber(format!("colav/{id}/weights")).wait().unwrap();
    let connect = ["--connect", at.as_str()];
    let mut a = colav_e2e::actor(&id, &dir, (0, 0), None, &[&connect[..], SLOW].concat());
    let (mut nan, mut forged) = (Vec::new(), 0);
    let ended = loop {
        if let Some(done) = a.wait_for(Duration::from_millis(20)) {
            break done;
        }
        // The learner's newest broadcast, as NaN and a version ahead: the right shape.
        while let Ok(Some(s)) = weights.try_recv() {
            let bytes = s.payload().to_bytes();
            let n = (bytes.len() - 32) / 4;
            let mut params = vec![0f32; n];
            if let Ok(mut h) = colav_remote::wire::decode_weights(&bytes, &mut params) {
                h.version += 1_000_000;
                nan = colav_remote::wire::encode_weights(&h, &vec![f32::NAN; n]);
            }
        }
        if !nan.is_empty() {
            forger.put(format!("colav/{id}/weights"), nan.clone()).wait().unwrap();
            forger.put(format!("colav/{id}/control"), vec![7u8; 15]).wait().unwrap();
            forged += 1;
        }
    };
    let (code, out) = ended;
    let said = log(&dir, "actor-0-0.log");
    assert_eq!(code, 0, "the actor ran to the end: {said}");
    assert!(forged > 20, "forged {forged} times");
    assert!(said.contains("refused"), "it said what it refused: {said}");
    let (lcode, _) = l.wait_for(Duration::from_secs(60)).expect("the learner ends");
    assert_eq!(lcode, 0, "learner: {}", log(&dir, "learner.log"));
    let s = learner_summary(&dir);
    let d = &s["delivery"]["0.0"];
    assert_eq!(d["transitions"], report(&out)["transitions"], "all it sent arrived");
    assert_eq!((d["duplicates"].as_u64(), d["gaps"].as_u64()), (Some(0), Some(0)));
    assert_eq!(s["rejected"]["non_finite"], 0, "it never acted on NaN weights");
    assert_eq!(s["episodes"], 30);
}
