"""Sub-region homogenization (services/rve/subregions.py) against lattices with exact answers,
the RVE homogenization, additivity and a 90° rotation."""
import math

import numpy as np
import pytest

from grainheat.services.rve.homogenize import contact_pairs, homogenize
from grainheat.services.rve.subregions import contact_points, homogenize_subregions

R = 0.005


def _lattice(mx, my, sx, sy):
    """mx × my disks of radius R at spacings sx, sy (overlapping when s < 2R), the lower-left
    centre at (sx/2, sy/2) so that the box [0, mx sx] × [0, my sy] is made of whole cells."""
    i, j = np.meshgrid(np.arange(mx), np.arange(my), indexing="xy")
    x = np.column_stack([(i.ravel() + 0.5) * sx, (j.ravel() + 0.5) * sy])
    r = np.full(len(x), R)
    pairs = np.column_stack(np.triu_indices(len(x), 1))
    near = np.hypot(*(x[pairs[:, 1]] - x[pairs[:, 0]]).T) < 2.5 * max(sx, sy)
    return x, r, contact_pairs(x, r, pairs[near])


def _chord(s):
    return 2 * math.sqrt(R * R - (s / 2) ** 2)


def test_rectangular_lattice_has_the_exact_lattice_values():
    """Spacings sx, sy < 2R: per lattice cell (sx sy) one x-contact (chord cx, length sx) and
    one y-contact (cy, sy), so K̃xx = cx/sy, K̃yy = cy/sx, F = I/2, and the solid area per cell
    is πR² (overlaps counted twice, the nominal porosity). Squares of 4 × 4 and 5 × 2 cells
    (whole cells) away from the lattice edge give exactly these values."""
    sx, sy = 0.0094, 0.0098
    mx, my = 24, 12
    x, r, pairs = _lattice(mx, my, sx, sy)
    # an interior block of 16 × 4 cells split in 4 × 2 sub-regions of 4 × 2 cells
    # (shifted by a quarter cell so that no contact point lies on an edge)
    box = (4.25 * sx, 20.25 * sx, 4.25 * sy, 8.25 * sy)
    m = homogenize_subregions(x, r, pairs, box, 2, 4)
    cx, cy = _chord(sx), _chord(sy)
    assert m.conductivity[..., 0] == pytest.approx(np.full((2, 4), cx / sy), rel=1e-12)
    assert m.conductivity[..., 1] == pytest.approx(np.full((2, 4), cy / sx), rel=1e-12)
    assert np.abs(m.conductivity[..., 2]).max() < 1e-15
    assert m.fabric[..., :2] == pytest.approx(np.full((2, 4, 2), 0.5), abs=1e-15)
    assert m.porosity == pytest.approx(np.full((2, 4), 1 - math.pi * R * R / (sx * sy)),
                                       rel=1e-12)
    assert m.contacts.tolist() == [[2 * 4 * 2] * 4] * 2


def test_square_lattice_subregion_equals_its_rve_homogenization():
    """The same Eq. 17 weights a_p l_p n⊗n per contact: the RVE's K̃ × hull area / considered
    contacts equals the sub-region's K̃ × area / contacts, and the RVE's K̃ tends to the
    sub-region's as the lattice grows (its hull is the centres' square less 4 corner triangles
    and loses the outer ring, a known O(1/m) edge effect: (m−1)(m−2) / ((m−1)² − 2))."""
    s = 0.0095
    sub_value = _chord(s) / s
    for m_side in (8, 16, 32):
        x, r, pairs = _lattice(m_side, m_side, s, s)
        lo = x.min(axis=0) - s / 2 - 1e-4
        hi = x.max(axis=0) + s / 2 + 1e-4
        walls = np.array([lo[0] + 0.5 * s, hi[0] - 0.5 * s, lo[1] + 0.5 * s, hi[1] - 0.5 * s])
        rve = homogenize(x, r, walls, pairs)
        sub = homogenize_subregions(x, r, pairs, (2.25 * s, (m_side - 1.75) * s, 2.25 * s,
                                                  (m_side - 1.75) * s), 1, 1)
        assert sub.conductivity[0, 0, 0] == pytest.approx(sub_value, rel=1e-12)
        per_contact_rve = rve.conductivity[0, 0] * rve.hull_area / (rve.counts["considered"] / 2)
        per_contact_sub = sub.conductivity[0, 0, 0] * (m_side - 4) ** 2 * s * s / (
            sub.contacts[0, 0] / 2)
        assert per_contact_rve == pytest.approx(per_contact_sub, rel=1e-12)
        edge = (m_side - 1) * (m_side - 2) / ((m_side - 1) ** 2 - 2)
        assert rve.conductivity[0, 0] == pytest.approx(edge * sub_value, rel=1e-12)
        assert rve.fabric == pytest.approx(sub.fabric[0, 0, [0, 2, 2, 1]].reshape(2, 2),
                                           abs=1e-15)


def _random_packing(rng, n=400, side=0.2):
    x = rng.uniform(0, side, (n, 2))
    r = rng.uniform(0.004, 0.008, n)
    pairs = contact_pairs(x, r, np.column_stack(np.triu_indices(n, 1)))
    return x, r, pairs


def test_subregions_add_up_to_the_whole_box(rng):
    """Each contact counts in one sub-region: Σ K̃·|S| over a 3 × 4 split equals the 1 × 1
    value × box area, and the solid areas add up likewise."""
    x, r, pairs = _random_packing(rng)
    box = (0.0, 0.2, 0.0, 0.2)
    whole = homogenize_subregions(x, r, pairs, box, 1, 1)
    split = homogenize_subregions(x, r, pairs, box, 3, 4)
    area_split, area_whole = (0.2 * 0.2) / 12, 0.2 * 0.2
    assert (split.conductivity * area_split).sum(axis=(0, 1)) == pytest.approx(
        whole.conductivity[0, 0] * area_whole, rel=1e-12)
    assert ((1 - split.porosity) * area_split).sum() == pytest.approx(
        (1 - whole.porosity[0, 0]) * area_whole, rel=1e-12)
    point = contact_points(x, r, pairs)
    assert split.contacts.sum() == np.count_nonzero(np.all((point >= 0) & (point < 0.2), axis=1))


def test_subregion_stresses_add_up_and_rotate(rng):
    """Σ σ·|S| over a 3 × 4 split equals the whole box's σ × its area (each contact counts
    once); a 90° rotation swaps σxx and σyy and turns σxy's sign; without E, no stress."""
    x, r, pairs = _random_packing(rng)
    box = (0.0, 0.2, 0.0, 0.2)
    ft = rng.normal(0.0, 1.0, len(pairs))
    whole = homogenize_subregions(x, r, pairs, box, 1, 1, young_modulus=600e6, tangential=ft)
    split = homogenize_subregions(x, r, pairs, box, 3, 4, young_modulus=600e6, tangential=ft)
    assert whole.stress is not None and split.stress is not None
    assert (split.stress * (0.04 / 12)).sum(axis=(0, 1)) == pytest.approx(
        whole.stress[0, 0] * 0.04, rel=1e-12)
    assert np.all(whole.stress[0, 0, :2] > 0)  # overlapping disks push: compression
    xr = np.column_stack([0.2 - x[:, 1], x[:, 0]])
    turned = homogenize_subregions(xr, r, pairs, box, 1, 1, young_modulus=600e6, tangential=ft)
    assert turned.stress is not None
    assert turned.stress[0, 0] == pytest.approx(whole.stress[0, 0][[1, 0, 2]] * [1, 1, -1],
                                                rel=1e-9)
    assert homogenize_subregions(x, r, pairs, box, 1, 1).stress is None


def test_rotating_the_packing_by_90_degrees_rotates_the_maps(rng):
    """(x, y) → (L − y, x) turns columns into rows: K̃xx ↔ K̃yy, K̃xy and f change sign."""
    x, r, pairs = _random_packing(rng)
    box = (0.0, 0.2, 0.0, 0.2)
    m = homogenize_subregions(x, r, pairs, box, 2, 2)
    xr = np.column_stack([0.2 - x[:, 1], x[:, 0]])
    mr = homogenize_subregions(xr, r, pairs, box, 2, 2)
    # sub-region (row, col) goes to (col, 1 − row)
    rot = lambda a: np.rot90(a, k=-1, axes=(0, 1))  # noqa: E731
    assert rot(m.porosity) == pytest.approx(mr.porosity, rel=1e-12)
    assert rot(m.conductivity[..., 0]) == pytest.approx(mr.conductivity[..., 1], rel=1e-12)
    assert rot(m.conductivity[..., 2]) == pytest.approx(-mr.conductivity[..., 2], rel=1e-12)
    assert rot(m.scalar_fabric) == pytest.approx(-mr.scalar_fabric, rel=1e-12, abs=1e-15)


def test_rectangles_are_half_open():
    """A contact whose point lies exactly on an edge belongs to the rectangle above (or to the
    right of) it, and to none when that edge is the box's top (or right) side."""
    r = np.array([0.5, 0.5])
    x = np.array([[0.5, 0.5], [0.5, 1.25]])  # equal disks: the contact point is at y = 0.875
    pairs = np.array([[0, 1]])
    below = homogenize_subregions(x, r, pairs, (0.0, 1.0, 0.0, 0.875), 1, 1)
    above = homogenize_subregions(x, r, pairs, (0.0, 1.0, 0.875, 2.0), 1, 1)
    split = homogenize_subregions(x, r, pairs, (0.0, 1.0, 0.0, 1.75), 2, 1)
    assert below.contacts.tolist() == [[0]] and above.contacts.tolist() == [[1]]
    assert split.contacts.tolist() == [[0], [1]]
    xs = x[:, ::-1]  # the same across a vertical edge at x = 0.875
    right = homogenize_subregions(xs, r, pairs, (0.0, 0.875, 0.0, 1.0), 1, 1)
    assert right.contacts.tolist() == [[0]]


def test_contact_point_is_the_centre_of_the_chord():
    x = np.array([[0.0, 0.0], [0.012, 0.0]])
    r = np.array([0.008, 0.006])
    p = contact_points(x, r, np.array([[0, 1]]))[0]
    # chord endpoints: |P − x0| = r0 and |P − x1| = r1 with P = (a, ±h)
    a = p[0]
    h = math.sqrt(r[0] ** 2 - a * a)
    assert math.hypot(a - 0.012, h) == pytest.approx(r[1], rel=1e-12)
    assert p[1] == 0.0
