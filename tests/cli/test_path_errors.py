"""OS errors on the paths a user gives, and their exit codes (issue 27). The suite runs as
root, so no chmod can make a permission error: the path cases are made with what root cannot
get past either — a path under a regular file (ENOTDIR), a missing parent, a folder where a
file is meant — and the dispatcher's mapping of every OSError kind to its exit code (2: a
path the user gave; 1: the system's, such as a full disk) is checked with a command that
raises each one."""
import errno
from pathlib import Path

import pytest

from grainheat.clients.cli import main

SCENE = Path(__file__).resolve().parents[2] / "clients" / "scenes" / "baseline_isotropic.toml"
CAMPAIGN = 'name = "x"\nparticles = 40\nseed = 5\nporosities = [0.12]\nratios = [1.0]\n'

CASES = [  # name, argv ({r}: a regular file, {m}: a missing folder, {d}: a folder), in stderr
    ("scene under a regular file", ["fvm", "run", "{r}/scene.toml"], "Not a directory"),
    ("scene in a missing folder", ["fvm", "run", "{m}/scene.toml"], "no such file"),
    ("scene is a folder", ["fvm", "run", "{d}"], "a folder"),
    ("campaign file under a regular file", ["campaign", "plan", "--file", "{r}/c.toml",
                                            "--db", "{d}/c.db"], "Not a directory"),
    ("database under a regular file", ["campaign", "plan", "--file", "{c}", "--db",
                                       "{r}/c.db"], "{r}"),
    ("database in a missing folder", ["campaign", "plan", "--file", "{c}", "--db",
                                      "{m}/c.db"], "does not exist"),
    ("database is a folder", ["campaign", "plan", "--file", "{c}", "--db", "{d}"],
     "not a file"),
    ("db check of a folder", ["db", "check", "--db", "{d}"], "not a file"),
    ("export --out under a regular file", ["db", "export", "--out", "{r}/x.csv"],
     "is a file, not a folder"),
    ("export --out is a folder", ["db", "export", "--out", "{d}"], "is a folder"),
    ("plot --out under a regular file", ["db", "plot", "--out", "{r}/figures"],
     "is a file, not a folder"),
    ("fvm --out under a regular file", ["fvm", "run", str(SCENE), "--out", "{r}/out"],
     "is a file, not a folder"),
    ("fvm --out is a regular file", ["fvm", "run", str(SCENE), "--out", "{r}"],
     "is a file, not a folder"),
]


@pytest.mark.parametrize("name, argv, expect", CASES, ids=[c[0] for c in CASES])
def test_a_bad_path_is_refused_with_exit_2_before_any_work(tmp_path, capsys, monkeypatch,
                                                           name, argv, expect):
    """Exit 2, the path named, no traceback, nothing written; and refused before the work:
    the scene's run and the export are made to fail if they are reached."""
    import grainheat.clients.fvm.simulation as simulation
    import grainheat.db.export as export

    def reached(*a, **k):
        raise AssertionError("the work ran before the path was refused")

    monkeypatch.setattr(simulation, "run_scene", reached)
    monkeypatch.setattr(export, "export", reached)
    monkeypatch.setattr(export, "plot_maps", reached)
    regular = tmp_path / "regular"
    regular.write_text("x")
    folder = tmp_path / "d"
    folder.mkdir()
    campaign = tmp_path / "c.toml"
    campaign.write_text(CAMPAIGN)
    names = {"{r}": str(regular), "{m}": str(tmp_path / "missing"), "{d}": str(folder),
             "{c}": str(campaign)}

    def fill(text):
        for key, value in names.items():
            text = text.replace(key, value)
        return text

    before = sorted(p.name for p in tmp_path.rglob("*"))
    code = main([*map(fill, argv), "--json"])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == "" and "internal error" not in err and "Traceback" not in err
    assert fill(expect) in err, err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


@pytest.mark.parametrize("error, code, text", [
    (FileNotFoundError(errno.ENOENT, "No such file or directory", "/x/y"), 2,
     "error: No such file or directory: /x/y"),
    (IsADirectoryError(errno.EISDIR, "Is a directory", "/x"), 2, "error: Is a directory: /x"),
    (NotADirectoryError(errno.ENOTDIR, "Not a directory", "/f/x"), 2,
     "error: Not a directory: /f/x"),
    (PermissionError(errno.EACCES, "Permission denied", "/root/x"), 2,
     "error: Permission denied: /root/x"),
    (FileExistsError(errno.EEXIST, "File exists", "/x"), 2, "error: File exists: /x"),
    (OSError(errno.ENOSPC, "No space left on device"), 1, "failed:"),
    (OSError(errno.EIO, "Input/output error"), 1, "failed:"),
    # and the other kinds the dispatcher tells apart: 2 bad input (README), 1 a failure,
    # 130 an interrupt (the shell's 128 + SIGINT)
    (ValueError("bad value"), 2, "error: bad value"),
    (RuntimeError("it broke"), 1, "failed: it broke"),
    (RecursionError("too deep"), 1, "internal error: RecursionError: too deep"),
    (MemoryError("no room"), 1, "out of memory"),
    (KeyboardInterrupt(), 130, "interrupted"),
    (KeyError("a bug"), 1, "internal error: KeyError"),
])
def test_each_kind_of_error_has_its_exit_code(tmp_path, capsys, monkeypatch, error, code, text):
    import grainheat.db.cli as db_cli

    def command(args):
        raise error

    monkeypatch.setattr(db_cli, "cmd_check", command)
    assert main(["db", "check", "--db", str(tmp_path / "x"), "--json"]) == code
    out, err = capsys.readouterr()
    assert out == "" and text in err and "Traceback" not in err
