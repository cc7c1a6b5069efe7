"""Love–Weber stress of contact forces against a lattice whose answer is known, and the
tensor's rotation with the packing."""
import numpy as np
import pytest

from grainheat.services.dem.contact_laws import pair_stiffness
from grainheat.services.rve.stress import contact_forces, love_weber_stress, stress_anisotropy

E = 600e6  # Pa, the reference material's Young's modulus
R = 0.005  # m


def _lattice(columns: int, rows: int, overlap_x: float, overlap_y: float):
    """Equal disks on a rectangular lattice whose horizontal (vertical) neighbours overlap by
    overlap_x (overlap_y); the diagonal neighbours do not touch. Returns (x, pairs of
    horizontal neighbours, pairs of vertical neighbours, cell spacings)."""
    ax, ay = 2 * R - overlap_x, 2 * R - overlap_y
    jj, ii = np.meshgrid(np.arange(rows), np.arange(columns), indexing="ij")
    x = np.column_stack([ii.ravel() * ax, jj.ravel() * ay])
    index = (jj * columns + ii)
    horizontal = np.column_stack([index[:, :-1].ravel(), index[:, 1:].ravel()])
    vertical = np.column_stack([index[:-1, :].ravel(), index[1:, :].ravel()])
    return x, horizontal, vertical, (ax, ay)


def test_a_lattice_under_known_overlaps_has_the_stress_of_its_forces():
    """Σ f l / V by hand: a horizontal contact carries f_x = s_n δ_x over the branch a_x,
    and there are (C − 1) R of them in the area C a_x · R a_y, so
    σxx = s_n δ_x (C − 1) / (C a_y); likewise σyy; a tangential spring f_t on the horizontal
    contacts adds σxy = −f_t (C − 1) / (2 C a_y); no xy otherwise."""
    columns, rows, dx, dy = 6, 4, 2e-4, 5e-4
    x, horizontal, vertical, (ax, ay) = _lattice(columns, rows, dx, dy)
    pairs = np.vstack([horizontal, vertical])
    radius = np.full(len(x), R)
    fn = contact_forces(x, radius, pairs, E)
    sn = pair_stiffness(E, R, R)
    assert fn[: len(horizontal)] == pytest.approx(sn * dx, rel=1e-9)
    assert fn[len(horizontal):] == pytest.approx(sn * dy, rel=1e-9)
    volume = columns * ax * rows * ay
    ft = np.r_[np.full(len(horizontal), 3.0), np.zeros(len(vertical))]
    sigma = love_weber_stress(x, pairs, fn, ft, volume)
    assert sigma[0, 0] == pytest.approx(sn * dx * (columns - 1) / (columns * ay), rel=1e-9)
    assert sigma[1, 1] == pytest.approx(sn * dy * (rows - 1) / (rows * ax), rel=1e-9)
    assert sigma[0, 1] == pytest.approx(-3.0 * (columns - 1) / (2 * columns * ay), rel=1e-9)
    assert sigma[0, 1] == sigma[1, 0]
    s = stress_anisotropy(love_weber_stress(x, pairs, fn, None, volume))
    assert s < 0  # the vertical contacts overlap more: they carry the load
    iso, h, v, _ = _lattice(columns, columns, dx, dx)
    both = np.vstack([h, v])
    f_iso = contact_forces(iso, np.full(len(iso), R), both, E)
    assert stress_anisotropy(love_weber_stress(iso, both, f_iso, None, 1.0)) == pytest.approx(
        0.0, abs=1e-12)


@pytest.mark.parametrize("angle", [0.3, np.pi / 2, 2.0])
def test_rotating_the_packing_rotates_the_stress(angle):
    """σ of the rotated packing is R σ Rᵀ (normal and tangential forces are frame-free)."""
    rng = np.random.default_rng(4)
    x, horizontal, vertical, (ax, ay) = _lattice(5, 5, 3e-4, 1e-4)
    x = x + rng.normal(0, 2e-5, x.shape)
    pairs = np.vstack([horizontal, vertical])
    radius = np.full(len(x), R)
    ft = rng.normal(0, 2.0, len(pairs))
    sigma = love_weber_stress(x, pairs, contact_forces(x, radius, pairs, E), ft, 1e-3)
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    xr = x @ rot.T
    turned = love_weber_stress(xr, pairs, contact_forces(xr, radius, pairs, E), ft, 1e-3)
    assert turned == pytest.approx(rot @ sigma @ rot.T, rel=1e-9, abs=1e-9 * np.abs(sigma).max())


def test_stress_refuses_an_empty_region():
    with pytest.raises(ValueError, match="area"):
        love_weber_stress(np.zeros((2, 2)), np.zeros((0, 2), np.int64), np.zeros(0), None, 0.0)
