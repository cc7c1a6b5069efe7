"""The console script: --json prints exactly one JSON object; bad input is a clear error."""
import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "grainheat.clients.cli"]


def _run(*args):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300)


def test_rve_json_is_one_object():
    out = _run("rve", "--particles", "40", "--porosity", "0.17", "--relax-steps", "500",
               "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["particles"] == 40
    assert result["box_porosity"] == pytest.approx(0.17, abs=2e-3)
    assert result["counts"]["considered"] > 10
    assert 0.0 < result["porosity"] < 0.3
    assert result["fabric"]["xx"] + result["fabric"]["yy"] == pytest.approx(1.0)
    assert result["steps"] > 500


@pytest.mark.parametrize("args, expect", [
    (("rve", "--porosity", "0.7"), "--porosity"),
    (("rve", "--ratio", "2"), "ratio must be in [0, 1]"),
    (("rve", "--particles", "1"), "--particles >= 3"),
])
def test_bad_input_is_a_clear_error_without_traceback(args, expect):
    out = _run(*args, "--json")
    assert out.returncode == 2
    assert expect in out.stderr
    assert "Traceback" not in out.stderr
    assert out.stdout == ""
