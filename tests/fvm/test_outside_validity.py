"""An answer outside what the surrogate's data supports is loud (issue 25, case 10): a scene
whose cells lie outside the validity region (η = 0.45, where the training data end near
0.18) ran with exit 0 and `warnings: []`, every cell given the K of a ~17 % bed. Now the
run's JSON `warnings` and stderr say how many cells, where and how far from the region (the
distance in the (η, f) plane to the card's hull, computed in-process); the human output
prints it; and `[conductivity] outside = "reject"` refuses the scene (exit 2, naming the
field and the cells). The shipped surrogate, in-process, through the dispatcher's main."""
import json
import logging
import subprocess
import sys
from pathlib import Path

import pytest

from grainheat.clients.cli import main
from grainheat.services.contracts.card import ValidityRegion, load_card
from grainheat.services.inference.registry import default_model_path

BASE = (Path(__file__).resolve().parents[2] / "clients" / "scenes" /
        "baseline_isotropic.toml").read_text()
ONNX = 'provider = "onnx"'
pytestmark = pytest.mark.skipif(not default_model_path().exists(),
                                reason="no shipped surrogate")


def _scene(tmp_path, porosity: str, kind: str = "uniform", provider: str = ONNX) -> Path:
    text = BASE.replace("porosity = 0.13", f"porosity = {porosity}", 1)
    text = text.replace('kind = "uniform"', f'kind = "{kind}"', 1)
    text = text.replace('provider = "field"\nkxx = 26.0\nkyy = 26.0\nkxy = 0.0', provider, 1)
    assert provider in text and f"porosity = {porosity}" in text
    text = text.replace("end = 5000.0", "end = 50.0").replace(
        "times = [500.0, 1000.0, 2000.0, 5000.0]", "times = [50.0]")
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def _run(capsys, path, *flags):
    code = main(["fvm", "run", str(path), *flags])
    out, err = capsys.readouterr()
    assert "internal error" not in err and "Traceback" not in err, err
    return code, out, err


def _region() -> ValidityRegion:
    return ValidityRegion.from_card(load_card(default_model_path()))


def test_a_bed_outside_the_region_warns_how_many_where_and_how_far(tmp_path, capsys, caplog):
    with caplog.at_level(logging.WARNING):
        code, out, _ = _run(capsys, _scene(tmp_path, "0.45"), "--json")
    assert code == 0
    result = json.loads(out)
    (warning,) = result["warnings"]
    assert "1280 of 1280 cells lie outside the surrogate's validity region" in warning
    assert warning in caplog.messages  # logged: on stderr (the next test runs it there)
    report = result["coupling"]["outside_validity"]
    nearest = _region().project([[0.45, 0.0]])[0]
    assert report["cells"] == 1280 == result["coupling"]["cells_outside_validity"]
    assert report["policy"] == "clamp" and report["farthest"]["porosity"] == 0.45
    assert report["max_distance"] == pytest.approx(0.45 - nearest[0], abs=1e-9)
    assert report["farthest"]["nearest"]["porosity"] == pytest.approx(nearest[0])
    assert f"is {report['max_distance']:.3g} from the region" in warning
    assert 0 < report["x_m"][0] < report["x_m"][1] < 2.5384  # the whole box
    assert "outside = 'reject' refuses" in warning


def test_only_the_cells_outside_are_counted_and_located(tmp_path, capsys):
    """Two sub-regions side by side, the right one outside: 640 cells, all in the right
    half of the box."""
    code, out, _ = _run(capsys, _scene(tmp_path, "[[0.13, 0.45]]", kind="subregions"),
                        "--json")
    report = json.loads(out)["coupling"]["outside_validity"]
    assert code == 0 and report["cells"] == 640 and report["of_cells"] == 1280
    assert 2.5384 / 2 < report["x_m"][0] < report["x_m"][1] < 2.5384
    assert report["cell_indices"][0] == 40  # row 0, the first cell of the right half


def test_the_human_output_prints_the_warning_first_and_stderr_has_it(tmp_path):
    run = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", "fvm", "run",
                          str(_scene(tmp_path, "0.45"))], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].startswith("warning: ")
    assert "outside the surrogate's validity region" in lines[0]
    assert "WARNING" in run.stderr and "1280 of 1280 cells lie outside" in run.stderr


def test_reject_refuses_the_scene_naming_the_field_and_the_cells(tmp_path, capsys):
    path = _scene(tmp_path, "0.45", provider=ONNX + '\noutside = "reject"')
    code, out, err = _run(capsys, path, "--json")
    assert code == 2 and out == ""
    assert "conductivity.outside = 'reject'" in err and "1280 of 1280 cells" in err
    assert "cells [0, 1, 2" in err and "from the region" in err


def test_extrapolate_warns_too(tmp_path, capsys):
    path = _scene(tmp_path, "0.2", provider=ONNX + '\noutside = "extrapolate"')
    code, out, _ = _run(capsys, path, "--json")
    (warning,) = json.loads(out)["warnings"]
    assert code == 0 and "the network's extrapolation" in warning


def test_a_bed_inside_the_region_has_no_warning(tmp_path, capsys, caplog):
    with caplog.at_level(logging.WARNING):
        code, out, _ = _run(capsys, _scene(tmp_path, "0.13"), "--json")
    result = json.loads(out)
    assert code == 0 and result["warnings"] == [] and not caplog.messages
    assert result["coupling"]["outside_validity"]["cells"] == 0
