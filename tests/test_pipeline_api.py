"""The Python surface (``grainheat.clients.pipeline``): every public name exists and every
function says what it takes and gives back; it runs without the serve extra's imports."""
import inspect
import subprocess
import sys

from grainheat.clients import pipeline


def test_every_public_name_exists_and_every_function_is_documented():
    for name in pipeline.__all__:
        obj = getattr(pipeline, name)
        assert inspect.getdoc(obj), name
        if inspect.isfunction(obj):
            assert len(inspect.getdoc(obj)) > 150, f"{name}: a docstring of one line"


def test_importing_it_loads_no_web_stack():
    code = ("import sys; from grainheat.clients import pipeline; "
            "print(sorted(m for m in ('httpx', 'fastapi', 'uvicorn', 'onnxruntime', 'torch') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_a_scene_from_a_dict_runs(tmp_path):
    scene = pipeline.scene({"domain": {"lx": 0.1, "ly": 0.05}, "grid": {"nx": 4, "ny": 2},
                            "conductivity": {"provider": "field", "kxx": 20.0, "kyy": 20.0},
                            "microstructure": {"kind": "uniform", "porosity": 0.13},
                            "boundary": {"bottom": {"kind": "temperature", "value": 100.0}},
                            "time": {"dt": 1.0, "end": 10.0}, "output": {"times": [10.0]},
                            "probes": [{"name": "A", "x": 0.05, "y": 0.04}]})
    result = pipeline.run_scene(scene, out=tmp_path)
    assert 0 < result["probes_k"]["A"]["10"] < 100
    assert result["conductivity_w_per_m_k"]["start"]["kxx"]["mean"] == 20.0
    assert (tmp_path / "temperature.pvd").exists()
