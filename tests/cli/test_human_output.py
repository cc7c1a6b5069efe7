"""What a person reads: ``fvm run`` and ``rve`` print short tables (the K the cells used,
probes, means, steps), long lists summarized; ``--json`` keeps every value."""
import json
import subprocess
import sys

import pytest

from grainheat.clients.fvm.cli import run_text, spread
from grainheat.services.rve.cli import rve_text

CLI = [sys.executable, "-m", "grainheat.clients.cli"]
SCENE = """
[domain]
lx = 1.0
ly = 0.5
[grid]
nx = 10
ny = 5
[microstructure]
kind = "subregions"
porosity = [[0.13, 0.13], [0.14, 0.14]]
[conductivity]
provider = "field"
kxx = [[20.0, 30.0], [25.0, 35.0]]
kyy = 26.0
kxy = 0.0
[boundary.bottom]
kind = "temperature"
value = 100.0
[time]
dt = 10.0
end = 200.0
[output]
times = [100.0, 200.0]
[[probes]]
name = "top_centre"
x = 0.5
y = 0.45
"""


def _run(*args):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "scene.toml"
    path.write_text(SCENE)
    return path


def test_fvm_run_prints_k_range_probes_means_and_steps(scene):
    out = _run("fvm", "run", str(scene))
    assert out.returncode == 0, out.stderr
    text = out.stdout
    lines = text.splitlines()
    assert lines[0].startswith("50 cells, 20 steps (euler, dt 10 s)")
    kxx = next(line for line in lines if line.split()[:1] == ["kxx"])
    low, mean, high = (float(v) for v in kxx.split()[1:])
    assert (low, high) == (20, 35) and 20 < mean < 35
    header = next(line for line in lines if line.startswith("T (K) at t (s)"))
    assert header.split()[-2:] == ["100", "200"]
    assert any(line.startswith("mean ") for line in lines)
    assert any(line.startswith("top_centre ") for line in lines)
    assert "cells_sent_per_update" not in text and "{" not in text
    assert len(lines) < 20


def test_fvm_run_json_keeps_every_value(scene):
    out = _run("fvm", "run", str(scene), "--json")
    result = json.loads(out.stdout)
    assert result["coupling"]["cells_sent_per_update"] == [50]
    k = result["conductivity_w_per_m_k"]
    assert list(k) == ["start"]  # K never changed
    assert (k["start"]["kxx"]["min"], k["start"]["kxx"]["max"]) == (20.0, 35.0)
    assert k["start"]["kyy"] == {"min": 26.0, "mean": 26.0, "max": 26.0}


def test_a_long_list_is_summarized():
    assert spread(list(range(1, 501))) == "500 values, min 1, mean 250.5, max 500"
    assert spread([1280]) == "1280"
    assert spread([]) == "none"


def test_fvm_text_of_an_evolving_scene_shows_k_at_start_and_end():
    ranges = {"kxx": {"min": 1.0, "mean": 2.0, "max": 3.0},
              "kyy": {"min": 1.0, "mean": 2.0, "max": 3.0},
              "kxy": {"min": 0.0, "mean": 0.0, "max": 0.0}}
    result = {"warnings": ["a warning"], "cells": 4, "steps": 3, "scheme": "bdf2", "dt_s": 1.0,
              "wall_time_s": 0.1,
              "conductivity_w_per_m_k": {"start": ranges, "end": ranges},
              "mean_temperature_k": {"1": 1.0}, "probes_k": {"A": {"1": 2.0}},
              "maximum_principle": {"checked": False},
              "coupling": {"provider": "http", "updates": 500, "queries": 500,
                           "cells_sent": 1000, "cells_sent_per_update": [2] * 500,
                           "cells_outside_validity": 0},
              "solver": {"factorizations": 1, "assemblies": 1, "time_per_step_s": 1e-4}}
    text = run_text(result)
    assert text.splitlines()[0] == "warning: a warning"
    assert "kxx (at the start)" in text and "kxx (at the end)" in text
    assert "per update: 500 values, min 2, mean 2, max 2" in text
    assert "[2, 2" not in text


def test_rve_prints_a_small_table():
    out = _run("rve", "--particles", "40", "--porosity", "0.15")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("RVE of 40 disks, seed 1")
    assert "K (W/(m·K))" in lines[1]
    xx = lines[2].split()
    assert xx[0] == "xx" and len(xx) == 4
    assert any(line.startswith("steps: approach") for line in lines)
    assert len(lines) <= 8


def test_rve_text_reports_k_as_k_times_k_tilde():
    summary = {"particles": 40, "seed": 3, "ratio": 0.5, "porosity": 0.15,
               "target_porosity": 0.15, "porosity_at_stop": 0.151, "f": 0.1,
               "fabric": {"xx": 0.55, "yy": 0.45, "xy": 0.0},
               "conductivity_dimensionless": {"xx": 0.2, "yy": 0.1, "xy": 0.0},
               "conductivity_w_per_m_k": {"xx": 20.0, "yy": 10.0, "xy": 0.0},
               "material_conductivity_w_per_m_k": 100.0,
               "counts": {"contacts": 50, "considered": 40, "internal": 20},
               "hull_area_m2": 0.003, "steps": {"approach": 1, "compression": 2, "relaxation": 3},
               "time_step_s": 1e-5, "converged": False,
               "equilibrium": {"kinetic_ratio": 1e-5, "unbalanced_ratio": 1e-3},
               "wall_time_s": {"total": 1.0, "compression": 0.5, "relaxation": 0.4,
                               "homogenization": 0.1}}
    text = rve_text(summary)
    assert [float(v) for v in text.splitlines()[2].split()[1:]] == [0.55, 0.2, 20.0]
    assert "NOT converged" in text
