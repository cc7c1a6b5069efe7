"""The refusal of a conductivity tensor that is not symmetric positive definite (issue 27: no
test reached it), by the rule Kxx > 0, Kyy > 0, Kxx Kyy > Kxy², in particular a negative Kxy
with |Kxy| > √(Kxx Kyy) (a rule written on Kxy instead of Kxy² would let it through)."""
import numpy as np
import pytest

from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition, check_conductivity
from grainheat.clients.fvm.solver import TransientSolver

INSULATED = {side: BoundaryCondition() for side in ("left", "right", "bottom", "top")}


@pytest.mark.parametrize("k", [
    [1.0, 1.0, -3.0],  # |Kxy| = 3 > √(1·1): negative
    [1.0, 1.0, 3.0],  # and positive
    [4.0, 1.0, -2.0],  # |Kxy| exactly √(Kxx Kyy): singular, refused
    [4.0, 1.0, -2.0000001],
    [-1.0, -1.0, 0.0],  # Kxx Kyy > 0 with both negative
    [0.0, 1.0, 0.0],
    [1.0, -2.0, 0.0],
])
def test_a_tensor_that_is_not_spd_is_refused(k):
    with pytest.raises(ValueError, match="symmetric positive definite"):
        check_conductivity(np.array(k), 4)
    with pytest.raises(ValueError, match="symmetric positive definite"):
        TransientSolver(Grid.uniform(1.0, 1.0, 2, 2), 1.0, k, INSULATED, 0.0, 1.0)


@pytest.mark.parametrize("k", [[4.0, 1.0, -1.9999], [4.0, 1.0, 1.9999], [1e-9, 1.0, 0.0]])
def test_a_tensor_just_inside_spd_is_accepted(k):
    assert check_conductivity(np.array(k), 4).shape == (4, 3)


def test_the_refusal_names_the_bad_cells():
    k = np.tile([2.0, 2.0, 0.5], (6, 1))
    k[[1, 4], 2] = -2.5  # |Kxy| > 2
    with pytest.raises(ValueError, match=r"not in cells \[1, 4\]"):
        check_conductivity(k, 6)
