"""Swapping the served model without a restart (issues 6 and 14): SIGHUP, once and in a
storm; the admin route, which takes a registered sha256 and never a path; and the models that
are refused at load and at reload (a tampered or lying card, a network that answers K̃ ≤ 0, a
card that is not the registry's), the old model serving on.

Each test runs a server of its own where it signals it or changes its model files.
"""
import json
import os
import re
import shutil
import signal
import sqlite3
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from grainheat.services.contracts.card import ModelFileError, card_digest, card_path, write_card
from grainheat.services.inference.launch import start_service, stop_service
from grainheat.services.inference.registry import default_model_path
from grainheat.services.inference.surrogate import Surrogate

from .conftest import running_server
from .helpers import GOOD

# 1. SIGHUP -----------------------------------------------------------------------------------

def test_one_sighup_reloads_and_the_server_keeps_answering():
    """One SIGHUP (two in a row are a known hang, not tested here): the server re-reads its
    model file, stays up and ready, and answers as before (the file is unchanged)."""
    proc, url = start_service(default_model_path())
    try:
        fd = proc.stderr.fileno()
        os.set_blocking(fd, False)  # the log is read while the server runs; never block on it

        def log() -> str:
            try:
                return os.read(fd, 1 << 16).decode(errors="replace")
            except BlockingIOError:
                return ""

        body = {"porosity": [0.12, 0.15, 0.40], "fabric_xx": [0.52, 0.5, 0.5],
                "fabric_yy": [0.48, 0.5, 0.5], "fabric_xy": [0.01, 0.0, 0.0],
                "conductivity": [80.0, 120.0, 100.0]}
        before = httpx.post(url + "/v1/conductivity", json=body, timeout=10).json()
        sha = httpx.get(url + "/readyz", timeout=10).json()["model_sha256"]
        seen = log()

        proc.send_signal(signal.SIGHUP)
        deadline = time.time() + 10.0
        ready = card = None
        while time.time() < deadline:
            assert proc.poll() is None, f"SIGHUP killed the server (rc {proc.returncode})"
            seen += log()
            try:
                ready = httpx.get(url + "/readyz", timeout=2)
                card = httpx.get(url + "/v1/model", timeout=2)
            except httpx.HTTPError:
                ready = card = None
            if ("SIGHUP" in seen and ready is not None and ready.status_code == 200
                    and card.status_code == 200):
                break
            time.sleep(0.05)
        assert "SIGHUP: model reloaded" in seen, seen[-2000:]
        assert "refused" not in seen
        assert ready.json()["status"] == "ready" and ready.json()["model_sha256"] == sha
        assert card.json()["sha256"] == sha

        assert httpx.get(url + "/healthz", timeout=10).json() == {"status": "ok"}
        after = httpx.post(url + "/v1/conductivity", json=body, timeout=10).json()
        assert after == before and after["inside"] == [True, True, False]
        # exactly one swap so far (the SIGHUP's): an explicit reload is the second
        r = httpx.post(url + "/v1/admin/reload", timeout=10)
        assert r.status_code == 200 and r.json()["model_sha256"] == sha
        assert r.json()["swaps"] == 2
        assert proc.poll() is None
    finally:
        stop_service(proc)


def test_a_storm_of_sighups_leaves_the_server_answering():
    """Ten SIGHUPs 1 ms apart (two were enough to hang the server for good): /healthz and a
    query still answer within seconds, and the reloads were folded, not queued one per signal
    while a reload held its lock."""
    proc, url = start_service(default_model_path())
    try:
        body = {"porosity": [0.13], "fabric": [0.0], "conductivity": 100.0}
        before = httpx.post(url + "/v1/conductivity", json=body, timeout=5).json()
        for _ in range(10):
            os.kill(proc.pid, signal.SIGHUP)
            time.sleep(0.001)
        deadline = time.time() + 15
        while True:
            try:
                health = httpx.get(url + "/healthz", timeout=2)
                break
            except httpx.HTTPError:
                assert time.time() < deadline, "the server stopped answering after SIGHUPs"
        assert health.status_code == 200 and proc.poll() is None
        after = httpx.post(url + "/v1/conductivity", json=body, timeout=5).json()
        assert after["kxx"] == before["kxx"]
        time.sleep(1.0)  # let the folded reloads finish
        swaps = httpx.post(url + "/v1/admin/reload", json={}, timeout=10).json()["swaps"]
        assert 2 <= swaps <= 11  # at least one SIGHUP reload plus this one, at most one each
    finally:
        stop_service(proc)


# 2. the admin route takes no path ------------------------------------------------------------

@pytest.mark.parametrize("path, status", [(12, 422), (["x"], 422), ("/etc/passwd", 422),
                                          ("x" * 5000, 413), ({"a": 1}, 422)])
def test_a_reload_path_is_refused_and_the_connection_stays_usable(server, path, status):
    """A path was a 500 that reset the connection, then any path was loaded; now a reload
    takes only a registered sha256 (or nothing), and the next request works on the same
    connection."""
    with httpx.Client(base_url=server, timeout=10) as http:
        response = http.post("/v1/admin/reload", json={"path": path})
        assert response.status_code == status
        if status == 422:
            assert "path: a reload takes a registered model" in response.json()["detail"]
        good = http.post("/v1/conductivity", json={"porosity": [0.13], "fabric": [0.0],
                                                   "conductivity": 100.0})
        assert good.status_code == 200


# 3. models that are refused, at load and at reload -------------------------------------------

def _copy_model(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    model = folder / "surrogate.onnx"
    shutil.copy(default_model_path(), model)
    shutil.copy(card_path(default_model_path()), card_path(model))
    return model


def _rewrite_card(model: Path, change, reseal: bool = True) -> None:
    card = json.loads(card_path(model).read_text())
    change(card)
    if reseal:
        card["card_sha256"] = card_digest(card)
    card_path(model).write_text(json.dumps(card))


def _set(path: list, value):
    def change(card):
        target = card
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return change


@pytest.mark.parametrize("change, reseal, message", [
    (_set(["metrics", "validation", "r2_kxx"], 0.999), False, "changed after it was written"),
    (_set(["inputs", "name"], "x"), True, "input name 'x' is not the model's"),
    (_set(["validity", "hull"], [[0.1, 0.0], [0.2, 0.0], [0.3, 0.0]]), True,
     "hull is empty"),
    (_set(["validity", "hull"], [[0.1, 0.0]]), True, "≥ 3 finite"),
    (lambda card: card["probes"]["outputs"][0].__setitem__(0, 0.5), True,
     "disagrees with its card's probes"),
    (lambda card: card.pop("probes"), True, "has no 'probes'"),
], ids=["tampered", "input-name", "empty-hull", "one-vertex", "probes-disagree", "no-probes"])
def test_a_lying_card_is_refused(tmp_path, change, reseal, message):
    model = _copy_model(tmp_path)
    _rewrite_card(model, change, reseal)
    with pytest.raises(ModelFileError, match=re.escape(message)):
        Surrogate(model)


def _negative_model(folder: Path) -> Path:
    """A well-formed ONNX model of one's own that answers K̃ = −(η, f) − 1, with an honest
    card (its probes are its own answers)."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    node = helper.make_node("Sub", ["minus_one", "porosity_fabric"], ["conductivity"])
    graph = helper.make_graph(
        [node], "negative",
        [helper.make_tensor_value_info("porosity_fabric", TensorProto.FLOAT, ["n", 2])],
        [helper.make_tensor_value_info("conductivity", TensorProto.FLOAT, ["n", 2])],
        [helper.make_tensor("minus_one", TensorProto.FLOAT, [2], [-1.0, -1.0])])
    model = _copy_model(folder)
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), model)
    card = json.loads(card_path(model).read_text())
    points = np.asarray(card["probes"]["points"], dtype=np.float32)
    card["probes"]["outputs"] = (-1.0 - points).astype(float).tolist()
    write_card(model, {k: v for k, v in card.items() if k not in ("sha256", "card_sha256")})
    return model


def test_a_model_that_answers_negative_conductivity_is_refused(tmp_path):
    with pytest.raises(ModelFileError, match="K̃ ≤ 0 at its own probes"):
        Surrogate(_negative_model(tmp_path))


def test_reload_refuses_bad_models_and_keeps_the_old_one(tmp_path):
    """The configured file replaced by a tampered card or a negative model: 409 and the old
    model keeps serving; a registered model whose card differs from the registry's: 409."""
    model = _copy_model(tmp_path / "served")
    registry = tmp_path / "registry.sqlite"
    with sqlite3.connect(registry) as conn:
        conn.execute("CREATE TABLE models (sha256 TEXT PRIMARY KEY, file TEXT, "
                     "dataset_hash TEXT, card TEXT, created REAL)")
        other = _copy_model(tmp_path / "other")
        card = json.loads(card_path(other).read_text())
        card["split"]["seed"] = 99  # the registry's record of the card differs from the file's
        conn.execute("INSERT INTO models VALUES (?, ?, ?, ?, ?)",
                     (card["sha256"], "other/surrogate.onnx", "x", json.dumps(card), 0.0))
    with running_server("--db", str(registry), model=model) as url:
        sha = httpx.get(url + "/readyz").json()["model_sha256"]
        _rewrite_card(model, _set(["metrics", "validation", "r2_kxx"], 0.999), reseal=False)
        r = httpx.post(url + "/v1/admin/reload")
        assert r.status_code == 409 and "changed after" in r.json()["detail"]
        _negative_model(tmp_path / "served")
        r = httpx.post(url + "/v1/admin/reload")
        assert r.status_code == 409 and "K̃ ≤ 0" in r.json()["detail"]
        r = httpx.post(url + "/v1/admin/reload", json={"sha256": card["sha256"]})
        assert r.status_code == 409 and "not the one registered" in r.json()["detail"]
        assert httpx.get(url + "/readyz").json()["model_sha256"] == sha
        r = httpx.post(url + "/v1/conductivity", content=GOOD,
                       headers={"content-type": "application/json"})
        assert r.status_code == 200 and r.json()["model_sha256"] == sha

