"""The console script: --json prints exactly one JSON object; bad input is a clear error."""
import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "grainheat.clients.cli"]


def _run(*args):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300)


def test_dem_compress_json_is_one_object():
    out = _run("dem", "compress", "--particles", "40", "--porosity", "0.17",
               "--relax-steps", "500", "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["particles"] == 40
    assert result["box_porosity"] == pytest.approx(0.17, abs=2e-3)
    assert result["contacts"] > 20
    assert result["steps"] > 500


@pytest.mark.parametrize("args, expect", [
    (("dem", "compress", "--porosity", "0.7"), "--porosity"),
    (("dem", "compress", "--ratio", "2"), "ratio must be in [0, 1]"),
])
def test_bad_input_is_a_clear_error_without_traceback(args, expect):
    out = _run(*args, "--json")
    assert out.returncode == 2
    assert expect in out.stderr
    assert "Traceback" not in out.stderr
    assert out.stdout == ""
