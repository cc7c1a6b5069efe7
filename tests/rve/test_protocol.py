"""The RVE protocol (docs/method.md §3 steps 1–5) on small packings.

Walls move 2–4× faster than SPEC's 5 mm/s to keep the tests short; the stop logic is the
same. Statistical assertions use fixed seeds; their margins are stated beside them.
"""
import numpy as np
import pytest

from grainheat.db.h5 import read_rve_arrays, save_rve
from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve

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
