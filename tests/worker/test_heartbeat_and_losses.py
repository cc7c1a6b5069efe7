"""Leases and attempts (issue 27): the heartbeat's cadence against the lease length (a beat
every lease/4, each renewing the full lease, so a lease never lapses while its coordinator
lives), and the three ways a run can end a job: the job's own error costs an attempt, a
lost executor (a broken process pool) or an interrupt costs none and puts the job back."""
import threading
from concurrent.futures import Executor, Future
from concurrent.futures.process import BrokenProcessPool

import pytest

from grainheat.db.store import Store
from grainheat.services.rve.protocol import ProtocolSettings, RveSpec
from grainheat.services.worker.coordinator import Heartbeat, WorkerLost, run_campaign


def _specs(n=2):
    return [RveSpec(particles=40, porosity=0.12 + 0.01 * s, ratio=1.0, seed=s,
                    protocol=ProtocolSettings(wall_speed=0.02)) for s in range(n)]


def test_the_heartbeat_renews_every_quarter_lease_for_a_whole_lease(tmp_path, monkeypatch):
    """The rule (docs/reliability.md): a beat every lease/4, each setting the expiry a whole
    lease after it, so three beats may be lost before a live coordinator's lease lapses.
    Checked without the clock (the suite runs on a loaded machine): the heartbeat's waits are
    recorded, and it is stopped after its third beat."""
    lease = 2.0
    db = tmp_path / "db.sqlite"
    with Store(db) as store:
        store.enqueue(_specs(1), "t")
        (key,) = [r[0] for r in store.conn.execute("SELECT key FROM jobs")]
        store.claim(key, "W", lease_s=lease)
    beats, waits = [], []
    original = Store.heartbeat

    def counted(self, worker, lease_s):
        beats.append(lease_s)
        return original(self, worker, lease_s)

    class Recorded(threading.Event):
        def wait(self, timeout=None):
            waits.append(timeout)
            return len(waits) > 3  # halted after three beats

    monkeypatch.setattr(Store, "heartbeat", counted)
    with Store(db, create=False) as store:
        beat = Heartbeat(store, "W", lease)
        beat.halt = Recorded()
        beat.run()  # in this thread: the waits return at once
        job = store.conn.execute("SELECT heartbeat, lease_expires FROM jobs").fetchone()
    assert waits == [lease / 4] * 4 and beats == [lease] * 3
    assert job["lease_expires"] - job["heartbeat"] == pytest.approx(lease)


class _Failing(Executor):
    """Every submitted job ends with ``error`` (raised by its future's result)."""

    def __init__(self, error):
        self.error, self.submitted = error, 0

    def submit(self, fn, /, *args, **kwargs):
        self.submitted += 1
        future = Future()
        future.set_exception(self.error)
        return future


def _jobs(db):
    with Store(db, create=False) as store:
        jobs = [dict(r) for r in store.conn.execute(
            "SELECT status, attempts, losses, failure_kind, lease_token FROM jobs")]
        outcomes = [r[0] for r in store.conn.execute("SELECT outcome FROM attempts")]
    return jobs, outcomes


@pytest.mark.parametrize(("error", "raised"), [
    (BrokenProcessPool("a worker died"), WorkerLost),
    (KeyboardInterrupt(), KeyboardInterrupt),
])
def test_a_lost_executor_or_an_interrupt_charges_no_attempt(tmp_path, error, raised):
    db = tmp_path / "db.sqlite"
    with Store(db) as store:
        store.enqueue(_specs(2), "t")
    with Store(db) as store, pytest.raises(raised):
        run_campaign(store, _Failing(error), max_attempts=3, lease_s=30.0, worker="W")
    jobs, outcomes = _jobs(db)
    assert [(j["status"], j["attempts"], j["losses"], j["failure_kind"], j["lease_token"])
            for j in jobs] == [("pending", 0, 1, "lost", None)] * 2
    assert outcomes == ["lost", "lost"]


def test_the_jobs_own_error_charges_one_attempt_each_time_up_to_the_limit(tmp_path):
    db = tmp_path / "db.sqlite"
    with Store(db) as store:
        store.enqueue(_specs(2), "t")
    executor = _Failing(ValueError("the job's own"))
    with Store(db) as store:
        report = run_campaign(store, executor, max_attempts=3, lease_s=30.0, worker="W")
    jobs, outcomes = _jobs(db)
    assert executor.submitted == 6 and report["counts"]["failed"] == 2
    assert [(j["status"], j["attempts"], j["losses"], j["failure_kind"]) for j in jobs] == \
        [("failed", 3, 0, "error")] * 2
    assert len(outcomes) == 6 and set(outcomes) == {"error"}
