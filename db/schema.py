"""The SQLite schema of the durable record, versioned with ``PRAGMA user_version``.

Each entry of :data:`MIGRATIONS` takes the database from version i to i + 1; a new
version is a new entry, never an edit of an old one. :func:`migrate` applies the missing
ones in one transaction each.
"""
from __future__ import annotations

import sqlite3

MIGRATIONS: list[str] = [
    # 0 -> 1: materials and size distributions, specs, jobs, RVE results, models
    """
    CREATE TABLE materials (
        hash TEXT PRIMARY KEY,            -- sha256 of the canonical JSON
        json TEXT NOT NULL
    );
    CREATE TABLE distributions (
        hash TEXT PRIMARY KEY,
        json TEXT NOT NULL
    );
    CREATE TABLE specs (
        key TEXT PRIMARY KEY,             -- RveSpec.key(): sha256 of spec + code version
        campaign TEXT NOT NULL,
        particles INTEGER NOT NULL,
        target_porosity REAL NOT NULL,
        ratio REAL NOT NULL,
        seed INTEGER NOT NULL,
        material TEXT NOT NULL REFERENCES materials(hash),
        distribution TEXT NOT NULL REFERENCES distributions(hash),
        code_version TEXT NOT NULL,
        json TEXT NOT NULL,
        created REAL NOT NULL
    );
    CREATE TABLE jobs (
        key TEXT PRIMARY KEY REFERENCES specs(key),
        status TEXT NOT NULL CHECK (status IN ('pending', 'running', 'done', 'failed')),
        attempts INTEGER NOT NULL DEFAULT 0,
        worker TEXT,
        started REAL,
        finished REAL,
        wall_time REAL,
        error TEXT
    );
    CREATE INDEX jobs_status ON jobs(status);
    CREATE TABLE results (
        key TEXT PRIMARY KEY REFERENCES specs(key),
        porosity REAL NOT NULL,           -- measured in the hull (not the target)
        porosity_at_stop REAL NOT NULL,
        fxx REAL NOT NULL, fyy REAL NOT NULL, fxy REAL NOT NULL, f REAL NOT NULL,
        kxx REAL NOT NULL, kyy REAL NOT NULL, kxy REAL NOT NULL,   -- K~ = K/k
        particles INTEGER NOT NULL, internal INTEGER NOT NULL,
        contacts INTEGER NOT NULL, considered INTEGER NOT NULL,
        hull_area REAL NOT NULL,          -- m^2
        steps_compression INTEGER NOT NULL, steps_relaxation INTEGER NOT NULL,
        converged INTEGER NOT NULL,
        kinetic_ratio REAL NOT NULL, unbalanced_ratio REAL NOT NULL,
        time_step REAL NOT NULL,          -- s
        wall_time REAL NOT NULL,          -- s, the RVE itself
        code_version TEXT NOT NULL,
        arrays TEXT NOT NULL,             -- HDF5 file of the packing, relative to the db
        summary TEXT NOT NULL,            -- the full JSON summary
        created REAL NOT NULL
    );
    CREATE TABLE models (
        sha256 TEXT PRIMARY KEY,
        file TEXT NOT NULL,
        dataset_hash TEXT NOT NULL,
        card TEXT NOT NULL,
        created REAL NOT NULL
    );
    """,
    # 1 -> 2 (issue 15): a lease per running job (owner, token, heartbeat, expiry), the kind
    # of the last failure, losses counted apart from attempts, a checksum per arrays file and
    # a log of every attempt
    """
    ALTER TABLE jobs ADD COLUMN lease_token TEXT;   -- the attempt holding the lease
    ALTER TABLE jobs ADD COLUMN heartbeat REAL;     -- s since the epoch, the owner's last sign
    ALTER TABLE jobs ADD COLUMN lease_expires REAL; -- s since the epoch; NULL: no live lease
    ALTER TABLE jobs ADD COLUMN failure_kind TEXT   -- why the last attempt did not finish
        CHECK (failure_kind IN ('error', 'lost', 'expired'));
    ALTER TABLE jobs ADD COLUMN losses INTEGER NOT NULL DEFAULT 0;  -- re-queued, no penalty
    ALTER TABLE results ADD COLUMN arrays_sha256 TEXT;  -- sha256 of the HDF5 file's bytes
    CREATE TABLE attempts (
        token TEXT PRIMARY KEY,           -- unique per attempt, also in the temporary file name
        key TEXT NOT NULL REFERENCES specs(key),
        worker TEXT NOT NULL,             -- the coordinator holding the lease: host:pid:nonce
        started REAL NOT NULL,
        finished REAL,
        outcome TEXT CHECK (outcome IN ('done', 'error', 'lost', 'expired', 'superseded')),
        error TEXT
    );
    CREATE INDEX attempts_key ON attempts(key);
    UPDATE jobs SET failure_kind = 'error' WHERE status = 'failed';
    """,
]

VERSION = len(MIGRATIONS)


def migrate(conn: sqlite3.Connection) -> int:
    """Bring the database to :data:`VERSION`; returns the version it had. Each step runs in
    one ``BEGIN IMMEDIATE`` transaction that re-reads the version first, so two processes
    opening an old database at once apply each migration once."""
    before = conn.execute("PRAGMA user_version").fetchone()[0]
    if before > VERSION:
        raise RuntimeError(f"the database has schema version {before}, newer than this "
                           f"code's {VERSION}: upgrade grainheat")
    for version in range(before, VERSION):
        conn.execute("BEGIN IMMEDIATE")
        try:
            if conn.execute("PRAGMA user_version").fetchone()[0] == version:
                for statement in _statements(MIGRATIONS[version]):
                    conn.execute(statement)
                conn.execute(f"PRAGMA user_version = {version + 1}")
            conn.execute("COMMIT")
        except BaseException:
            if conn.in_transaction:
                try:
                    conn.execute("ROLLBACK")
                except sqlite3.Error:  # SQLite rolled back already (a full disk): the
                    pass               # original error says more
            raise
    return before


def _statements(script: str) -> list[str]:
    """The complete SQL statements of a script, in order."""
    out, part = [], ""
    for piece in script.split(";"):
        part += piece + ";"
        if sqlite3.complete_statement(part):
            if part.strip(" \n;"):
                out.append(part)
            part = ""
    return out
