"""``grainheat validate`` end to end on a small packing, through the real service on
loopback: the JSON contract, the report files, and bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest

CLI = [sys.executable, "-m", "grainheat.clients.cli"]


def _run(*args, timeout=600):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("validate")
    packing = tmp / "packing.h5"
    out = _run("validate", "--regenerate", "--particles", "400", "--packing", str(packing),
               "--out", str(tmp / "report"), "--json")
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout), tmp, packing


def test_json_has_the_contract_keys_and_shapes(small_run):
    result, _, _ = small_run
    assert result["packing"]["particles"] == 400
    assert 0.05 < result["packing"]["porosity"] < 0.25
    sub = result["subregions"]
    for key in ("porosity", "f", "kxx", "kyy", "kxy"):
        assert np.asarray(sub[key]).shape == (2, 10)
        assert np.all(np.isfinite(sub[key]))
    assert 0 <= sub["outside_validity"] <= 20
    assert set(result["probes_m"]) == {"A", "B"}
    times = {"500", "1000", "2000", "5000"}
    for block in (result["dem"], result["fvm"]["without_ml"], result["fvm"]["with_ml"]):
        assert set(block["mean_temperature_k"]) >= times
        assert set(block["probes_k"]["A"]) >= times and set(block["probes_k"]["B"]) >= times
        assert block["wall_time_s"] > 0
        # heated from below at 100 K from 0 K: bounded, and rising; neither controller is
        # monotone (the DEM's BDF4 at 3e-4 K a step, the FVM's extrapolated Euler at 0.1 K):
        # each may pass 100 K by its error (this small box is at 100 K by 500 s: about 1e-6 K
        # and 1e-5 K over it here)
        series = [block["mean_temperature_k"][t] for t in ("500", "1000", "2000", "5000")]
        error = 3e-4 if block is result["dem"] else 0.1
        assert 0 < series[0] <= series[-1] + error <= 100 + 2 * error
    for run in ("without_ml", "with_ml"):
        assert set(result["errors_percent"][run]) >= {"A", "B", "mean"}
        assert all(np.isfinite(result["errors_percent"][run][k]) for k in ("A", "B", "mean"))
    assert result["fvm"]["with_ml"]["coupling"]["provider"] == "http"
    # 400 disks: a box of 0.44 m × 0.087 m, cells of the paper's size: one per sub-region
    grid = result["grid"]
    assert {k: grid[k] for k in ("nx", "ny", "dt_s")} == {"nx": 10, "ny": 2, "dt_s": 1.0}
    # two rows of cells leave no room for the wall layer of cells: the small box stays
    # uniform; the wall layer is measured (one R per column)
    assert not grid["graded"] and grid["cells_y"] == 2
    assert len(grid["wall_layer"]["column_layer"]) == 10
    assert result["fvm"]["with_ml"]["coupling"]["cells_sent"] == 20
    assert result["dem"]["energy_balance_residual"] < 1e-9
    assert result["dem"]["scheme"] == "BDF4, error-controlled, 0.0003 K"


def test_every_stage_is_named_and_the_stages_add_up_to_the_total(small_run):
    """The wall times of the stages are consecutive laps of one clock, so their sum is the
    total (a sum, not a duration threshold), and the human summary names every one."""
    from grainheat.clients.scenes.validation.cli import STAGE_LABELS, summary_text

    result, _, _ = small_run
    walls = dict(result["wall_time_s"])
    total = walls.pop("total")
    assert list(walls) == ["start", "packing", "subregions", "wall_layer", "setup", "dem_heat",
                           "sampling", "checks", "fvm_without_ml", "service_start",
                           "service_query", "fvm_with_ml", "service_stop", "comparison",
                           "uncertainty_band", "resolution_check", "summary", "report"]
    assert sum(walls.values()) == pytest.approx(total, abs=1e-6)
    assert min(walls.values()) >= 0
    result["packing"]["file"] = "packing.h5"
    line = next(x for x in summary_text(result).splitlines() if x.startswith("wall time"))
    assert all(STAGE_LABELS[k] in line for k in walls) and f"total {total:.2f}" in line


def test_report_files_are_written(small_run):
    result, tmp, _ = small_run
    report = tmp / "report"
    text = (report / "validation.md").read_text()
    assert "## Errors" in text and "../shared" not in text
    # it names the folder it was written into, not the shipped docs/
    assert f"`{report.as_posix()}/validation.json`" in text and "`docs/validation.json`" not in text
    for name in ("packing", "conductivity", "dem_maps", "fvm_maps", "time", "profiles"):
        assert (report / "figures" / f"validation_{name}.png").stat().st_size > 10_000
    assert json.loads((report / "validation.json").read_text())["packing"]["particles"] == 400
    # the packing and its DEM temperatures as VTK particles, read back with meshio
    meshio = pytest.importorskip("meshio")
    particles = meshio.read(report / "validation_particles.vtu")
    assert len(particles.points) == 400
    active = particles.point_data["active"] > 0
    for t in ("500", "1000", "2000", "5000"):
        field = particles.point_data[f"temperature_{t}s_K"][active]
        # heated from 0 K by a wall at 100 K: within the bounds, up to the controlled
        # steps' error (3e-4 K a step), and the DEM reports the same mean at 5000 s
        assert field.min() > -1e-3 and field.max() < 100.0 + 1e-3
    mean = json.loads((report / "validation.json").read_text())["dem"]["mean_temperature_k"]
    area = particles.point_data["radius_m"][active] ** 2
    last = particles.point_data["temperature_5000s_K"][active]
    assert np.sum(area * last) / np.sum(area) == pytest.approx(mean["5000"], abs=1e-6)


def test_the_stored_packing_reruns_to_the_same_answer(small_run):
    """Without --regenerate the file is read back: the same sub-region maps and DEM answer."""
    result, _, packing = small_run
    out = _run("validate", "--packing", str(packing), "--json")
    assert out.returncode == 0, out.stderr[-3000:]
    again = json.loads(out.stdout)
    assert again["subregions"]["kyy"] == result["subregions"]["kyy"]
    assert again["dem"]["mean_temperature_k"] == result["dem"]["mean_temperature_k"]


def test_the_default_controller_matches_the_methods_steps_in_fewer(small_run):
    """The default FVM stepping (the controller at 0.1 K, docs/benchmarks.md) against the
    method's implicit Euler at dt = 1 s (``--dt 1``) on the stored packing, the same DEM
    reference: the errors against the DEM are no larger (within 0.2 %-points = 0.2 K, twice
    the tolerance; on this small box Euler's own time error is large, and the controller's
    answer is closer), and the controller takes a tenth of the steps or fewer."""
    result, _, packing = small_run
    out = _run("validate", "--packing", str(packing), "--dt", "1", "--json")
    assert out.returncode == 0, out.stderr[-3000:]
    fixed = json.loads(out.stdout)
    assert fixed["dem"] == result["dem"] | {"wall_time_s": fixed["dem"]["wall_time_s"],
                                            "coupled_dem": fixed["dem"]["coupled_dem"],
                                            "explicit_check": fixed["dem"]["explicit_check"]}
    for run in ("without_ml", "with_ml"):
        fvm = result["fvm"][run]
        assert fvm["scheme"] == "adaptive, 0.1 K" and fixed["fvm"][run]["scheme"] == "euler"
        assert fvm["stepping"]["steps"] * 10 <= fixed["fvm"][run]["stepping"]["steps"] == 5000
        assert fvm["coupling"]["queries"] >= 1 and fvm["solver"]["factorizations"] >= 1
        for key in ("A", "B", "mean"):
            assert result["errors_percent"][run][key] <= \
                fixed["errors_percent"][run][key] + 0.2


def test_the_dem_heat_tolerance_says_what_it_did(small_run):
    """``--heat-tolerance 0.01``: the DEM heat's controller at 0.01 K a step reports its
    steps (fewer than at the default 3e-4 K), and its answer at the output times is within
    0.05 K of the default's."""
    result, _, packing = small_run
    out = _run("validate", "--packing", str(packing), "--heat-tolerance", "0.01", "--json")
    assert out.returncode == 0, out.stderr[-3000:]
    adaptive = json.loads(out.stdout)
    assert adaptive["dem"]["scheme"] == "BDF4, error-controlled, 0.01 K"
    assert 0 < adaptive["dem"]["stepping"]["steps"] < result["dem"]["stepping"]["steps"]
    for t, value in result["dem"]["mean_temperature_k"].items():
        assert adaptive["dem"]["mean_temperature_k"][t] == pytest.approx(value, abs=0.05)


@pytest.mark.parametrize("args, expect", [
    (("--tolerance", "0"), "--tolerance"),
    (("--dt", "3"), "--dt"),
    (("--dt", "1", "--tolerance", "0.1"), "not allowed with"),
    (("--heat-tolerance", "-1"), "--heat-tolerance"),
    (("--particles", "100"), "need --regenerate"),
    (("--regenerate", "--particles", "5"), "--particles"),
    (("--regenerate", "--wall-speed", "-1"), "--wall-speed"),
    (("--packing", "/nonexistent/p.h5"), "no packing file"),
    (("--suite", "--packing", "/nonexistent/p.h5"), "not with --packing"),
])
def test_bad_input_is_a_clear_error(args, expect, tmp_path):
    out = _run("validate", *args, "--json", timeout=120)
    assert out.returncode == 2, out.stderr
    assert expect in out.stderr and "Traceback" not in out.stderr
    assert out.stdout == ""
