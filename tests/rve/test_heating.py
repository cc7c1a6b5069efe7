"""The DEM heat solution of the validation scene (frozen network: energy balance, agreement
with the explicit pipe model, staged steps, the error-controlled BDF4 default)."""
import numpy as np
import pytest

from grainheat.clients.fvm.grid import Grid
from grainheat.clients.scenes.validation.sampling import CellSampler
from grainheat.clients.scenes.validation.scene import ValidationSettings
from grainheat.services.rve.heating import (
    HEAT_TOLERANCE,
    active_disks,
    cubic_at,
    explicit_check,
    explicit_series,
    heated_graph,
    record_matrix,
    solve_heat,
)
from grainheat.services.rve.packing import make_packing

from .test_packing import small_spec


@pytest.fixture(scope="module")
def packing():
    return make_packing(small_spec(300))


@pytest.fixture(scope="module")
def graph(packing):
    return heated_graph(packing, packing.spec.material, 100.0)


def _solve(packing, graph, steps, scheme="bdf2", snapshots=(20.0, 40.0), **controller):
    grid = Grid.uniform(packing.spec.width, packing.spec.height, 8, 4)
    area = np.pi * packing.radius**2
    sampler = CellSampler(packing.position, area, grid.x_faces, grid.y_faces)
    return solve_heat(graph, area, sampler.cell, np.array([5, 30]), steps, scheme, snapshots,
                      **controller)


@pytest.fixture(scope="module")
def fine(packing, graph):
    """BDF2 at a uniform 1/512 s: after its first 0.5 s (the singular start) within 2e-4 K of
    steps half as long (below), a fifth of the bound it judges."""
    return _solve(packing, graph, ((40.0, 1 / 512),))


def _after(heat, start=0.5):
    keep = heat.times >= start
    return heat.times[keep], np.column_stack([heat.mean, heat.cells])[keep]


@pytest.mark.parametrize("scheme", ["euler", "bdf2"])
def test_energy_balance_holds_to_round_off(packing, graph, scheme, tol):
    """Σ C ΔT equals the heat let in by the bottom wall, stage by stage (module docstring of
    heat.py); a relative residual at round-off (many steps of sums of ~300 terms)."""
    heat = _solve(packing, graph, ((1.0, 0.05), (10.0, 0.5), (40.0, 2.0)), scheme)
    assert heat.energy_residual < 1e3 * tol["roundoff"]
    stored = graph.heat_capacity @ heat.snapshots[40.0]
    assert heat.heat_in_j == pytest.approx(stored, rel=0.05 if scheme == "bdf2" else 1e-9)
    assert heat.times[-1] == 40.0 and np.all(np.diff(heat.times) > 0)


def test_staged_steps_converge_at_second_order(packing, graph):
    """BDF2 on staged steps (one implicit Euler step at each stage start, a local O(dt²)
    error, so second order overall): against steps 16 × finer, halving every step divides the
    error at 40 s by 4 (observed order in [1.8, 2.2])."""
    steps = ((1.0, 1 / 16), (10.0, 0.25), (40.0, 1.0))

    def scaled(factor):
        return tuple((until, dt * factor) for until, dt in steps)

    reference = _solve(packing, graph, scaled(1 / 16)).snapshots[40.0]
    e1, e2 = (np.abs(_solve(packing, graph, scaled(f)).snapshots[40.0] - reference).max()
              for f in (1.0, 0.5))
    assert 1.8 < np.log2(e1 / e2) < 2.2


def test_frozen_network_agrees_with_the_explicit_pipe_model(packing, graph):
    """The explicit kernel of the coupled DEM (forward Euler at half its stable step) against
    the frozen network with fine steps over 20 s: forward Euler is first order, its error
    ~ dt/2 · max|d²T/dt²|·t stays below 0.05 K here, out of a 100 K step."""
    heat = _solve(packing, graph, ((20.0, 0.01),), snapshots=(20.0,))
    check = explicit_check(packing, packing.spec.material, graph, heat.snapshots[20.0], 20.0)
    assert check["max_abs_difference_k"] < 0.05
    assert check["mean_temperature_k"] > 10.0  # the window is long enough to heat the box


def test_the_explicit_series_agrees_with_the_frozen_network_at_every_sample(packing, graph):
    """``explicit_series`` (the DEM stage of ``bench pareto``) at 5, 10, 20 s against the
    frozen network: forward Euler's first-order error, made at the singular start, decays as
    the field smooths (0.1 K on single disks at 5 s), so the differences shrink from sample to
    sample and end within the 0.05 K of the test above; its last sample is the one-window
    ``explicit_check``'s temperatures (splitting the run at the samples changes the steps
    only by rounding)."""
    times = [5.0, 10.0, 20.0]
    heat = _solve(packing, graph, ((20.0, 0.01),), snapshots=tuple(times))
    states, run = explicit_series(packing, packing.spec.material, graph, times)
    assert states.shape == (3, packing.n) and run["explicit_steps"] > 100
    gaps = [np.abs(state - heat.snapshots[t]).max() for t, state in zip(times, states)]
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 0.05
    assert np.all(states[1].mean() > states[0].mean())  # heating, not a copy
    one = explicit_check(packing, packing.spec.material, graph, states[-1], 20.0)
    assert one["max_abs_difference_k"] < 1e-3  # the same model; steps differ by rounding
    with pytest.raises(ValueError, match="increase"):
        explicit_series(packing, packing.spec.material, graph, [5.0, 2.0])


def test_a_disk_touching_only_the_heated_wall_is_active_and_a_rattler_is_not():
    """Disks 0–1 touch each other, disk 2 touches only the heated bottom wall, disk 3 nothing."""
    from grainheat.services.dem.thermal import contact_graph

    r = np.full(4, 0.005)
    x = np.array([[0.02, 0.03], [0.0295, 0.03], [0.05, 0.0049], [0.08, 0.03]])
    walls = np.array([0.0, 0.1, 0.0, 0.1])
    g = contact_graph(x, r, np.ones(4), walls, np.array([0, 0, 100.0, 0]),
                      np.array([False, False, True, False]), 100.0, 100.0,
                      np.column_stack(np.triu_indices(4, 1)))
    assert g.pairs.tolist() == [[0, 1]] and g.wall_links[:, 0].tolist() == [2]
    assert active_disks(g).tolist() == [True, True, True, False]


def test_disks_without_contact_are_left_out(graph):
    active = active_disks(graph)
    touched = np.zeros(graph.n, bool)
    touched[graph.pairs.ravel()] = True
    touched[graph.wall_links[:, 0]] = True
    assert np.array_equal(active, touched)


def test_validation_settings_refuse_heat_stages_that_miss_the_end(packing, graph):
    with pytest.raises(ValueError, match="whole steps"):
        _solve(packing, graph, ((1.0, 0.3), (40.0, 2.0)))
    assert ValidationSettings().heat_steps is None  # the controller, by default
    with pytest.raises(ValueError, match="heat stages end"):
        ValidationSettings(heat_steps=((1.0, 0.5),))


def test_the_controlled_bdf4_is_within_its_bound_of_fine_steps(packing, graph, fine):
    """The default (error-controlled BDF4, local error ≤ 3e-4 K per step): every disk at 20
    and 40 s, and the mean and the probe cells at every fine step after 0.5 s (through the
    cubic between its own steps) within 1e-3 K of fine steps, the bound the scene is held
    to; in far fewer steps; and hitting the snapshot times exactly. (One probe cell touches
    the heated wall: the hardest case.)"""
    heat = _solve(packing, graph, None)
    assert heat.scheme.startswith("BDF4") and not heat.fixed_steps
    for t in (20.0, 40.0):
        assert np.abs(heat.snapshots[t] - fine.snapshots[t]).max() < 1e-3
    times, series = _after(fine)
    assert np.abs(heat.series_at(times) - series).max() < 1e-3
    assert len(heat.times) - 1 < (len(fine.times) - 1) / 20
    counts = heat.counts
    assert counts["solves"] == counts["steps"] + counts["rejected_steps"]
    assert counts["over_tolerance"] == 0
    assert 20.0 in heat.times and heat.times[-1] == 40.0


def test_the_fine_reference_is_converged(packing, graph, fine):
    """Halving the fine steps moves the disks and the series after 0.5 s by < 2e-4 K."""
    finer = _solve(packing, graph, ((40.0, 1 / 1024),))
    assert np.abs(finer.snapshots[40.0] - fine.snapshots[40.0]).max() < 2e-4
    times, series = _after(fine)
    assert np.abs(finer.series_at(times) - series).max() < 2e-4


def test_the_controller_error_falls_with_its_tolerance(packing, graph, fine):
    """A tenth of the tolerance, a smaller error and more steps (BDF4: the steps grow
    as tolerance^(-1/5), so about 1.6 ×, within the ladder's power-of-two rounding)."""
    runs = [_solve(packing, graph, None, tolerance=tol) for tol in (3e-3, 3e-4)]
    errors = [np.abs(h.snapshots[40.0] - fine.snapshots[40.0]).max() for h in runs]
    assert errors[1] < errors[0]
    steps = [len(h.times) - 1 for h in runs]
    assert 1.1 < steps[1] / steps[0] < 3.0
    assert HEAT_TOLERANCE == 3e-4


@pytest.mark.parametrize("order", [2, 3, 4])
def test_the_controlled_energy_balance_holds_to_round_off(packing, graph, order, tol):
    """Each BDF-q step's own identity Σⱼ αⱼ Σ C T(t + h − jh) = h · (heat in at t + h) holds
    to round-off; the heat let in (the trapezoidal rule over the steps) is the heat stored."""
    heat = _solve(packing, graph, None, order=order)
    assert heat.energy_residual < 1e3 * tol["roundoff"]
    stored = graph.heat_capacity @ heat.snapshots[40.0]
    assert heat.heat_in_j == pytest.approx(stored, rel=1e-3)


def test_the_controlled_bdf_agrees_with_the_explicit_pipe_model(packing, graph):
    """As the fine staged steps do above: within forward Euler's own 0.05 K at 20 s."""
    heat = _solve(packing, graph, None, snapshots=(20.0,))
    check = explicit_check(packing, packing.spec.material, graph, heat.snapshots[20.0], 20.0)
    assert check["max_abs_difference_k"] < 0.05


def test_the_record_matrix_gives_the_means_the_stored_heat_and_the_wall_flow(packing, graph,
                                                                              rng):
    """One sparse product gives what the per-cell loop and the dot products gave."""
    from grainheat.services.dem.thermal import FrozenNetwork

    area = np.pi * packing.radius**2
    cell = rng.integers(0, 6, packing.n)
    active, matrix, q0 = record_matrix(graph, area, cell, [np.array([1]), np.array([2, 3])])
    t = rng.uniform(0, 100, packing.n)
    row = matrix @ t
    w = np.where(active, area, 0.0)
    assert row[0] == pytest.approx(w @ t / w.sum(), rel=1e-12)
    group = np.isin(cell, [2, 3]) & active
    assert row[2] == pytest.approx(w[group] @ t[group] / w[group].sum(), rel=1e-12)
    assert row[3] == pytest.approx(graph.heat_capacity @ t, rel=1e-12)
    assert q0 + row[4] == pytest.approx(FrozenNetwork(graph).wall_heat_flow(t), rel=1e-9)


def test_the_cubic_between_steps_is_exact_for_a_cubic():
    times = np.array([0.0, 0.5, 1.5, 2.0, 4.0, 8.0])
    values = np.column_stack([1 + 2 * times - times**2 + 0.5 * times**3, 3 - times])
    t = np.linspace(0, 8, 41)
    expect = np.column_stack([1 + 2 * t - t**2 + 0.5 * t**3, 3 - t])
    assert cubic_at(t, times, values) == pytest.approx(expect, abs=1e-10)
