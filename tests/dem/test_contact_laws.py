"""Scalar laws against closed forms (Eq. 5–8, 11)."""
import math

import pytest

from grainheat.services.dem import contact_laws as cl


def test_chord_of_equal_circles():
    # equal circles r at distance d: half chord sqrt(r² − (d/2)²)
    r, d = 0.005, 0.009
    assert cl.overlap_chord(r, r, d) == pytest.approx(2 * math.sqrt(r * r - d * d / 4), rel=1e-13)


def test_chord_of_unequal_circles_matches_geometry():
    r1, r2, d = 0.003, 0.007, 0.0095
    x = (d * d + r1 * r1 - r2 * r2) / (2 * d)  # distance from centre 1 to the chord
    assert cl.overlap_chord(r1, r2, d) == pytest.approx(2 * math.sqrt(r1 * r1 - x * x), rel=1e-12)


def test_chord_limits():
    assert cl.overlap_chord(0.005, 0.005, 0.0101) == 0.0
    assert cl.overlap_chord(0.003, 0.007, 0.001) == 0.006  # contained: smaller diameter
    assert cl.wall_chord(0.005, 0.004) == pytest.approx(0.006)
    assert cl.wall_chord(0.005, 0.006) == 0.0


def test_stiffness_and_forces():
    assert cl.pair_stiffness(600e6, 0.005, 0.005) == pytest.approx(600e6 * 0.005)
    assert cl.wall_stiffness(600e6, 0.005, 2.0) == pytest.approx(2 * 600e6 * 0.005)
    assert cl.normal_force(1e6, -1e-4) == 0.0
    assert cl.normal_force(1e6, 1e-4) == pytest.approx(100.0)


def test_tangential_spring_and_cap():
    # elastic below the cap: f_t = −s_t Δu
    assert cl.tangential_force(0.0, 1e6, 1e-6, 10.0, 0.5) == pytest.approx(-1.0)
    # capped at μ f_n, with the sign of the trial force
    assert cl.tangential_force(0.0, 1e6, 1e-4, 10.0, 0.5) == pytest.approx(-5.0)
    assert cl.tangential_force(0.0, 1e6, -1e-4, 10.0, 0.5) == pytest.approx(5.0)


def test_pipe_conductance():
    assert cl.pipe_conductance(100.0, 0.002, 0.01) == pytest.approx(20.0)
