//! What the viewer's tests share: a viewer on loopback and a WebSocket client of its own.
// Each test crate uses its own share of these.
#![allow(dead_code)]

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::Duration;

use colav_config::{Config, Setting};
use colav_viewer::{Options, Source, Viewer};
use futures_util::{SinkExt, StreamExt};
use serde_json::Value;
use tokio_tungstenite::tungstenite::Message;

pub type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

pub const LOOPBACK: IpAddr = IpAddr::V4(Ipv4Addr::LOCALHOST);

pub fn setting(s: Setting) -> Config {
    let mut c = Config::default();
    c.env.setting = s;
    c
}

pub async fn start(source: Source, speed: f64) -> Viewer {
    colav_viewer::start(source, Options { host: LOOPBACK, port: 0, speed }).await.unwrap()
}

pub async fn connect(addr: SocketAddr) -> (Socket, Value) {
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws")).await.unwrap();
    let hello = next(&mut ws).await;
    assert_eq!(hello["type"], "hello", "{hello}");
    (ws, hello)
}

/// The next JSON frame, within 5 s.
pub async fn next(ws: &mut Socket) -> Value {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(5), ws.next())
            .await
            .expect("a frame within 5 s")
            .expect("the socket is open")
            .expect("a good frame");
        if let Message::Text(t) = m {
            return serde_json::from_str(t.as_str()).unwrap();
        }
    }
}

/// The next frame of type `kind` (state, error, ...).
pub async fn next_of(ws: &mut Socket, kind: &str) -> Value {
    loop {
        let v = next(ws).await;
        if v["type"] == kind {
            return v;
        }
    }
}

pub async fn send(ws: &mut Socket, cmd: Value) {
    ws.send(Message::Text(cmd.to_string().into())).await.unwrap();
}

/// The obstacle's centre in a state frame.
pub fn pos(state: &Value) -> [f64; 3] {
    let p = &state["obstacle"]["pos"];
    std::array::from_fn(|i| p[i].as_f64().unwrap())
}

/// The first state frame for which `ready` holds, among the next `frames`: a command shows from
/// the frame the clock sends when it carries the command out, and a few frames sent before
/// may still be on their way.
pub async fn state_once(ws: &mut Socket, frames: usize, ready: impl Fn(&Value) -> bool) -> Value {
    for _ in 0..frames {
        let s = next_of(ws, "state").await;
        if ready(&s) {
            return s;
        }
    }
    panic!("no state frame of the next {frames} was the one awaited");
}
