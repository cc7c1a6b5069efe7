"""The store API: the only module that writes SQL (DESIGN.md).

SQLite (WAL, foreign keys on, every write in a transaction) keeps specs, jobs, results and
models; each RVE's arrays live in their own HDF5 file under ``<db>.arrays/``, written to a
temporary name unique to the attempt and renamed into place, so a crash never leaves half a
file under the real name and two writers never share a temporary file. A result row is
inserted only after its file is complete, with the file's sha256; a file without a row is
simply rewritten by the re-run.

Jobs are leased (docs/reliability.md): a coordinator claims a job with a token, renews the
lease with heartbeats, and stores the result only while it still holds that token. A lease
that expired (its coordinator died) is taken back without counting an attempt; attempts count
only the failures the job itself raised.
"""
from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import shutil
import sqlite3
import time
import uuid
from contextlib import contextmanager
from pathlib import Path

import h5py

from grainheat.services.contracts.limits import LEASE_S  # the default lease of a job, s
from grainheat.services.contracts.result_row import RESULT_COLUMNS, ResultRow

from .h5 import write_rve
from .schema import migrate

BUSY_TIMEOUT_S = 30.0  # how long a statement waits for another process's lock, s


class StoreError(ValueError):
    """The database file is missing or is not a grainheat database (bad input, exit 2)."""


class DatabaseFailure(RuntimeError):
    """The machine failed the database: a full disk, a lock held by another process past
    :data:`BUSY_TIMEOUT_S`, an I/O error, a corrupt file (exit 1; nothing stored is lost)."""


# SQLite's primary result codes that say the machine failed, not the code (sqlite3.h)
_BUSY, _LOCKED, _NOMEM, _READONLY, _IOERR, _CORRUPT, _FULL, _CANTOPEN, _PROTOCOL, _NOTADB = \
    5, 6, 7, 8, 10, 11, 13, 14, 15, 26


def machine_failure(err: BaseException, path: Path) -> BaseException | None:
    """What to raise instead of ``err`` when it is a failure of the machine, not of the
    code: :class:`DatabaseFailure` (or ``MemoryError``) with a message that says what happened
    to ``path`` and what to do; None for anything else (an SQL error is a bug)."""
    if isinstance(err, OSError) and err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        where = f": {err.filename}" if err.filename else ""
        what = ("a file would pass this process's file size limit (ulimit -f)"
                if err.errno == errno.EFBIG else "the disk is full")
        return DatabaseFailure(f"{path}: cannot write the database or its arrays: {what} "
                               f"({err.strerror}{where}); free some space and run again: "
                               "what was stored is kept")
    code = getattr(err, "sqlite_errorcode", None)
    if not isinstance(err, sqlite3.Error) or code is None:
        return None
    code &= 0xFF
    if code in (_BUSY, _LOCKED, _PROTOCOL):
        return DatabaseFailure(f"{path}: the database is locked by another process (waited "
                               f"{BUSY_TIMEOUT_S:g} s: {err}); run again once it is done")
    if code == _FULL or (code in (_IOERR, _CANTOPEN) and _disk_full(path)):
        return DatabaseFailure(f"{path}: the disk is full ({err}); free some space and run "
                               "again: what was stored is kept")
    if code in (_IOERR, _CANTOPEN):
        return DatabaseFailure(f"{path}: the database file cannot be read or written ({err}); "
                               "check the disk and the file's folder")
    if code in (_CORRUPT, _NOTADB):
        return DatabaseFailure(f"{path}: the database file is corrupt ({err}); restore it "
                               "from a copy (`grainheat db check` lists what is readable)")
    if code == _READONLY:
        return DatabaseFailure(f"{path}: the database cannot be written ({err}); check its "
                               "permissions and those of its folder")
    if code == _NOMEM:
        return MemoryError(f"SQLite on {path}: {err}")
    return None


def _disk_full(path: Path, below: int = 1 << 20) -> bool:
    """Whether the disk holding ``path`` has less than ``below`` bytes free."""
    try:
        return shutil.disk_usage(Path(path).parent).free < below
    except OSError:
        return False


class Store:
    """A database file and its arrays folder.

    ``create=False`` refuses a path that does not exist (commands that only read); nothing
    is created beside the path until a result is written.
    """

    def __init__(self, path: Path, create: bool = True):
        self.path = Path(path)
        self.arrays_dir = self.path.with_suffix(".arrays")
        self.create = create
        if not self.path.exists():
            if not create:
                raise StoreError(f"no database at {self.path} (make one with `grainheat "
                                 "campaign plan`)")
            if not self.path.parent.is_dir():
                raise StoreError(f"{self.path}: folder {self.path.parent} does not exist")
        elif not self.path.is_file():
            raise StoreError(f"{self.path}: not a file")
        elif self.path.stat().st_size:
            with self.path.open("rb") as f:
                if f.read(16) != b"SQLite format 3\x00":
                    raise StoreError(f"{self.path}: not a grainheat database (not SQLite)")
        elif not create:  # refused before sqlite3 writes a header into it
            raise StoreError(f"{self.path}: an empty file, not a grainheat database (make one "
                             "with `grainheat campaign plan`)")
        try:
            self.conn = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
            self.conn.row_factory = sqlite3.Row
            self._check_tables()  # before WAL, which another program's file would keep
            self.conn.execute("PRAGMA journal_mode = WAL")
            self.conn.execute("PRAGMA foreign_keys = ON")
            self.conn.execute("PRAGMA synchronous = NORMAL")
            before = migrate(self.conn)
        except sqlite3.DatabaseError as err:
            failure = machine_failure(err, self.path)
            if failure is not None and getattr(err, "sqlite_errorcode", 0) & 0xFF != _NOTADB:
                raise failure from None  # locked, a full disk, a corrupt grainheat database
            raise StoreError(f"{self.path}: not a grainheat database ({err})") from None
        if 0 < before < 2:  # rows written before checksums: record those of intact files
            self.record_missing_checksums()

    def _check_tables(self) -> None:
        """Refuse another program's SQLite file: tables, but none of ours."""
        names = {r[0] for r in self.conn.execute("SELECT name FROM sqlite_master")}
        version = self.conn.execute("PRAGMA user_version").fetchone()[0]
        if not self.create and not names:
            self.conn.close()
            raise StoreError(f"{self.path}: a database without tables, not a grainheat one "
                             "(make one with `grainheat campaign plan`)")
        if names - {"sqlite_sequence"} and not {"specs", "jobs", "results"} <= names \
                or version and not {"specs", "jobs", "results"} <= names:
            self.conn.close()
            raise StoreError(f"{self.path}: not a grainheat database (its tables: "
                             f"{', '.join(sorted(names)) or 'none'})")

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, kind, err, tb) -> None:
        """Close; a failure of the machine inside the block (a full disk, a lock held past
        the timeout, a corrupt file) leaves as :class:`DatabaseFailure` saying what to do."""
        try:
            self.close()
        except sqlite3.Error:
            if err is None:
                raise
        failure = machine_failure(err, self.path) if err is not None else None
        if failure is not None:
            raise failure from err

    @contextmanager
    def transaction(self):
        """``BEGIN IMMEDIATE`` … ``COMMIT``; on any error (a failed COMMIT too) rolled back,
        unless SQLite already did (it may, on a full disk or an I/O error), and re-raised."""
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield self.conn
            self.conn.execute("COMMIT")
        except BaseException:
            if self.conn.in_transaction:
                try:
                    self.conn.execute("ROLLBACK")
                except sqlite3.Error:  # the original error says more
                    pass
            raise

    # ------------------------------------------------------------------ specs and jobs
    def enqueue(self, specs, campaign: str) -> int:
        """Add specs (``RveSpec``) as pending jobs; known keys are left alone. Returns new."""
        from grainheat.services.rve.protocol import CODE_VERSION  # noqa: PLC0415 (start-up of db export and serve: numba, scipy, ~0.5 s)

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

    def release_expired(self, now: float | None = None) -> int:
        """Running jobs whose lease expired (their coordinator died or stalled) go back to
        'pending' without an attempt counted: kind 'expired', one more loss. Live leases are
        left alone. Returns how many."""
        now = time.time() if now is None else now
        with self.transaction() as c:
            expired = "status = 'running' AND (lease_expires IS NULL OR lease_expires < ?)"
            self._drop_partials(c.execute(f"SELECT key, lease_token FROM jobs WHERE {expired}",
                                          (now,)).fetchall())
            c.execute("UPDATE attempts SET finished = ?, outcome = 'expired' WHERE outcome IS "
                      f"NULL AND token IN (SELECT lease_token FROM jobs WHERE {expired})",
                      (now, now))
            return c.execute("UPDATE jobs SET status = 'pending', worker = NULL, "
                             "lease_token = NULL, lease_expires = NULL, failure_kind = "
                             f"'expired', losses = losses + 1 WHERE {expired}", (now,)).rowcount

    def release_owned(self, worker: str, kind: str = "lost") -> int:
        """This coordinator's running jobs back to 'pending' without an attempt counted
        (its executor broke: ``kind`` 'lost'). Returns how many."""
        now = time.time()
        with self.transaction() as c:
            self._drop_partials(c.execute("SELECT key, lease_token FROM jobs WHERE status = "
                                          "'running' AND worker = ?", (worker,)).fetchall())
            c.execute("UPDATE attempts SET finished = ?, outcome = ? WHERE outcome IS NULL AND "
                      "worker = ?", (now, kind, worker))
            return c.execute("UPDATE jobs SET status = 'pending', worker = NULL, lease_token = "
                             "NULL, lease_expires = NULL, failure_kind = ?, losses = losses + 1 "
                             "WHERE status = 'running' AND worker = ?", (kind, worker)).rowcount

    def _partial(self, key: str, token: str) -> Path:
        """The temporary arrays file of one attempt."""
        return self.arrays_dir / f".{key}.{token}.h5.partial"

    def _drop_partials(self, rows) -> None:
        """Remove what dead attempts (key, token) left half-written."""
        for key, token in rows:
            if token:
                self._partial(key, token).unlink(missing_ok=True)

    def runnable(self, max_attempts: int, limit: int = -1) -> list[tuple[str, str]]:
        """(key, spec JSON) of pending jobs and failed ones with attempts left."""
        rows = self.conn.execute(
            "SELECT j.key, s.json FROM jobs j JOIN specs s USING (key) "
            "WHERE j.status = 'pending' OR (j.status = 'failed' AND j.attempts < ?) "
            "ORDER BY s.particles DESC, s.target_porosity, s.ratio, s.seed LIMIT ?",
            (max_attempts, limit))
        return [(r["key"], r["json"]) for r in rows]

    def claim(self, key: str, worker: str, max_attempts: int = 1 << 30,
              lease_s: float = LEASE_S) -> str | None:
        """Lease a runnable job for ``worker``; returns the attempt's token, or None if the job
        is no longer runnable (another coordinator took it, or it is done)."""
        token = uuid.uuid4().hex
        now = time.time()
        with self.transaction() as c:
            cur = c.execute(
                "UPDATE jobs SET status = 'running', worker = ?, started = ?, lease_token = ?, "
                "heartbeat = ?, lease_expires = ? WHERE key = ? AND (status = 'pending' OR "
                "(status = 'failed' AND attempts < ?))",
                (worker, now, token, now, now + lease_s, key, max_attempts))
            if not cur.rowcount:
                return None
            c.execute("INSERT INTO attempts (token, key, worker, started) VALUES (?, ?, ?, ?)",
                      (token, key, worker, now))
        return token

    def mark_running(self, key: str, worker: str, lease_s: float = LEASE_S) -> str:
        """Lease a job whatever its status (tests and one-off use); returns the token."""
        with self.transaction() as c:
            c.execute("UPDATE jobs SET status = 'pending' WHERE key = ?", (key,))
        token = self.claim(key, worker, lease_s=lease_s)
        if token is None:
            raise StoreError(f"no job {key}")
        return token

    def heartbeat(self, worker: str, lease_s: float = LEASE_S) -> int:
        """Renew every lease ``worker`` holds; returns how many."""
        now = time.time()
        with self.transaction() as c:
            return c.execute("UPDATE jobs SET heartbeat = ?, lease_expires = ? WHERE status = "
                             "'running' AND worker = ?", (now, now + lease_s, worker)).rowcount

    def put_result(self, result, token: str | None = None) -> bool:
        """Store an ``RveResult``: its arrays file (a temporary name unique to the attempt,
        checksummed, renamed into place), then its row and the job, in one transaction. With
        ``token``, only while that attempt still holds the job's lease: otherwise nothing is
        written and the result is dropped (another coordinator took the job over). Returns
        whether it was stored."""
        key = result.spec.key()
        name = f"{key}.h5"
        # HDF5 writes into memory and Python writes the bytes: a full disk is then a plain
        # OSError (ENOSPC), while HDF5 failing a write of its own left a file it later
        # crashed on (SIGSEGV at exit, issue 25)
        image = io.BytesIO()
        with h5py.File(image, "w") as f:
            write_rve(f, "rve", result)
        data = image.getbuffer()
        checksum = hashlib.sha256(data).hexdigest()
        partial = self._partial(key, token or uuid.uuid4().hex)
        try:
            try:
                self.arrays_dir.mkdir(exist_ok=True)
                with partial.open("wb") as out:
                    out.write(data)
            except OSError as err:
                failure = machine_failure(err, self.path)
                if failure is None:
                    raise
                raise failure from None
            s = result.summary()
            row = ResultRow.from_summary(s, _code_version())
            cols = ", ".join(("key", *RESULT_COLUMNS, "arrays", "summary", "created",
                              "arrays_sha256"))
            marks = ", ".join("?" * (len(RESULT_COLUMNS) + 5))
            now = time.time()
            with self.transaction() as c:  # the write lock: one lease holder renames at a time
                if token is not None:
                    held = c.execute("SELECT 1 FROM jobs WHERE key = ? AND status = 'running' "
                                     "AND lease_token = ?", (key, token)).fetchone()
                    if held is None:
                        c.execute("UPDATE attempts SET finished = ?, outcome = 'superseded' "
                                  "WHERE token = ? AND outcome IS NULL", (now, token))
                        return False
                os.replace(partial, self.arrays_dir / name)
                c.execute(f"INSERT OR REPLACE INTO results ({cols}) VALUES ({marks})",
                          (key, *row.values(),
                           f"{self.arrays_dir.name}/{name}", json.dumps(s, default=float), now,
                           checksum))
                c.execute("UPDATE jobs SET status = 'done', finished = ?, wall_time = ?, "
                          "error = NULL, failure_kind = NULL, lease_token = NULL, "
                          "lease_expires = NULL WHERE key = ?",
                          (now, row.wall_time, key))
                c.execute("UPDATE attempts SET finished = ?, outcome = 'done' WHERE token = ?",
                          (now, token))
            return True
        finally:
            partial.unlink(missing_ok=True)

    def mark_failed(self, key: str, error: str, token: str | None = None) -> bool:
        """The job itself raised: one attempt counted, kind 'error'. With ``token``, only
        while that attempt holds the lease. Returns whether it was recorded."""
        now = time.time()
        with self.transaction() as c:
            held = "" if token is None else " AND status = 'running' AND lease_token = ?"
            cur = c.execute("UPDATE jobs SET status = 'failed', finished = ?, error = ?, "
                            "attempts = attempts + 1, failure_kind = 'error', lease_token = "
                            f"NULL, lease_expires = NULL WHERE key = ?{held}",
                            (now, error[-4000:], key, *(() if token is None else (token,))))
            c.execute("UPDATE attempts SET finished = ?, error = ?, outcome = ? WHERE token = ? "
                      "AND outcome IS NULL",
                      (now, error[-4000:], "error" if cur.rowcount else "superseded", token))
            return bool(cur.rowcount)

    # ------------------------------------------------------------------ reading
    def counts(self) -> dict:
        rows = self.conn.execute("SELECT status, COUNT(*) AS n FROM jobs GROUP BY status")
        out = {"pending": 0, "running": 0, "done": 0, "failed": 0}
        out.update({r["status"]: r["n"] for r in rows})
        return out

    def material_conductivity(self) -> float:
        """k (W/(m·K)) of the database's material (the first one, as a campaign has one)."""
        return float(self._material()["conductivity"])

    def material_young_modulus(self) -> float:
        """E (Pa) of the database's material (Eq. 7's stiffness, for the contact forces)."""
        return float(self._material()["young_modulus"])

    def _material(self) -> dict:
        row = self.conn.execute("SELECT json FROM materials LIMIT 1").fetchone()
        if row is None:
            raise ValueError(f"{self.path}: the database has no material")
        return json.loads(row["json"])

    def job_cost(self) -> dict:
        """The finished RVE jobs: how many, their disk counts, and the sum of their wall
        times (s, core-seconds: each job runs on one core)."""
        jobs, seconds = self.conn.execute("SELECT COUNT(*), COALESCE(SUM(wall_time), 0) "
                                         "FROM jobs WHERE status = 'done'").fetchone()
        sizes = [r[0] for r in self.conn.execute("SELECT DISTINCT particles FROM specs "
                                                "ORDER BY particles")]
        return {"rves": int(jobs), "rve_seconds": float(seconds), "particles": sizes}

    def attempts(self, key: str) -> int:
        return self.conn.execute("SELECT attempts FROM jobs WHERE key = ?", (key,)).fetchone()[0]

    def failures(self) -> list[dict]:
        rows = self.conn.execute("SELECT j.key, j.attempts, j.failure_kind, j.losses, j.error, "
                                 "s.particles, "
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

    def verify_row(self, row: dict) -> str | None:
        """Why the arrays file of a result row cannot be trusted, or None: it must exist,
        match the stored sha256 (rows from before schema 2 have none), open as HDF5 and hold
        the row's key, ``particles`` positions and radii, and ``contacts`` pairs of which
        ``considered`` are flagged."""
        path = self.arrays_path(row)
        if not path.is_file():
            return f"arrays file {row['arrays']} is missing"
        if row.get("arrays_sha256") and file_sha256(path) != row["arrays_sha256"]:
            return f"arrays file {row['arrays']}: sha256 differs from the stored one"
        try:
            with h5py.File(path, "r") as f:
                g = f["rve"]
                n, m = row["particles"], row["contacts"]
                shapes = {"position": (n, 2), "radius": (n,), "contacts/pairs": (m, 2),
                          "contacts/considered": (m,)}
                for name, shape in shapes.items():
                    if g[name].shape != shape:
                        return (f"arrays file {row['arrays']}: {name} has shape "
                                f"{g[name].shape}, the row says {shape}")
                if int(g["contacts/considered"][()].sum()) != row["considered"]:
                    return f"arrays file {row['arrays']}: considered contacts differ from the row"
                if str(g.attrs["key"]) != row["key"]:
                    return f"arrays file {row['arrays']}: holds key {g.attrs['key']}"
        except (OSError, KeyError, ValueError) as err:
            return f"arrays file {row['arrays']}: cannot read it ({err})"
        return None

    def record_missing_checksums(self) -> int:
        """Store the sha256 of each arrays file that has none (rows from before schema 2) and
        passes :meth:`verify_row`. Returns how many were recorded."""
        done = 0
        for row in self.results():
            if row.get("arrays_sha256") or self.verify_row(row) is not None:
                continue
            checksum = file_sha256(self.arrays_path(row))
            with self.transaction() as c:
                c.execute("UPDATE results SET arrays_sha256 = ? WHERE key = ?",
                          (checksum, row["key"]))
            done += 1
        return done

    def integrity(self, most: int = 20) -> list[str]:
        """What SQLite's ``PRAGMA quick_check`` finds wrong with the file's pages (at most
        ``most`` lines; [] if it is intact)."""
        try:
            rows = [r[0] for r in self.conn.execute(f"PRAGMA quick_check({int(most)})")]
        except sqlite3.DatabaseError as err:  # too damaged to walk its pages at all
            if machine_failure(err, self.path) is None:
                raise
            return [str(err)]
        lines = [line.strip() for row in rows for line in str(row).splitlines()
                 if line.strip() and not line.startswith("*** in database")]
        return [] if lines == ["ok"] else lines

    def require_intact(self) -> None:
        """:class:`DatabaseFailure` if :meth:`integrity` finds damaged pages (an export
        must not read rows from a file that may have lost some)."""
        damage = self.integrity(5)
        if damage:
            raise DatabaseFailure(f"{self.path}: the database file is corrupt (PRAGMA "
                                  f"quick_check: {'; '.join(damage)}); restore it from a copy "
                                  "(`grainheat db check` lists what is readable)")

    def check(self) -> dict:
        """The whole database against its files: the file's own pages (:meth:`integrity`),
        each result row's arrays (:meth:`verify_row`), files without a row, temporary files
        left behind, jobs marked done without a row, and running jobs whose lease expired.
        A damaged file is the first problem; what can still be read is checked after it."""
        damage = self.integrity()
        try:
            report = self._check_rows()
        except sqlite3.DatabaseError as err:
            if not damage or machine_failure(err, self.path) is None:
                raise
            report = {"db": str(self.path), "rows": 0, "rows_ok": 0,
                      "rows_without_checksum": 0, "problems": [], "files_without_row": [],
                      "temporary_files": [], "expired_leases": 0, "jobs": None,
                      "unreadable": str(err)}
        report["database_file"] = damage or "ok"
        if damage:
            report["problems"].insert(0, {"key": None, "problem": "the database file is "
                                          f"corrupt (PRAGMA quick_check: {'; '.join(damage[:3])}"
                                          f"{'; …' if len(damage) > 3 else ''}); restore it "
                                          "from a copy"})
        return report

    def _check_rows(self) -> dict:
        rows = self.results()
        bad = [{"key": r["key"], "problem": p} for r in rows
               if (p := self.verify_row(r)) is not None]
        named = {Path(r["arrays"]).name for r in rows}
        files = sorted(self.arrays_dir.iterdir()) if self.arrays_dir.is_dir() else []
        done_without_row = [{"key": r[0], "problem": "job marked done without a result row"}
                            for r in self.conn.execute(
                                "SELECT key FROM jobs WHERE status = 'done' AND key NOT IN "
                                "(SELECT key FROM results)")]
        expired = self.conn.execute(
            "SELECT COUNT(*) FROM jobs WHERE status = 'running' AND (lease_expires IS NULL OR "
            "lease_expires < ?)", (time.time(),)).fetchone()[0]
        return {"db": str(self.path), "rows": len(rows), "rows_ok": len(rows) - len(bad),
                "rows_without_checksum": sum(1 for r in rows if not r.get("arrays_sha256")),
                "problems": bad + done_without_row,
                "files_without_row": [f.name for f in files if f.suffix == ".h5"
                                      and f.name not in named],
                "temporary_files": [f.name for f in files if f.name.endswith(".partial")],
                "expired_leases": expired, "jobs": self.counts()}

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
    return hashlib.sha256(text.encode()).hexdigest()


def file_sha256(path: Path) -> str:
    """sha256 (hex) of a file's bytes, read in chunks: the checksum the results table keeps
    of each arrays file."""
    with Path(path).open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _code_version() -> str:
    from grainheat.services.rve.protocol import CODE_VERSION  # noqa: PLC0415 (start-up of db export and serve: numba, scipy, ~0.5 s)

    return CODE_VERSION


def default_packing_path() -> Path:
    """The shipped reference packing of the validation scene, ``db/data/validation_packing.h5``
    (its format: ``services.rve.packing``)."""
    return Path(__file__).resolve().parent / "data" / "validation_packing.h5"


def suite_packing_paths() -> list[Path]:
    """The shipped suite of reference packings: the default one, then ``db/data/packings``
    (seeds and preparations, docs/validation.md)."""
    folder = default_packing_path().parent / "packings"
    return [default_packing_path(), *sorted(folder.glob("*.h5"))]


def default_db_path() -> Path:
    """The shipped database, or $GRAINHEAT_DB."""
    return Path(os.environ.get("GRAINHEAT_DB", Path(__file__).resolve().parent / "data" /
                               "grainheat.sqlite"))
