"""Reading never creates; exports and `db check` open every HDF5 file and refuse, skip or
report a bad one; an old database migrates with its data (issue 15). Real SQLite and HDF5
files, through the dispatcher's main."""
import json
import shutil
import sqlite3

import pytest

from grainheat.clients.cli import main
from grainheat.db.schema import MIGRATIONS, VERSION
from grainheat.db.store import Store

from .small import copy_database, filled_database


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    return filled_database(tmp_path_factory.mktemp("db") / "db.sqlite", [0.12, 0.13, 0.14],
                           stored=3)


@pytest.fixture
def copy(filled, tmp_path):
    """A private copy of the filled database and its arrays."""
    return copy_database(filled, tmp_path / "db.sqlite")


def _cli(capsys, *args):
    code = main([*args, "--json"])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if out else None), err


@pytest.mark.parametrize("command", [("campaign", "status"), ("campaign", "run"),
                                     ("db", "export"), ("db", "check"), ("db", "plot")])
def test_a_read_of_a_missing_database_creates_nothing(tmp_path, capsys, command):
    typo = tmp_path / "tpyo.sqlite"
    code, out, err = _cli(capsys, *command, "--db", str(typo))
    assert code == 2 and out is None
    assert "no database at" in err and str(typo) in err
    assert list(tmp_path.iterdir()) == []


def test_a_file_that_is_not_a_database_is_refused_and_nothing_created_beside_it(tmp_path,
                                                                             capsys):
    text = tmp_path / "passwd"
    text.write_text("root:x:0:0:root:/root:/bin/bash\n" * 50)
    before = text.read_bytes()
    code, _, err = _cli(capsys, "campaign", "status", "--db", str(text))
    assert code == 2 and "not a grainheat database" in err and "internal error" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["passwd"]
    assert text.read_bytes() == before
    other = tmp_path / "other.sqlite"  # another program's SQLite file is left as it was
    with sqlite3.connect(other) as c:
        c.execute("CREATE TABLE notes (body TEXT)")
    c.close()
    before = other.read_bytes()
    code, _, err = _cli(capsys, "db", "check", "--db", str(other))
    assert code == 2 and "not a grainheat database" in err
    assert other.read_bytes() == before  # not even switched to WAL
    empty = tmp_path / "empty.sqlite"
    empty.touch()
    code, _, err = _cli(capsys, "campaign", "status", "--db", str(empty))
    assert code == 2 and "empty file" in err and empty.stat().st_size == 0


def test_status_of_an_existing_database_creates_no_arrays_folder(copy, capsys):
    shutil.rmtree(copy.with_suffix(".arrays"))
    code, out, _ = _cli(capsys, "campaign", "status", "--db", str(copy))
    assert code == 0 and out["counts"]["done"] == 3
    assert not copy.with_suffix(".arrays").exists()


def _damage(db):
    """Flip bytes in one arrays file, delete another; returns their keys."""
    with Store(db, create=False) as store:
        rows = store.results()
        flipped, deleted = store.arrays_path(rows[0]), store.arrays_path(rows[1])
    data = bytearray(flipped.read_bytes())
    data[len(data) // 2] ^= 0xFF
    flipped.write_bytes(bytes(data))
    deleted.unlink()
    return rows[0]["key"], rows[1]["key"], rows[2]["key"]


def test_export_refuses_a_corrupt_or_missing_arrays_file_by_default(copy, tmp_path, capsys):
    flipped, deleted, _ = _damage(copy)
    out_file = tmp_path / "d.csv"
    code, out, err = _cli(capsys, "db", "export", "--db", str(copy), "--out", str(out_file))
    assert code == 1 and out is None and not out_file.exists()
    assert "2 of 3 result rows cannot be trusted" in err
    assert "sha256 differs" in err and "is missing" in err


def test_export_skip_leaves_bad_rows_out_and_lists_them(copy, tmp_path, capsys):
    flipped, deleted, intact = _damage(copy)
    code, out, err = _cli(capsys, "db", "export", "--db", str(copy), "--out",
                          str(tmp_path / "d.csv"), "--on-corrupt", "skip")
    assert code == 0 and out["rves"] == 1 and out["rows"] == 2  # the intact RVE and its twin
    assert sorted(s["key"] for s in out["skipped"]) == sorted([flipped, deleted])
    assert (tmp_path / "d.csv").read_text().count(intact) == 2


def test_another_rves_file_is_caught_even_with_a_matching_checksum(copy):
    """A row's file replaced by another RVE's, checksum updated to match: the shapes or the
    key give it away."""
    with Store(copy, create=False) as store:
        a, b = store.results()[:2]
        shutil.copy(store.arrays_path(b), store.arrays_path(a))
        with store.transaction() as c:
            c.execute("UPDATE results SET arrays_sha256 = ? WHERE key = ?",
                      (b["arrays_sha256"], a["key"]))
        (row,) = [r for r in store.results() if r["key"] == a["key"]]
        problem = store.verify_row(row)
    assert problem is not None and ("holds key" in problem or "shape" in problem)


def test_db_check_reports_every_problem_and_exits_1(copy, capsys):
    code, out, _ = _cli(capsys, "db", "check", "--db", str(copy))
    assert code == 0 and out["clean"] and out["rows_ok"] == 3
    flipped, deleted, _ = _damage(copy)
    (copy.with_suffix(".arrays") / "stray.h5").write_bytes(b"")
    code, out, err = _cli(capsys, "db", "check", "--db", str(copy))
    assert code == 1 and not out["clean"] and out["rows_ok"] == 1
    assert sorted(p["key"] for p in out["problems"]) == sorted([flipped, deleted])
    assert out["files_without_row"] == ["stray.h5"] and "internal error" not in err


def test_a_schema_1_database_migrates_and_keeps_its_data(filled, tmp_path):
    """Rebuild the filled database at schema 1 (the shipped one's), then open it: version 2,
    the same rows, checksums recorded for its intact files, attempts unchanged."""
    old = tmp_path / "db.sqlite"  # rows name their files db.arrays/…
    with sqlite3.connect(old) as dst, sqlite3.connect(filled) as src:
        dst.executescript(MIGRATIONS[0])
        for table in ("materials", "distributions", "specs", "jobs", "results"):
            cols = [r[1] for r in dst.execute(f"PRAGMA table_info({table})")]
            rows = src.execute(f"SELECT {', '.join(cols)} FROM {table}").fetchall()
            dst.executemany(f"INSERT INTO {table} VALUES ({', '.join('?' * len(cols))})", rows)
        dst.execute("UPDATE jobs SET attempts = 2")
        dst.execute("PRAGMA user_version = 1")
    shutil.copytree(filled.with_suffix(".arrays"), old.with_suffix(".arrays"))
    with Store(old, create=False) as store:
        assert store.conn.execute("PRAGMA user_version").fetchone()[0] == VERSION == 2
        rows = store.results()
        assert len(rows) == 3 and all(r["arrays_sha256"] for r in rows)
        assert {r["attempts"] for r in store.conn.execute("SELECT attempts FROM jobs")} == {2}
        assert store.check()["problems"] == []


def test_the_shipped_database_opens_at_the_current_schema_and_is_intact():
    from grainheat.db.store import default_db_path

    with Store(default_db_path(), create=False) as store:
        report = store.check()
    assert report["rows"] == report["rows_ok"] == 217 and report["rows_without_checksum"] == 0
