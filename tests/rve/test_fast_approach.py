"""The fast approach (issue 11): walls fast while the packing is loose, then the method's
speed. It must stop at the same target within the same tolerance, keep results bit for bit
for a seed, never run past its trigger, and be off unless asked for (or defaulted)."""
import numpy as np
import pytest

from grainheat.services.rve.compression import compression_scene
from grainheat.services.rve.protocol import (
    APPROACH_MARGIN,
    RveSpec,
    approach,
    run_rve,
)

from .test_protocol import FAST


@pytest.mark.parametrize("target", [0.12, 0.16])
def test_the_fast_approach_stops_within_the_same_tolerance(target):
    protocol = FAST.model_copy(update={"approach_speed": 0.1})
    result = run_rve(RveSpec(particles=80, porosity=target, seed=5, protocol=protocol))
    assert target <= result.porosity_at_stop <= target + protocol.porosity_tolerance
    assert 0 < result.approach_steps < result.compression_steps
    assert result.summary()["steps"]["approach"] == result.approach_steps


def test_a_seed_gives_the_same_fast_rve_bit_for_bit():
    protocol = FAST.model_copy(update={"approach_speed": 0.1})
    spec = RveSpec(particles=60, porosity=0.14, seed=9, protocol=protocol)
    a, b = run_rve(spec), run_rve(spec)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.walls, b.walls)
    assert a.homogenized.porosity == b.homogenized.porosity
    assert a.approach_steps == b.approach_steps
    slow = RveSpec(particles=60, porosity=0.14, seed=9, protocol=FAST)
    assert spec.key() != slow.key()  # the protocol is part of what the key records


def test_the_approach_ends_at_its_trigger_and_restores_the_wall_speed():
    """Box porosity just below the trigger, walls back at their speed,
    and a trigger already passed costs no step."""
    sim = compression_scene(n=60, initial_porosity=0.55, seed=3)
    speed = sim.walls.velocity.copy()
    steps = approach(sim, 0.1, 0.30)
    assert steps > 0 and np.array_equal(sim.walls.velocity, speed)
    # one fast step moves a wall ~1e-6 m of a ~0.2 m box: the porosity lands within 1e-4
    assert 0.30 - 1e-4 <= sim.box_porosity() <= 0.30
    assert approach(sim, 0.1, 0.35) == 0


def test_the_trigger_stays_a_margin_above_the_target(monkeypatch):
    """For a target of 0.18 the approach ends at 0.28 box porosity, not at the default
    0.23, which would lie past jamming (the stop comes at about target + 0.01). The box
    porosity is read where the approach hands back to the method's speed."""
    import grainheat.services.rve.protocol as protocol_module

    ended = []

    def recorded(sim, speed, box_porosity, *rest):
        steps = approach(sim, speed, box_porosity, *rest)
        ended.append(sim.box_porosity())
        return steps

    monkeypatch.setattr(protocol_module, "approach", recorded)
    protocol = FAST.model_copy(update={"approach_speed": 0.1})
    result = run_rve(RveSpec(particles=60, porosity=0.18, seed=4, protocol=protocol))
    assert 0.18 <= result.porosity_at_stop <= 0.18 + protocol.porosity_tolerance
    assert protocol.approach_porosity < 0.18 + APPROACH_MARGIN  # the margin decides here
    # one fast step moves a wall ~1e-6 m: the box porosity lands within 1e-4 below 0.28
    assert len(ended) == 1 and 0.28 - 1e-4 <= ended[0] <= 0.28


def test_approach_speed_none_is_the_spec_protocol():
    result = run_rve(RveSpec(particles=60, porosity=0.14, seed=2,
                             protocol=FAST.model_copy(update={"approach_speed": None})))
    assert result.approach_steps == 0
