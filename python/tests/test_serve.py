"""`colav serve` from another language: a Python robot loop on eclipse-zenoh, speaking the JSON of
docs/design.md section 5.4, gets colav.SafetyLayer's command for the policy's action."""

import json
import socket
import subprocess
import time

import numpy as np
import zenoh

import colav


def _client(endpoint):
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


def test_a_python_robot_loop_gets_the_policys_command_behind_the_safety_layer(colav_bin, trained, tmp_path):
    model, _ = trained
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    log = open(tmp_path / "serve.log", "w")
    node = subprocess.Popen([colav_bin, "serve", "--model", str(model), "--listen", endpoint, "--name", "py"],
                            stdout=subprocess.PIPE, stderr=log, text=True)
    try:
        assert "colav/serve/py/state" in node.stdout.readline()
        session = None
        for _ in range(100):
            try:
                session = _client(endpoint)
                break
            except zenoh.ZError:
                time.sleep(0.1)
        assert session is not None
        # A liveliness query answers at once, empty until the node serves.
        deadline = time.monotonic() + 30
        while not list(session.liveliness().get("colav/serve/py/alive", timeout=0.5)):
            assert time.monotonic() < deadline, "the node never served"
            time.sleep(0.05)
        commands = session.declare_subscriber("colav/serve/py/command")
        time.sleep(0.3)

        env = colav.ComauEnv(setting="iv")
        obs, _ = env.reset(seed=colav.episode_seed(colav.EVAL_SEED, 0))
        layer = colav.SafetyLayer(setting="iv")
        policy = colav.Policy.load(model)

        def answer(seq):
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                sample = commands.try_recv()
                if sample is None:
                    time.sleep(0.001)
                    continue
                c = json.loads(bytes(sample.payload.to_bytes()))
                if c["seq"] == seq and not (c["reason"] or "").startswith("stale state"):
                    return c
            raise AssertionError(f"no answer to state {seq}")

        for seq in range(20):
            st = env.state()
            track = {"position": st["obstacle"], "velocity": st["obstacle_velocity"], "age": 0.05}
            state = {"seq": seq, "q": st["q"], "qd": st["qd"], "target": st["target"], "obstacle": track}
            session.put("colav/serve/py/state", json.dumps(state))
            c = answer(seq)
            want = layer.decide(st["q"], st["qd"], policy(obs), obstacle=st["obstacle"],
                                obstacle_velocity=st["obstacle_velocity"], age=0.05)
            assert c["command"] == list(want["command"]), seq
            assert (c["intervention"], c["reason"]) == (want["intervention"], None), seq
            obs, *_ = env.step(np.array(c["command"]))
        # A state without its fields: the node brakes, naming why, for the last seq it had.
        session.put("colav/serve/py/state", json.dumps({"seq": 99, "q": [0] * 6}))
        c = answer(19)
        assert c["command"] == [0.0] * 6 and "undecodable state" in c["reason"], c
        session.close()
    finally:
        node.kill()
        node.wait()
        log.close()
