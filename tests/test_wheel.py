"""The wheel: built from this checkout, installed into a fresh virtual environment with the
core dependencies only, it carries every shipped file and runs the core commands."""
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENE = """
[domain]
lx = 1.0
ly = 0.5
[grid]
nx = 8
ny = 4
[microstructure]
kind = "uniform"
porosity = 0.13
[conductivity]
provider = "field"
kxx = 26.0
kyy = 26.0
[boundary.bottom]
kind = "temperature"
value = 100.0
[time]
dt = 10.0
end = 1000.0
[output]
times = [1000.0]
[[probes]]
name = "A"
x = 0.5
y = 0.4
"""


def _run(cmd, cwd, timeout=600):
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{cmd}: {out.stderr[-3000:]}"
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    dist = tmp_path_factory.mktemp("dist")
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(dist),
          str(ROOT)], dist)
    (path,) = dist.glob("grainheat-*.whl")
    return path


def test_the_wheel_carries_every_shipped_file(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = [p.relative_to(ROOT / "db") for p in (ROOT / "db" / "data").rglob("*")
               if p.is_file() and p.suffix in {".sqlite", ".onnx", ".json", ".h5"}]
    missing = [str(p) for p in shipped if f"grainheat/db/{p.as_posix()}" not in names]
    assert len(shipped) > 217 and not missing, f"not in the wheel: {missing[:5]}"
    assert "grainheat/clients/scenes/baseline_isotropic.toml" in names
    assert not any(n.endswith((".sqlite-wal", ".sqlite-shm", ".partial")) for n in names)


def test_core_dependencies_and_extras(wheel):
    """Core = the numerical stack; the web stack, plotting, Dask and torch are extras."""
    meta = zipfile.ZipFile(wheel).read(
        next(n for n in zipfile.ZipFile(wheel).namelist() if n.endswith("METADATA"))).decode()
    requires = [line.split(":", 1)[1].strip() for line in meta.splitlines()
                if line.startswith("Requires-Dist:")]
    import re

    def name(requirement):
        return re.match(r"[A-Za-z0-9_.\-]+", requirement).group(0)

    core = {name(r) for r in requires if "extra ==" not in r}
    assert core == {"numpy", "scipy", "numba", "pydantic", "tqdm", "h5py", "pyamg",
                    "threadpoolctl", "qdldl"}
    extra_of = {}
    for r in requires:
        if "extra ==" in r:
            name = r.split(";")[0].split(">")[0].split("=")[0].split("[")[0].strip()
            extra_of.setdefault(r.split("extra ==")[1].strip().strip("'\""), set()).add(name)
    assert {"fastapi", "onnxruntime", "uvicorn", "httpx"} <= extra_of["serve"]
    assert "torch" in extra_of["train"] and "torch" not in extra_of["serve"]
    assert extra_of["plots"] == {"matplotlib", "meshio"}
    assert extra_of["cluster"] == {"distributed"}
    assert "Requires-Python: >=3.11" in meta


def test_a_fresh_install_without_extras_runs_the_core_commands(wheel, tmp_path):
    """In a new venv with only the core dependencies (and cwd away from this checkout, so
    nothing is imported from it): --help, a tiny `fvm run`, a 20-disk `rve`, and the shipped
    database exports with every one of its rows' HDF5 files present."""
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], tmp_path)
    _run([str(venv / "bin" / "pip"), "install", "--quiet", str(wheel)], tmp_path)
    grainheat = str(venv / "bin" / "grainheat")
    assert "validate" in _run([grainheat, "--help"], tmp_path).stdout
    (tmp_path / "tiny.toml").write_text(SCENE)
    fvm = json.loads(_run([grainheat, "fvm", "run", "tiny.toml", "--json"], tmp_path).stdout)
    assert 0 < fvm["probes_k"]["A"]["1000"] < 100
    rve = json.loads(_run([grainheat, "rve", "--particles", "20", "--porosity", "0.15",
                           "--json"], tmp_path).stdout)
    assert 0.15 <= rve["porosity_at_stop"] <= 0.151
    check = ("import grainheat.db.store as s, pathlib\n"
             "db = s.default_db_path()\n"
             "assert 'site-packages' in str(db), db\n"
             "with s.Store(db) as st:\n"
             "    rows = st.results()\n"
             "    print(len(rows), sum(st.arrays_path(r).is_file() for r in rows))\n")
    out = _run([str(venv / "bin" / "python"), "-c", check], tmp_path).stdout.split()
    assert out == ["217", "217"]  # the paper grid (136) and the turning paths (81)
    for module in ("fastapi", "matplotlib", "distributed", "torch"):
        probe = subprocess.run([str(venv / "bin" / "python"), "-c", f"import {module}"],
                               cwd=tmp_path, capture_output=True)
        assert probe.returncode != 0, f"{module} came with the core install"
