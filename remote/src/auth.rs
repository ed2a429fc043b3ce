//! Who may talk to a run over Zenoh (docs/design.md §5.3), with Zenoh's own means: its
//! user/password authentication (a challenge with a nonce and an HMAC of the password; the
//! password never crosses the link) and its access control. Each remote actor has its own
//! user, `colav-actor-<id>`, and a learner given their passwords refuses every session that
//! does not prove one. Access is denied by default: actor k's session may put only its own
//! batches and episodes (`…/actor/k/…`), ask only for its goodbye, the weights and the run's
//! documents, subscribe only to the weights, the heartbeat and its own acks, and declare only
//! its own presence; anything else, and every wildcard key expression, is refused by Zenoh,
//! whatever it intersects. The learner then checks that what comes under actor k's keys says
//! it is actor k's, so a stolen actor folder lets its holder be that one actor, not another,
//! and not the learner. Over a `tls/` endpoint the link is Zenoh's TLS with both sides'
//! certificates checked against the run's own authority (`ca.pem`, `cert.pem`, `key.pem`
//! beside the credentials file, as scripts/remote-credentials.sh makes them), and actor k's
//! session must also present actor k's certificate.

use std::path::{Path, PathBuf};

use crate::{Keys, RemoteError};

/// Credentials: lines `user:password` in a file, the form of Zenoh's password dictionary. An
/// actor's holds its one line; the learner's holds a line per remote actor and is handed to
/// Zenoh as it is. The TLS files beside it are taken too if they are there.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    /// The file.
    pub path: PathBuf,
    users: Vec<(String, String)>,
    /// The folder of `ca.pem`, `cert.pem` and `key.pem`, where the credentials file has them
    /// beside it.
    pub tls: Option<PathBuf>,
}

/// The TLS files a credentials folder holds.
pub const TLS_FILES: [&str; 3] = ["ca.pem", "cert.pem", "key.pem"];

/// The start of a remote actor's user name; its id follows.
pub const ACTOR_USER: &str = "colav-actor-";

/// Actor `id`'s user name (and its certificate's common name).
pub fn actor_user(id: u32) -> String {
    format!("{ACTOR_USER}{id}")
}

/// The actor id a user name stands for.
fn actor_of(user: &str) -> Option<u32> {
    let digits = user.strip_prefix(ACTOR_USER)?;
    let canonical = !digits.starts_with('0') || digits == "0";
    digits.parse().ok().filter(|_| canonical && digits.bytes().all(|b| b.is_ascii_digit()))
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let users: Vec<_> = self.users.iter().map(|(u, _)| u).collect();
        write!(f, "Credentials {{ path: {:?}, users: {users:?}, passwords: <hidden> }}", self.path)
    }
}

/// The shortest password a credentials file may hold: scripts/remote-credentials.sh writes 32
/// hex digits.
pub const MIN_PASSWORD: usize = 16;

impl Credentials {
    /// Reads and checks `path`: lines `user:password`, each user `colav-actor-<id>` and once,
    /// each password at least [`MIN_PASSWORD`] characters without spaces.
    pub fn read(path: &Path) -> Result<Self, RemoteError> {
        let bad = |message: String| RemoteError::Credentials {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let mut users: Vec<(String, String)> = Vec::new();
        for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let at = |m: String| bad(format!("line {}: {m}", n + 1));
            let (user, password) =
                line.split_once(':').ok_or_else(|| at("it is not user:password".into()))?;
            if actor_of(user).is_none() {
                return Err(at(format!(
                    "user `{user}` is not {ACTOR_USER}<id>: each remote actor has its own (scripts/remote-credentials.sh makes them)"
                )));
            }
            if password.len() < MIN_PASSWORD || password.chars().any(char::is_whitespace) {
                return Err(at(format!(
                    "the password must be at least {MIN_PASSWORD} characters, without spaces"
                )));
            }
            if users.iter().any(|(u, _)| u == user) {
                return Err(at(format!("user `{user}` comes twice")));
            }
            users.push((user.into(), password.into()));
        }
        if users.is_empty() {
            return Err(bad("it is empty".into()));
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        let present = TLS_FILES.map(|f| dir.join(f).is_file());
        let tls = match present {
            [true, true, true] => Some(dir.to_path_buf()),
            [false, false, false] => None,
            _ => {
                return Err(bad(format!(
                    "beside it, {} must all be there or none (scripts/remote-credentials.sh makes them)",
                    TLS_FILES.join(", ")
                )));
            }
        };
        Ok(Self { path: path.to_path_buf(), users, tls })
    }

    /// The credentials a configuration's `transport.credentials` names, if it names any.
    pub fn named(path: &str) -> Result<Option<Self>, RemoteError> {
        (!path.is_empty()).then(|| Self::read(Path::new(path))).transpose()
    }

    /// The actor ids it admits, in the file's order.
    pub fn actors(&self) -> Vec<u32> {
        self.users.iter().filter_map(|(u, _)| actor_of(u)).collect()
    }

    /// The one actor these credentials are, checked to be `id`: an actor's file holds one line.
    pub(crate) fn as_actor(&self, id: u32) -> Result<(&str, &str), RemoteError> {
        let bad = |message: String| RemoteError::Credentials {
            path: self.path.display().to_string(),
            message,
        };
        let [(user, password)] = self.users.as_slice() else {
            return Err(bad(format!(
                "it holds {} users, as the learner's does: an actor takes its own folder's (actor-<id>/credentials)",
                self.users.len()
            )));
        };
        match actor_of(user) {
            Some(k) if k == id => Ok((user, password)),
            _ => Err(bad(format!("they are {user}'s, not actor {id}'s ({})", actor_user(id)))),
        }
    }
}

/// A client's side, for actor `id`: prove its credentials (and, over TLS, present its
/// certificate).
pub(crate) fn client(
    c: &mut zenoh::Config,
    creds: &Credentials,
    id: u32,
) -> Result<(), RemoteError> {
    let (user, password) = creds.as_actor(id)?;
    let r = (|| {
        set(c, "transport/auth/usrpwd/user", &json(user))?;
        set(c, "transport/auth/usrpwd/password", &json(password))?;
        if tls(c, creds, "connect")? {
            // The learner's certificate must be the run authority's and name the address it
            // was reached by (scripts/remote-credentials.sh names the listen address, or this
            // host's for a wildcard, and each --learner-name): docs/design.md §5.3.
            set(c, "transport/link/tls/verify_name_on_connect", "true")?;
        }
        Ok(())
    })();
    r.map_err(|message| RemoteError::Credentials {
        path: creds.path.display().to_string(),
        message,
    })
}

/// The learner's side: only sessions that prove one of `creds`' users open, and what each may
/// do.
pub(crate) fn router(
    c: &mut zenoh::Config,
    run_id: &str,
    creds: &Credentials,
) -> Result<(), String> {
    set(c, "transport/auth/usrpwd/dictionary_file", &json(&creds.path.display().to_string()))?;
    let tls = tls(c, creds, "listen")?;
    set(c, "access_control", &access_control(run_id, &creds.actors(), tls))
}

/// Zenoh's TLS settings for one side (`listen` or `connect`), where the credentials have TLS
/// files: the run's authority, this side's certificate and key, and mutual TLS (which Zenoh's
/// client needs too, or it presents no certificate). Whether there were any.
fn tls(c: &mut zenoh::Config, creds: &Credentials, side: &str) -> Result<bool, String> {
    let Some(dir) = &creds.tls else { return Ok(false) };
    let file = |name: &str| json(&dir.join(name).display().to_string());
    set(c, "transport/link/tls/root_ca_certificate", &file("ca.pem"))?;
    set(c, &format!("transport/link/tls/{side}_certificate"), &file("cert.pem"))?;
    set(c, &format!("transport/link/tls/{side}_private_key"), &file("key.pem"))?;
    set(c, "transport/link/tls/enable_mtls", "true")?;
    Ok(true)
}

fn set(c: &mut zenoh::Config, key: &str, value: &str) -> Result<(), String> {
    c.insert_json5(key, value).map_err(|e| format!("{key}: {e}"))
}

fn json(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// Zenoh's access-control document for run `run_id`'s remote actors `ids`: deny by default;
/// per actor, a subject (its user, and over TLS its certificate's name too) and a policy of
/// what it may send (ingress) and be sent (egress). Zenoh allows a message only where an allow
/// rule's key expression includes the message's, so a wildcard reaches nothing it was not
/// given whole.
pub(crate) fn access_control(run_id: &str, ids: &[u32], tls: bool) -> String {
    let k = Keys::new(run_id);
    let (mut rules, mut subjects, mut policies) = (String::new(), String::new(), String::new());
    for &id in ids {
        let subject = format!("actor-{id}");
        let mut names = Vec::new();
        for (n, (messages, flow, keys)) in actor_rules(&k, id).iter().enumerate() {
            let name = format!("{subject}-{n}");
            rules += &format!(
                "    {{ id: {}, messages: [{}], flows: [\"{flow}\"], permission: \"allow\", key_exprs: [{}] }},\n",
                json(&name),
                messages.iter().map(|m| json(m)).collect::<Vec<_>>().join(", "),
                keys.iter().map(|s| json(s)).collect::<Vec<_>>().join(", "),
            );
            names.push(json(&name));
        }
        let user = json(&actor_user(id));
        let certificate =
            if tls { format!(", cert_common_names: [{user}]") } else { String::new() };
        subjects +=
            &format!("    {{ id: {}, usernames: [{user}]{certificate} }},\n", json(&subject));
        policies += &format!(
            "    {{ id: {0}, rules: [{1}], subjects: [{0}] }},\n",
            json(&subject),
            names.join(", ")
        );
    }
    format!(
        "{{\n  enabled: true,\n  default_permission: \"deny\",\n  rules: [\n{rules}  ],\n  subjects: [\n{subjects}  ],\n  policies: [\n{policies}  ],\n}}"
    )
}

/// What actor `id` may do: (messages, flow, key expressions).
fn actor_rules(k: &Keys, id: u32) -> Vec<(Vec<&'static str>, &'static str, Vec<String>)> {
    let own = |what: &str| k.actor(id, what);
    let asks = vec![own("goodbye"), k.key("weights/latest"), k.key("doc/*")];
    let hears = vec![k.key("weights"), k.key("control"), k.acks(id)];
    let learner = vec![k.key("alive/learner")];
    // Where the learner listens and answers, so that the actor's publishers and queries find
    // it (a publisher sends only where a subscriber is declared); and others' presence.
    let mut declared = vec![k.key("alive/learner"), k.all_tokens()];
    declared.extend(["transitions", "episodes", "goodbye"].map(|w| k.actors(w)));
    declared.extend([k.key("weights/latest"), k.key("doc/*")]);
    vec![
        (vec!["put"], "ingress", vec![own("transitions"), own("episodes")]),
        (vec!["query"], "ingress", asks.clone()),
        (vec!["declare_subscriber"], "ingress", hears.clone()),
        (vec!["declare_liveliness_subscriber", "liveliness_query"], "ingress", learner),
        (vec!["liveliness_token"], "ingress", vec![k.actor_tokens(id)]),
        (vec!["put"], "egress", hears),
        (vec!["reply"], "egress", asks),
        (
            vec![
                "liveliness_token",
                "declare_subscriber",
                "declare_queryable",
                "declare_liveliness_subscriber",
            ],
            "egress",
            declared,
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn a_credentials_file_holds_actors_each_once() {
        let d = tempfile::tempdir().unwrap();
        let pw = "0123456789abcdef0123";
        let one = write(d.path(), "one", &format!("colav-actor-3:{pw}\n"));
        let c = Credentials::read(&one).unwrap();
        assert_eq!(c.actors(), [3]);
        assert!(c.as_actor(3).is_ok());
        let e = c.as_actor(4).unwrap_err().to_string();
        assert!(e.contains("colav-actor-3's, not actor 4's"), "{e}");
        assert!(!format!("{c:?}").contains("0123456789"), "Debug hides the password");
        let list = write(d.path(), "list", &format!("colav-actor-1:{pw}\ncolav-actor-2:{pw}\n"));
        let c = Credentials::read(&list).unwrap();
        assert_eq!(c.actors(), [1, 2]);
        let e = c.as_actor(1).unwrap_err().to_string();
        assert!(e.contains("holds 2 users"), "{e}");
        for (name, text, why) in [
            ("empty", String::new(), "empty"),
            ("twice", format!("colav-actor-1:{pw}\ncolav-actor-1:{pw}x\n"), "comes twice"),
            ("no-colon", "colav-actor-1".into(), "user:password"),
            ("short", "colav-actor-1:short".into(), "at least"),
            ("shared", format!("colav-actor:{pw}"), "is not colav-actor-<id>"),
            ("leading-zero", format!("colav-actor-01:{pw}"), "is not colav-actor-<id>"),
            ("stranger", format!("mallory:{pw}"), "is not colav-actor-<id>"),
        ] {
            let e = Credentials::read(&write(d.path(), name, &text)).unwrap_err().to_string();
            assert!(e.contains(why) && e.contains(name), "{name}: {e}");
        }
        assert!(Credentials::read(&d.path().join("absent")).is_err());
    }

    #[test]
    fn the_access_control_document_is_zenohs_and_denies_by_default() {
        let text = access_control("run-1", &[2, 5], true);
        let mut c = zenoh::Config::default();
        set(&mut c, "access_control", &text).unwrap();
        assert!(text.contains(r#"default_permission: "deny""#), "{text}");
        assert!(text.contains("\"colav/run-1/actor/5/transitions\""), "{text}");
        assert!(text.contains(r#"cert_common_names: ["colav-actor-2"]"#), "{text}");
        assert!(!text.contains(r#"permission: "deny", "#), "only allow rules: {text}");
        let plain = access_control("run-1", &[2], false);
        assert!(!plain.contains("cert_common_names"), "{plain}");
    }
}
