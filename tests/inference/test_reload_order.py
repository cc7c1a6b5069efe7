"""The order of checks on reload (issue 27): a refused model never serves. The "other" model
here is a *different* model (the shipped state model: its own sha256, a valid file), so a swap
that made it current before the card check would show on /readyz; a copy of the served file
could not tell. It is first offered under the served model's card record (refused: 409, the
old sha256 serves on), then under its own (accepted: the sha256 changes, so the refusal was
the check's, not the file's); and in process through the holder, whose swap count and current
model stay as they were after a refusal."""
import json
import shutil
import sqlite3

import httpx
import pytest

from grainheat.services.contracts.card import ModelFileError, card_path
from grainheat.services.inference.model_holder import ModelHolder
from grainheat.services.inference.registry import default_model_path

from .conftest import running_server
from .helpers import GOOD, copy_model

STATE = default_model_path().parent / "surrogate_state.onnx"


def test_the_holder_refuses_a_different_model_whose_card_is_not_the_registered_one():
    holder = ModelHolder(default_model_path())
    served = holder.current
    with pytest.raises(ModelFileError, match="not the one registered"):
        holder.swap(STATE, card_sha256=served.card_sha256)
    assert holder.current is served and holder.swaps == 0
    new = holder.swap(STATE)  # the same file on its own terms: accepted, and different
    assert holder.current is new and new.sha256 != served.sha256 and holder.swaps == 1


def _registry(path, rows):
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE models (sha256 TEXT PRIMARY KEY, file TEXT, "
                     "dataset_hash TEXT, card TEXT, created REAL)")
        conn.executemany("INSERT INTO models VALUES (?, ?, ?, ?, ?)", rows)
    conn.close()


def test_a_refused_reload_by_sha256_never_serves_the_other_model(tmp_path):
    model = copy_model(tmp_path / "served")
    other = tmp_path / "other" / STATE.name
    other.parent.mkdir()
    shutil.copy(STATE, other)
    shutil.copy(card_path(STATE), card_path(other))
    own_card = json.loads(card_path(other).read_text())
    served_card = json.loads(card_path(model).read_text())
    sha = own_card["sha256"]
    registry = tmp_path / "registry.sqlite"
    _registry(registry, [(sha, f"other/{STATE.name}", "x", json.dumps(served_card), 0.0)])
    with running_server("--db", str(registry), model=model) as url:
        served = httpx.get(url + "/readyz", timeout=10).json()["model_sha256"]
        assert served != sha
        r = httpx.post(url + "/v1/admin/reload", json={"sha256": sha}, timeout=30)
        assert r.status_code == 409 and "not the one registered" in r.json()["detail"]
        assert httpx.get(url + "/readyz", timeout=10).json()["model_sha256"] == served
        answer = httpx.post(url + "/v1/conductivity", content=GOOD, timeout=10,
                            headers={"content-type": "application/json"})
        assert answer.status_code == 200 and answer.json()["model_sha256"] == served
        with sqlite3.connect(registry) as conn:  # the registry's record made right
            conn.execute("UPDATE models SET card = ? WHERE sha256 = ?",
                         (json.dumps(own_card), sha))
        conn.close()
        r = httpx.post(url + "/v1/admin/reload", json={"sha256": sha}, timeout=30)
        assert r.status_code == 200 and r.json()["model_sha256"] == sha
        assert httpx.get(url + "/readyz", timeout=10).json()["model_sha256"] == sha
