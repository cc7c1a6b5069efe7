"""The window rule of the training set (issue 21: the same estimator for an RVE and for a
packing's squares), against a lattice whose η, K̃ and stress are known by hand, and its
rotation: a lattice turned by 90° swaps xx and yy and flips f and s."""
import json

import h5py
import numpy as np
import pytest

from grainheat.db.export import window_measures
from grainheat.services.dem.contact_laws import pair_stiffness

E = 600e6  # Pa
R = 0.005  # m


def _write_lattice(path, columns, rows, overlap_x, overlap_y, turned=False):
    """An RVE arrays file (the store's layout) of equal disks on a rectangular lattice whose
    horizontal (vertical) neighbours overlap by overlap_x (overlap_y), walls placed so that
    the window (walls less 2 r_max) spans whole lattice cells, its edges a quarter cell off
    the contact points (none lies on an edge), and at least R inside the lattice: by its
    periodicity such a window holds exactly one disk area and one contact of each kind per
    cell. ``turned``: the same lattice rotated by 90° (x, y) → (−y, x)."""
    ax, ay = 2 * R - overlap_x, 2 * R - overlap_y
    jj, ii = np.meshgrid(np.arange(rows), np.arange(columns), indexing="ij")
    x = np.column_stack([ii.ravel() * ax, jj.ravel() * ay])
    index = jj * columns + ii
    pairs = np.vstack([np.column_stack([index[:, :-1].ravel(), index[:, 1:].ravel()]),
                       np.column_stack([index[:-1, :].ravel(), index[1:, :].ravel()])])
    margin = 2 * R  # the rule's margin: 2 r_max
    walls = np.array([1.25 * ax - margin, (columns - 1.75) * ax + margin,
                      1.25 * ay - margin, (rows - 1.75) * ay + margin])
    if turned:
        x = np.column_stack([-x[:, 1], x[:, 0]])
        walls = np.array([-walls[3], -walls[2], walls[0], walls[1]])
    spec = {"sizes": {"r_min": R, "r_max": R}}
    with h5py.File(path, "w") as f:
        g = f.create_group("rve")
        g.attrs["spec"] = json.dumps(spec)
        g["position"], g["radius"], g["walls"] = x, np.full(len(x), R), walls
        g["contacts/pairs"] = pairs
    return ax, ay


def _by_hand(ax, ay, overlap_x, overlap_y):
    """One disk, one horizontal and one vertical contact per cell ax·ay: η = 1 − πR²/(ax ay)
    (the nominal porosity: each cell holds one disk's area), K̃xx = w_x a_x/(a_x a_y) with the
    chord w = 2√(R² − (a/2)²) (Eq. 17), σxx = s_n δ_x a_x/(a_x a_y), F = ½ I; two contacts
    per disk, so the coordination z = 2 n_c / n_d = 4."""
    sn = pair_stiffness(E, R, R)
    wx, wy = 2 * np.sqrt(R**2 - (ax / 2) ** 2), 2 * np.sqrt(R**2 - (ay / 2) ** 2)
    sxx, syy = sn * overlap_x / ay, sn * overlap_y / ax
    return {"porosity": 1 - np.pi * R**2 / (ax * ay), "f": 0.0, "kxx": wx / ay,
            "kyy": wy / ax, "kxy": 0.0, "stress_anisotropy": (sxx - syy) / (sxx + syy),
            "log_mean_stress": np.log(0.5 * (sxx + syy)), "coordination": 4.0}


@pytest.mark.parametrize("overlaps", [(2e-4, 2e-4), (4e-4, 1e-4)])
def test_a_lattice_under_a_known_load_has_its_hand_computed_measures(tmp_path, overlaps):
    ax, ay = _write_lattice(tmp_path / "rve.h5", 12, 10, *overlaps)
    got = window_measures(tmp_path / "rve.h5", E)
    want = _by_hand(ax, ay, *overlaps)
    for name, value in want.items():
        # every term is a sum of identical exact terms: round-off only (1e-9 relative)
        assert got[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name


def test_turning_the_lattice_by_90_degrees_swaps_xx_and_yy(tmp_path):
    overlaps = (4e-4, 1e-4)
    _write_lattice(tmp_path / "a.h5", 12, 10, *overlaps)
    _write_lattice(tmp_path / "b.h5", 12, 10, *overlaps, turned=True)
    a, b = window_measures(tmp_path / "a.h5", E), window_measures(tmp_path / "b.h5", E)
    assert a["stress_anisotropy"] > 0.5  # the harder horizontal contacts: a real anisotropy
    assert b["kxx"] == pytest.approx(a["kyy"], rel=1e-9)
    assert b["kyy"] == pytest.approx(a["kxx"], rel=1e-9)
    assert b["f"] == pytest.approx(-a["f"], abs=1e-12)
    assert b["stress_anisotropy"] == pytest.approx(-a["stress_anisotropy"], rel=1e-9)
    for same in ("porosity", "log_mean_stress", "coordination"):
        assert b[same] == pytest.approx(a[same], rel=1e-9)
