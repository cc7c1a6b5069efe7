"""The store API: the only module that writes SQL (DESIGN.md).

SQLite (WAL, foreign keys on, every write in a transaction) keeps specs, jobs, results and
models; each RVE's arrays live in their own HDF5 file under ``<db>.arrays/``, written to a
temporary name and renamed into place, so a crash never leaves half a file under the real
name. A result row is inserted only after its file is complete; a file without a row is
simply rewritten by the re-run.
"""
from __future__ import annotations

import json
import os
import sqlite3
import time
from contextlib import contextmanager
from pathlib import Path

from .h5 import write_rve_file
from .schema import migrate

RESULT_COLUMNS = ("porosity", "porosity_at_stop", "fxx", "fyy", "fxy", "f", "kxx", "kyy", "kxy",
                  "particles", "internal", "contacts", "considered", "hull_area",
                  "steps_compression", "steps_relaxation", "converged", "kinetic_ratio",
                  "unbalanced_ratio", "time_step", "wall_time", "code_version")


class Store:
    """A database file and its arrays folder."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.arrays_dir = self.path.with_suffix(".arrays")
        self.arrays_dir.mkdir(exist_ok=True)
        self.conn = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        self.conn.row_factory = sqlite3.Row
        self.conn.execute("PRAGMA journal_mode = WAL")
        self.conn.execute("PRAGMA foreign_keys = ON")
        self.conn.execute("PRAGMA synchronous = NORMAL")
        migrate(self.conn)

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def transaction(self):
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield self.conn
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        self.conn.execute("COMMIT")

    # ------------------------------------------------------------------ specs and jobs
    def enqueue(self, specs, campaign: str) -> int:
        """Add specs (``RveSpec``) as pending jobs; known keys are left alone. Returns new."""
        from grainheat.services.rve.protocol import CODE_VERSION

        added = 0
        now = time.time()
        with self.transaction() as c:
            for spec in specs:
                key = spec.key()
                material = spec.material.model_dump_json()
                sizes = spec.sizes.model_dump_json()
                c.execute("INSERT OR IGNORE INTO materials VALUES (?, ?)",
                          (_sha(material), material))
                c.execute("INSERT OR IGNORE INTO distributions VALUES (?, ?)",
                          (_sha(sizes), sizes))
                cur = c.execute(
                    "INSERT OR IGNORE INTO specs VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (key, campaign, spec.particles, spec.porosity, spec.ratio, spec.seed,
                     _sha(material), _sha(sizes), CODE_VERSION, spec.model_dump_json(), now))
                if cur.rowcount:
                    c.execute("INSERT INTO jobs (key, status) VALUES (?, 'pending')", (key,))
                    added += 1
        return added

    def release_running(self) -> int:
        """Jobs left 'running' by a coordinator that died go back to 'pending'."""
        with self.transaction() as c:
            return c.execute("UPDATE jobs SET status = 'pending', worker = NULL "
                             "WHERE status = 'running'").rowcount

    def runnable(self, max_attempts: int) -> list[tuple[str, str]]:
        """(key, spec JSON) of pending jobs and failed ones with attempts left."""
        rows = self.conn.execute(
            "SELECT j.key, s.json FROM jobs j JOIN specs s USING (key) "
            "WHERE j.status = 'pending' OR (j.status = 'failed' AND j.attempts < ?) "
            "ORDER BY s.particles DESC, s.target_porosity, s.ratio, s.seed", (max_attempts,))
        return [(r["key"], r["json"]) for r in rows]

    def mark_running(self, key: str, worker: str) -> None:
        with self.transaction() as c:
            c.execute("UPDATE jobs SET status = 'running', worker = ?, started = ?, "
                      "attempts = attempts + 1 WHERE key = ?", (worker, time.time(), key))

    def put_result(self, result) -> None:
        """Store an ``RveResult``: its arrays file first, then its row and the job, in one
        transaction."""
        key = result.spec.key()
        name = f"{key}.h5"
        write_rve_file(self.arrays_dir / name, result)
        s = result.summary()
        values = {
            "porosity": s["porosity"], "porosity_at_stop": s["porosity_at_stop"],
            "fxx": s["fabric"]["xx"], "fyy": s["fabric"]["yy"], "fxy": s["fabric"]["xy"],
            "f": s["f"], "kxx": s["conductivity_dimensionless"]["xx"],
            "kyy": s["conductivity_dimensionless"]["yy"],
            "kxy": s["conductivity_dimensionless"]["xy"],
            "particles": s["counts"]["particles"], "internal": s["counts"]["internal"],
            "contacts": s["counts"]["contacts"], "considered": s["counts"]["considered"],
            "hull_area": s["hull_area_m2"], "steps_compression": s["steps"]["compression"],
            "steps_relaxation": s["steps"]["relaxation"], "converged": int(s["converged"]),
            "kinetic_ratio": s["equilibrium"]["kinetic_ratio"],
            "unbalanced_ratio": s["equilibrium"]["unbalanced_ratio"],
            "time_step": s["time_step_s"], "wall_time": s["wall_time_s"]["total"],
            "code_version": _code_version(),
        }
        cols = ", ".join(("key", *RESULT_COLUMNS, "arrays", "summary", "created"))
        marks = ", ".join("?" * (len(RESULT_COLUMNS) + 4))
        with self.transaction() as c:
            c.execute(f"INSERT OR REPLACE INTO results ({cols}) VALUES ({marks})",
                      (key, *[values[k] for k in RESULT_COLUMNS], f"{self.arrays_dir.name}/{name}",
                       json.dumps(s, default=float), time.time()))
            c.execute("UPDATE jobs SET status = 'done', finished = ?, wall_time = ?, error = NULL "
                      "WHERE key = ?", (time.time(), values["wall_time"], key))

    def mark_failed(self, key: str, error: str) -> None:
        with self.transaction() as c:
            c.execute("UPDATE jobs SET status = 'failed', finished = ?, error = ? WHERE key = ?",
                      (time.time(), error[-4000:], key))

    # ------------------------------------------------------------------ reading
    def counts(self) -> dict:
        rows = self.conn.execute("SELECT status, COUNT(*) AS n FROM jobs GROUP BY status")
        out = {"pending": 0, "running": 0, "done": 0, "failed": 0}
        out.update({r["status"]: r["n"] for r in rows})
        return out

    def material_conductivity(self) -> float:
        """k (W/(m·K)) of the database's material (the first one, as a campaign has one)."""
        row = self.conn.execute("SELECT json FROM materials LIMIT 1").fetchone()
        if row is None:
            raise ValueError(f"{self.path}: the database has no material")
        return float(json.loads(row["json"])["conductivity"])

    def attempts(self, key: str) -> int:
        return self.conn.execute("SELECT attempts FROM jobs WHERE key = ?", (key,)).fetchone()[0]

    def failures(self) -> list[dict]:
        rows = self.conn.execute("SELECT j.key, j.attempts, j.error, s.particles, "
                                 "s.target_porosity, s.ratio, s.seed FROM jobs j JOIN specs s "
                                 "USING (key) WHERE j.status = 'failed'")
        return [dict(r) for r in rows]

    def results(self) -> list[dict]:
        """Every result row with its spec's target, ratio and seed."""
        rows = self.conn.execute(
            "SELECT r.*, s.target_porosity, s.ratio, s.seed, s.campaign FROM results r "
            "JOIN specs s USING (key) ORDER BY s.target_porosity, s.ratio, s.seed")
        return [dict(r) for r in rows]

    def arrays_path(self, row: dict) -> Path:
        return self.path.parent / row["arrays"]

    # ------------------------------------------------------------------ models
    def add_model(self, sha256: str, file: str, dataset_hash: str, card: dict) -> None:
        """Register a model; ``file`` is relative to the database's folder."""
        with self.transaction() as c:
            c.execute("INSERT OR REPLACE INTO models VALUES (?, ?, ?, ?, ?)",
                      (sha256, file, dataset_hash, json.dumps(card), time.time()))

    def models(self) -> list[dict]:
        rows = self.conn.execute("SELECT * FROM models ORDER BY created DESC")
        return [dict(r) for r in rows]


def _sha(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode()).hexdigest()


def _code_version() -> str:
    from grainheat.services.rve.protocol import CODE_VERSION

    return CODE_VERSION


def default_db_path() -> Path:
    """The shipped database, or $GRAINHEAT_DB."""
    return Path(os.environ.get("GRAINHEAT_DB", Path(__file__).resolve().parent / "data" /
                               "grainheat.sqlite"))
