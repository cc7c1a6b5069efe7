"""Sub-region rules on the edges (issue 27): the squares are half-open, [x_lo, x_hi) ×
[y_lo, y_hi), in both directions, and the box too. A 2 × 2 lattice of unit-spaced disks in a
2 × 2 box cut into 2 × 2 squares puts its four contact points exactly on the interior edges,
(1, 0.5), (1, 1.5), (0.5, 1) and (1.5, 1); two more disks outside put contacts exactly on the
box's bottom edge (counted) and its top edge (not). The counts by hand."""
import numpy as np
import pytest

from grainheat.services.rve.subregions import homogenize_subregions

R = 0.505  # overlapping unit-spaced neighbours


def _lattice():
    x = np.array([[0.5, 0.5], [1.5, 0.5], [0.5, 1.5], [1.5, 1.5],
                  [1.5, -0.5],  # below the box: its contact with disk 1 at (1.5, 0)
                  [0.5, 2.5]])  # above: its contact with disk 2 at (0.5, 2)
    pairs = np.array([[0, 1], [2, 3], [0, 2], [1, 3], [4, 1], [2, 5]])
    return x, np.full(len(x), R), pairs


def test_contacts_on_interior_and_box_edges_go_to_the_square_above_and_right():
    x, radius, pairs = _lattice()
    maps = homogenize_subregions(x, radius, pairs, (0.0, 2.0, 0.0, 2.0), 2, 2)
    # row 0 bottom: (0, 0) none; (0, 1) the bottom horizontal (1, 0.5) and the bottom edge
    # (1.5, 0); row 1: (1, 0) the left vertical (0.5, 1); (1, 1) the top horizontal (1, 1.5)
    # and the right vertical (1.5, 1); the top-edge contact (0.5, 2) is outside
    assert maps.contacts.tolist() == [[0, 2], [1, 2]]
    f = maps.fabric
    assert np.isnan(f[0, 0]).all()
    assert f[0, 1] == pytest.approx([0.5, 0.5, 0.0])  # one horizontal, one vertical
    assert f[1, 0] == pytest.approx([0.0, 1.0, 0.0])
    assert f[1, 1] == pytest.approx([0.5, 0.5, 0.0])


def test_the_same_lattice_turned_by_90_degrees_counts_the_same_way():
    """x ↔ y: the rule is the same in both directions (the map is transposed)."""
    x, radius, pairs = _lattice()
    maps = homogenize_subregions(x[:, ::-1].copy(), radius, pairs, (0.0, 2.0, 0.0, 2.0), 2, 2)
    assert maps.contacts.tolist() == [[0, 1], [2, 2]]


def test_disk_centres_on_edges_follow_the_same_half_open_rule():
    """Tiny isolated disks centred on the interior corner (1, 1), on x = 1 at y = 0.5, on the
    left edge x = 0 and on the right edge x = 2 (outside): disks per square by hand."""
    x = np.array([[1.0, 1.0], [1.0, 0.5], [0.0, 0.5], [2.0, 0.5], [0.5, 2.0], [0.5, 0.0]])
    maps = homogenize_subregions(x, np.full(len(x), 0.01), np.zeros((0, 2), int),
                                 (0.0, 2.0, 0.0, 2.0), 2, 2)
    assert maps.disks.tolist() == [[2, 1], [0, 1]]
