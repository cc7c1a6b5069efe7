"""Every benchmark, campaign, database and training command once, through the real console
entry point with ``--json``: stdout must be exactly one JSON object, and its content must be
physically sensible or consistent with what the test put in (README.md, "Commands").

The database commands share one tiny database built once for the module: the worker tests'
``small_campaign`` (40 disks, fast walls) widened to 3 porosities × 2 ratios = 6 RVEs, because
``grainheat train`` refuses fewer than 5 RVEs.
"""
import csv
import hashlib
import json
import math
import sqlite3
import subprocess
import sys

import numpy as np
import pytest

from grainheat.db.store import Store
from grainheat.services.executor import make_executor
from grainheat.services.worker.coordinator import run_campaign
from tests.fvm.test_scene_and_coupling import OPENFOAM
from tests.worker.conftest import small_campaign  # noqa: F401 - a fixture, used by name
from tests.worker.test_campaign import _check_complete

CLI = [sys.executable, "-m", "grainheat.clients.cli"]
N_RVES = 6


def _json(*args, cwd=None, timeout=300) -> dict:
    """Run ``grainheat ARGS --json``; stdout must be exactly one JSON object."""
    out = subprocess.run([*CLI, *args, "--json"], capture_output=True, text=True,
                         timeout=timeout, cwd=cwd)
    assert out.returncode == 0, out.stderr[-3000:]
    decoder = json.JSONDecoder()
    text = out.stdout.strip()
    result, end = decoder.raw_decode(text)
    assert end == len(text), f"more than one JSON value on stdout: {text[end:end + 200]!r}"
    assert isinstance(result, dict)
    return result


def _finite(*values) -> bool:
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


@pytest.fixture(scope="module")
def campaign():
    """``small_campaign`` with a third porosity, its own name and seeds (so its keys differ
    from the fixture's own four specs, which the status test enqueues on top)."""
    return small_campaign.__wrapped__().model_copy(
        update={"name": "cli", "seed": 100, "porosities": [0.12, 0.13, 0.14]})


@pytest.fixture(scope="module")
def database(tmp_path_factory, campaign):
    """A real SQLite file + arrays folder with 6 finished 40-disk RVEs (run on 2 processes,
    as ``grainheat campaign run`` does), checked with the worker tests' own checker."""
    path = tmp_path_factory.mktemp("db") / "db.sqlite"
    with Store(path) as store:
        assert store.enqueue(campaign.specs(), campaign.name) == N_RVES
        with make_executor(2) as (executor, where):
            result = run_campaign(store, executor, where=where)
        assert result["counts"]["done"] == N_RVES and not result["failures"]
        _check_complete(store, campaign)
    return path


# ----------------------------------------------------------------------------- benchmarks
def test_bench_dem_reports_a_stable_step_and_consistent_throughput():
    """5000 steps of the 500-disk compression scene (generated packing, no file needed).

    The step must be below the critical one (else the run is unstable); the walls only move
    inward, so the box porosity can only fall from its initial 0.575 (and after 0.1 s at
    5 mm/s a wall it falls by well under 0.05); throughput must equal particles × steps over the
    reported wall time; the three phase shares are fractions summing to 1.
    """
    r = _json("bench", "dem", "--steps", "5000")
    assert r["particles"] == 500 and r["steps"] == 5000 and r["threads"] == 1
    assert r["packing"].startswith("generated")
    assert r["time_step_s"] == pytest.approx(2e-5) and r["time_step_s"] < r["critical_time_step_s"]
    assert 0.525 < r["final_box_porosity"] < 0.575
    assert r["particle_steps_per_s"] == pytest.approx(500 * 5000 / r["wall_time_s"], rel=1e-9)
    assert r["list_builds"] >= 1 and r["contacts_at_end"] >= 0
    shares = r["share"]
    assert all(0.0 <= s <= 1.0 for s in shares.values())
    assert sum(shares.values()) == pytest.approx(1.0, abs=1e-12)


def test_bench_heat_frozen_network_agrees_with_the_explicit_pipe_model():
    """500 disks, frozen step 50 s (100 BDF2 steps over 5000 s).

    Both integrators solve the same linear network ODE; at the explicit step the two differ
    only by forward Euler's O(dt/τ) error, so their gap over the 100 s window must be under
    1 K (1 % of the 100 K drive), and strictly smaller than the gap at dt = 50 s (half the
    window), which must still be finite and under the 100 K range of the problem. With the
    bottom at 100 K and the other walls insulated, the mean lies in (0, 100] K (a hair of
    BDF2 overshoot allowed). A triangular lattice has at most 3 contacts per disk.
    """
    r = _json("bench", "heat", "--particles", "500", "--dt", "50")
    assert r["particles"] == 500 and r["frozen_steps"] == 100
    assert 500 < r["contacts"] <= 3 * 500 and r["wall_contacts"] > 0
    assert 0.0 < r["mean_temperature_at_end_k"] <= 100.0 + 1e-6
    assert r["explicit_steps"] * r["explicit_dt_s"] == pytest.approx(100.0, rel=1e-12)
    coarse = r["max_abs_diff_at_window_k"]["frozen dt=50 s"]
    fine = r["max_abs_diff_at_window_k"]["frozen dt=explicit dt"]
    assert _finite(coarse, fine)
    assert 0.0 <= fine < 1.0 and fine < coarse < 100.0


def test_bench_fvm_reproduces_the_openfoam_baseline_mean():
    """The 80 × 16, 5000-step isotropic baseline (one timed repeat after the warm-up).

    The mean temperature at 5000 s must equal the OpenFOAM reference the FVM tests use
    (6 decimals given, so 1e-6 K); the time per step times the steps cannot exceed the run's
    wall time, and the one factorization is part of that run.
    """
    r = _json("bench", "fvm", "--repeats", "1")
    assert r["cells"] == 80 * 16 and r["steps"] == 5000
    assert r["mean_temperature_at_5000_s_k"] == pytest.approx(OPENFOAM[5000][0], abs=1e-6)
    assert 0 < r["median_time_per_step_s"] * r["steps"] <= r["median_run_s"]
    assert 0 < r["factorization_s"] < r["median_run_s"]


def test_bench_serve_round_trips_on_loopback():
    """A real ``grainheat serve`` and a bare echo on 127.0.0.1, 5 repeats per batch size,
    0.5 s of load.

    Each batch size (1, 1280, 10⁵) must report positive finite medians with p99 ≥ median for
    the service and an echo median, and each ratio must be the service's median over the
    echo's (no bound on the ratio itself: 5 repeats on 2 shared cores are too noisy); the
    goals must repeat the table; the load phase must have completed requests over at least
    the asked 0.5 s, and its items/s must equal requests × 1280 over the measured seconds.
    """
    r = _json("bench", "serve", "--repeats", "5", "--seconds", "0.5")
    assert [b["items"] for b in r["batches"]] == [1, 1280, 100_000]
    for batch in r["batches"]:
        for mode in ("json", "binary"):
            m = batch[mode]
            assert _finite(m["median_s"], m["p99_s"], m["echo_median_s"])
            assert 0 < m["median_s"] <= m["p99_s"] and m["echo_median_s"] > 0
            assert m["ratio_to_echo"] == pytest.approx(m["median_s"] / m["echo_median_s"],
                                                       rel=1e-12)
    by_items = {b["items"]: b for b in r["batches"]}
    assert r["goals"]["binary_1280_over_echo"] == by_items[1280]["binary"]["ratio_to_echo"]
    assert r["goals"]["json_100000_s"] == by_items[100_000]["json"]["median_s"]
    floor = r["in_process_1280"]
    assert floor["ratio"] == pytest.approx(floor["surrogate_s"] / floor["bare_onnxruntime_s"])
    load = r["concurrent"]
    assert load["clients"] == 4 and load["requests"] >= 1 and load["seconds"] >= 0.5
    assert load["items_per_s"] == pytest.approx(load["requests"] * 1280 / load["seconds"],
                                                rel=1e-9)


# ----------------------------------------------------------------------------- database
def test_campaign_status_counts_every_job_and_names_the_failure(database, small_campaign,
                                                                tmp_path):
    """On a copy of the 6-RVE database, the 4 specs of ``small_campaign`` are enqueued and one
    of them is marked failed with a known error: status must report exactly 6 done, 3 pending,
    1 failed, 0 running, and list that one failure with its key, attempt and error text.
    """
    db = tmp_path / "status.sqlite"
    with sqlite3.connect(database) as src, sqlite3.connect(db) as dst:
        src.backup(dst)
    specs = small_campaign.specs()
    with Store(db) as store:
        assert store.enqueue(specs, small_campaign.name) == 4
        store.mark_running(specs[0].key(), "test")
        store.mark_failed(specs[0].key(), "boom: a known failure")
    r = _json("campaign", "status", "--db", str(db))
    assert r["db"] == str(db)
    assert r["counts"] == {"pending": 3, "running": 0, "done": N_RVES, "failed": 1}
    (failure,) = r["failures"]
    assert failure["key"] == specs[0].key() and failure["attempts"] == 1
    assert failure["error"] == "boom: a known failure"
    assert failure["particles"] == 40 and failure["target_porosity"] == specs[0].porosity


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_db_export_csv_and_npz_with_and_without_the_90_degree_twins(database, tmp_path):
    """``--augment rot90`` gives each of the 6 RVEs its 90° twin (12 rows), ``none`` only the
    RVEs (6 rows). In every twin K̃xx and K̃yy swap, K̃xy and f change sign and η stays, exactly
    (the export copies values, it computes nothing). CSV and NPZ of the same data carry the
    same dataset hash, which differs from the un-augmented one.
    """
    rot_csv = _json("db", "export", "--db", str(database), "--format", "csv", "--augment",
                    "rot90", "--out", str(tmp_path / "rot.csv"))
    none_csv = _json("db", "export", "--db", str(database), "--format", "csv", "--augment",
                     "none", "--out", str(tmp_path / "none.csv"))
    rot_npz = _json("db", "export", "--db", str(database), "--format", "npz", "--augment",
                    "rot90", "--out", str(tmp_path / "rot.npz"))
    none_npz = _json("db", "export", "--db", str(database), "--format", "npz", "--augment",
                     "none", "--out", str(tmp_path / "none.npz"))
    assert none_csv["rows"] == none_npz["rows"] == N_RVES
    assert rot_csv["rows"] == rot_npz["rows"] == 2 * N_RVES
    assert rot_csv["rves"] == none_csv["rves"] == N_RVES
    assert rot_csv["dataset_sha256"] == rot_npz["dataset_sha256"] != none_csv["dataset_sha256"]
    assert none_csv["dataset_sha256"] == none_npz["dataset_sha256"]

    rows = _read_csv(tmp_path / "rot.csv")
    assert len(rows) == 2 * N_RVES and len(_read_csv(tmp_path / "none.csv")) == N_RVES
    original = {r["key"]: r for r in rows if r["rotation"] == "0"}
    twins = {r["key"]: r for r in rows if r["rotation"] == "90"}
    assert len(original) == len(twins) == N_RVES and original.keys() == twins.keys()
    for key, a in original.items():
        b = twins[key]
        assert float(b["kxx"]) == float(a["kyy"]) and float(b["kyy"]) == float(a["kxx"])
        assert float(b["kxy"]) == -float(a["kxy"]) and float(b["f"]) == -float(a["f"])
        assert float(b["porosity"]) == float(a["porosity"])
        assert 0 < float(a["kxx"]) < 1 and 0 < float(a["kyy"]) < 1  # K̃ = K / k of a porous bed

    npz = np.load(tmp_path / "rot.npz")
    first, second = slice(0, N_RVES), slice(N_RVES, 2 * N_RVES)
    assert np.array_equal(npz["key"][first], npz["key"][second])
    assert np.array_equal(npz["rotation"], [0] * N_RVES + [90] * N_RVES)
    assert np.array_equal(npz["kxx"][second], npz["kyy"][first])
    assert np.array_equal(npz["kyy"][second], npz["kxx"][first])
    assert np.load(tmp_path / "none.npz")["kxx"].shape == (N_RVES,)


def test_db_plot_writes_the_figure(database, tmp_path):
    """``db plot --out DIR`` writes ``database_maps.png`` there: a real PNG over 10 kB (three
    colour-mapped panels at 130 dpi; an empty or failed figure is a few kB at most), and it
    counts the 6 RVEs."""
    out = tmp_path / "figures"
    r = _json("db", "plot", "--db", str(database), "--out", str(out))
    assert r["rves"] == N_RVES
    (figure,) = r["figures"]
    png = out / "database_maps.png"
    assert figure == str(png)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_train_exports_an_onnx_model_its_card_describes(database, tmp_path):
    """300 epochs on the 6 RVEs (12 rows with twins). The card's sha256 must be the sha256 of
    the written .onnx file, the dataset hash must be the one ``db export`` reports for the
    same (rot90) data, R² values must be finite numbers (≤ 1 by definition; too few epochs
    and points to ask for more), the 80/20 split by RVE must keep every twin with its RVE
    (even, nonzero row counts summing to 12), and the model must be registered in the database.
    """
    pytest.importorskip("torch")
    out = tmp_path / "model"
    r = _json("train", "--db", str(database), "--out", str(out), "--epochs", "300")
    model, card_path = out / "surrogate.onnx", out / "surrogate.card.json"
    assert r["files"] == {"model": str(model), "card": str(card_path)}
    assert model.stat().st_size > 0 and card_path.stat().st_size > 0
    card = json.loads(card_path.read_text())
    digest = hashlib.sha256(model.read_bytes()).hexdigest()
    assert card["sha256"] == digest == r["sha256"]
    exported = _json("db", "export", "--db", str(database), "--out", str(tmp_path / "d.csv"))
    assert card["dataset_sha256"] == r["dataset_sha256"] == exported["dataset_sha256"]
    r2 = [v for part in r["metrics"].values() if isinstance(part, dict)
          for k, v in part.items() if k.startswith("r2")]
    assert len(r2) == 4 and all(_finite(v) and v <= 1.0 for v in r2)
    rows = (r["metrics"]["train"]["rows"], r["metrics"]["validation"]["rows"])
    assert sum(rows) == 2 * N_RVES and all(n > 0 and n % 2 == 0 for n in rows)  # twins together
    with Store(database) as store:
        assert digest in [m["sha256"] for m in store.models()]
