"""Leases, attempts and worker death under SIGKILL and a second coordinator (issue 15), on
real SQLite files, real coordinator processes and real worker processes."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from grainheat.db.store import Store
from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve

CLI = [sys.executable, "-m", "grainheat.clients.cli"]
CAMPAIGN = ('name = "lease"\nparticles = 40\nseed = 5\nporosities = [0.12, 0.13, 0.14]\n'
            'ratios = [1.0, 0.0]\n[protocol]\nwall_speed = 0.02\n')  # 6 RVEs of ~0.5 s
# (a seed whose 6 RVEs all stop: 40 disks are near the fewest the stop test handles, and
# with some seeds an RVE passes its target; the lease tests need every job to succeed)


@pytest.fixture(scope="module")
def one_result():
    spec = RveSpec(particles=40, porosity=0.13, ratio=1.0, seed=2,
                   protocol=ProtocolSettings(wall_speed=0.02))
    return run_rve(spec)


def _planned(tmp_path) -> Path:
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    db = tmp_path / "db.sqlite"
    subprocess.run([*CLI, "campaign", "plan", "--file", str(tmp_path / "c.toml"), "--db",
                    str(db)], check=True, capture_output=True)
    return db


def _children(pid: int) -> set[int]:
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        out |= {int(c) for c in (task / "children").read_text().split()}
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _attempts(db: Path) -> list[dict]:
    with Store(db, create=False) as store:
        return [dict(r) for r in store.conn.execute("SELECT * FROM attempts")]


def test_a_live_lease_is_left_alone_and_an_expired_one_taken_over_without_penalty(
        tmp_path, one_result):
    key = one_result.spec.key()
    with Store(tmp_path / "db.sqlite") as a, Store(tmp_path / "db.sqlite") as b:
        a.enqueue([one_result.spec], "t")
        token_a = a.claim(key, "A", lease_s=0.5)
        assert token_a is not None
        assert b.claim(key, "B") is None and b.release_expired() == 0  # live: left alone
        a.heartbeat("A", lease_s=0.5)
        time.sleep(0.6)
        assert b.release_expired() == 1  # A stopped beating: expired, re-queued
        (job,) = b.conn.execute("SELECT * FROM jobs").fetchall()
        assert (job["status"], job["attempts"], job["losses"], job["failure_kind"]) == \
            ("pending", 0, 1, "expired")
        token_b = b.claim(key, "B")
        assert token_b is not None and token_b != token_a
        assert not a.put_result(one_result, token_a)  # A woke up: its result is dropped
        assert b.put_result(one_result, token_b)
        outcomes = dict(b.conn.execute("SELECT token, outcome FROM attempts").fetchall())
        assert outcomes == {token_a: "expired", token_b: "done"}
        assert not list(b.arrays_dir.glob("*.partial"))


def test_attempts_count_only_the_jobs_own_failures(tmp_path, one_result):
    """Eight lost leases cost nothing; then three genuine failures exhaust --max-attempts 3."""
    key = one_result.spec.key()
    with Store(tmp_path / "db.sqlite") as store:
        store.enqueue([one_result.spec], "t")
        for _ in range(8):
            store.claim(key, "dead", lease_s=0.0)
            store.release_expired(now=time.time() + 1)
        assert store.attempts(key) == 0 and store.runnable(3)
        for n in range(1, 4):
            token = store.claim(key, "C", max_attempts=3)
            assert token is not None
            assert store.mark_failed(key, f"boom {n}", token)
            assert store.attempts(key) == n
        assert store.runnable(3) == [] and store.claim(key, "C", max_attempts=3) is None
        (failure,) = store.failures()
        assert (failure["attempts"], failure["losses"], failure["failure_kind"]) == \
            (3, 8, "error")


def test_a_dead_attempts_temporary_file_is_its_own_and_is_removed(tmp_path, one_result):
    key = one_result.spec.key()
    with Store(tmp_path / "db.sqlite") as store:
        store.enqueue([one_result.spec], "t")
        dead = store.claim(key, "dead", lease_s=0.0)
        store.arrays_dir.mkdir()
        half = store.arrays_dir / f".{key}.{dead}.h5.partial"
        half.write_bytes(b"half an HDF5 file")  # what a SIGKILL mid-write leaves
        store.release_expired(now=time.time() + 1)
        assert not half.exists()
        live = store.claim(key, "live")
        assert live != dead and store.put_result(one_result, live)
        assert sorted(p.name for p in store.arrays_dir.iterdir()) == [f"{key}.h5"]


def test_killing_only_the_coordinator_takes_its_workers_down_and_costs_no_attempt(tmp_path):
    """SIGKILL to the coordinator's pid alone (not its group): its worker processes are gone
    within 5 s; a second coordinator takes the expired leases over and finishes every job
    once, with no attempt counted."""
    db = _planned(tmp_path)
    proc = subprocess.Popen([*CLI, "campaign", "run", "--db", str(db), "--workers", "2",
                             "--lease", "1"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 90
        with Store(db, create=False) as store:
            while store.counts()["done"] < 1 and time.time() < deadline:
                time.sleep(0.1)
        workers = _children(proc.pid)
        assert workers, "the coordinator has no worker processes"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.time() + 5
        while any(map(_alive, workers)) and time.time() < deadline:
            time.sleep(0.05)
        assert not any(map(_alive, workers)), "workers outlived their coordinator"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
    out = subprocess.run([*CLI, "campaign", "run", "--db", str(db), "--workers", "2",
                          "--max-attempts", "1"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    with Store(db, create=False) as store:
        assert store.counts() == {"pending": 0, "running": 0, "done": 6, "failed": 0}
        jobs = store.conn.execute("SELECT attempts, losses FROM jobs").fetchall()
        assert all(j["attempts"] == 0 for j in jobs) and sum(j["losses"] for j in jobs) >= 1
    done = [a["key"] for a in _attempts(db) if a["outcome"] == "done"]
    assert len(done) == len(set(done)) == 6


def test_two_coordinators_on_one_database_run_each_job_once(tmp_path):
    db = _planned(tmp_path)
    args = [*CLI, "campaign", "run", "--db", str(db), "--workers", "1", "--lease", "5"]
    procs = [subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    for p in procs:
        assert p.wait(timeout=120) == 0, p.stderr.read() if p.stderr else ""
    attempts = _attempts(db)
    assert sorted(a["outcome"] for a in attempts) == ["done"] * 6  # nothing ran twice
    assert len({a["key"] for a in attempts}) == 6 and len({a["worker"] for a in attempts}) == 2
    with Store(db, create=False) as store:
        assert store.counts()["done"] == 6 and not list(store.arrays_dir.glob("*.partial"))
