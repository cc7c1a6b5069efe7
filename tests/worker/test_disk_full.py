"""A full disk under `campaign run` (issue 25, case 7): every run ends with exit 1 and a clear
message — never a signal (it was SIGSEGV, exit 139, after HDF5 failed a write of its own) nor
`internal error` (it was "database or disk is full") — and once space is back a re-run
finishes exactly the missing jobs with every row and file intact.

Real processes on a real full file system: a 1 MiB tmpfs, mounted for the test (root only),
filled to a few levels of free space so that the disk runs out in each place a run writes
(the SQLite file and its WAL at open, a result's row, an arrays file). Without root the
closest real mechanism runs instead: the file size limit (RLIMIT_FSIZE, EFBIG)."""
import json
import os
import resource
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "grainheat.clients.cli"]
CAMPAIGN = ('name = "full"\nparticles = 40\nseed = 7\nporosities = [0.12, 0.14]\n'
            'ratios = [1.0, 0.0]\n[protocol]\nwall_speed = 0.02\n')


def _cli(*args, limit: int | None = None):
    def cap():  # in the child only: files may not grow past `limit` bytes
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))

    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300,
                          preexec_fn=cap if limit is not None else None)


def _failed_cleanly(out) -> None:
    """Exit 1 with `grainheat: failed:` naming the disk, no signal, no internal error."""
    assert out.returncode == 1, (out.returncode, out.stderr[-3000:])
    assert "grainheat: failed:" in out.stderr, out.stderr[-3000:]
    assert "internal error" not in out.stderr and "Traceback" not in out.stderr, \
        out.stderr[-3000:]
    assert out.stdout == ""


def _finishes_intact(db) -> None:
    """Space is back: the re-run finishes every job; `db check` finds nothing wrong."""
    out = _cli("campaign", "run", "--db", str(db), "--workers", "1", "--lease", "1", "--json")
    assert out.returncode == 0, out.stderr[-3000:]
    assert json.loads(out.stdout)["counts"] == {"pending": 0, "running": 0, "done": 4,
                                                "failed": 0}
    out = _cli("db", "check", "--db", str(db), "--json")
    report = json.loads(out.stdout)
    assert out.returncode == 0 and report["rows_ok"] == 4 and report["problems"] == []
    assert report["temporary_files"] == [] and report["database_file"] == "ok"


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs, unmounted after the test."""
    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
                          capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({made.stderr.strip()}); "
                    "test_a_file_size_limit_is_a_clear_failure covers the mechanism")
    yield mount
    if subprocess.run(["umount", str(mount)], capture_output=True).returncode != 0:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)  # busy: detach it


# free space left after filling, KiB: at open (the WAL and its index), a row, an arrays file
@pytest.mark.parametrize("free_kib", [4, 32, 96, 128])
def test_a_full_disk_is_a_clear_failure_and_the_rerun_finishes(small_disk, tmp_path, free_kib):
    campaign = tmp_path / "c.toml"
    campaign.write_text(CAMPAIGN)
    db = small_disk / "c.db"
    assert _cli("campaign", "plan", "--file", str(campaign), "--db", str(db),
                "--json").returncode == 0
    filler = small_disk / "filler"
    stat = os.statvfs(small_disk)
    filler.write_bytes(b"\0" * max(stat.f_bavail * stat.f_frsize - free_kib * 1024, 0))
    for _ in range(2):  # the run that hits the full disk, and the next one
        out = _cli("campaign", "run", "--db", str(db), "--workers", "1", "--lease", "1",
                   "--json")
        if out.returncode == 0:  # this much space held every result
            break
        _failed_cleanly(out)
        assert "disk is full" in out.stderr, out.stderr[-3000:]
    filler.unlink()
    _finishes_intact(db)


@pytest.mark.parametrize("limit_kib", [40])
def test_a_file_size_limit_is_a_clear_failure(tmp_path, limit_kib):
    """RLIMIT_FSIZE: a write past the limit is refused (EFBIG) like a full disk's."""
    campaign = tmp_path / "c.toml"
    campaign.write_text(CAMPAIGN)
    db = tmp_path / "c.db"
    assert _cli("campaign", "plan", "--file", str(campaign), "--db", str(db),
                "--json").returncode == 0
    out = _cli("campaign", "run", "--db", str(db), "--workers", "1", "--lease", "1", "--json",
               limit=limit_kib * 1024)
    if out.returncode != 0:
        _failed_cleanly(out)
    _finishes_intact(db)
