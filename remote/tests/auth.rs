//! A learner with credentials, on loopback: sessions that do not prove them get nothing, an
//! authenticated actor gets its documents and heartbeats, and an authenticated session cannot
//! pose as the learner (its forged stop never reaches an actor).

use std::path::Path;
use std::time::{Duration, Instant};

use colav_remote::{ActorLink, Credentials, LearnerLink, wire};
use colav_shm_types::Control;
use zenoh::Wait;

/// A port for this test alone: loopback, from the process id.
fn endpoint(offset: u16) -> String {
    format!("tcp/127.0.0.1:{}", 20_000 + (std::process::id() % 20_000) as u16 + offset)
}

fn credentials(dir: &Path, name: &str, line: &str) -> Credentials {
    let path = dir.join(name);
    std::fs::write(&path, format!("{line}\n")).unwrap();
    Credentials::read(&path).unwrap()
}

#[test]
fn only_sessions_that_prove_the_credentials_get_in_and_none_poses_as_the_learner() {
    let dir = tempfile::tempdir().unwrap();
    let good = credentials(dir.path(), "run", "colav-actor:0123456789abcdef0123456789abcdef");
    let wrong = credentials(dir.path(), "wrong", "colav-actor:ffffffffffffffffffffffffffffffff");
    let stranger = credentials(dir.path(), "stranger", "mallory:0123456789abcdef0123456789abcdef");
    let (run, at) = ("auth-test", endpoint(0));
    let learner = LearnerLink::listen(run, &at, Duration::ZERO, Some(&good)).unwrap();
    learner.serve("config", "the run's configuration".into());
    let short = Duration::from_secs(2);
    for (who, creds) in [
        ("no credentials", None),
        ("a wrong password", Some(&wrong)),
        ("another user", Some(&stranger)),
    ] {
        let got = colav_remote::fetch(run, &at, &["config"], short, creds);
        assert!(got.is_err(), "{who}: {got:?}");
    }
    let docs =
        colav_remote::fetch(run, &at, &["config"], Duration::from_secs(10), Some(&good)).unwrap();
    assert_eq!(docs, ["the run's configuration"]);

    // An authenticated session that publishes a stop where only the learner may.
    let mut actor =
        ActorLink::connect(run, &at, (0, 0), 8, Duration::from_secs(10), Some(&good)).unwrap();
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"client\"".to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("connect/endpoints", format!("[\"{at}\"]")),
        ("transport/auth/usrpwd/user", "\"colav-actor\"".into()),
        ("transport/auth/usrpwd/password", "\"0123456789abcdef0123456789abcdef\"".into()),
    ] {
        c.insert_json5(k, &v).unwrap();
    }
    let forger = zenoh::open(c).wait().unwrap();
    let stop = Control { beat: 99, stop: 1, learner_pid: 1, updates: 0 };
    let (mut beats, mut stops) = (0, 0);
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(3) {
        forger.put(format!("colav/{run}/control"), wire::encode_control(&stop)).wait().unwrap();
        learner.beat(&Control { beat: 1, stop: 0, learner_pid: 2, updates: 0 }).unwrap();
        if let Some(c) = actor.control().unwrap() {
            beats += 1;
            stops += c.stop as usize;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(beats > 10, "the learner's heartbeats reach the actor: {beats}");
    assert_eq!(stops, 0, "a forged stop reached the actor");
    assert!(actor.learner_present());
}

/// A run's credentials folder, as scripts/remote-credentials.sh makes it, its learner's
/// certificate naming `names`.
fn access(dir: &Path, name: &str, names: &[&str]) -> std::path::PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let out = dir.join(name);
    let ok = std::process::Command::new(root.join("scripts/remote-credentials.sh"))
        .arg(&out)
        .args(names)
        .status()
        .unwrap()
        .success();
    assert!(ok, "scripts/remote-credentials.sh");
    out
}

#[test]
fn over_tls_only_the_runs_own_certificates_and_password_get_in() {
    let dir = tempfile::tempdir().unwrap();
    let (mine, other) =
        (access(dir.path(), "mine", &["127.0.0.1"]), access(dir.path(), "other", &["127.0.0.1"]));
    let read = |p: std::path::PathBuf| Credentials::read(&p.join("credentials")).unwrap();
    let learner_side = read(mine.join("learner"));
    assert!(learner_side.tls.is_some(), "the TLS files beside the credentials are found");
    let (run, at) = ("tls-test", endpoint(1).replace("tcp/", "tls/"));
    let learner = LearnerLink::listen(run, &at, Duration::ZERO, Some(&learner_side)).unwrap();
    learner.serve("config", "over TLS".into());
    let short = Duration::from_secs(2);
    // Another run's certificates and password: the handshake fails.
    let theirs = read(other.join("actor"));
    assert!(colav_remote::fetch(run, &at, &["config"], short, Some(&theirs)).is_err());
    // The run's password with another run's certificates: still refused.
    let mixed_dir = dir.path().join("mixed");
    std::fs::create_dir_all(&mixed_dir).unwrap();
    for f in ["ca.pem", "cert.pem", "key.pem"] {
        std::fs::copy(other.join("actor").join(f), mixed_dir.join(f)).unwrap();
    }
    std::fs::copy(mine.join("actor/credentials"), mixed_dir.join("credentials")).unwrap();
    let mixed = read(mixed_dir);
    assert!(colav_remote::fetch(run, &at, &["config"], short, Some(&mixed)).is_err());
    let ours = read(mine.join("actor"));
    let docs = colav_remote::fetch(run, &at, &["config"], Duration::from_secs(10), Some(&ours));
    assert_eq!(docs.unwrap(), ["over TLS"]);
    drop(learner);
    // The run's own files, but a learner certificate that names another address than the one
    // the actor reached it by: the actor refuses it (it could be anyone's with that cert).
    let misnamed = access(dir.path(), "misnamed", &["192.0.2.1", "elsewhere.example"]);
    let at = endpoint(2).replace("tcp/", "tls/");
    let learner =
        LearnerLink::listen(run, &at, Duration::ZERO, Some(&read(misnamed.join("learner"))));
    learner.unwrap().serve("config", "over TLS".into());
    assert!(
        colav_remote::fetch(run, &at, &["config"], short, Some(&read(misnamed.join("actor"))))
            .is_err()
    );
    // Half the TLS files: refused when read, naming what is missing.
    std::fs::remove_file(mine.join("actor/key.pem")).unwrap();
    let e = Credentials::read(&mine.join("actor/credentials")).unwrap_err().to_string();
    assert!(e.contains("key.pem"), "{e}");
}
