"""The RVE protocol (docs/method.md §3 steps 1–5) on small packings.

Walls move 2–4× faster than SPEC's 5 mm/s to keep the tests short; the stop logic is the
same. Statistical assertions use fixed seeds; their margins are stated beside them.
"""
import numpy as np
import pytest

from grainheat.db.h5 import read_rve_arrays, save_rve
from grainheat.services.contracts.errors import ParameterError
from grainheat.services.dem.params import Material
from grainheat.services.rve.protocol import (
    ProtocolSettings,
    RveSpec,
    StepBudgetError,
    check_step_budget,
    estimated_steps,
    run_rve,
)

FAST = ProtocolSettings(wall_speed=0.02)


@pytest.mark.parametrize("target, ratio", [(0.15, 1.0), (0.12, 0.5), (0.14, 0.0)])
def test_compression_stops_within_tolerance(target, ratio):
    result = run_rve(RveSpec(particles=80, porosity=target, ratio=ratio, seed=5, protocol=FAST))
    assert target <= result.porosity_at_stop <= target + FAST.porosity_tolerance
    assert result.converged
    assert result.kinetic_ratio < FAST.kinetic_ratio
    assert result.unbalanced_ratio < FAST.unbalanced_ratio


def test_horizontal_compression_gives_a_clearly_signed_fabric():
    """Same layouts compressed isotropically and purely horizontally (ratio 0): the horizontal
    one has more x-aligned contacts, f = Fxx − Fyy > 0. At 300 disks the seed-to-seed std
    of f is ≈ 0.035 (4 seeds measured); the paired difference was 0.06–0.09."""
    slow = ProtocolSettings(wall_speed=0.01)
    for seed in (1, 2):
        iso = run_rve(RveSpec(particles=300, porosity=0.14, ratio=1.0, seed=seed, protocol=slow))
        hor = run_rve(RveSpec(particles=300, porosity=0.14, ratio=0.0, seed=seed, protocol=slow))
        assert abs(iso.homogenized.scalar_fabric) < 0.1
        assert hor.homogenized.scalar_fabric - iso.homogenized.scalar_fabric > 0.04
        assert hor.homogenized.scalar_fabric > 0.04


def test_a_seed_reproduces_its_rve_bit_for_bit():
    spec = RveSpec(particles=60, porosity=0.14, seed=9, protocol=FAST)
    a, b = run_rve(spec), run_rve(spec)
    assert np.array_equal(a.position, b.position)
    assert np.array_equal(a.homogenized.conductivity, b.homogenized.conductivity)
    assert a.spec.key() == b.spec.key() != RveSpec(particles=60, porosity=0.14, seed=10).key()


def test_target_too_close_to_jamming_is_an_error_not_a_silent_miss():
    coarse = ProtocolSettings(wall_speed=0.02, max_check_porosity_change=0.05,
                              max_check_steps=100_000)
    with pytest.raises(RuntimeError, match="passed the target porosity"):
        run_rve(RveSpec(particles=60, porosity=0.19, seed=5, protocol=coarse))


def test_relaxation_cap_is_recorded():
    capped = ProtocolSettings(wall_speed=0.02, max_relax_steps=0, kinetic_ratio=1e-30)
    result = run_rve(RveSpec(particles=60, porosity=0.14, seed=2, protocol=capped))
    assert result.relaxation_steps == 0 and not result.converged
    assert result.summary()["converged"] is False


def test_packing_round_trips_through_hdf5(tmp_path):
    result = run_rve(RveSpec(particles=60, porosity=0.14, seed=3, protocol=FAST))
    path = save_rve(tmp_path / "rve.h5", result)
    back = read_rve_arrays(path)
    assert np.array_equal(back["position"], result.position)
    assert np.array_equal(back["contacts"]["pairs"], result.homogenized.contacts)
    geometry = result.contact_geometry()
    assert np.array_equal(back["contacts"]["widths"], geometry["widths"])
    assert back["key"] == result.spec.key()
    assert back["summary"]["porosity"] == result.homogenized.porosity
    assert not [k for k in __import__("h5py").File(path, "r") if k.endswith(".partial")]


# ---------------------------------------------------------------- the step budget (issue 25)
@pytest.mark.parametrize("changes, named", [
    ({"protocol": ProtocolSettings(wall_speed=1e-12)}, "protocol.wall_speed = 1e-12"),
    ({"material": Material(young_modulus=1e300)}, "material.young_modulus = 1e+300"),
    ({"material": Material(young_modulus=1e308)}, "material.young_modulus = 1e+308"),
    ({"protocol": ProtocolSettings(max_relax_steps=10**12)}, "max_relax_steps = 1000000000000"),
])
def test_a_spec_that_would_run_for_ever_is_refused_before_any_work(changes, named):
    """Each of these ran for minutes (still going at 60 s): the estimate refuses it at
    once, naming the fields that set the step count."""
    spec = RveSpec(particles=40, **changes)
    with pytest.raises(ParameterError, match="more than the step budget") as refused:
        check_step_budget(spec)
    assert named in str(refused.value) and "--max-steps" in str(refused.value)


@pytest.mark.parametrize("particles, ratio, approach", [(40, 1.0, 0.05), (100, 0.0, 0.05),
                                                        (60, 0.5, None)])
def test_the_estimate_bounds_the_steps_an_rve_takes(particles, ratio, approach):
    """The estimate counts the walls' travel to a box porosity at the target and the
    relaxation's whole cap: above the real count in all, and for the approach and the
    compression within 20 % of theirs (measured 0.98-1.09 over 40-500 disks)."""
    spec = RveSpec(particles=particles, ratio=ratio, seed=4,
                   protocol=ProtocolSettings(wall_speed=0.02, approach_speed=approach))
    estimate, result = estimated_steps(spec), run_rve(spec)
    assert result.compression_steps + result.relaxation_steps <= estimate["total"]
    assert 0.8 * result.compression_steps < estimate["approach"] + estimate["compression"] \
        < 1.2 * result.compression_steps


def test_an_rve_past_its_budget_stops_and_one_within_it_is_the_same_rve():
    """A chunk of steps runs whole or not at all, so a budget never changes an RVE: it is
    bit for bit the unbudgeted one, or a StepBudgetError naming the phase."""
    spec = RveSpec(particles=40, porosity=0.14, seed=6, protocol=FAST)
    free = run_rve(spec, max_steps=None)
    spent = free.compression_steps + free.relaxation_steps
    same = run_rve(spec, max_steps=spent)
    assert np.array_equal(same.position, free.position) and same.converged == free.converged
    with pytest.raises(StepBudgetError, match="step budget of 5000 DEM steps in the"):
        run_rve(spec, max_steps=5000)
    with pytest.raises(StepBudgetError, match="in the relaxation"):
        run_rve(spec, max_steps=free.compression_steps)


def test_a_target_below_ten_tolerances_is_refused():
    """`--porosity 1e-300` stopped at η = 0.0009 with no word: the stop band
    [target, target + tolerance] cannot tell such a target from 0."""
    with pytest.raises(ValueError, match="below 10 × protocol.porosity_tolerance"):
        RveSpec(porosity=1e-300)
    RveSpec(porosity=1e-4, protocol=ProtocolSettings(porosity_tolerance=1e-5))  # finer: fine


def test_every_shipped_spec_keeps_its_key():
    """A field added to RveSpec later (``turn``) leaves the keys of the specs made before it:
    every spec of the shipped database re-reads to the key it is stored under."""
    import sqlite3

    from grainheat.db.store import default_db_path

    with sqlite3.connect(f"file:{default_db_path()}?mode=ro", uri=True) as conn:
        rows = conn.execute("SELECT key, json FROM specs").fetchall()
    assert len(rows) >= 100
    assert all(RveSpec.model_validate_json(spec).key() == key for key, spec in rows)
    assert RveSpec(turn=0.02).key() != RveSpec().key()


def test_a_turning_strain_path_sets_the_stress_apart_from_the_fabric():
    """Horizontal compression to η + 0.03, then vertical to η: the last strain loads the
    vertical contacts (stress anisotropy s < 0) while the fabric keeps most of the horizontal
    path (f above the one-stretch vertical RVE's); one stretch of horizontal compression has
    s > 0. Both at the same seed and target, 300 disks."""
    from grainheat.services.rve.stress import stress_descriptors

    def s_and_f(**fields):
        r = run_rve(RveSpec(particles=300, porosity=0.14, seed=7, **fields))
        h = r.homogenized
        d = stress_descriptors(r.position, r.radius, h.contacts[h.considered], h.hull_area,
                               r.spec.material.young_modulus)
        return d["stress_anisotropy"], h.scalar_fabric

    s_one, f_one = s_and_f(ratio=0.0)
    s_turn, f_turn = s_and_f(ratio=0.0, turn=0.03)
    assert s_one > 0.05 and f_one > 0.02
    assert s_turn < -0.05
    assert f_turn > -0.5 * f_one  # the fabric does not follow the stress all the way
