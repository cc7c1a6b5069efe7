"""The validity region is the convex hull of the training (η, f), not its bounding box."""
import numpy as np
import pytest

from grainheat.services.contracts.card import ValidityRegion

# a right triangle: its bounding box is the unit square, half of which lies outside it
TRIANGLE = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.2, 0.2], [0.1, 0.5]])


def test_points_in_the_box_but_outside_the_hull_are_outside():
    region = ValidityRegion.from_points(TRIANGLE)
    assert region.box_min.tolist() == [0.0, 0.0] and region.box_max.tolist() == [1.0, 1.0]
    inside = np.array([[0.1, 0.1], [0.49, 0.49], [0.0, 0.5], [0.5, 0.0]])
    outside_hull = np.array([[0.9, 0.9], [0.51, 0.51], [0.3, 0.8]])  # all in the box
    assert region.contains(inside).all()
    assert not region.contains(outside_hull).any()


def test_projection_lands_on_the_hypotenuse():
    """The nearest hull point of (a, b) beyond x + y = 1 is ((1 + a − b)/2, (1 − a + b)/2)."""
    region = ValidityRegion.from_points(TRIANGLE)
    p = np.array([[0.9, 0.9], [0.8, 0.5], [0.5, 0.5]])
    q = region.project(p)
    a, b = p[:2, 0], p[:2, 1]
    assert q[:2] == pytest.approx(np.column_stack([(1 + a - b) / 2, (1 - a + b) / 2]),
                                  abs=1e-15)
    assert q[2] == pytest.approx(p[2])  # on the edge already: unchanged
    assert region.contains(q).all()


def test_the_shipped_region_is_a_proper_subset_of_its_box():
    """On the shipped card, a grid over the box has points outside the hull (the box is not
    the region) and every training-like corner of the hull is inside."""
    from grainheat.services.inference.registry import default_model_path
    from grainheat.services.inference.surrogate import Surrogate

    region = Surrogate(default_model_path()).region
    eta = np.linspace(region.box_min[0], region.box_max[0], 41)
    f = np.linspace(region.box_min[1], region.box_max[1], 41)
    grid = np.column_stack([a.ravel() for a in np.meshgrid(eta, f)])
    share = region.contains(grid).mean()
    assert 0.5 < share < 0.97
    assert region.contains(region.hull).all()
