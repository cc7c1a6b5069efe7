"""Rose histograms, figures and a small representativeness study on real processes."""
import json

import numpy as np
import pytest

from grainheat.clients.studies.representativeness import representativeness
from grainheat.services.rve.figures import rose_histogram
from grainheat.services.rve.protocol import ProtocolSettings


def test_rose_histogram_folds_opposite_normals():
    angles = np.array([0.05, np.pi + 0.05, np.pi / 2 + 0.01, -np.pi / 2 + 0.01])
    normals = np.column_stack([np.cos(angles), np.sin(angles)])
    edges, counts = rose_histogram(normals, bins=4)
    assert edges[0] == 0 and edges[-1] == pytest.approx(np.pi)
    assert counts.tolist() == [2, 0, 2, 0]


def test_small_study_writes_table_json_and_figures(tmp_path):
    result = representativeness([30, 40], seeds=2, porosity=0.15, out=tmp_path, workers=2,
                                settings=ProtocolSettings(wall_speed=0.02))
    assert not result["failures"]
    assert [row["particles"] for row in result["table"]] == [30, 40]
    for row in result["table"]:
        assert row["seeds"] == 2 and row["mean_k"] > 0 and row["std_k"] >= 0
    stored = json.loads((tmp_path / "representativeness.json").read_text())
    assert len(stored["runs"]) == 4
    assert (tmp_path / "representativeness_k.png").stat().st_size > 1000
    assert "| 30 | 2 |" in (tmp_path / "representativeness.md").read_text()
