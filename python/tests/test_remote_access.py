"""What a stranger with the official Zenoh client (eclipse-zenoh from PyPI) gets from a
learner that listens for remote actors: nothing without the run's certificates and an actor's
password, and with them (an authenticated actor) still no way to pose as the learner, on any
key expression, wildcards included (docs/design.md §5.3). Loopback only, multicast scouting
off."""

import json
import os
import socket
import subprocess
import time
from pathlib import Path

import pytest
import zenoh

ROOT = Path(__file__).resolve().parents[2]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def credentials(dir, name):
    out = dir / name
    subprocess.run([ROOT / "scripts/remote-credentials.sh", out, "127.0.0.1"], check=True)
    return out


def open_session(endpoint, tls=None, password=None):
    """A client session to `endpoint`, with the TLS files of folder `tls` and the user and
    password of its credentials file (or `password` instead); raises when refused."""
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    if tls is not None:
        for key, file in [("root_ca_certificate", "ca.pem"), ("connect_certificate", "cert.pem"),
                          ("connect_private_key", "key.pem")]:
            c.insert_json5(f"transport/link/tls/{key}", json.dumps(str(tls / file)))
        c.insert_json5("transport/link/tls/enable_mtls", "true")
        user, secret = (tls / "credentials").read_text().strip().split(":", 1)
        c.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        c.insert_json5("transport/auth/usrpwd/password", json.dumps(password or secret))
    return zenoh.open(c)


def drain(subscriber):
    """The payloads a subscriber has received so far."""
    out = []
    while (sample := subscriber.try_recv()) is not None:
        out.append(sample.payload.to_bytes())
    return out


def eventually(query, seconds=20):
    """`query()`'s first non-empty answer within `seconds` (an empty list after them)."""
    deadline = time.monotonic() + seconds
    while not (got := query()) and time.monotonic() < deadline:
        time.sleep(0.2)
    return got


@pytest.fixture
def learner(colav_bin, tmp_path):
    """A learner of one remote actor listening on loopback over TLS with its run's
    credentials; yields (run id, endpoint, the run's credentials folder, another run's)."""
    mine, other = credentials(tmp_path, "mine"), credentials(tmp_path, "other")
    run_id, port = f"pyattack-{os.getpid()}", free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    p = subprocess.Popen(
        [colav_bin, "learner", "--run-id", run_id, "--run", tmp_path / "run", "--episodes", "5",
         "--set", f"transport.listen={endpoint}",
         "--set", f"transport.credentials={mine / 'learner/credentials'}",
         "--set", "actors.count=1", "--set", "learner.no_actor_seconds=60"],
        stdout=subprocess.DEVNULL, stderr=open(tmp_path / "learner.log", "w"))
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                open_session(endpoint, mine / "actor-0").close()
                break
            except zenoh.ZError:
                assert p.poll() is None, (tmp_path / "learner.log").read_text()
                assert time.monotonic() < deadline, "the learner never listened"
                time.sleep(0.2)
        yield run_id, endpoint, mine, other
    finally:
        p.terminate()
        p.wait(timeout=30)


def test_without_the_runs_certificates_and_password_no_session_opens(learner):
    run_id, endpoint, mine, other = learner
    plain = endpoint.replace("tls/", "tcp/")
    with pytest.raises(zenoh.ZError):
        open_session(plain)  # plain TCP to the TLS port
    with pytest.raises(zenoh.ZError):
        open_session(endpoint, other / "actor-0")  # another run's certificates and password
    with pytest.raises(zenoh.ZError):
        open_session(endpoint, mine / "actor-0", password="0" * 32)  # the run's certificates
    # The run's own actor files: the session opens and finds the learner and its config (the
    # learner declares them just after it listens).
    s = open_session(endpoint, mine / "actor-0")
    try:
        tokens = eventually(lambda: [str(r.ok.key_expr) for r in
                                     s.liveliness().get(f"colav/{run_id}/alive/learner",
                                                        timeout=2) if r.ok])
        assert f"colav/{run_id}/alive/learner" in tokens
        docs = eventually(lambda: [r.ok.payload.to_string() for r in
                                   s.get(f"colav/{run_id}/doc/config", timeout=2) if r.ok])
        assert "[safety]" in docs[0]
    finally:
        s.close()


def test_an_authenticated_actor_cannot_send_what_only_the_learner_sends(learner):
    run_id, endpoint, mine, _ = learner
    k = f"colav/{run_id}"
    forger, watcher = (open_session(endpoint, mine / "actor-0"),
                       open_session(endpoint, mine / "actor-0"))
    try:
        keys = [f"{k}/weights", f"{k}/control", f"{k}/ack/0/0"]
        subs = {key: watcher.declare_subscriber(key) for key in keys}
        forger.declare_queryable(f"{k}/doc/forged", lambda q: q.reply(q.key_expr, "x"))
        time.sleep(1.0)
        forged = b"forged by an actor" * 4
        wildcards = [f"{k}/*", f"{k}/**", "colav/**", "**", f"{k}/weight$*",
                     "colav/*/control", f"{k}/$*trol"]
        for key in keys + wildcards:
            forger.put(key, forged)
        time.sleep(1.5)
        got = {key: drain(subs[key]) for key in keys}
        # The learner's own heartbeat reaches the watcher (every 0.1 s): its subscription works,
        # so a forged payload would have been seen.
        assert len(got[f"{k}/control"]) > 3, got
        assert [key for key in keys if forged in got[key]] == [], got
        answers = [r for r in watcher.get(f"{k}/doc/forged", timeout=2) if r.ok]
        assert answers == [], "an actor's queryable answered"
        # Nor may it listen where it was not given: another actor's acks, everything (a
        # session of its own, since a session hands what it was let receive to every local
        # subscriber that matches).
        spy = open_session(endpoint, mine / "actor-0")
        try:
            subs = [spy.declare_subscriber(key) for key in (f"{k}/ack/1/0", f"{k}/**")]
            time.sleep(1.0)
            assert [drain(s) for s in subs] == [[], []]
        finally:
            spy.close()
    finally:
        forger.close()
        watcher.close()
