"""A wall layer that replaces whole uniform cells (clients/fvm/grid.py::aligned_wall_layer,
GradeSpec's span and cells): beyond it the faces are the uniform grid's."""
import numpy as np
import pytest

from grainheat.clients.fvm.grid import Grid, aligned_wall_layer, wall_layer
from grainheat.clients.fvm.scene import GradeSpec, GridSpec

CELL = 0.5077 / 16  # m, the paper grid's cell


@pytest.mark.parametrize("first, ratio", [(0.008, 1.4), (0.002, 1.3), (0.004, 1.5),
                                          (0.0005, 1.2)])
def test_the_layer_fills_whole_cells_grows_by_at_most_the_ratio_and_meets_the_uniform_cell(
        first, ratio):
    k, m = aligned_wall_layer(CELL, first, ratio)
    widths = wall_layer(k * CELL, m, first, ratio)
    assert widths.sum() == pytest.approx(k * CELL, rel=1e-12) and m > k
    assert widths[0] == pytest.approx(first) and widths.max() <= CELL * (1 + 1e-12)
    steps = np.append(widths[1:], CELL) / widths
    assert np.all(steps >= 1 - 1e-12) and np.all(steps <= ratio * (1 + 1e-12))


def test_beyond_the_layer_the_faces_are_the_uniform_grids():
    k, m = aligned_wall_layer(CELL, 0.008, 1.4)
    assert (k, m) == (4, 7)
    spec = GridSpec(nx=80, ny=16 - k + m, grade=GradeSpec(side="bottom", first=0.008,
                                                          ratio=1.4, span=k * CELL, cells=m))
    graded, uniform = spec.build(2.5384, 0.5077), Grid.uniform(2.5384, 0.5077, 80, 16)
    np.testing.assert_allclose(graded.y_faces[m:], uniform.y_faces[k:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(graded.x_faces, uniform.x_faces, rtol=0, atol=1e-12)
    top = GridSpec(nx=4, ny=16 - k + m, grade=GradeSpec(side="top", first=0.008, ratio=1.4,
                                                        span=k * CELL, cells=m))
    np.testing.assert_allclose(np.diff(top.build(1.0, 0.5077).y_faces)[::-1],
                               np.diff(graded.y_faces), rtol=1e-12)


def test_span_and_cells_go_together_and_must_leave_part_of_the_axis():
    with pytest.raises(ValueError, match="together"):
        GradeSpec(side="bottom", first=0.008, span=0.1)
    spec = GridSpec(nx=4, ny=7, grade=GradeSpec(side="bottom", first=0.008, ratio=1.4,
                                                span=0.6, cells=7))
    with pytest.raises(ValueError, match="must leave part"):
        spec.build(1.0, 0.5)


def test_a_first_cell_as_wide_as_the_uniform_one_is_refused():
    with pytest.raises(ValueError, match="first < cell"):
        aligned_wall_layer(CELL, CELL, 1.4)
