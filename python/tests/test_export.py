"""`colav export`'s policy.onnx, run by ONNX Runtime, acts as colav's own forward pass, and its
contract.json describes what colav feeds it."""

import json
import struct
import sys
from pathlib import Path

import numpy as np
import onnxruntime as ort

import colav

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from onnx_check import evaluation_states  # noqa: E402

STATES = 10_000


def _scale_output_layer(src, dst, factor):
    """Copies a model file with every output-layer weight times `factor`: a short training
    leaves the output layer near its U(-3e-3, 3e-3) start, and actions near 0 would agree with
    any graph that outputs about 0."""
    data = bytearray(open(src, "rb").read())
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    layers = [k for k in header if k.startswith("average.l") and k.endswith(".weight")]
    last = max(layers, key=lambda k: int(k.split(".")[1][1:]))
    for group in ("online", "target", "average"):
        lo, hi = header[last.replace("average", group)]["data_offsets"]
        w = np.frombuffer(bytes(data[8 + n + lo : 8 + n + hi]), dtype="<f4") * factor
        data[8 + n + lo : 8 + n + hi] = w.astype("<f4").tobytes()
    open(dst, "wb").write(bytes(data))


def test_onnx_runtime_acts_as_colav_on_ten_thousand_evaluation_states(cli, tmp_path, trained):
    model, _ = trained
    scaled = tmp_path / "scaled.safetensors"
    _scale_output_layer(model, scaled, 300.0)
    out = tmp_path / "deploy"
    cli("export", "--model", scaled, "--out", out)
    contract = json.loads((out / "contract.json").read_text())
    names = [e["name"] for e in contract["observation"]["entries"]]
    assert len(names) == len(set(names)) == colav.OBS_DIM
    assert [e["index"] for e in contract["observation"]["entries"]] == list(range(colav.OBS_DIM))
    bound = np.array(contract["action"]["velocity_bound"])

    # States of colav's evaluation episodes (setting iv's seeds), the policy acting in them.
    states, actions, _ = evaluation_states(colav.Policy.load(scaled), STATES)

    session = ort.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
    assert [i.name for i in session.get_inputs()] == [contract["onnx"]["input"]]
    got_action, got_velocity = session.run(
        [contract["onnx"]["action_output"], contract["onnx"]["joint_velocity_output"]],
        {contract["onnx"]["input"]: states},
    )
    assert got_action.shape == got_velocity.shape == (STATES, colav.ACT_DIM)
    assert np.abs(got_action - actions).max() <= 1e-5
    assert np.abs(got_velocity - actions * bound).max() <= 1e-5
    # The states and actions span what a policy does: not all near zero, not all saturated.
    assert np.abs(actions).max() > 0.5 and (np.abs(actions) < 0.9).mean() > 0.2
    assert len(np.unique(states[:, 18])) > 100, "the obstacle moves through the states"


def test_the_contract_carries_the_models_configuration_and_refuses_a_residual_model(cli, colav_bin, tmp_path, trained):
    import subprocess

    model, _ = trained
    cli("export", "--model", model, "--out", tmp_path / "d")
    contract = json.loads((tmp_path / "d" / "contract.json").read_text())
    assert contract["trained_with"]["env"]["episode_steps"] == 40
    assert contract["dt"] == contract["trained_with"]["env"]["dt"]
    assert contract["observation"]["layout"] == "comau-2"
    assert contract["model"]["weights"] == "average" and len(contract["model"]["weights_sha256"]) == 64
    online = json.loads(cli("export", "--model", model, "--out", tmp_path / "o", "--weights", "online") and (tmp_path / "o" / "contract.json").read_text())
    assert online["model"]["weights_sha256"] != contract["model"]["weights_sha256"]

    run = tmp_path / "residual"
    args = ["train-sync", "--setting", "iv", "--episodes", "1", "--run", run,
            "--set", "env.episode_steps=20", "--set", "env.residual=apf"]
    cli(*args)
    p = subprocess.run([colav_bin, "export", "--model", run / "model.safetensors", "--out", tmp_path / "r"],
                       capture_output=True, text=True)
    assert p.returncode != 0 and "env.residual = apf" in p.stderr, p.stderr
    assert not (tmp_path / "r").exists(), "nothing is written for a refused model"
