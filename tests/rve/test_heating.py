"""The DEM heat solution of the validation scene (frozen network: energy balance, agreement
with the explicit pipe model, staged steps)."""
import numpy as np
import pytest

from grainheat.clients.fvm.grid import Grid
from grainheat.clients.scenes.validation.sampling import CellSampler
from grainheat.clients.scenes.validation.scene import ValidationSettings
from grainheat.services.rve.heating import (
    active_disks,
    explicit_check,
    explicit_series,
    heated_graph,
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


def _solve(packing, graph, steps, scheme="bdf2", snapshots=(20.0, 40.0)):
    grid = Grid.uniform(packing.spec.width, packing.spec.height, 8, 4)
    area = np.pi * packing.radius**2
    sampler = CellSampler(packing.position, area, grid.x_faces, grid.y_faces)
    return solve_heat(graph, area, sampler.cell, np.array([5, 30]), steps, scheme, snapshots)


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
    assert ValidationSettings().heat_steps[-1][0] == ValidationSettings().t_end
