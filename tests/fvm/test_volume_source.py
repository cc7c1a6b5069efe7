"""A transient volumetric source (issue 27: no test or scene used one) against exact answers:
insulated on every side, a uniform q heats a uniform field as T0 + q t / (ρc_p), exactly, for
every scheme and the error-controlled stepping (A T = 0 for a uniform T, and each scheme is
exact for a linear T(t)); a non-uniform q in an anisotropic K keeps the energy balance
Σ ρc_p V T(t) = Σ ρc_p V T0 + t Σ q V (the fluxes between cells cancel in pairs)."""
import numpy as np
import pytest

from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition
from grainheat.clients.fvm.solver import TransientSolver

INSULATED = {side: BoundaryCondition() for side in ("left", "right", "bottom", "top")}
RHO_CP = 2.0e6  # J/(m³K)


@pytest.mark.parametrize("scheme", ["euler", "crank-nicolson", "bdf2"])
@pytest.mark.parametrize("k", [[5.0, 5.0, 0.0], [5.0, 2.0, -1.5]])
def test_a_uniform_source_heats_an_insulated_box_at_q_over_rho_cp(scheme, k):
    grid = Grid.uniform(0.3, 0.2, 6, 4)
    q = 4.0e4  # W/m³: 0.02 K/s
    solver = TransientSolver(grid, RHO_CP, k, INSULATED, 10.0, 2.0, scheme=scheme,
                             heat_source=q)
    solver.march(50)
    assert solver.temperature == pytest.approx(10.0 + q * 100.0 / RHO_CP, abs=1e-9)


def test_the_controlled_steps_heat_at_q_over_rho_cp_too():
    grid = Grid.uniform(0.3, 0.2, 6, 4)
    solver = TransientSolver(grid, RHO_CP, [5.0, 2.0, 1.0], INSULATED, 0.0, 1.0,
                             heat_source=-2.0e4)
    record = solver.integrate_adaptive(300.0, 1e-6, output_times=[100.0], steady_stop=False)
    assert record["snapshots"][100.0] == pytest.approx(np.full(grid.n, -1.0), abs=1e-9)
    assert record["snapshots"][300.0] == pytest.approx(np.full(grid.n, -3.0), abs=1e-9)


@pytest.mark.parametrize("scheme", ["euler", "bdf2"])
def test_a_non_uniform_source_keeps_the_energy_balance(scheme):
    """A hot spot in one corner cell, a sink in another, the rest zero: the mean of ρc_p V T
    grows by t Σ q V (here a net 1 W per metre of depth over the box), whatever K does
    inside; and the source cell is the warmest."""
    grid = Grid.uniform(0.4, 0.2, 8, 4)
    q = np.zeros(grid.n)
    q[0], q[-1] = 3.0, -1.0
    q /= grid.volumes  # W/m³ so that q V = 3 W and −1 W
    solver = TransientSolver(grid, RHO_CP, [5.0, 2.0, 1.5], INSULATED, 0.0, 5.0,
                             scheme=scheme, heat_source=q)
    solver.march(40)
    energy = float(np.sum(RHO_CP * grid.volumes * solver.temperature))
    assert energy == pytest.approx(2.0 * 200.0, rel=1e-9)
    assert int(np.argmax(solver.temperature)) == 0 and int(np.argmin(solver.temperature)) \
        == grid.n - 1
