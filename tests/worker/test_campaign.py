"""Campaign planning, running, faults and resumption (issue 4)."""
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from grainheat.db.store import Store
from grainheat.services.executor import make_executor
from grainheat.services.worker.campaign import PRESETS, Campaign, CampaignError, load_campaign
from grainheat.services.worker.coordinator import run_campaign


def test_paper_preset_is_17_porosities_by_8_ratios_with_distinct_seeds():
    specs = PRESETS["paper"].specs()
    assert len(specs) == 136
    assert sorted({s.porosity for s in specs}) == pytest.approx(np.arange(0.10, 0.1801, 0.005))
    assert sorted({s.ratio for s in specs}) == pytest.approx(np.linspace(0, 1, 8))
    assert len({s.seed for s in specs}) == 136 and len({s.key() for s in specs}) == 136


def test_the_paths_preset_turns_every_spec_and_shares_no_key_or_seed_with_the_paper():
    paths, paper = PRESETS["paths"].specs(), PRESETS["paper"].specs()
    assert len(paths) == 9 * 3 * 3 and {s.turn for s in paths} == {0.01, 0.02, 0.04}
    assert not {s.key() for s in paths} & {s.key() for s in paper}
    assert not {s.seed for s in paths} & {s.seed for s in paper}
    assert all(s.turn is None for s in paper)


def test_the_command_offers_exactly_the_presets():
    """The CLI lists the presets by name (registering a command imports no RVE code)."""
    import argparse

    from grainheat.services.worker import cli

    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    plan = parser._subparsers._group_actions[0].choices["campaign"]  # noqa: SLF001
    plan = plan._subparsers._group_actions[0].choices["plan"]  # noqa: SLF001
    preset = next(a for a in plan._actions if a.dest == "preset")  # noqa: SLF001
    assert sorted(preset.choices) == sorted(PRESETS)


def test_enqueue_is_idempotent(tmp_path, small_campaign):
    with Store(tmp_path / "db.sqlite") as store:
        assert store.enqueue(small_campaign.specs(), "small") == 4
        assert store.enqueue(small_campaign.specs(), "small") == 0
        assert store.counts() == {"pending": 4, "running": 0, "done": 0, "failed": 0}


def _check_complete(store: Store, campaign: Campaign):
    rows = store.results()
    assert sorted(r["key"] for r in rows) == sorted(s.key() for s in campaign.specs())
    for row in rows:
        with h5py.File(store.arrays_path(row), "r") as f:
            g = f["rve"]
            assert g["position"].shape == (row["particles"], 2)
            assert g["contacts/pairs"].shape[0] == row["contacts"]
            assert g.attrs["key"] == row["key"]
    assert not list(store.arrays_dir.glob("*.partial"))


def test_campaign_on_local_processes(tmp_path, small_campaign):
    with Store(tmp_path / "db.sqlite") as store:
        store.enqueue(small_campaign.specs(), "small")
        with make_executor(2) as (executor, where):
            result = run_campaign(store, executor, where=where)
        assert result["counts"]["done"] == 4 and not result["failures"]
        _check_complete(store, small_campaign)
        for row in store.results():  # measured, not target, porosity
            target = row["target_porosity"]
            assert target <= row["porosity_at_stop"] <= target + 1e-3
        with make_executor(2) as (executor, where):  # a re-run is a no-op
            assert run_campaign(store, executor, where=where)["submitted"] == 0


def test_campaign_on_a_dask_local_cluster(tmp_path, small_campaign):
    pytest.importorskip("distributed")
    with Store(tmp_path / "db.sqlite") as store:
        store.enqueue(small_campaign.specs(), "small")
        with make_executor(2, scheduler="local") as (executor, where):
            result = run_campaign(store, executor, where=where)
        assert "LocalCluster" in where and result["counts"]["done"] == 4
        _check_complete(store, small_campaign)


def test_failing_spec_is_recorded_retried_and_the_others_finish(tmp_path, small_campaign):
    """A target too close to jamming for coarse checks fails deterministically."""
    bad = Campaign(name="bad", particles=60, seed=5, porosities=[0.19], ratios=[1.0],
                   protocol={"wall_speed": 0.02, "max_check_porosity_change": 0.05,
                             "max_check_steps": 100000})
    with Store(tmp_path / "db.sqlite") as store:
        store.enqueue(small_campaign.specs(), "small")
        store.enqueue(bad.specs(), "bad")
        with make_executor(2) as (executor, where):
            result = run_campaign(store, executor, max_attempts=2, where=where)
        assert result["counts"] == {"pending": 0, "running": 0, "done": 4, "failed": 1}
        (failure,) = result["failures"]
        assert failure["attempts"] == 2 and "passed the target porosity" in failure["error"]


def test_sigkill_mid_campaign_loses_nothing(tmp_path):
    """Kill the coordinator and its workers with SIGKILL while jobs run; a second run
    finishes exactly the planned set of rows, each once, with intact HDF5 files."""
    campaign_file = tmp_path / "c.toml"
    campaign_file.write_text('name = "kill"\nparticles = 40\nseed = 3\n'
                             'porosities = [0.12, 0.13, 0.14, 0.15]\nratios = [1.0, 0.5, 0.0]\n'
                             '[protocol]\nwall_speed = 0.02\n')
    db = tmp_path / "db.sqlite"
    cli = [sys.executable, "-m", "grainheat.clients.cli"]
    subprocess.run([*cli, "campaign", "plan", "--file", str(campaign_file), "--db", str(db)],
                   check=True, capture_output=True)
    proc = subprocess.Popen([*cli, "campaign", "run", "--db", str(db), "--workers", "2",
                             "--lease", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 120
    with Store(db) as store:
        while store.counts()["done"] < 3 and time.time() < deadline:
            time.sleep(0.2)
        done_before = store.counts()["done"]
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert 3 <= done_before < 12
    out = subprocess.run([*cli, "campaign", "run", "--db", str(db), "--workers", "2"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    campaign = load_campaign(campaign_file)
    with Store(db) as store:
        assert store.counts() == {"pending": 0, "running": 0, "done": 12, "failed": 0}
        n_rows = store.conn.execute("SELECT COUNT(*) FROM results").fetchone()[0]
        assert n_rows == 12
        _check_complete(store, campaign)


@pytest.mark.parametrize("text, expect", [
    ('name = "x"\nparticles = 5\n', "particles"),
    ('name = "x"\nporosities = {start = 0.1, stop = 0.2}\n', "porosities"),
    ('name = "x"\n[material]\nyoung_modulus = -1\n', "material.young_modulus"),
    ('particles = 50\n', "name"),
])
def test_bad_campaign_file_names_the_field(tmp_path, text, expect):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(CampaignError, match=expect):
        load_campaign(path)


def test_cli_campaign_on_a_dask_scheduler_with_grainheat_workers(tmp_path):
    """The commands the compose stack runs: a scheduler, `grainheat worker` processes, and
    `grainheat campaign run --scheduler tcp://…` as the single writer."""
    distributed = pytest.importorskip("distributed")
    campaign_file = tmp_path / "c.toml"
    campaign_file.write_text('name = "dask"\nparticles = 40\nseed = 11\nporosities = [0.13]\n'
                             'ratios = [1.0, 0.0]\n[protocol]\nwall_speed = 0.02\n')
    db = tmp_path / "db.sqlite"
    cli = [sys.executable, "-m", "grainheat.clients.cli"]
    subprocess.run([*cli, "campaign", "plan", "--file", str(campaign_file), "--db", str(db)],
                   check=True, capture_output=True)
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                                  "--host", "127.0.0.1", "--port", str(port),
                                  "--dashboard-address", "127.0.0.1:0"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                 start_new_session=True)
    worker = subprocess.Popen([*cli, "worker", "--scheduler", address, "--nworkers", "1"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    try:
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(1, timeout=60)
        out = subprocess.run([*cli, "campaign", "run", "--db", str(db), "--scheduler",
                              address, "--json"], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
    finally:
        for proc in (worker, scheduler):
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=30)
    import json

    result = json.loads(out.stdout)
    assert result["counts"]["done"] == 2 and "dask cluster" in result["where"]
