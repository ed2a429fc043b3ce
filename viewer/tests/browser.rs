//! The page in a real headless browser (Debian's chromium, driven over the DevTools protocol):
//! it loads without console errors, its 3D canvas is not blank, and a key press moves the
//! obstacle, as the server's own state shows. With COLAV_VIEWER_SCREENSHOT=FILE.png it also
//! keeps its screenshot (the README's picture is made so).

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine;
use colav_baselines::Controller;
use colav_config::Setting;
use colav_viewer::Source;
use colav_viewer::live::Pilot;
use colav_viewer::protocol::Mode;
use common::{Socket, connect, next_of, pos, send, setting, start};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::Message;

const WIDTH: u32 = 1280;
const HEIGHT: u32 = 760;
/// The panel on the right is this wide; the canvas is the rest.
const PANEL: u32 = 340;

/// The browser, killed when dropped.
struct Browser(Child);

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn chromium() -> Option<String> {
    if let Ok(c) = std::env::var("COLAV_CHROMIUM") {
        return Some(c);
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .into_iter()
        .find(|p| std::path::Path::new(p).exists())
        .map(String::from)
}

/// Starts headless chromium with its own profile and no network of its own (no sync, no
/// component updates); returns it and its DevTools address.
fn launch(exe: &str, profile: &std::path::Path) -> (Browser, String) {
    let mut child = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-quic",
            "--no-first-run",
            "--remote-debugging-port=0",
            &format!("--window-size={WIDTH},{HEIGHT}"),
            &format!("--user-data-dir={}", profile.display()),
            "about:blank",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chromium starts");
    let stderr = child.stderr.take().unwrap();
    let browser = Browser(child);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(url) = line.strip_prefix("DevTools listening on ") {
                let _ = tx.send(url.trim().to_string());
            }
        }
    });
    let url = rx.recv_timeout(Duration::from_secs(30)).expect("chromium's DevTools address");
    (browser, url)
}

/// A DevTools connection: commands by id, events kept for later.
struct Devtools {
    ws: Socket,
    next: u64,
    session: Option<String>,
    events: Vec<Value>,
}

impl Devtools {
    async fn call(&mut self, method: &str, params: Value) -> Value {
        self.next += 1;
        let id = self.next;
        let mut msg = json!({"id": id, "method": method, "params": params});
        if let Some(s) = &self.session {
            msg["sessionId"] = json!(s);
        }
        self.ws.send(Message::Text(msg.to_string().into())).await.unwrap();
        loop {
            let m = tokio::time::timeout(Duration::from_secs(60), self.ws.next())
                .await
                .unwrap_or_else(|_| panic!("{method}: no answer in 60 s"))
                .unwrap()
                .unwrap();
            let Message::Text(t) = m else { continue };
            let v: Value = serde_json::from_str(t.as_str()).unwrap();
            if v["id"] == id {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
            self.events.push(v);
        }
    }

    async fn eval(&mut self, expr: &str) -> Value {
        let r =
            self.call("Runtime.evaluate", json!({"expression": expr, "returnByValue": true})).await;
        r["result"]["value"].clone()
    }

    async fn key(&mut self, kind: &str, key: &str, code: u32) {
        let p = json!({"type": kind, "key": key, "code": key, "windowsVirtualKeyCode": code});
        self.call("Input.dispatchKeyEvent", p).await;
    }

    /// Console errors, uncaught exceptions and error log entries seen so far.
    fn errors(&self) -> Vec<String> {
        self.events
            .iter()
            .filter(|e| {
                let p = &e["params"];
                match e["method"].as_str() {
                    Some("Runtime.exceptionThrown") => true,
                    Some("Runtime.consoleAPICalled") => {
                        p["type"] == "error" || p["type"] == "assert"
                    }
                    Some("Log.entryAdded") => p["entry"]["level"] == "error",
                    _ => false,
                }
            })
            .map(|e| e.to_string())
            .collect()
    }
}

/// The newest state: the frames that queued up while the test slept are skipped.
async fn latest_state(ws: &mut Socket) -> Value {
    let mut last = next_of(ws, "state").await;
    while let Ok(Some(Ok(Message::Text(t)))) =
        tokio::time::timeout(Duration::from_millis(10), ws.next()).await
    {
        let v: Value = serde_json::from_str(t.as_str()).unwrap();
        if v["type"] == "state" {
            last = v;
        }
    }
    last
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_draws_the_arm_and_a_key_steers_the_obstacle() {
    let Some(exe) = chromium() else {
        if std::env::var_os("COLAV_SKIP_BROWSER").is_some() {
            eprintln!("SKIPPED: no chromium, and COLAV_SKIP_BROWSER is set");
            return;
        }
        panic!(
            "the browser test needs Debian's chromium (scripts/test.sh installs it; or set COLAV_CHROMIUM, or COLAV_SKIP_BROWSER=1 to skip)"
        );
    };
    let cfg = setting(Setting::IV);
    let pilots = vec![Pilot::Controller(Controller::PotentialField)];
    let source =
        Source::Live { cfg, pilots, follow: None, episode: 0, mode: Mode::Setting, record: None };
    let viewer = start(source, 1.0).await;
    let page = format!("http://{}/", viewer.addr);

    let profile = tempfile::tempdir().unwrap();
    let (_browser, devtools) = launch(&exe, profile.path());
    let (ws, _) = tokio_tungstenite::connect_async(devtools.as_str()).await.unwrap();
    let mut cdp = Devtools { ws, next: 0, session: None, events: Vec::new() };
    let target = cdp.call("Target.createTarget", json!({"url": "about:blank"})).await;
    let attached = cdp
        .call("Target.attachToTarget", json!({"targetId": target["targetId"], "flatten": true}))
        .await;
    cdp.session = Some(attached["sessionId"].as_str().unwrap().to_string());
    for domain in ["Runtime.enable", "Log.enable", "Page.enable"] {
        cdp.call(domain, json!({})).await;
    }
    cdp.call("Page.navigate", json!({"url": page})).await;
    // Software WebGL compiles its shaders slowly: allow a minute for the first frame.
    let deadline = Instant::now() + Duration::from_secs(60);
    while cdp.eval("window.colavReady === true").await != json!(true) {
        assert!(Instant::now() < deadline, "no frame drawn in 60 s; errors: {:?}", cdp.errors());
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    assert_eq!(cdp.errors(), Vec::<String>::new(), "console errors");

    // The canvas is not blank: many pixels differ from the background, in many colours.
    let shot = cdp.call("Page.captureScreenshot", json!({"format": "png"})).await;
    let bytes =
        base64::engine::general_purpose::STANDARD.decode(shot["data"].as_str().unwrap()).unwrap();
    if let Some(path) = std::env::var_os("COLAV_VIEWER_SCREENSHOT") {
        std::fs::write(path, &bytes).unwrap();
    }
    let decoder = png::Decoder::new(std::io::Cursor::new(&bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let (w, h) = (info.width, info.height);
    assert!(w > PANEL && h > 100, "screenshot {w}x{h}");
    let px = |x: u32, y: u32| {
        let i = ((y * w + x) as usize) * channels;
        [buf[i], buf[i + 1], buf[i + 2]]
    };
    let background = [0xf4, 0xf5, 0xf7];
    let (mut differ, mut colours) = (0usize, std::collections::HashSet::new());
    for y in (0..h).step_by(2) {
        for x in (0..w - PANEL).step_by(2) {
            let p = px(x, y);
            differ += (p != background) as usize;
            colours.insert(p);
        }
    }
    let total = ((h / 2) * ((w - PANEL) / 2)) as usize;
    assert!(differ * 20 > total, "only {differ} of {total} canvas pixels are not background");
    assert!(colours.len() > 50, "only {} colours on the canvas", colours.len());

    // Held, an arrow key moves the obstacle away from the camera, horizontally.
    let (mut watch, _) = connect(viewer.addr).await;
    send(&mut watch, json!({"cmd": "mode", "mode": "manual"})).await;
    let _ = next_of(&mut watch, "state").await;
    let still = pos(&latest_state(&mut watch).await);
    assert_eq!(still, pos(&next_of(&mut watch, "state").await), "manual, no key: still");
    cdp.key("keyDown", "ArrowUp", 38).await;
    tokio::time::sleep(Duration::from_millis(1000)).await;
    cdp.key("keyUp", "ArrowUp", 38).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let a = pos(&latest_state(&mut watch).await);
    let b = pos(&next_of(&mut watch, "state").await);
    assert_eq!(a, b, "let go, it stops");
    let d: Vec<f64> = (0..3).map(|i| a[i] - still[i]).collect();
    let moved = d.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(moved > 0.05, "the obstacle moved {moved} m while the key was held");
    let camera = cdp.eval("[window.colavCamera.forward[0], window.colavCamera.forward[1]]").await;
    let f = [camera[0].as_f64().unwrap(), camera[1].as_f64().unwrap()];
    let along = (d[0] * f[0] + d[1] * f[1]) / moved / f[0].hypot(f[1]);
    assert!(along > 0.99 && d[2].abs() < 1e-9, "moved {d:?}, the camera looks along {f:?}");
    // In the setting's motion, a steering key takes the obstacle over.
    send(&mut watch, json!({"cmd": "mode", "mode": "setting"})).await;
    // The page shows it (software WebGL makes the page lag the server).
    let deadline = Instant::now() + Duration::from_secs(10);
    while cdp.eval("window.colavState.mode").await != json!("setting") {
        assert!(Instant::now() < deadline, "the page never showed the setting's motion");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    cdp.key("keyDown", "KeyW", 87).await;
    cdp.key("keyUp", "KeyW", 87).await;
    let deadline = Instant::now() + Duration::from_secs(5);
    while next_of(&mut watch, "state").await["mode"] != "manual" {
        assert!(Instant::now() < deadline, "W did not take the obstacle over");
    }
    assert_eq!(cdp.errors(), Vec::<String>::new(), "console errors");
    viewer.stop().await.unwrap();

    // Served beyond loopback, the page connects with the printed URL's token and not without.
    let cfg = setting(Setting::IV);
    let pilots = vec![Pilot::Controller(Controller::PotentialField)];
    let source =
        Source::Live { cfg, pilots, follow: None, episode: 0, mode: Mode::Setting, record: None };
    let any = std::net::IpAddr::V4(std::net::Ipv4Addr::UNSPECIFIED);
    let open =
        colav_viewer::start(source, colav_viewer::Options { host: any, port: 0, speed: 1.0 })
            .await
            .unwrap();
    let token = open.url.split_once("?token=").expect("a token in the URL").1.to_string();
    let here = format!("http://127.0.0.1:{}/", open.addr.port());
    for (url, connects) in [(format!("{here}?token={token}"), true), (here.clone(), false)] {
        cdp.call("Page.navigate", json!({"url": url})).await;
        let deadline = Instant::now() + Duration::from_secs(if connects { 30 } else { 3 });
        let mut got = false;
        while Instant::now() < deadline && !got {
            got = cdp.eval("window.colavState !== undefined").await == json!(true);
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        assert_eq!(
            got,
            connects,
            "{url}: state frames {}",
            if connects { "expected" } else { "without the token" }
        );
    }
    open.stop().await.unwrap();
}
