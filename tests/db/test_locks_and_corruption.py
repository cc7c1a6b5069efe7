"""The database fails the machine's way, never the code's (issue 25, case 8): a lock another
process holds past the busy timeout, a database that process opened in
``locking_mode=EXCLUSIVE``, and pages overwritten on disk each end with exit 1 and a message
that says what happened (`locked by another process`, `corrupt`) — not `internal error`
after 30 s, not "not a grainheat database". Real SQLite files and a real second process,
through the dispatcher's main (the busy timeout is shortened to keep the test short)."""
import json
import random
import subprocess
import sys

import pytest

import grainheat.db.store as store_module
from grainheat.clients.cli import main
from grainheat.db.store import Store

from .small import copy_database, filled_database

LOCKER = """
import sqlite3, sys
c = sqlite3.connect(sys.argv[1], isolation_level=None)
if sys.argv[2] == "exclusive":  # the whole file, for as long as the connection lives
    c.execute("PRAGMA locking_mode = EXCLUSIVE")
    c.execute("BEGIN IMMEDIATE")
    c.execute("UPDATE jobs SET error = error")
    c.execute("COMMIT")
else:  # a writer in the middle of its transaction
    c.execute("BEGIN IMMEDIATE")
print("locked", flush=True)
sys.stdin.read()
"""
CAMPAIGN = 'name = "x"\nparticles = 40\nporosities = [0.12]\nratios = [1.0]\n'


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    return filled_database(tmp_path_factory.mktemp("db") / "db.sqlite",
                           [0.12, 0.13, 0.14, 0.15], stored=3)


@pytest.fixture
def copy(filled, tmp_path):
    """A private copy of the filled database (one file, no WAL) and its arrays."""
    return copy_database(filled, tmp_path / "db.sqlite")


@pytest.fixture
def short_busy_timeout(monkeypatch):
    monkeypatch.setattr(store_module, "BUSY_TIMEOUT_S", 0.5)


def _locked(db, mode):
    """A second process holding ``db`` in ``mode`` until its stdin closes."""
    proc = subprocess.Popen([sys.executable, "-c", LOCKER, str(db), mode],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def _cli(capsys, *args):
    code = main([*args, "--json"])
    out, err = capsys.readouterr()
    assert "internal error" not in err and "Traceback" not in err, err
    return code, (json.loads(out) if out else None), err


@pytest.mark.parametrize("mode", ["write", "exclusive"])
def test_a_lock_held_by_another_process_is_a_clear_failure(copy, tmp_path, capsys,
                                                           short_busy_timeout, mode):
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    writes = [("campaign", "plan", "--file", str(tmp_path / "c.toml"), "--db", str(copy)),
              ("campaign", "run", "--db", str(copy), "--workers", "1")]
    reads = [("campaign", "status", "--db", str(copy)), ("db", "check", "--db", str(copy)),
             ("db", "export", "--db", str(copy), "--out", str(tmp_path / "d.csv"))]
    with Store(copy, create=False) as store:
        before = store.counts()
    locker = _locked(copy, mode)
    try:
        for args in writes + (reads if mode == "exclusive" else []):
            code, out, err = _cli(capsys, *args)
            assert code == 1 and out is None, (args, err)
            assert "locked by another process" in err and str(copy) in err, (args, err)
            assert "not a grainheat database" not in err
        if mode == "write":  # WAL: readers go on beside a writer
            for args in reads:
                assert _cli(capsys, *args)[0] == 0, args
    finally:
        locker.stdin.close()
        locker.wait(timeout=30)
    with Store(copy, create=False) as store:  # nothing changed meanwhile, and it works again
        assert store.counts() == before
    assert _cli(capsys, "campaign", "plan", "--file", str(tmp_path / "c.toml"), "--db",
                str(copy))[0] == 0


def _overwrite(db, where: str, seed: int = 0) -> None:
    """Random bytes over some of the file's pages, its 100-byte header kept."""
    data = bytearray(db.read_bytes())
    page = int.from_bytes(data[16:18], "big")
    pages = len(data) // page
    spans = {"schema page": [(100, page)], "second page": [(page, 2 * page)],
             "a middle page": [((pages // 2) * page, (pages // 2 + 1) * page)],
             "the last page": [((pages - 1) * page, pages * page)],
             "every page but the first": [(page, pages * page)]}[where]
    rng = random.Random(seed)
    for a, b in spans:
        data[a:b] = rng.randbytes(b - a)
    db.write_bytes(bytes(data))


@pytest.mark.parametrize("where", ["schema page", "second page", "a middle page",
                                   "the last page", "every page but the first"])
def test_overwritten_pages_are_reported_corrupt_by_check_and_export(copy, tmp_path, capsys,
                                                                    where):
    _overwrite(copy, where)
    code, report, err = _cli(capsys, "db", "check", "--db", str(copy))
    assert code == 1, err
    if report is not None:  # what the check could still read, the file's damage first
        assert report["database_file"] != "ok" and report["problems"][0]["key"] is None
        assert "corrupt" in report["problems"][0]["problem"] and not report["clean"]
    else:  # too damaged to open at all
        assert "grainheat: failed:" in err and "corrupt" in err
    out_file = tmp_path / "d.csv"
    code, out, err = _cli(capsys, "db", "export", "--db", str(copy), "--out", str(out_file))
    assert code == 1 and out is None and not out_file.exists(), err
    assert "grainheat: failed:" in err and "corrupt" in err and str(copy) in err


def test_an_intact_database_passes_the_page_check(copy, capsys):
    code, report, _ = _cli(capsys, "db", "check", "--db", str(copy))
    assert code == 0 and report["database_file"] == "ok" and report["rows_ok"] == 3
