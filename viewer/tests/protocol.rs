//! The viewer's server through its WebSocket protocol and HTTP, with a Rust client: frames at
//! the control rate, steering within the speed bound, bad input refused without harm to the
//! other pages, only its own files served, recording, replay and following a run's weights.

mod common;

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use colav_baselines::Controller;
use colav_config::{Config, Setting};
use colav_viewer::Source;
use colav_viewer::live::Pilot;
use colav_viewer::protocol::Mode;
use common::{connect, next_of, pos, send, setting, start, state_once};
use futures_util::{SinkExt, StreamExt};
use serde_json::json;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_tungstenite::tungstenite::Message;

fn live(cfg: Config, record: Option<std::path::PathBuf>) -> Source {
    let pilots = vec![
        Pilot::Controller(Controller::PotentialField),
        Pilot::Controller(Controller::Straight),
    ];
    Source::Live { cfg, pilots, follow: None, episode: 3, mode: Mode::Setting, record }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn state_frames_come_one_step_at_a_time_no_faster_than_real_time() {
    let cfg = setting(Setting::IV);
    let dt = cfg.env.dt;
    let viewer = start(live(cfg, None), 1.0).await;
    let (mut ws, hello) = connect(viewer.addr).await;
    assert_eq!(hello["source"], "live");
    assert_eq!(hello["pilots"], json!(["apf", "straight"]));
    let first = next_of(&mut ws, "state").await;
    assert_eq!(first["episode"], 3);
    assert_eq!(first["capsules"].as_array().unwrap().len(), colav_env::robot::CAPSULES);
    let t0 = Instant::now();
    let mut step = first["step"].as_u64().unwrap();
    let frames = 20;
    for _ in 0..frames {
        let s = next_of(&mut ws, "state").await;
        let now = s["step"].as_u64().unwrap();
        assert_eq!(now, step + 1, "one control step per frame");
        step = now;
    }
    let elapsed = t0.elapsed().as_secs_f64();
    // The clock can fall behind on a loaded machine, never run ahead of real time.
    assert!(elapsed >= (frames - 1) as f64 * dt * 0.95, "{frames} frames in {elapsed} s");
    viewer.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn steering_moves_the_obstacle_that_way_within_its_speed() {
    let cfg = setting(Setting::IV);
    let (dt, speed) = (cfg.env.dt, cfg.obstacle.speed);
    let viewer = start(live(cfg, None), 1.0).await;
    let (mut ws, _) = connect(viewer.addr).await;
    send(&mut ws, json!({"cmd": "mode", "mode": "manual"})).await;
    send(&mut ws, json!({"cmd": "steer", "dir": [0.0, 1.0, 0.0]})).await;
    let mut last = state_once(&mut ws, 5, |s| s["mode"] == "manual").await;
    let start = pos(&last);
    for _ in 0..10 {
        let s = next_of(&mut ws, "state").await;
        let (a, b) = (pos(&last), pos(&s));
        assert!(dist(a, b) <= speed * dt + 1e-9, "moved {} in a step", dist(a, b));
        last = s;
    }
    let end = pos(&last);
    assert!(end[1] - start[1] > 5.0 * speed * dt, "y {} -> {}", start[1], end[1]);
    assert!((end[0] - start[0]).abs() < 1e-9 && (end[2] - start[2]).abs() < 1e-9);
    // A direction past the bound is refused; zero stops it.
    send(&mut ws, json!({"cmd": "steer", "dir": [3.0, 0.0, 0.0]})).await;
    let e = next_of(&mut ws, "error").await;
    assert!(e["message"].as_str().unwrap().contains("[-1, 1]"), "{e}");
    send(&mut ws, json!({"cmd": "steer", "dir": [0.0, 0.0, 0.0]})).await;
    let (mut a, mut b) =
        (pos(&next_of(&mut ws, "state").await), pos(&next_of(&mut ws, "state").await));
    for _ in 0..5 {
        if a == b {
            break;
        }
        (a, b) = (b, pos(&next_of(&mut ws, "state").await));
    }
    assert_eq!(a, b, "stopped");
    // Dragging: it heads for the point and stops there.
    let goal = [b[0], b[1] - 0.03, b[2] + 0.02];
    send(&mut ws, json!({"cmd": "goal", "pos": goal})).await;
    for _ in 0..6 {
        last = next_of(&mut ws, "state").await;
    }
    assert!(dist(pos(&last), goal) < 1e-9, "{:?} not at {goal:?}", pos(&last));
    viewer.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_gets_an_error_or_a_closed_socket_and_the_others_are_served() {
    let viewer = start(live(setting(Setting::V), None), 2.0).await;
    let (mut bystander, _) = connect(viewer.addr).await;
    let (mut ws, _) = connect(viewer.addr).await;
    for (bad, says) in [
        ("{not json", "not a command"),
        (r#"{"cmd":"teleport","pos":[0,0,0]}"#, "unknown variant"),
        (r#"{"cmd":"steer","dir":[1,0]}"#, "not a command"),
        (r#"{"cmd":"pilot","name":"skynet"}"#, "no pilot"),
        (r#"{"cmd":"speed","factor":0}"#, "speed"),
        (r#"{"cmd":"seek","frame":3}"#, "live view"),
    ] {
        ws.send(Message::Text(bad.into())).await.unwrap();
        let e = next_of(&mut ws, "error").await;
        assert!(e["message"].as_str().unwrap().contains(says), "{bad}: {e}");
    }
    ws.send(Message::Binary(vec![1, 2, 3].into())).await.unwrap();
    assert!(next_of(&mut ws, "error").await["message"].as_str().unwrap().contains("binary"));
    // Oversized: the server closes this socket.
    let huge = format!(r#"{{"cmd":"pilot","name":"{}"}}"#, "x".repeat(64 * 1024));
    let _ = ws.send(Message::Text(huge.into())).await;
    let closed = tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            match ws.next().await {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return,
                Some(Ok(_)) => {}
            }
        }
    })
    .await;
    assert!(closed.is_ok(), "the oversized frame's socket stayed open");
    // A client that vanishes without a close handshake.
    let (vanishing, _) = connect(viewer.addr).await;
    drop(vanishing.into_inner());
    // The bystander was served throughout and still is; a new page connects.
    let s = next_of(&mut bystander, "state").await;
    assert_eq!(s["type"], "state");
    let (mut late, _) = connect(viewer.addr).await;
    send(&mut late, json!({"cmd": "pause"})).await;
    state_once(&mut late, 5, |s| s["paused"] == true).await;
    viewer.stop().await.unwrap();
}

async fn http_status(addr: SocketAddr, path: &str) -> (u16, String) {
    raw(addr, path, &addr.to_string(), "").await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_viewers_own_files_are_served() {
    let viewer = start(live(setting(Setting::IV), None), 1.0).await;
    for (path, mime) in [
        ("/", "text/html"),
        ("/viewer.js", "text/javascript"),
        ("/vendor/three/three.module.js", "text/javascript"),
        ("/vendor/three/LICENSE", "text/plain"),
    ] {
        let (code, text) = http_status(viewer.addr, path).await;
        assert_eq!(code, 200, "{path}");
        assert!(text.to_lowercase().contains(&format!("content-type: {mime}")), "{path}");
    }
    for path in [
        "/../Cargo.toml",
        "/../../../../etc/passwd",
        "/%2e%2e/Cargo.toml",
        "/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd",
        "/vendor/..%2f..%2fCargo.toml",
        "/vendor/three/../../src/lib.rs",
        "/..%5c..%5cCargo.toml",
        "/src/lib.rs",
        "/web/viewer.js",
    ] {
        let (code, text) = http_status(viewer.addr, path).await;
        assert_eq!(code, 404, "{path}: {text}");
    }
    viewer.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recording_is_a_trace_that_replays_in_the_same_page() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("view.csv");
    let cfg = setting(Setting::IV);
    let viewer = start(live(cfg.clone(), Some(file.clone())), 5.0).await;
    let (mut ws, _) = connect(viewer.addr).await;
    let mut shown = Vec::new();
    while shown.len() < 30 {
        let s = next_of(&mut ws, "state").await;
        shown.push(s);
    }
    send(&mut ws, json!({"cmd": "pause"})).await;
    let last = state_once(&mut ws, 5, |s| s["paused"] == true).await;
    viewer.stop().await.unwrap();
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), colav_eval::trace::COLUMNS.join(","));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len() as u64, last["step"].as_u64().unwrap(), "a row per step taken");

    let replay = start(Source::Replay { cfg, trace: file.clone() }, 1.0).await;
    let (mut ws, hello) = connect(replay.addr).await;
    assert_eq!(
        (hello["source"].as_str(), hello["frames"].as_u64()),
        (Some("replay"), Some(rows.len() as u64))
    );
    send(&mut ws, json!({"cmd": "pause"})).await;
    let k = 11;
    send(&mut ws, json!({"cmd": "seek", "frame": k})).await;
    let s = loop {
        let s = next_of(&mut ws, "state").await;
        if s["frame"] == k {
            break s;
        }
    };
    // Row k is step k + 1 of the live view's episode, drawn from the same joint angles.
    let live = shown.iter().find(|l| l["step"] == k + 1).expect("the live view showed that step");
    assert_eq!(s["step"], k + 1);
    assert_eq!(s["q"], live["q"]);
    assert_eq!(s["capsules"], live["capsules"]);
    assert_eq!(s["obstacle"]["pos"], live["obstacle"]["pos"]);
    assert_eq!(s["clearance"], live["clearance"]);
    send(&mut ws, json!({"cmd": "seek", "frame": rows.len()})).await;
    assert!(next_of(&mut ws, "error").await["message"].as_str().unwrap().contains("past"));
    send(&mut ws, json!({"cmd": "new_target"})).await;
    assert!(next_of(&mut ws, "error").await["message"].as_str().unwrap().contains("replays"));
    replay.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_followed_run_flies_its_newest_weights() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = setting(Setting::IV);
    let pilots = vec![
        Pilot::Naf { name: "run".into(), policy: None, version: String::new() },
        Pilot::Controller(Controller::PotentialField),
    ];
    let follow = Some((0, dir.path().to_path_buf()));
    let source = Source::Live {
        cfg: cfg.clone(),
        pilots,
        follow,
        episode: 0,
        mode: Mode::Setting,
        record: None,
    };
    let viewer = start(source, 4.0).await;
    let (mut ws, _) = connect(viewer.addr).await;
    let s = next_of(&mut ws, "state").await;
    assert_eq!(s["pilot"]["version"], "waiting for weights");
    assert_eq!(
        s["action"],
        json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        "no weights: the arm holds still"
    );
    let agent = colav_agent::Learning::fresh(&cfg).agent;
    for updates in ["17", "42"] {
        let model = colav_agent::model_of(&agent, &cfg, &[("updates", updates.into())]);
        model.save(&dir.path().join("model.safetensors")).unwrap();
        let want = format!("{updates} updates");
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let s = next_of(&mut ws, "state").await;
            if s["pilot"]["version"] == want.as_str() {
                break;
            }
            assert!(Instant::now() < deadline, "still {} after 10 s", s["pilot"]["version"]);
        }
    }
    let s = next_of(&mut ws, "state").await;
    assert_ne!(s["action"], json!([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), "the followed weights act");
    viewer.stop().await.unwrap();
}

/// A raw request with the given Host and extra header lines: its status code and the whole
/// response.
async fn raw(addr: SocketAddr, path: &str, host: &str, extra: &str) -> (u16, String) {
    let mut tcp = tokio::net::TcpStream::connect(addr).await.unwrap();
    let req = format!("GET {path} HTTP/1.1\r\nHost: {host}\r\n{extra}Connection: close\r\n\r\n");
    tcp.write_all(req.as_bytes()).await.unwrap();
    // To the end, or (an upgraded WebSocket stays open) to the end of the headers.
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    while !out.windows(4).any(|w| w == b"\r\n\r\n") || !out.starts_with(b"HTTP/1.1 101") {
        let n = tokio::time::timeout(Duration::from_secs(5), tcp.read(&mut buf))
            .await
            .expect("an answer within 5 s")
            .unwrap();
        if n == 0 {
            break;
        }
        out.extend_from_slice(&buf[..n]);
    }
    let text = String::from_utf8_lossy(&out).into_owned();
    let code = text.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (code, text)
}

/// The status code of [`raw`].
async fn raw_status(addr: SocketAddr, path: &str, host: &str, extra: &str) -> u16 {
    raw(addr, path, host, extra).await.0
}

const UPGRADE: &str = "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_viewers_own_page_may_connect_and_a_foreign_host_is_refused() {
    let viewer = start(live(setting(Setting::IV), None), 1.0).await;
    let (addr, own) = (viewer.addr, viewer.addr.to_string());
    assert_eq!(viewer.url, format!("http://{addr}/"), "no token on loopback");
    let origin = |o: &str| format!("{UPGRADE}Origin: {o}\r\n");
    assert_eq!(raw_status(addr, "/ws", &own, &origin(&format!("http://{own}"))).await, 101);
    assert_eq!(raw_status(addr, "/ws", &own, UPGRADE).await, 101, "a client with no Origin");
    assert_eq!(raw_status(addr, "/ws", &own, &origin("http://evil.example.com")).await, 403);
    assert_eq!(raw_status(addr, "/ws", &own, &origin("null")).await, 403);
    let rebound = format!("rebind.evil.com:{}", addr.port());
    assert_eq!(raw_status(addr, "/ws", &rebound, &origin(&format!("http://{rebound}"))).await, 403);
    assert_eq!(raw_status(addr, "/", &rebound, "").await, 403);
    assert_eq!(raw_status(addr, "/", &own, "").await, 200);
    assert_eq!(raw_status(addr, "/", &format!("localhost:{}", addr.port()), "").await, 200);
    // The refused never reached the clock: a page's first state frame still comes.
    let (mut ws, _) = connect(addr).await;
    next_of(&mut ws, "state").await;
    viewer.stop().await.unwrap();
}

/// Resident memory of this process, bytes.
fn rss() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap();
    statm.split(' ').nth(1).unwrap().parse::<u64>().unwrap() * 4096
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pages_are_capped_and_a_thousand_visits_leave_memory_where_it_was() {
    let viewer = start(live(setting(Setting::IV), None), 20.0).await;
    let visit = |n: usize| async move {
        for _ in 0..n {
            let (mut ws, _) = connect(viewer.addr).await;
            ws.close(None).await.unwrap();
        }
    };
    visit(100).await;
    let before = rss();
    visit(1000).await;
    let grown = rss().saturating_sub(before);
    assert!(grown < 8 << 20, "1000 visits grew the resident set by {} MB", grown >> 20);
    let mut pages = Vec::new();
    for _ in 0..colav_viewer::guard::MAX_PAGES {
        pages.push(connect(viewer.addr).await.0);
    }
    let over = tokio_tungstenite::connect_async(format!("ws://{}/ws", viewer.addr)).await;
    assert!(format!("{:?}", over.unwrap_err()).contains("503"), "the page beyond the cap");
    viewer.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_commands_neither_floods_the_other_pages_nor_is_obeyed() {
    let cfg = setting(Setting::IV);
    let dt = cfg.env.dt;
    let viewer = start(live(cfg, None), 1.0).await;
    let (mut flood, _) = connect(viewer.addr).await;
    let (mut watcher, _) = connect(viewer.addr).await;
    let watch = Duration::from_millis(1500);
    let watching = tokio::spawn(async move {
        let (start, mut frames) = (Instant::now(), 0usize);
        while let Some(left) = watch.checked_sub(start.elapsed()) {
            match tokio::time::timeout(left, watcher.next()).await {
                Ok(Some(Ok(Message::Text(_)))) => frames += 1,
                Ok(Some(Ok(_))) => {}
                _ => break,
            }
        }
        frames
    });
    let (mut dropped, start) = (0, Instant::now());
    for _ in 0..3000 {
        flood.send(Message::Text(r#"{"cmd":"steer","dir":[1,0,0]}"#.into())).await.unwrap();
    }
    while start.elapsed() < watch {
        match tokio::time::timeout(Duration::from_millis(50), flood.next()).await {
            Ok(Some(Ok(Message::Text(t)))) if t.contains("too many commands") => dropped += 1,
            _ => {}
        }
    }
    let frames = watching.await.unwrap();
    let seconds = watch.as_secs_f64();
    assert!(dropped > 2000, "commands beyond the page's budget were dropped: {dropped}");
    // A frame per step and at most one per 20 ms for the commands that went through (every
    // one of them brought its own frame before, hundreds here).
    let most = seconds / dt + seconds / 0.02 + 5.0;
    assert!((frames as f64) < most, "{frames} frames in {seconds:.1} s (at most {most:.0})");
    viewer.stop().await.unwrap();
}

/// A person steering the obstacle through the page's commands at the arm's nearest point, at a
/// person's speed, for several episodes, while a network (untrained: it moves the arm about)
/// flies it behind the safety layer: the obstacle touches the arm only at rest.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn steered_at_the_arm_at_a_persons_speed_the_obstacle_touches_it_only_at_rest() {
    use rand::SeedableRng;
    let mut cfg = setting(Setting::IV);
    cfg.obstacle.speed = colav_config::PERSON_SPEED;
    cfg.env.episode_steps = 80;
    let layout = colav_naf::Layout::new(colav_env::OBS_DIM, colav_env::ACT_DIM, &cfg.naf.hidden);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(4);
    let policy = colav_naf::Policy::new(layout.clone(), layout.init::<f32>(&mut rng));
    let pilot =
        Pilot::Naf { name: "net".into(), policy: Some(Box::new(policy)), version: "0".into() };
    let source = Source::Live {
        cfg,
        pilots: vec![pilot],
        follow: None,
        episode: 0,
        mode: Mode::Manual,
        record: None,
    };
    let viewer = start(source, 4.0).await;
    let (mut ws, _) = connect(viewer.addr).await;
    let (mut episodes, mut contacts, mut braked, mut moving) =
        (std::collections::HashSet::new(), 0, 0, 0);
    for _ in 0..300 {
        let s = next_of(&mut ws, "state").await;
        episodes.insert(s["episode"].as_u64().unwrap());
        let speed = s["arm_speed"].as_f64().unwrap();
        moving += usize::from(!colav_env::at_rest(speed));
        braked += usize::from(s["changed_by"] == "brake");
        let clearance = s["clearance"].as_f64().unwrap_or(f64::INFINITY);
        if clearance <= colav_env::CONTACT_TOLERANCE {
            contacts += 1;
            assert!(colav_env::at_rest(speed), "contact at {speed} rad/s: {s}");
        }
        let arm = &s["closest"]["arm"];
        let at: [f64; 3] = std::array::from_fn(|i| arm[i].as_f64().unwrap());
        send(&mut ws, json!({"cmd": "goal", "pos": at})).await;
    }
    assert!(episodes.len() >= 3, "episodes {episodes:?}");
    assert!(
        contacts > 0 && braked > 0 && moving > 0,
        "{contacts} contacts, {braked} braked, {moving} moving"
    );
    viewer.stop().await.unwrap();
}
