//! Who may talk to a run over Zenoh (docs/design.md §5.3), with Zenoh's own means: its
//! user/password authentication (a challenge with a nonce and an HMAC of the password; the
//! password never crosses the link) and its access control. A learner given credentials
//! refuses every session that does not prove them, and lets an authenticated actor publish
//! batches and episodes, ask for goodbyes, weights and documents, and declare its presence,
//! but never publish weights, control or acks, serve anything, or pose as the learner. Over a
//! `tls/` endpoint the link is Zenoh's TLS with both sides' certificates checked against the
//! run's own authority (`ca.pem`, `cert.pem`, `key.pem` beside the credentials file, as
//! scripts/remote-credentials.sh makes them).

use std::path::{Path, PathBuf};

use crate::{Keys, RemoteError};

/// A run's credentials: one `user:password` line in a file (the form of Zenoh's password
/// dictionary, so the learner hands Zenoh the file itself), and the TLS files beside it if
/// they are there.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    /// The file.
    pub path: PathBuf,
    /// The user actors authenticate as.
    pub user: String,
    password: String,
    /// The folder of `ca.pem`, `cert.pem` and `key.pem`, where the credentials file has them
    /// beside it.
    pub tls: Option<PathBuf>,
}

/// The TLS files a credentials folder holds.
pub const TLS_FILES: [&str; 3] = ["ca.pem", "cert.pem", "key.pem"];

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Credentials {{ path: {:?}, user: {:?}, password: <hidden> }}",
            self.path, self.user
        )
    }
}

/// The shortest password a credentials file may hold: launch.sh writes 32 hex digits.
pub const MIN_PASSWORD: usize = 16;

impl Credentials {
    /// Reads and checks `path`: one line `user:password`, the user of letters, digits, '-'
    /// and '_', the password at least [`MIN_PASSWORD`] characters without spaces.
    pub fn read(path: &Path) -> Result<Self, RemoteError> {
        let bad = |message: String| RemoteError::Credentials {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let line = lines.next().ok_or_else(|| bad("it is empty".into()))?;
        if lines.next().is_some() {
            return Err(bad("it must hold one line, user:password".into()));
        }
        let (user, password) =
            line.split_once(':').ok_or_else(|| bad("its line is not user:password".into()))?;
        let user_ok = !user.is_empty()
            && user.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !user_ok {
            return Err(bad(format!("user `{user}` must be letters, digits, '-' and '_'")));
        }
        if password.len() < MIN_PASSWORD || password.chars().any(char::is_whitespace) {
            return Err(bad(format!(
                "the password must be at least {MIN_PASSWORD} characters, without spaces"
            )));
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
        Ok(Self { path: path.to_path_buf(), user: user.into(), password: password.into(), tls })
    }

    /// The credentials a configuration's `transport.credentials` names, if it names any.
    pub fn named(path: &str) -> Result<Option<Self>, RemoteError> {
        (!path.is_empty()).then(|| Self::read(Path::new(path))).transpose()
    }
}

/// A client's side: prove the credentials (and, over TLS, present its certificate).
pub(crate) fn client(c: &mut zenoh::Config, creds: &Credentials) -> Result<(), String> {
    set(c, "transport/auth/usrpwd/user", &json(&creds.user))?;
    set(c, "transport/auth/usrpwd/password", &json(&creds.password))?;
    if tls(c, creds, "connect")? {
        // The learner's certificate must be the run authority's and name the address it was
        // reached by (scripts/remote-credentials.sh names the listen address, or this host's
        // for a wildcard, and each --learner-name): docs/design.md §5.3.
        set(c, "transport/link/tls/verify_name_on_connect", "true")?;
    }
    Ok(())
}

/// The learner's side: only sessions that prove `creds` open, and what they may do.
pub(crate) fn router(
    c: &mut zenoh::Config,
    run_id: &str,
    creds: &Credentials,
) -> Result<(), String> {
    set(c, "transport/auth/usrpwd/dictionary_file", &json(&creds.path.display().to_string()))?;
    tls(c, creds, "listen")?;
    set(c, "access_control", &access_control(run_id, &creds.user))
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

/// Zenoh's access-control document for run `run_id`'s actors, authenticated as `user`:
/// everything they may do is allowed by default; what only the learner may do is denied
/// (incoming from them: publications of weights, control and acks, any queryable, any reply,
/// and the learner's presence token).
pub(crate) fn access_control(run_id: &str, user: &str) -> String {
    let k = Keys::new(run_id);
    let list = |keys: &[String]| keys.iter().map(|s| json(s)).collect::<Vec<_>>().join(", ");
    let learners = list(&[k.key("weights"), k.key("control"), k.key("ack/**")]);
    let everything = list(&["**".to_string()]);
    let presence = list(&[k.key("alive/learner")]);
    format!(
        r#"{{
  enabled: true,
  default_permission: "allow",
  rules: [
    {{ id: "only-the-learner-sends", messages: ["put", "delete"], flows: ["ingress"], permission: "deny", key_exprs: [{learners}] }},
    {{ id: "only-the-learner-serves", messages: ["declare_queryable", "reply"], flows: ["ingress"], permission: "deny", key_exprs: [{everything}] }},
    {{ id: "only-the-learner-is-the-learner", messages: ["liveliness_token"], flows: ["ingress"], permission: "deny", key_exprs: [{presence}] }},
  ],
  subjects: [{{ id: "actors", usernames: [{user}] }}],
  policies: [{{ id: "actors", rules: ["only-the-learner-sends", "only-the-learner-serves", "only-the-learner-is-the-learner"], subjects: ["actors"] }}],
}}"#,
        user = json(user),
    )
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
    fn a_credentials_file_holds_one_good_line() {
        let d = tempfile::tempdir().unwrap();
        let good = write(d.path(), "good", "colav-actor:0123456789abcdef0123\n");
        let c = Credentials::read(&good).unwrap();
        assert_eq!(c.user, "colav-actor");
        assert!(!format!("{c:?}").contains("0123456789"), "Debug hides the password");
        for (name, text, why) in [
            ("empty", "", "empty"),
            ("two", "a:0123456789abcdef0\nb:0123456789abcdef0\n", "one line"),
            ("no-colon", "colav-actor", "user:password"),
            ("short", "colav-actor:short", "at least"),
            ("user", "co lav:0123456789abcdef0123", "letters"),
        ] {
            let e = Credentials::read(&write(d.path(), name, text)).unwrap_err().to_string();
            assert!(e.contains(why) && e.contains(name), "{name}: {e}");
        }
        assert!(Credentials::read(&d.path().join("absent")).is_err());
    }

    #[test]
    fn the_access_control_document_is_zenohs() {
        let mut c = zenoh::Config::default();
        set(&mut c, "access_control", &access_control("run-1", "colav-actor")).unwrap();
        let text = access_control("run-1", "colav-actor");
        assert!(
            text.contains("\"colav/run-1/weights\"") && text.contains("\"colav/run-1/ack/**\"")
        );
    }
}
