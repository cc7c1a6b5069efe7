"""The validation comparison (clients/scenes/validation/scene.py: compare, probe_window_cells)
on hand-made series (issue 27). The DEM side is 100 (1 − e^(−t/1000)) K everywhere; the FVM's
window cells differ from it by offsets that average to zero over the whole window, plus
planted bumps: +2 K on probe A at 1230 s, +3 K on B at 490 s (just before one cell's diffusion
time, 500 s here), +0.5 K on the mean at 5000 s (an output time). So, in % of 100 K: the max
over all times is 2, 3 and 0.5 at those times; after 500 s only A's and the mean's remain; at
the output times only the mean's."""
from types import SimpleNamespace

import numpy as np
import pytest

from grainheat.clients.scenes.validation.scene import OUTPUT_TIMES, compare, probe_window_cells


def _grid(nx, ny):
    return SimpleNamespace(nx=nx, ny=ny)


@pytest.mark.parametrize(("cell", "window", "cells"), [
    (2 + 1 * 5, 3, [1, 2, 3, 6, 7, 8, 11, 12, 13]),  # (i, j) = (2, 1): all inside
    (0, 3, [0, 1, 5, 6]),  # the corner: clipped on two sides
    (4 + 3 * 5, 5, [7, 8, 9, 12, 13, 14, 17, 18, 19]),  # far corner: 5 × 5 clipped to 3 × 3
    (2 + 1 * 5, 1, [7]),
])
def test_the_probe_window_is_the_window_by_window_square_clipped_to_the_grid(cell, window,
                                                                            cells):
    assert sorted(probe_window_cells(_grid(5, 4), cell, window).tolist()) == cells


def test_an_even_window_is_refused():
    with pytest.raises(ValueError, match="odd"):
        probe_window_cells(_grid(5, 4), 0, 2)


def _dem(t):
    return 100.0 * (1.0 - np.exp(-np.asarray(t, dtype=float) / 1000.0))


def _case(adaptive: bool):
    nx, ny = 4, 3
    fvm_dt = 5.0
    dem_times = np.arange(0.0, 6000.0 + 1e-9, 10.0)
    fvm_times = np.arange(0.0, 6000.0 + 1e-9, fvm_dt)
    dem = _dem(dem_times)

    def series_at(times):
        v = _dem(times)
        return np.column_stack([v, v, v])

    heat = SimpleNamespace(mean=dem, cells=np.column_stack([dem, dem]), times=dem_times,
                           fixed_steps=not adaptive, series_at=series_at)
    windows = [np.array([0, 1, 2]), np.array([5, 6])]  # A: 3 cells, B: 2
    base = _dem(fvm_times)
    probes = {}
    for k, offset in enumerate([1.0, 0.0, -1.0]):
        probes[f"A#{k}"] = base + offset + 2.0 * np.isclose(fvm_times, 1230.0)
    for k, offset in enumerate([0.7, -0.7]):
        probes[f"B#{k}"] = base + offset + 3.0 * np.isclose(fvm_times, 490.0)
    mean = base + 0.5 * np.isclose(fvm_times, 5000.0)
    snapshots = {t: np.full(nx * ny, float(_dem(t))) for t in OUTPUT_TIMES}
    run = {"arrays": {"times": fvm_times, "mean": mean, "probes": probes,
                      "snapshots": snapshots}}
    settings = SimpleNamespace(ny=ny, fvm_dt=fvm_dt, fvm_tolerance=1e-3 if adaptive else None)
    maps = SimpleNamespace(conductivity=np.ones((ny, nx, 3)), porosity=np.zeros((ny, nx)))
    reference = SimpleNamespace(settings=settings, heat=heat, probes={"A": (0, 0), "B": (0, 0)},
                                windows=windows, grid=_grid(nx, ny), maps=maps,
                                dem_fields={t: snapshots[t].reshape(ny, nx)
                                            for t in OUTPUT_TIMES}, profiles={})
    material = SimpleNamespace(conductivity=1.0, density=1.0, heat_capacity=1.0)
    # one cell's diffusion time (H/ny)² / α = 500 s with α = 1 m²/s
    packing = SimpleNamespace(spec=SimpleNamespace(material=material,
                                                   height=ny * np.sqrt(500.0)))
    return packing, reference, run, settings


@pytest.mark.parametrize("adaptive", [False, True])
def test_the_three_readings_of_the_errors(adaptive):
    packing, reference, run, settings = _case(adaptive)
    out = compare(packing, reference, run, settings)
    errors = out["errors"]
    assert errors["A"] == pytest.approx(2.0, abs=1e-9)
    assert errors["B"] == pytest.approx(3.0, abs=1e-9)
    assert errors["mean"] == pytest.approx(0.5, abs=1e-9)
    assert errors["at_time_s"] == {"A": 1230.0, "B": 490.0, "mean": 5000.0}
    resolved = out["errors_resolved"]
    assert resolved["A"] == pytest.approx(2.0, abs=1e-9)
    assert resolved["B"] == pytest.approx(0.0, abs=1e-9)
    at_outputs = out["errors_at_output_times"]
    assert at_outputs["A"] == pytest.approx(0.0, abs=1e-9)
    assert at_outputs["B"] == pytest.approx(0.0, abs=1e-9)
    assert at_outputs["mean"] == pytest.approx(0.5, abs=1e-9)
    assert out["probes_k"]["A"]["1000"] == pytest.approx(float(_dem(1000.0)), abs=1e-9)
    assert out["probes_k"]["B"]["5000"] == pytest.approx(float(_dem(5000.0)), abs=1e-9)
