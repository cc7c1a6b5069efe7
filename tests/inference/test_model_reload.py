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
import subprocess
import sys
import threading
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
from .helpers import GOOD, copy_model, fixed_batch_model, pocket_model, reseal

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
        while httpx.get(url + "/readyz", timeout=5).json()["swaps"] < 1:  # a folded reload
            assert time.time() < deadline, "no SIGHUP reload was ever done"
            time.sleep(0.05)
        swaps = httpx.post(url + "/v1/admin/reload", json={}, timeout=10).json()["swaps"]
        assert 2 <= swaps <= 11  # the SIGHUP reloads (one to ten: folded) plus this one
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



# 4. a bad card or model never ends reloading, nor start-up in an internal error (issue 25) ----

def _deep_card(model: Path) -> None:
    """The card nested 10⁵ deep (json.loads raised RecursionError)."""
    card_path(model).write_text('{"metrics": ' + "[" * 100_000 + "]" * 100_000 + "}")


BAD_MODELS = {  # name: (how to make it from a copy of the shipped model, what the refusal says)
    "nested-1e5": (_deep_card, "nested too deeply"),
    "box_min-one-value": (lambda m: reseal(m, _set(["validity", "box_min"], [0.1])),
                          "validity.box_min"),
    "sha256-a-number": (lambda m: reseal(m, _set(["sha256"], 123)), "sha256 is not a string"),
    "box_max-a-string": (lambda m: reseal(m, _set(["validity", "box_max"], [0.2, "wide"])),
                         "validity.box_max.1"),
    "fixed-batch": (lambda m: fixed_batch_model(m.parent), "fixed batch size of 1"),
}


def _bad_model(folder: Path, name: str) -> Path:
    model = copy_model(folder)
    make, _ = BAD_MODELS[name]
    made = make(model)
    return made if isinstance(made, Path) else model


@pytest.mark.parametrize("name", list(BAD_MODELS))
def test_each_bad_card_is_a_refusal_that_names_the_field(tmp_path, name):
    """Each of these raised RecursionError, IndexError, TypeError, numpy's or onnxruntime's
    own error out of the loader; now each is a ModelFileError naming what is wrong."""
    model = _bad_model(tmp_path, name)
    with pytest.raises(ModelFileError, match=re.escape(BAD_MODELS[name][1])):
        Surrogate(model)


def _serve_once(model: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "serve", "--model",
                           str(model), "--port", "1"], capture_output=True, text=True,
                          timeout=120, env={k: v for k, v in os.environ.items()
                                            if k != "GRAINHEAT_API_TOKEN"})


@pytest.mark.parametrize("name", ["nested-1e5", "sha256-a-number", "fixed-batch"])
def test_serve_refuses_a_bad_model_at_start_with_exit_2(tmp_path, name):
    """``serve`` ended in ``internal error``; now exit 2, the problem named, no traceback."""
    out = _serve_once(_bad_model(tmp_path, name))
    assert out.returncode == 2, out.stderr[-2000:]
    assert "grainheat: error:" in out.stderr and BAD_MODELS[name][1] in out.stderr
    assert "internal error" not in out.stderr and "Traceback" not in out.stderr


def test_sighup_and_the_admin_route_survive_every_bad_model(tmp_path):
    """The configured file replaced by each bad model in turn: a SIGHUP logs the refusal
    (the reloader task used to end, silently, and never serve a SIGHUP again) and the admin
    route answers a JSON 409 (it was a plain-text 500); the old model serves on. Then the good
    file back and one more SIGHUP: it is reloaded."""
    model = copy_model(tmp_path / "served")
    good = {p.name: p.read_bytes() for p in (model, card_path(model))}
    proc, url = start_service(model)
    try:
        fd = proc.stderr.fileno()
        os.set_blocking(fd, False)
        seen = [""]

        def wait_for_log(text: str, count: int) -> None:
            deadline = time.time() + 20
            while seen[0].count(text) < count:
                assert time.time() < deadline, f"no {count}× {text!r} in: {seen[0][-3000:]}"
                assert proc.poll() is None, f"the server died: {seen[0][-3000:]}"
                try:
                    seen[0] += os.read(fd, 1 << 16).decode(errors="replace")
                except BlockingIOError:
                    time.sleep(0.05)

        sha = httpx.get(url + "/readyz").json()["model_sha256"]
        for i, name in enumerate(BAD_MODELS, start=1):
            _bad_model(tmp_path / "served", name)
            proc.send_signal(signal.SIGHUP)
            wait_for_log("SIGHUP: model refused", i)
            r = httpx.post(url + "/v1/admin/reload", timeout=30)
            assert r.status_code == 409, (name, r.text[:300])
            assert r.headers["content-type"] == "application/json"
            assert BAD_MODELS[name][1] in r.json()["detail"]
            assert httpx.get(url + "/readyz").json()["model_sha256"] == sha
        for name, data in good.items():
            (tmp_path / "served" / name).write_bytes(data)
        proc.send_signal(signal.SIGHUP)
        wait_for_log("SIGHUP: model reloaded", 1)
        assert "Traceback" not in seen[0]
        r = httpx.post(url + "/v1/conductivity", content=GOOD,
                       headers={"content-type": "application/json"})
        assert r.status_code == 200 and r.json()["model_sha256"] == sha
    finally:
        stop_service(proc)


# 5. a negative pocket between the sampled points (issue 25, case 3) --------------------------

def test_a_negative_pocket_inside_the_region_is_found_at_load(tmp_path):
    """A network negative on a band of η 2·10⁻⁵ wide through its region, between every point
    the old check sampled (its 41 × 41 grid and edge points, where it equals the shipped
    network): queries there were 500s under every policy and /readyz said ready. The load
    check now bounds the network over cells that cover the region, so it finds the pocket:
    the model is refused, naming a point in it, at load, at start-up and at reload."""
    model, witness = pocket_model(tmp_path / "pocket")
    import onnxruntime as ort

    session = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    assert session.run(None, {"porosity_fabric": witness[None].astype(np.float32)})[0].max() < 0
    with pytest.raises(ModelFileError, match=r"answers K̃ = \(-.* inside its validity region"):
        Surrogate(model)
    out = _serve_once(model)
    assert out.returncode == 2 and "inside its validity region" in out.stderr
    served = copy_model(tmp_path / "served")
    with running_server(model=served) as url:
        for name in ("surrogate.onnx", "surrogate.card.json"):
            shutil.copy(model.parent / name, served.parent / name)
        r = httpx.post(url + "/v1/admin/reload")
        assert r.status_code == 409 and "inside its validity region" in r.json()["detail"]
        eta, f = witness
        for outside in ("clamp", "reject", "extrapolate"):
            r = httpx.post(url + "/v1/conductivity", json={
                "porosity": [eta], "fabric": [f], "conductivity": 100.0, "outside": outside})
            assert r.status_code == 200 and r.json()["kxx"][0] > 0


def test_an_answer_the_proof_excludes_is_withheld_with_a_503(tmp_path):
    """Should the network still answer K̃ ≤ 0 inside its region (a bug in the proof, a broken
    runtime; here: a loaded model's session swapped for the pocket network behind the load
    check's back), the hot path does not 500: a 503 that names the items, the withheld items
    counted in /metrics, and /readyz 503 ``degraded`` until another model is swapped in."""
    import asyncio

    import onnxruntime as ort

    from grainheat.services.inference.app import create_app
    from grainheat.services.inference.model_holder import ModelHolder
    from grainheat.services.inference.settings import ServiceSettings

    model, witness = pocket_model(tmp_path / "pocket")
    surrogate = Surrogate(default_model_path())
    surrogate.session = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    app = create_app(ServiceSettings(model_path=default_model_path()))
    app.holder = ModelHolder(default_model_path(), surrogate)

    async def calls():
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://127.0.0.1") as c:
            bad = await c.post("/v1/conductivity", json={
                "porosity": [0.14, witness[0]], "fabric": [0.0, witness[1]],
                "conductivity": 100.0})
            good = await c.post("/v1/conductivity", content=GOOD,
                                headers={"content-type": "application/json"})
            return bad, good, await c.get("/readyz"), await c.get("/metrics")

    bad, good, ready, metrics = asyncio.run(calls())
    assert bad.status_code == 503 and "withheld" in bad.json()["detail"]
    assert "[1]" in bad.json()["detail"]
    assert good.status_code == 200
    assert ready.status_code == 503 and ready.json()["status"] == "degraded"
    assert "grainheat_withheld_items_total 1.0" in metrics.text


# 6. a locked registry does not stall the event loop (issue 25, case 5) ------------------------

def test_a_locked_registry_holds_only_the_reload_not_the_server(tmp_path):
    """Another program holds the registry locked: a reload by sha256 answers 409 (locked)
    after its wait, and /healthz, asked after the reload was sent, is answered before it
    (the lookup blocked the event loop for everyone for 5 s)."""
    model = copy_model(tmp_path / "served")
    registry = tmp_path / "registry.sqlite"
    card = json.loads(card_path(model).read_text())
    with sqlite3.connect(registry) as conn:
        conn.execute("CREATE TABLE models (sha256 TEXT PRIMARY KEY, file TEXT, "
                     "dataset_hash TEXT, card TEXT, created REAL)")
        conn.execute("INSERT INTO models VALUES (?, ?, ?, ?, ?)",
                     (card["sha256"], "served/surrogate.onnx", "x", json.dumps(card), 0.0))
    with running_server("--db", str(registry), model=model) as url:
        assert httpx.post(url + "/v1/admin/reload", json={"sha256": card["sha256"]}
                          ).status_code == 200
        holder = sqlite3.connect(registry, isolation_level=None)
        holder.execute("BEGIN EXCLUSIVE")
        try:
            order, answers = [], {}

            def reload():
                answers["reload"] = httpx.post(url + "/v1/admin/reload", timeout=30,
                                               json={"sha256": card["sha256"]})
                order.append("reload")

            thread = threading.Thread(target=reload)
            thread.start()
            time.sleep(0.3)  # the reload is waiting on the lock by now
            assert httpx.get(url + "/healthz", timeout=30).status_code == 200
            order.append("health")
            thread.join(30)
        finally:
            holder.rollback()
            holder.close()
        assert order == ["health", "reload"]
        assert answers["reload"].status_code == 409
        assert "locked" in answers["reload"].json()["detail"]
