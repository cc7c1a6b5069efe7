"""The console script: --json prints exactly one JSON object; bad input is a clear error."""
import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "grainheat.clients.cli"]


def _run(*args):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300)


def test_rve_json_is_one_object_and_out_writes_packing_and_figure(tmp_path):
    out = _run("rve", "--particles", "40", "--porosity", "0.15", "--out", str(tmp_path),
               "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["particles"] == 40
    assert 0.15 <= result["porosity_at_stop"] <= 0.151
    assert result["counts"]["considered"] > 10
    assert result["fabric"]["xx"] + result["fabric"]["yy"] == pytest.approx(1.0)
    assert (tmp_path / "rve.h5").exists() and (tmp_path / "rve.png").stat().st_size > 1000


@pytest.mark.parametrize("args, expect", [
    (("rve", "--porosity", "0.7"), "--porosity"),
    (("rve", "--ratio", "2"), "--ratio"),
    (("rve", "--particles", "1"), "--particles"),
    (("rve", "--porosity", "nan"), "--porosity"),
])
def test_bad_input_is_a_clear_error_without_traceback(args, expect):
    out = _run(*args, "--json")
    assert out.returncode == 2
    assert expect in out.stderr
    assert "Traceback" not in out.stderr
    assert out.stdout == ""


def test_uniform_bed_scene_runs_rve_then_fvm(tmp_path):
    out = _run("scene", "uniform-bed", "--particles", "40", "--porosity", "0.15", "--out",
               str(tmp_path), "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    k = result["conductivity_w_per_m_k"]
    assert k["kxx"] > 0 and k["kyy"] > 0
    fvm = result["fvm"]
    assert fvm["cells"] == 1280 and fvm["steps"] == 5000
    means = [fvm["mean_temperature_k"][t] for t in ("500", "1000", "2000", "5000")]
    assert 0 < means[0] < means[1] < means[2] < means[3] < 100
    assert (tmp_path / "rve.png").exists() and (tmp_path / "fvm" / "series.csv").exists()
    ml = result["with_ml"]  # the shipped surrogate, in-process
    assert ml["fvm"]["coupling"]["provider"] == "onnx"
    assert 0 <= ml["max_abs_difference_k"] < 20.0


def test_bed_map_scene_runs_through_the_real_service(tmp_path):
    out = _run("scene", "bed-map", "--out", str(tmp_path), "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    eta = result["subregions"]["porosity"]
    assert len(eta) == 2 and len(eta[0]) == 10
    assert eta[0][0] < eta[0][5]  # denser at the lateral walls
    ml = result["with_ml"]
    assert ml["coupling"]["provider"] == "http" and ml["coupling"]["cells_sent"] == 1280
    assert ml["coupling"]["queries"] == 1 and ml["solver"]["factorizations"] == 1
    # K from the service vs the RVEs' own K: the card's validation RMSE is ~5 % of K̃; for
    # diffusion |∂T/∂ln K| = |t ∂T/∂t| ≤ 100 K · max η e^{−η²}/√π = 100 K/√(2eπ) ≈ 24 K, so
    # two RMSEs (10 %) bound the difference by 2.4 K (measured: 0.5–0.9 K)
    assert all(0 <= d < 2.4 for d in result["max_abs_difference_k"].values())
    assert (tmp_path / "with_ml" / "series.csv").exists()
