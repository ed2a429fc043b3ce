//! Helpers for the end-to-end tests: the `colav` binary, unique run ids, child processes that
//! are killed when a test ends, whatever its outcome.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The `colav` binary of this workspace, built first if a test runs alone.
pub fn colav() -> PathBuf {
    let root =
        Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf();
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let bin = target.join("debug").join("colav");
    static BUILD: std::sync::Once = std::sync::Once::new();
    BUILD.call_once(|| {
        // As from a shell: cargo gives a test its package's variables (CARGO_PKG_NAME,
        // CARGO_MANIFEST_DIR, ...), and ring's build script reruns when they change, which
        // rebuilt ring, Zenoh and colav here and again for the next build outside the tests
        // (scripts/python-tests.sh's).
        let mut cargo = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
        for (name, _) in std::env::vars_os() {
            let name = name.to_string_lossy();
            let package = ["CARGO_PKG_", "CARGO_MANIFEST_", "CARGO_CRATE_", "CARGO_BIN_"];
            if package.iter().any(|p| name.starts_with(p))
                || ["CARGO_PRIMARY_PACKAGE", "CARGO_TARGET_TMPDIR"].contains(&&*name)
            {
                cargo.env_remove(&*name);
            }
        }
        let ok = cargo
            .args(["build", "--quiet", "--bin", "colav", "--features", "colav-cli/remote"])
            .current_dir(&root)
            .status()
            .expect("cargo runs")
            .success();
        assert!(ok, "building colav failed");
    });
    bin
}

/// A run id no other test or run uses.
pub fn run_id(name: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!("t{}-{}-{name}", std::process::id(), N.fetch_add(1, Ordering::Relaxed))
}

/// A child process that is killed when dropped.
pub struct Proc {
    /// The child.
    pub child: Child,
}

impl Proc {
    /// Starts `colav` with `args`, stdout captured, stderr to a log file.
    pub fn start(args: &[&str], log: &Path) -> Self {
        let mut cmd = Command::new(colav());
        cmd.args(args);
        Self::spawn(cmd, log)
    }

    /// Starts `cmd`, stdout captured, stderr to a log file.
    pub fn spawn(mut cmd: Command, log: &Path) -> Self {
        let err = std::fs::File::create(log).expect("log file");
        let child = cmd
            .env("COLAV_LOG", "info")
            .stdout(Stdio::piped())
            .stderr(err)
            .spawn()
            .expect("the process starts");
        Self { child }
    }

    /// Waits up to `limit` for the exit; returns (status code, stdout) or None on time-out.
    pub fn wait_for(&mut self, limit: Duration) -> Option<(i32, String)> {
        let start = Instant::now();
        while start.elapsed() < limit {
            if let Some(status) = self.child.try_wait().expect("wait") {
                let mut out = String::new();
                if let Some(mut s) = self.child.stdout.take() {
                    use std::io::Read;
                    s.read_to_string(&mut out).ok();
                }
                return Some((status.code().unwrap_or(-1), out));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }

    /// SIGINT, as Ctrl-C sends it.
    pub fn interrupt(&self) {
        let _ = Command::new("kill").args(["-INT", &self.child.id().to_string()]).status();
    }

    /// SIGKILL.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Removes a run's shared-memory files when dropped (after a failed test too).
pub struct DomainGuard(pub String);

impl Drop for DomainGuard {
    fn drop(&mut self) {
        colav_shm_types::remove_domain_files(&self.0);
    }
}

/// A test's run directory under the system's temporary directory, emptied when created and
/// removed when dropped; kept (and its path printed) when the test fails, for the logs in it.
pub struct RunDir(PathBuf);

impl RunDir {
    /// A fresh directory named after the test and this process.
    pub fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("colav-e2e-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("run directory");
        Self(d)
    }
}

impl std::ops::Deref for RunDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("run directory kept for inspection: {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A small, fast configuration for process tests: short episodes, a small network.
pub const FAST: &[&str] = &[
    "--set",
    "env.episode_steps=60",
    "--set",
    "naf.hidden=[32, 32]",
    "--set",
    "naf.warmup=200",
    "--set",
    "naf.replay_capacity=200000",
    "--set",
    "learner.replay_ratio=8",
    "--set",
    "learner.metrics_seconds=0.2",
    "--set",
    "learner.publish_every=2",
];

/// `colav learner` of run `id` into `dir`, sized for `actors`, stopping after `episodes`, with
/// [`FAST`] and then `extra`; its log is `dir/learner.log`.
pub fn learner(id: &str, dir: &Path, actors: u32, episodes: u32, extra: &[&str]) -> Proc {
    let args = learner_args(id, dir, actors, episodes, extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    Proc::start(&args, &dir.join("learner.log"))
}

/// The arguments of [`learner`].
pub fn learner_args(
    id: &str,
    dir: &Path,
    actors: u32,
    episodes: u32,
    extra: &[&str],
) -> Vec<String> {
    let (ep, n) = (episodes.to_string(), actors.to_string());
    let d = dir.to_str().expect("a UTF-8 path");
    let mut args =
        vec!["learner", "--run-id", id, "--run", d, "--actors", &n, "--episodes", &ep, "-q"];
    args.extend_from_slice(FAST);
    args.extend_from_slice(extra);
    args.into_iter().map(String::from).collect()
}

/// `colav actor` `actor_id` of run `id` in its `generation`, for `episodes` or until told,
/// with [`FAST`] and then `extra`; its log is `dir/actor-<id>-<generation>.log`.
pub fn actor(
    id: &str,
    dir: &Path,
    process: (u32, u64),
    episodes: Option<u64>,
    extra: &[&str],
) -> Proc {
    let args = actor_args(id, process, episodes, extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    Proc::start(&args, &actor_log(dir, process))
}

/// Where [`actor`] logs.
pub fn actor_log(dir: &Path, (actor_id, generation): (u32, u64)) -> PathBuf {
    dir.join(format!("actor-{actor_id}-{generation}.log"))
}

/// The arguments of [`actor`].
pub fn actor_args(
    id: &str,
    (actor_id, generation): (u32, u64),
    episodes: Option<u64>,
    extra: &[&str],
) -> Vec<String> {
    let (a, g) = (actor_id.to_string(), generation.to_string());
    let e = episodes.map(|e| e.to_string());
    let mut args = vec!["actor", "--run-id", id, "--actor-id", &a, "--generation", &g];
    if let Some(e) = &e {
        args.extend_from_slice(&["--max-episodes", e]);
    }
    args.extend_from_slice(FAST);
    args.extend_from_slice(extra);
    args.into_iter().map(String::from).collect()
}

/// Two hosts on one machine: network namespaces joined by a veth pair, the learner's side at
/// [`Hosts::LEARNER_IP`] and the actors' at [`Hosts::ACTORS_IP`], made for one test and removed
/// when dropped. Processes started in them get a private /dev/shm and iceoryx2 folder, so
/// shared memory cannot quietly carry what the network should.
pub struct Hosts {
    /// The learner's namespace.
    pub learner: String,
    /// The actors' namespace.
    pub actors: String,
    /// The learner's end of the veth pair.
    pub learner_veth: String,
}

impl Hosts {
    /// The learner's address.
    pub const LEARNER_IP: &str = "10.77.0.1";
    /// The actors' address.
    pub const ACTORS_IP: &str = "10.77.0.2";

    /// New namespaces named after the test. Where they cannot be made (not root, no `ip`):
    /// None with a message if `COLAV_SKIP_NETNS=1` asks to skip, else a panic that says so.
    pub fn new(name: &str) -> Option<Self> {
        static N: AtomicU32 = AtomicU32::new(0);
        let tag = format!("{}{}", std::process::id(), N.fetch_add(1, Ordering::Relaxed));
        let h = Self {
            learner: format!("colav-{tag}-l-{name}"),
            actors: format!("colav-{tag}-a-{name}"),
            learner_veth: format!("cv{tag}l"),
        };
        let peer = format!("cv{tag}a");
        let steps: Vec<Vec<&str>> = vec![
            vec!["netns", "add", &h.learner],
            vec!["netns", "add", &h.actors],
            vec![
                "link",
                "add",
                &h.learner_veth,
                "netns",
                &h.learner,
                "type",
                "veth",
                "peer",
                "name",
                &peer,
                "netns",
                &h.actors,
            ],
        ];
        let learner_addr = format!("{}/24", Self::LEARNER_IP);
        let actors_addr = format!("{}/24", Self::ACTORS_IP);
        let inside: Vec<(&str, Vec<&str>)> = vec![
            (&h.learner, vec!["addr", "add", &learner_addr, "dev", &h.learner_veth]),
            (&h.actors, vec!["addr", "add", &actors_addr, "dev", &peer]),
            (&h.learner, vec!["link", "set", &h.learner_veth, "up"]),
            (&h.actors, vec!["link", "set", &peer, "up"]),
            (&h.learner, vec!["link", "set", "lo", "up"]),
            (&h.actors, vec!["link", "set", "lo", "up"]),
        ];
        let ok = |args: &[&str]| {
            Command::new("ip").args(args).stderr(Stdio::null()).status().is_ok_and(|s| s.success())
        };
        let made = steps.iter().all(|s| ok(s))
            && inside.iter().all(|(ns, s)| ok(&[&["-n", ns][..], s].concat()));
        if made {
            return Some(h);
        }
        drop(h);
        let why = "network namespaces could not be made (the remote-actor tests need root and `ip netns`)";
        if std::env::var("COLAV_SKIP_NETNS").as_deref() == Ok("1") {
            eprintln!("SKIPPED: {why}; COLAV_SKIP_NETNS=1 asked to skip");
            return None;
        }
        panic!("{why}; set COLAV_SKIP_NETNS=1 to skip them");
    }

    /// `program args` in namespace `ns`, with a private /dev/shm and /tmp/iceoryx2.
    pub fn command(&self, ns: &str, program: &Path, args: &[String]) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns, "unshare", "-m", "sh", "-c"]);
        c.arg(
            "mount -t tmpfs colav-shm /dev/shm && mkdir -p /tmp/iceoryx2 \
               && mount -t tmpfs colav-iox /tmp/iceoryx2 && exec \"$0\" \"$@\"",
        );
        c.arg(program).args(args);
        c
    }

    /// Takes the link down or brings it up again.
    pub fn link(&self, up: bool) {
        let state = if up { "up" } else { "down" };
        let ok = Command::new("ip")
            .args(["-n", &self.learner, "link", "set", &self.learner_veth, state])
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "setting the link {state}");
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Removing a namespace removes its end of the veth pair, and so the pair.
        for ns in [&self.learner, &self.actors] {
            let _ = Command::new("ip").args(["netns", "del", ns]).stderr(Stdio::null()).status();
        }
    }
}

/// The learner's `learner.json`.
pub fn learner_summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("learner.json")).expect("learner.json");
    serde_json::from_str(&text).expect("learner.json parses")
}

/// Waits until `f` holds or `limit` passes.
pub fn eventually(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Processes whose command line holds `needle` (a test's run id), this one aside.
pub fn processes_with(needle: &str) -> Vec<u32> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").expect("/proc").flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        if String::from_utf8_lossy(&cmd).contains(needle) && pid != std::process::id() {
            found.push(pid);
        }
    }
    found
}
