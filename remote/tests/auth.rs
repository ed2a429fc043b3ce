//! A learner with credentials, on loopback: sessions that do not prove them get nothing; an
//! authenticated actor gets its documents and heartbeats; and an actor's credentials let it be
//! that one actor only: no wildcard put or token, no other actor's keys, no learner's key
//! reaches anyone, and what it sends under its own keys in another actor's name is dropped.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use colav_remote::{ActorLink, Credentials, LearnerLink, wire};
use colav_shm_types::{Control, EpisodeSummary, Goodbye, TransitionBatch, WeightsHeader};
use zenoh::Wait;

/// A port for this test alone: loopback, from the process id.
fn endpoint(offset: u16) -> String {
    format!("tcp/127.0.0.1:{}", 20_000 + (std::process::id() % 20_000) as u16 + offset)
}

fn credentials(dir: &Path, name: &str, lines: &[&str]) -> Credentials {
    let path = dir.join(name);
    std::fs::write(&path, lines.iter().map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    Credentials::read(&path).unwrap()
}

const PASSWORD: &str = "0123456789abcdef0123456789abcdef";

/// A raw client session of the test's own, as `user` with `password` (and the TLS files of
/// folder `tls`): what an attacker holding a copy of an actor's folder can open.
fn session(at: &str, user: &str, password: &str, tls: Option<&Path>) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    let mut set = |k: &str, v: String| c.insert_json5(k, &v).unwrap();
    set("mode", "\"client\"".into());
    set("scouting/multicast/enabled", "false".into());
    set("connect/endpoints", format!("[\"{at}\"]"));
    set("transport/auth/usrpwd/user", format!("\"{user}\""));
    set("transport/auth/usrpwd/password", format!("\"{password}\""));
    if let Some(d) = tls {
        let file = |f: &str| format!("\"{}\"", d.join(f).display());
        set("transport/link/tls/root_ca_certificate", file("ca.pem"));
        set("transport/link/tls/connect_certificate", file("cert.pem"));
        set("transport/link/tls/connect_private_key", file("key.pem"));
        set("transport/link/tls/enable_mtls", "true".into());
    }
    zenoh::open(c).wait().unwrap()
}

#[test]
fn only_sessions_that_prove_the_credentials_get_in_and_none_poses_as_the_learner() {
    let dir = tempfile::tempdir().unwrap();
    let line = format!("colav-actor-0:{PASSWORD}");
    let good = credentials(dir.path(), "run", &[&line]);
    let wrong = credentials(dir.path(), "wrong", &["colav-actor-0:ffffffffffffffffffffffff"]);
    let stranger = credentials(dir.path(), "stranger", &[&format!("colav-actor-9:{PASSWORD}")]);
    let (run, at) = ("auth-test", endpoint(0));
    let learner = LearnerLink::listen(run, &at, Duration::ZERO, Some(&good)).unwrap();
    learner.serve("config", "the run's configuration".into());
    let short = Duration::from_secs(2);
    for (who, id, creds) in [
        ("no credentials", 0, None),
        ("a wrong password", 0, Some(&wrong)),
        ("a user the learner does not know", 9, Some(&stranger)),
    ] {
        let got = colav_remote::fetch(run, &at, id, &["config"], short, creds);
        assert!(got.is_err(), "{who}: {got:?}");
    }
    // Another actor's credentials are refused before anything is sent.
    let e = colav_remote::fetch(run, &at, 1, &["config"], short, Some(&good)).unwrap_err();
    assert!(e.to_string().contains("colav-actor-0's, not actor 1's"), "{e}");
    let long = Duration::from_secs(10);
    let docs = colav_remote::fetch(run, &at, 0, &["config"], long, Some(&good)).unwrap();
    assert_eq!(docs, ["the run's configuration"]);

    // An authenticated session that publishes a stop where only the learner may.
    let mut actor = ActorLink::connect(run, &at, (0, 0), 8, long, Some(&good)).unwrap();
    let forger = session(&at, "colav-actor-0", PASSWORD, None);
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

/// A run's credentials folder, as scripts/remote-credentials.sh makes it, for actors
/// `first`..`first + count`, its learner's certificate naming `names`.
fn access(dir: &Path, name: &str, first: u32, count: u32, names: &[&str]) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let out = dir.join(name);
    let ok = std::process::Command::new(root.join("scripts/remote-credentials.sh"))
        .arg(&out)
        .args(["--first-id", &first.to_string(), "--actors", &count.to_string()])
        .args(names)
        .status()
        .unwrap()
        .success();
    assert!(ok, "scripts/remote-credentials.sh");
    out
}

fn read(p: PathBuf) -> Credentials {
    Credentials::read(&p.join("credentials")).unwrap()
}

#[test]
fn over_tls_only_the_runs_own_certificates_and_password_get_in() {
    let dir = tempfile::tempdir().unwrap();
    let mine = access(dir.path(), "mine", 0, 1, &["127.0.0.1"]);
    let other = access(dir.path(), "other", 0, 1, &["127.0.0.1"]);
    let learner_side = read(mine.join("learner"));
    assert!(learner_side.tls.is_some(), "the TLS files beside the credentials are found");
    let (run, at) = ("tls-test", endpoint(1).replace("tcp/", "tls/"));
    let learner = LearnerLink::listen(run, &at, Duration::ZERO, Some(&learner_side)).unwrap();
    learner.serve("config", "over TLS".into());
    let short = Duration::from_secs(2);
    // Another run's certificates and password: the handshake fails.
    let theirs = read(other.join("actor-0"));
    assert!(colav_remote::fetch(run, &at, 0, &["config"], short, Some(&theirs)).is_err());
    // The run's password with another run's certificates: still refused.
    let mixed_dir = dir.path().join("mixed");
    std::fs::create_dir_all(&mixed_dir).unwrap();
    for f in ["ca.pem", "cert.pem", "key.pem"] {
        std::fs::copy(other.join("actor-0").join(f), mixed_dir.join(f)).unwrap();
    }
    std::fs::copy(mine.join("actor-0/credentials"), mixed_dir.join("credentials")).unwrap();
    let mixed = read(mixed_dir);
    assert!(colav_remote::fetch(run, &at, 0, &["config"], short, Some(&mixed)).is_err());
    let ours = read(mine.join("actor-0"));
    let docs = colav_remote::fetch(run, &at, 0, &["config"], Duration::from_secs(10), Some(&ours));
    assert_eq!(docs.unwrap(), ["over TLS"]);
    drop(learner);
    // The run's own files, but a learner certificate that names another address than the one
    // the actor reached it by: the actor refuses it (it could be anyone's with that cert).
    let misnamed = access(dir.path(), "misnamed", 0, 1, &["192.0.2.1", "elsewhere.example"]);
    let at = endpoint(2).replace("tcp/", "tls/");
    let learner =
        LearnerLink::listen(run, &at, Duration::ZERO, Some(&read(misnamed.join("learner"))));
    learner.unwrap().serve("config", "over TLS".into());
    let misnamed_actor = read(misnamed.join("actor-0"));
    assert!(colav_remote::fetch(run, &at, 0, &["config"], short, Some(&misnamed_actor)).is_err());
    // Half the TLS files: refused when read, naming what is missing.
    std::fs::remove_file(mine.join("actor-0/key.pem")).unwrap();
    let e = Credentials::read(&mine.join("actor-0/credentials")).unwrap_err().to_string();
    assert!(e.contains("key.pem"), "{e}");
}

fn batch(actor_id: u32, seq: u64) -> TransitionBatch {
    TransitionBatch { actor_id, seq, count: 1, ..TransitionBatch::default() }
}

/// Actor 1's folder in an attacker's hands, with the learner of actors 1 and 2 and a real actor
/// 2: every wildcard form and every key not actor 1's reaches no one, and actor 1's own keys
/// carry nothing in actor 2's name. Actor 1's own batch, sent as itself, still arrives (so the
/// test would see it if the access control let nothing through).
#[test]
fn an_actors_credentials_let_it_be_that_actor_and_no_other() {
    let dir = tempfile::tempdir().unwrap();
    let folder = access(dir.path(), "run", 1, 2, &["127.0.0.1"]);
    let (run, at) = ("confine-test", endpoint(3).replace("tcp/", "tls/"));
    let learner_side = read(folder.join("learner"));
    assert_eq!(learner_side.actors(), [1, 2]);
    let mut learner = LearnerLink::listen(run, &at, Duration::ZERO, Some(&learner_side)).unwrap();
    let long = Duration::from_secs(10);
    let mut real =
        ActorLink::connect(run, &at, (2, 0), 8, long, Some(&read(folder.join("actor-2"))));
    let real = real.as_mut().unwrap();
    let mine = folder.join("actor-1");
    let (user, password) = {
        let text = std::fs::read_to_string(mine.join("credentials")).unwrap();
        let (u, p) = text.trim().split_once(':').unwrap();
        (u.to_string(), p.to_string())
    };
    assert_eq!(user, "colav-actor-1");
    // Actor 1's certificate with actor 2's password: the subject is user and certificate.
    let other_pw = std::fs::read_to_string(folder.join("actor-2/credentials")).unwrap();
    let other_pw = other_pw.trim().split_once(':').unwrap().1.to_string();
    let cross = session(&at, "colav-actor-2", &other_pw, Some(&mine));
    let attacker = session(&at, &user, &password, Some(&mine));

    let k = format!("colav/{run}");
    let stop = wire::encode_control(&Control { beat: 99, stop: 1, learner_pid: 1, updates: 0 });
    let nan = wire::encode_weights(
        &WeightsHeader { epoch: 1, version: 9, step: 0, len: 4 },
        &[f32::NAN; 4],
    );
    let as_two = wire::encode_batch(&batch(2, 0));
    let episode =
        wire::encode_episode(&EpisodeSummary { actor_id: 2, steps: 1, ..Default::default() });
    let goodbye = wire::encode_goodbye(&Goodbye { actor_id: 2, ..Default::default() });
    let wildcards = [
        format!("{k}/*"),
        format!("{k}/**"),
        "colav/**".into(),
        "**".into(),
        format!("{k}/weight$*"),
        "colav/*/control".into(),
        format!("{k}/$*trol"),
    ];
    let mut forged: Vec<(String, Vec<u8>)> = Vec::new();
    for key in &wildcards {
        forged.extend([(key.clone(), stop.clone()), (key.clone(), nan.clone())]);
        forged.push((key.clone(), as_two.clone()));
    }
    for (what, payload) in [
        ("control", &stop),
        ("weights", &nan),
        ("ack/2/0", &wire::encode_ack(&wire::Ack { received: 50, consumed: 50 })),
        ("actor/2/transitions", &as_two),
        ("actor/*/transitions", &as_two),
        ("actor/2/episodes", &episode),
        // Its own keys, in actor 2's name: the access control lets it through; the learner
        // drops it.
        ("actor/1/transitions", &as_two),
        ("actor/1/episodes", &episode),
    ] {
        forged.push((format!("{k}/{what}"), payload.clone()));
    }
    let mut tokens = Vec::new();
    for key in [
        format!("{k}/alive/*"),
        format!("{k}/alive/actor/2/7"),
        format!("{k}/alive/actor/**"),
        format!("{k}/alive/learner"),
    ] {
        tokens.extend(attacker.liveliness().declare_token(key).wait().ok());
    }
    let mut goodbyes_answered = 0;
    let start = Instant::now();
    let (mut beats, mut stops, mut weights) = (0, 0, 0);
    let (mut batches, mut theirs, mut episodes, mut goodbyes) = (0, 0, 0, 0);
    let mut params = vec![0.5f32; 4];
    while start.elapsed() < Duration::from_secs(4) {
        for (key, payload) in &forged {
            let _ = attacker.put(key, payload.clone()).wait();
            let _ = cross.put(key, payload.clone()).wait();
        }
        for key in [format!("{k}/actor/2/goodbye"), format!("{k}/actor/1/goodbye")] {
            let replies = attacker
                .get(key)
                .payload(goodbye.clone())
                .timeout(Duration::from_millis(100))
                .wait()
                .unwrap();
            goodbyes_answered += replies.iter().filter(|r| r.result().is_ok()).count();
        }
        let _ = attacker
            .put(format!("{k}/actor/1/transitions"), wire::encode_batch(&batch(1, 0)))
            .wait();
        learner.beat(&Control { beat: 1, stop: 0, learner_pid: 2, updates: 0 }).unwrap();
        learner.poll();
        learner.take_batches(|b| if b.actor_id == 1 { theirs += 1 } else { batches += 1 });
        learner.take_episodes(|_| episodes += 1);
        learner.take_goodbyes(|_| goodbyes += 1);
        if let Some(c) = real.control().unwrap() {
            beats += 1;
            stops += c.stop as usize;
        }
        if real.take_weights(&mut params).unwrap().is_some() {
            weights += 1;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(beats > 10, "the learner's heartbeats reach actor 2: {beats}");
    assert_eq!((stops, weights), (0, 0), "a forged stop or weights reached actor 2");
    assert_eq!(params, [0.5; 4]);
    assert_eq!((batches, episodes, goodbyes, goodbyes_answered), (0, 0, 0, 0));
    assert_eq!(theirs, 1, "actor 1's own first batch, as itself, is taken once");
    assert!(learner.stats().misattributed > 0, "{:?}", learner.stats());
    assert_eq!(learner.live_actors(), 1, "only the real actor 2's presence");
    // The real actor still delivers, under its own keys.
    assert!(real.try_send(&batch(2, 0), Duration::from_millis(100)).unwrap());
    let start = Instant::now();
    while batches == 0 && start.elapsed() < long {
        learner.poll();
        learner.take_batches(|b| batches += (b.actor_id == 2) as usize);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(batches, 1);
    drop(tokens);
}
