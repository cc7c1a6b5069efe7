"""`db check` and the schema migration against databases damaged by hand (issue 27): a job
marked done whose result row is gone, an arrays file truncated on disk before a schema-1
database migrates (no checksum may be recorded for it), and running jobs whose leases are
live, expired or missing (only the last two are `expired_leases`)."""
import json
import shutil
import sqlite3
import time

import pytest

from grainheat.clients.cli import main
from grainheat.db.schema import MIGRATIONS
from grainheat.db.store import Store

from .small import copy_database, filled_database


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    """Three RVEs stored, two pending."""
    return filled_database(tmp_path_factory.mktemp("db") / "db.sqlite",
                           [0.12, 0.13, 0.14, 0.15, 0.16], stored=3)


@pytest.fixture
def copy(filled, tmp_path):
    return copy_database(filled, tmp_path / "db.sqlite")


def _check(capsys, db):
    code = main(["db", "check", "--db", str(db), "--json"])
    out, _ = capsys.readouterr()
    return code, json.loads(out)


def test_a_job_marked_done_without_its_result_row_is_a_problem(copy, capsys):
    with Store(copy, create=False) as store:
        key = store.results()[0]["key"]
        with store.transaction() as c:
            c.execute("DELETE FROM results WHERE key = ?", (key,))
        (status,) = store.conn.execute("SELECT status FROM jobs WHERE key = ?",
                                       (key,)).fetchone()
    assert status == "done"
    code, out = _check(capsys, copy)
    assert code == 1 and not out["clean"]
    assert {"key": key, "problem": "job marked done without a result row"} in out["problems"]
    assert out["rows"] == out["rows_ok"] == 2


def test_migration_records_no_checksum_for_a_file_that_fails_verification(filled, tmp_path,
                                                                          capsys):
    """Schema 1 (no checksums), one arrays file cut to half its bytes on disk: opening it
    migrates and records the sha256 of the two intact files only; `db check` names the
    third."""
    old = tmp_path / "db.sqlite"
    with sqlite3.connect(old) as dst, sqlite3.connect(filled) as src:
        dst.executescript(MIGRATIONS[0])
        for table in ("materials", "distributions", "specs", "jobs", "results"):
            cols = [r[1] for r in dst.execute(f"PRAGMA table_info({table})")]
            rows = src.execute(f"SELECT {', '.join(cols)} FROM {table}").fetchall()
            dst.executemany(f"INSERT INTO {table} VALUES ({', '.join('?' * len(cols))})", rows)
        dst.execute("PRAGMA user_version = 1")
        bad_file, bad_key = dst.execute("SELECT arrays, key FROM results ORDER BY key"
                                        ).fetchone()
    dst.close()
    src.close()
    shutil.copytree(filled.with_suffix(".arrays"), old.with_suffix(".arrays"))
    path = tmp_path / bad_file
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with Store(old, create=False) as store:
        sums = {r["key"]: r["arrays_sha256"] for r in store.results()}
    assert sums[bad_key] is None
    assert sum(1 for k, s in sums.items() if k != bad_key and s) == 2
    code, out = _check(capsys, old)
    assert code == 1 and [p["key"] for p in out["problems"]] == [bad_key]
    assert out["rows_without_checksum"] == 1


def test_db_check_counts_expired_and_missing_leases_not_live_ones(copy, capsys):
    with Store(copy, create=False) as store:
        a, b = (r[0] for r in store.conn.execute(
            "SELECT key FROM jobs WHERE status = 'pending' ORDER BY key"))
        assert store.claim(a, "live", lease_s=3600.0) is not None
    code, out = _check(capsys, copy)
    assert code == 0 and out["expired_leases"] == 0 and out["clean"]
    assert out["jobs"]["running"] == 1
    with Store(copy, create=False) as store:
        assert store.claim(b, "dead", lease_s=-1.0) is not None  # expired a second ago
    code, out = _check(capsys, copy)
    assert code == 0 and out["expired_leases"] == 1 and not out["clean"]
    with Store(copy, create=False) as store:
        with store.transaction() as c:  # a running row with no lease at all: expired too
            c.execute("UPDATE jobs SET lease_expires = NULL WHERE key = ?", (a,))
        assert store.conn.execute("SELECT lease_expires FROM jobs WHERE key = ?",
                                  (b,)).fetchone()[0] < time.time()
    code, out = _check(capsys, copy)
    assert out["expired_leases"] == 2


def test_a_database_of_a_newer_schema_is_refused_and_left_as_it_was(copy):
    """user_version one above this code's: opening it must not downgrade or write it."""
    from grainheat.db.schema import VERSION

    with sqlite3.connect(copy) as conn:
        conn.execute(f"PRAGMA user_version = {VERSION + 1}")
    conn.close()
    with pytest.raises(RuntimeError, match="newer than this code's"):
        Store(copy, create=False)
    with sqlite3.connect(copy) as conn:
        assert conn.execute("PRAGMA user_version").fetchone()[0] == VERSION + 1
    conn.close()
