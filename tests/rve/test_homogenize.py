"""Homogenization against hand-countable packings (docs/method.md §3 step 5, Eq. 12, 17)."""
import math

import numpy as np
import pytest

from grainheat.services.rve.classify import considered, touches_wall
from grainheat.services.rve.homogenize import contact_pairs, homogenize
from grainheat.services.rve.hull import (
    HullError,
    clipped_disk_areas,
    convex_hull,
    lens_area,
    polygon_area,
    porosity_in_hull,
)

R = 0.005
FAR_WALLS = np.array([-10.0, 10.0, -10.0, 10.0])


def _all_pairs(n):
    i, j = np.triu_indices(n, 1)
    return np.column_stack([i, j])


def _square_lattice(m, spacing):
    g = np.stack(np.meshgrid(np.arange(m), np.arange(m), indexing="xy"), -1).reshape(-1, 2)
    x = g * spacing
    walls = np.array([-R + 1e-4, (m - 1) * spacing + R - 1e-4,
                      -R + 1e-4, (m - 1) * spacing + R - 1e-4])  # the outer ring touches
    return x, np.full(m * m, R), walls


def test_square_lattice_counts_fabric_and_conductivity():
    """m × m lattice, outer ring peripheral: 2(m−1)(m−2) considered contacts, half each way;
    the hull is the m × m square of centres minus its 4 corner triangles."""
    m, s = 6, 0.0095
    x, r, walls = _square_lattice(m, s)
    pairs = contact_pairs(x, r, _all_pairs(len(r)))
    h = homogenize(x, r, walls, pairs)
    assert h.counts == {"particles": 36, "internal": 16, "contacts": 2 * m * (m - 1),
                        "considered": 2 * (m - 1) * (m - 2)}
    assert h.hull_area == pytest.approx(((m - 1) ** 2 - 2) * s * s, rel=1e-12)
    assert h.fabric == pytest.approx(np.diag([0.5, 0.5]), abs=1e-15)
    chord = 2 * math.sqrt(R * R - (s / 2) ** 2)
    kxx = (m - 1) * (m - 2) * chord * s / h.hull_area
    assert h.conductivity == pytest.approx(np.diag([kxx, kxx]), rel=1e-12, abs=1e-15)


def _hexagonal_patch(rings, spacing):
    sites = [(q, p) for q in range(-rings, rings + 1) for p in range(-rings, rings + 1)
             if abs(q + p) <= rings]
    q, p = np.array(sites, float).T
    return np.column_stack([spacing * (q + p / 2), spacing * p * math.sqrt(3) / 2])


def test_hexagonal_patch_is_isotropic_with_known_counts():
    """A hexagon-shaped patch has as many contacts in each of its 3 directions: F = I/2."""
    rings, s = 4, 0.0096
    x = _hexagonal_patch(rings, s)
    r = np.full(len(x), R)
    pairs = contact_pairs(x, r, _all_pairs(len(r)))
    h = homogenize(x, r, FAR_WALLS, pairs)
    n_sites = 3 * rings * (rings + 1) + 1
    assert len(x) == n_sites
    assert len(pairs) == 3 * rings * (3 * rings + 1)  # 3 directions × rings(3 rings + 1)
    assert h.fabric == pytest.approx(np.eye(2) / 2, abs=1e-14)
    chord = 2 * math.sqrt(R * R - (s / 2) ** 2)
    hull_area = 3 * math.sqrt(3) / 2 * (rings * s) ** 2  # regular hexagon of side rings·s
    assert h.hull_area == pytest.approx(hull_area, rel=1e-12)
    k_iso = len(pairs) * chord * s / (2 * hull_area)  # Σ n⊗n = (n_c / 2) I
    assert h.conductivity == pytest.approx(np.eye(2) * k_iso, rel=1e-12, abs=1e-15)


def test_classification_hand_made():
    """Three disks in a row against x_lo: the first touches the wall."""
    x = np.array([[R - 1e-4, 0.0], [3 * R - 2e-4, 0.0], [5 * R - 3e-4, 0.0], [0.05, 0.05]])
    r = np.full(4, R)
    walls = np.array([0.0, 1.0, -1.0, 1.0])
    assert touches_wall(x, r, walls).tolist() == [True, False, False, False]
    pairs = np.array([[0, 1], [1, 2]])
    assert considered(pairs, np.array([False, True, True, True])).tolist() == [True, True]
    assert considered(pairs, np.array([False, False, True, True])).tolist() == [False, True]


def test_hull_area_of_known_point_sets(rng):
    square = np.array([[0, 0], [2, 0], [2, 1], [0, 1.0]])
    inside = rng.uniform([0, 0], [2, 1], (50, 2))
    hull = convex_hull(np.vstack([square, inside]))
    assert polygon_area(hull) == pytest.approx(2.0, rel=1e-14)
    tri = convex_hull(np.array([[0, 0], [1, 0], [0, 1], [0.2, 0.2]]))
    assert polygon_area(tri) == pytest.approx(0.5)
    with pytest.raises(HullError):
        convex_hull(np.array([[0, 0], [1, 1], [2, 2.0]]))


def test_clipped_disk_areas_known_cases():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    x = np.array([[0.5, 0.5], [0.5, 0.0], [0.0, 0.0], [2.0, 2.0]])
    r = np.full(4, 0.1)
    a = clipped_disk_areas(x, r, square)
    assert a == pytest.approx([math.pi * 0.01, math.pi * 0.005, math.pi * 0.0025, 0.0],
                              rel=1e-12, abs=1e-15)


def test_lens_area_limits():
    assert lens_area(1.0, 1.0, 2.0) == pytest.approx(0.0)
    assert lens_area(1.0, 2.0, 0.5) == pytest.approx(math.pi)
    # equal circles at distance r: 2 r² (π/3 − √3/4)
    assert lens_area(1.0, 1.0, 1.0) == pytest.approx(2 * (math.pi / 3 - math.sqrt(3) / 4))


def test_porosity_of_square_lattice_nominal_and_corrected():
    """Nominal porosity counts whole clipped disks; the corrected one removes the lenses."""
    m, s = 8, 0.0095
    x, r, walls = _square_lattice(m, s)
    pairs = contact_pairs(x, r, _all_pairs(len(r)))
    hull = convex_hull(x)
    nominal = porosity_in_hull(x, r, hull)
    # interior unit cells: a quarter of 4 disks each, i.e. one disk per s² cell
    assert nominal == pytest.approx(1 - math.pi * R * R / (s * s), rel=1e-12)
    corrected = porosity_in_hull(x, r, hull, pairs, overlap_corrected=True)
    assert corrected > nominal


def _random_packing(rng, n=60):
    x = rng.uniform(-0.03, 0.03, (n, 2))
    r = rng.uniform(0.004, 0.007, n)
    return x, r, contact_pairs(x, r, _all_pairs(n))


@pytest.mark.parametrize("theta", [math.pi / 2, 0.3, -1.1])
def test_rotating_the_packing_rotates_the_tensors(rng, theta):
    x, r, pairs = _random_packing(rng)
    h = homogenize(x, r, FAR_WALLS, pairs)
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    hr = homogenize(x @ rot.T, r, FAR_WALLS, pairs)
    assert hr.fabric == pytest.approx(rot @ h.fabric @ rot.T, abs=1e-13)
    assert hr.conductivity == pytest.approx(rot @ h.conductivity @ rot.T, abs=1e-13)
    assert hr.porosity == pytest.approx(h.porosity, abs=1e-12)
    if theta == math.pi / 2:  # swaps xx ↔ yy, flips the off-diagonal sign
        assert hr.conductivity[0, 0] == pytest.approx(h.conductivity[1, 1], rel=1e-12)
        assert hr.fabric[0, 1] == pytest.approx(-h.fabric[0, 1], abs=1e-14)
        assert hr.scalar_fabric == pytest.approx(-h.scalar_fabric, abs=1e-14)


def test_fabric_and_conductivity_equal_a_per_contact_trigonometric_twin(rng):
    """An independent loop over the contacts: angle θ = atan2 of the centre line, chord
    2 r₁ sin α with cos α = (d² + r₁² − r₂²)/(2 d r₁) (law of cosines), weight chord·d, and
    the hull area from scipy's ConvexHull.volume; F = mean of (cos²θ, sin²θ, sinθ cosθ) and
    K̃ = Σ weight (…)/area must equal homogenize() to round-off."""
    from scipy.spatial import ConvexHull

    for _ in range(5):
        x, r, pairs = _random_packing(rng)
        h = homogenize(x, r, FAR_WALLS, pairs)
        members = np.unique(pairs)
        area = ConvexHull(x[members]).volume
        f_sum, k_sum = np.zeros(3), np.zeros(3)
        for i, j in pairs:
            dx, dy = x[j] - x[i]
            d = math.hypot(dx, dy)
            theta = math.atan2(dy, dx)
            if d <= abs(r[i] - r[j]):
                chord = 2 * min(r[i], r[j])
            else:
                alpha = math.acos((d * d + r[i] ** 2 - r[j] ** 2) / (2 * d * r[i]))
                chord = 2 * r[i] * math.sin(alpha)
            trig = np.array([math.cos(theta) ** 2, math.sin(theta) ** 2,
                             math.sin(theta) * math.cos(theta)])
            f_sum += trig
            k_sum += chord * d * trig
        f_ref, k_ref = f_sum / len(pairs), k_sum / area
        assert [h.fabric[0, 0], h.fabric[1, 1], h.fabric[0, 1]] == pytest.approx(f_ref,
                                                                                 abs=1e-14)
        assert [h.conductivity[0, 0], h.conductivity[1, 1], h.conductivity[0, 1]] == \
            pytest.approx(k_ref, rel=1e-11, abs=1e-15)
