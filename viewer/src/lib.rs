//! `colav view`: the arm in 3D in a browser. The server owns the simulation and runs it at the
//! control rate in real time (times a speed factor); pages draw the state frames it sends and
//! send commands back: a person steers the obstacle while the policy runs (the paper's
//! robustness test, section IV.B), switches pilots, pauses and steps. A trace plays back in the
//! same page, and a run in progress is followed by reading the weights it writes.
//!
//! Pages get only the server's own files (the page, its script, three.js vendored from npm);
//! the protocol is in [`protocol`].

pub mod assets;
pub mod guard;
pub mod live;
pub mod protocol;
pub mod replay;

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime};

use axum::extract::State as Extract;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::http::{HeaderMap, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use colav_config::Config;
use tokio::sync::{broadcast, mpsc, oneshot, watch};

use live::{Live, Pilot, Weights};
use protocol::{Command, Hello, Mode, ObstacleSpec};
use replay::Replay;

/// Why the viewer could not start or stopped.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The address is taken or not ours.
    #[error("cannot listen on {addr}")]
    Bind {
        /// host:port.
        addr: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] colav_config::ConfigError),
    /// The trace to replay could not be read.
    #[error(transparent)]
    Trace(#[from] colav_plot::PlotError),
    /// Recording, or serving, failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// What the page shows.
pub enum Source {
    /// A simulation.
    Live {
        /// Its configuration (a validated one).
        cfg: Config,
        /// Who may act, the first at the start.
        pilots: Vec<Pilot>,
        /// A run directory whose newest `model.safetensors` the pilot at this index follows.
        follow: Option<(usize, PathBuf)>,
        /// Evaluation episode to start from.
        episode: u64,
        /// Who moves the obstacle at the start.
        mode: Mode,
        /// Write every step as a trace here.
        record: Option<PathBuf>,
    },
    /// A trace played back.
    Replay {
        /// The scene's configuration (the obstacle's radius, the step length).
        cfg: Config,
        /// The trace.
        trace: PathBuf,
    },
}

/// Where and how fast.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Address to listen on.
    pub host: IpAddr,
    /// Port; 0 picks a free one.
    pub port: u16,
    /// Clock speed factor, (0, 20].
    pub speed: f64,
}

/// The least time between two state frames that commands (not the clock) cause.
const MIN_FRAME_GAP: Duration = Duration::from_millis(20);

/// Fastest clock: twenty control steps per step length.
pub const MAX_SPEED: f64 = 20.0;

enum Sim {
    Live(Box<Live>),
    Replay(Replay),
}

impl Sim {
    fn state_json(&self, paused: bool, speed: f64) -> Arc<str> {
        let s = match self {
            Sim::Live(l) => l.state(paused, speed),
            Sim::Replay(r) => r.state(paused, speed),
        };
        serde_json::to_string(&s).expect("a state frame serialises").into()
    }

    fn step(&mut self) -> std::io::Result<()> {
        match self {
            Sim::Live(l) => l.step(),
            Sim::Replay(r) => {
                r.advance();
                Ok(())
            }
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Sim::Live(l) => l.flush(),
            Sim::Replay(_) => Ok(()),
        }
    }
}

/// A command from client `client`, answered with `Err(message)` if refused; `None` says the
/// client has gone.
struct Request {
    client: u64,
    cmd: Option<Command>,
    reply: oneshot::Sender<Result<(), String>>,
}

#[derive(Clone)]
struct Hub {
    guard: Arc<guard::Guard>,
    hello: Arc<str>,
    frames: broadcast::Sender<Arc<str>>,
    requests: mpsc::Sender<Request>,
    stop: watch::Receiver<bool>,
    next_client: Arc<AtomicU64>,
}

/// A viewer serving in the background (on the caller's tokio runtime).
pub struct Viewer {
    /// Where it listens.
    pub addr: SocketAddr,
    /// The page's address, with the token it asks for beyond loopback.
    pub url: String,
    stop: watch::Sender<bool>,
    server: tokio::task::JoinHandle<std::io::Result<()>>,
    clock: tokio::task::JoinHandle<Result<(), ViewError>>,
}

impl Viewer {
    /// Stops serving, closes the pages' connections and flushes the recording.
    pub async fn stop(self) -> Result<(), ViewError> {
        let _ = self.stop.send(true);
        let clock = self.clock.await.expect("the viewer's clock does not panic");
        self.server.await.expect("the viewer's server does not panic")?;
        clock
    }

    /// Runs until `signal` resolves or the clock fails (a recording that cannot be written).
    pub async fn serve_until(
        mut self,
        signal: impl std::future::Future<Output = ()>,
    ) -> Result<(), ViewError> {
        tokio::select! {
            _ = signal => self.stop().await,
            r = &mut self.clock => {
                let _ = self.stop.send(true);
                self.server.await.expect("the viewer's server does not panic")?;
                r.expect("the viewer's clock does not panic")
            }
        }
    }
}

/// Starts serving `source` on `opts`' address.
pub async fn start(source: Source, opts: Options) -> Result<Viewer, ViewError> {
    let addr = SocketAddr::new(opts.host, opts.port);
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|source| ViewError::Bind { addr: addr.to_string(), source })?;
    let addr = listener.local_addr()?;
    let guard = Arc::new(guard::Guard::new(addr)?);
    let url = match guard.token() {
        Some(t) => format!("http://{addr}/?token={t}"),
        None => format!("http://{addr}/"),
    };
    let (sim, hello, dt, follow) = prepare(source)?;
    let (stop_tx, stop) = watch::channel(false);
    let (frames, _) = broadcast::channel(64);
    let (requests, rx) = mpsc::channel(64);
    let (weights_tx, weights_rx) = mpsc::channel(4);
    if let (Some((pilot, run)), Sim::Live(l)) = (follow, &sim) {
        tokio::spawn(follow_run(run, pilot, l.config().clone(), weights_tx, stop.clone()));
    }
    let speed = opts.speed.clamp(f64::MIN_POSITIVE, MAX_SPEED);
    let clock = tokio::spawn(clock(sim, dt, speed, frames.clone(), rx, weights_rx, stop.clone()));
    let hub = Hub {
        guard,
        hello: serde_json::to_string(&hello).expect("hello serialises").into(),
        frames,
        requests,
        stop: stop.clone(),
        next_client: Arc::new(AtomicU64::new(0)),
    };
    let app = axum::Router::new().route("/ws", get(upgrade)).fallback(asset).with_state(hub);
    let mut stopping = stop.clone();
    let server = tokio::spawn(async move {
        axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                stopped(&mut stopping).await;
            })
            .await
    });
    Ok(Viewer { addr, url, stop: stop_tx, server, clock })
}

type Prepared = (Sim, Hello, f64, Option<(usize, PathBuf)>);

fn prepare(source: Source) -> Result<Prepared, ViewError> {
    let hello = |cfg: &Config, source: &'static str| Hello {
        kind: "hello",
        version: env!("CARGO_PKG_VERSION"),
        source,
        setting: cfg.env.setting.to_string(),
        dt: cfg.env.dt,
        episode_steps: cfg.env.episode_steps,
        reach_radius: cfg.target.reach_radius,
        obstacle: cfg
            .obstacle
            .enabled
            .then_some(ObstacleSpec { radius: cfg.obstacle.radius, speed: cfg.obstacle.speed }),
        obstacle_box: [cfg.obstacle.adversary_min, cfg.obstacle.adversary_max],
        pilots: Vec::new(),
        frames: None,
        file: None,
    };
    Ok(match source {
        Source::Live { cfg, pilots, follow, episode, mode, record } => {
            let trace = record.as_deref().map(colav_eval::Trace::create).transpose()?;
            let live = Live::new(&cfg, pilots, episode, mode, trace)?;
            let mut h = hello(&cfg, "live");
            h.pilots = live.pilot_names();
            (Sim::Live(Box::new(live)), h, cfg.env.dt, follow)
        }
        Source::Replay { cfg, trace } => {
            let r = Replay::read(&trace, cfg.obstacle.radius, cfg.obstacle.enabled)?;
            let mut h = hello(&cfg, "replay");
            h.frames = Some(r.len());
            h.file = Some(trace.display().to_string());
            (Sim::Replay(r), h, cfg.env.dt, None)
        }
    })
}

fn period(dt: f64, speed: f64) -> tokio::time::Interval {
    let mut i = tokio::time::interval(Duration::from_secs_f64(dt / speed));
    i.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    i
}

/// The simulation's own task: a step per tick, a state frame to every page per tick, and the
/// pages' commands in between.
async fn clock(
    mut sim: Sim,
    dt: f64,
    mut speed: f64,
    frames: broadcast::Sender<Arc<str>>,
    mut requests: mpsc::Receiver<Request>,
    mut weights: mpsc::Receiver<Weights>,
    mut stop: watch::Receiver<bool>,
) -> Result<(), ViewError> {
    let mut paused = false;
    let mut tick = period(dt, speed);
    let mut steerer = None;
    let mut since_flush = 0u32;
    let mut last_frame = Instant::now();
    loop {
        tokio::select! {
            _ = tick.tick() => {
                if !paused {
                    sim.step()?;
                    since_flush += 1;
                    // Flushed about once a second, so that a killed viewer loses little.
                    if since_flush as f64 * dt >= 1.0 {
                        sim.flush()?;
                        since_flush = 0;
                    }
                }
                let _ = frames.send(sim.state_json(paused, speed));
                last_frame = Instant::now();
            }
            Some(req) = requests.recv() => {
                let Some(cmd) = req.cmd else {
                    // A page that steered and went away lets go of the obstacle.
                    if steerer == Some(req.client) {
                        if let Sim::Live(l) = &mut sim {
                            let _ = l.command(&Command::Steer { dir: [0.0; 3] });
                        }
                        steerer = None;
                    }
                    continue;
                };
                if matches!(cmd, Command::Steer { .. } | Command::Goal { .. }) {
                    steerer = Some(req.client);
                }
                let before = speed;
                let r = obey(&mut sim, &mut paused, &mut speed, &cmd);
                if speed != before {
                    tick = period(dt, speed);
                }
                let _ = req.reply.send(r);
                // A command's effect shows at once, but at most one such frame a tick-free
                // interval: a page's flood of commands must not flood every other page.
                if last_frame.elapsed() >= MIN_FRAME_GAP {
                    let _ = frames.send(sim.state_json(paused, speed));
                    last_frame = Instant::now();
                }
            }
            Some(w) = weights.recv() => {
                if let Sim::Live(l) = &mut sim {
                    tracing::info!(version = %w.version, "new weights");
                    l.new_weights(w);
                }
            }
            _ = stopped(&mut stop) => break,
        }
    }
    sim.flush()?;
    Ok(())
}

/// Carries out one command: the clock's own here, the scene's by the simulation.
fn obey(sim: &mut Sim, paused: &mut bool, speed: &mut f64, cmd: &Command) -> Result<(), String> {
    match (cmd, sim) {
        (Command::Pause, _) => *paused = true,
        (Command::Resume, _) => *paused = false,
        (Command::Step, sim) => sim.step().map_err(|e| format!("step: {e}"))?,
        (Command::Speed { factor }, _) => {
            if !(factor.is_finite() && *factor > 0.0 && *factor <= MAX_SPEED) {
                return Err(format!("speed: the factor must be in (0, {MAX_SPEED}], got {factor}"));
            }
            *speed = *factor;
        }
        (Command::Seek { frame }, Sim::Replay(r)) => r.seek(*frame)?,
        (cmd, Sim::Live(l)) => l.command(cmd)?,
        (cmd, Sim::Replay(_)) => {
            return Err(format!(
                "{cmd:?} is a command of the live view; this page replays a trace"
            ));
        }
    }
    Ok(())
}

/// Reads a run's `model.safetensors` again whenever it changes, and hands its averaged weights
/// to pilot `pilot`. Only reads: the learner writes the file atomically beside its checkpoint.
async fn follow_run(
    run: PathBuf,
    pilot: usize,
    cfg: Config,
    weights: mpsc::Sender<Weights>,
    mut stop: watch::Receiver<bool>,
) {
    let path = run.join(colav_run::MODEL);
    let mut seen: Option<(SystemTime, u64)> = None;
    let mut every = tokio::time::interval(Duration::from_millis(500));
    loop {
        tokio::select! {
            _ = every.tick() => {}
            _ = stopped(&mut stop) => return,
        }
        let Ok(meta) = std::fs::metadata(&path) else { continue };
        let stamp = (meta.modified().unwrap_or(SystemTime::UNIX_EPOCH), meta.len());
        if seen == Some(stamp) {
            continue;
        }
        seen = Some(stamp);
        let (p, cfg) = (path.clone(), cfg.clone());
        let loaded = tokio::task::spawn_blocking(move || -> Result<Weights, String> {
            let model = colav_naf::model::Model::load(&p).map_err(|e| e.to_string())?;
            colav_agent::check_fits(&model, &cfg).map_err(|e| e.to_string())?;
            let version = model.extra.get("updates").map_or("?".into(), |u| format!("{u} updates"));
            let policy = colav_naf::Policy::new(model.layout.clone(), model.average.clone());
            Ok(Weights { pilot, policy, version })
        })
        .await
        .expect("loading a model does not panic");
        match loaded {
            Ok(w) => {
                if weights.send(w).await.is_err() {
                    return;
                }
            }
            Err(e) => {
                tracing::warn!(file = %path.display(), error = %e, "cannot follow these weights")
            }
        }
    }
}

async fn upgrade(
    ws: WebSocketUpgrade,
    headers: HeaderMap,
    uri: Uri,
    Extract(hub): Extract<Hub>,
) -> Response {
    let page = match hub.guard.check_socket(&headers, uri.query()).and_then(|()| hub.guard.admit())
    {
        Ok(page) => page,
        Err(refusal) => {
            tracing::warn!(status = %refusal.0, reason = refusal.1.trim(), "WebSocket refused");
            return refusal.into_response();
        }
    };
    ws.max_message_size(protocol::MAX_COMMAND_BYTES)
        .max_frame_size(protocol::MAX_COMMAND_BYTES)
        .on_upgrade(move |socket| client(socket, hub, page))
}

/// One page: the hello, then every state frame, and its commands passed to the clock. A page
/// too slow for the frames skips some; it never holds up the clock or the other pages.
async fn client(mut socket: WebSocket, hub: Hub, _page: guard::Page) {
    let id = hub.next_client.fetch_add(1, Ordering::Relaxed);
    let mut budget = guard::Budget::default();
    let mut frames = hub.frames.subscribe();
    let mut stop = hub.stop.clone();
    if socket.send(Message::Text(hub.hello.as_ref().into())).await.is_err() {
        return;
    }
    loop {
        tokio::select! {
            frame = frames.recv() => match frame {
                Ok(f) => {
                    if socket.send(Message::Text(f.as_ref().into())).await.is_err() {
                        break;
                    }
                }
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => break,
            },
            msg = socket.recv() => {
                let text = match msg {
                    Some(Ok(Message::Text(t))) => t,
                    Some(Ok(Message::Binary(_))) => {
                        let e = protocol::Error::json("binary frames are not part of the protocol: send JSON text");
                        if socket.send(Message::Text(e.into())).await.is_err() { break }
                        continue;
                    }
                    Some(Ok(Message::Ping(_) | Message::Pong(_))) => continue,
                    // Closed, broken, or a frame over the size limit.
                    Some(Ok(Message::Close(_))) | Some(Err(_)) | None => break,
                };
                let answer = match serde_json::from_str::<Command>(text.as_str()) {
                    Ok(_) if !budget.take() => Err(format!(
                        "too many commands: at most {} a second; this one was dropped",
                        guard::COMMANDS_PER_SECOND
                    )),
                    Ok(cmd) => ask(&hub, id, Some(cmd)).await,
                    Err(e) => Err(format!("not a command: {e}")),
                };
                if let Err(message) = answer
                    && socket.send(Message::Text(protocol::Error::json(message).into())).await.is_err()
                {
                    break;
                }
            }
            _ = stopped(&mut stop) => {
                let _ = socket.send(Message::Close(None)).await;
                break;
            }
        }
    }
    let _ = ask(&hub, id, None).await;
}

/// Resolves once the viewer is told to stop.
async fn stopped(stop: &mut watch::Receiver<bool>) {
    let _ = stop.wait_for(|s| *s).await;
}

async fn ask(hub: &Hub, client: u64, cmd: Option<Command>) -> Result<(), String> {
    let (reply, answer) = oneshot::channel();
    if hub.requests.send(Request { client, cmd, reply }).await.is_err() {
        return Err("the viewer is stopping".into());
    }
    answer.await.unwrap_or(Err("the viewer is stopping".into()))
}

/// The server's own files, by exact path; anything else is 404.
async fn asset(uri: Uri, headers: HeaderMap, Extract(hub): Extract<Hub>) -> Response {
    if let Err(refusal) = hub.guard.check_host(&headers) {
        return refusal.into_response();
    }
    match assets::find(uri.path()) {
        Some((mime, body)) => ([(axum::http::header::CONTENT_TYPE, mime)], body).into_response(),
        None => (axum::http::StatusCode::NOT_FOUND, "not found\n").into_response(),
    }
}

/// Serves `source` until Ctrl-C, on a runtime of its own; `ready` is told the address and the
/// page's URL once the viewer listens.
pub fn run(
    source: Source,
    opts: Options,
    ready: impl FnOnce(SocketAddr, &str),
) -> Result<(), ViewError> {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    rt.block_on(async move {
        let viewer = start(source, opts).await?;
        ready(viewer.addr, &viewer.url);
        viewer
            .serve_until(async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await
    })
}
