"""The validation figures say what they show: axis labels, a unit on every colour bar, and the
source's figure number (Figs. 10–20) in each title."""
from types import SimpleNamespace

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from grainheat.clients.scenes.validation import report  # noqa: E402

W, H = 2.0, 0.4


def _kept(monkeypatch, draw):
    """The figure ``draw`` made (kept open past its plt.close)."""
    monkeypatch.setattr(plt, "close", lambda fig=None: None)
    before = set(plt.get_fignums())
    draw()
    (number,) = set(plt.get_fignums()) - before
    return plt.figure(number)


def _check(fig, number: str):
    titles = [fig.get_suptitle()] + [
        ax.get_title() for ax in fig.axes]
    assert any(number in t for t in titles), titles
    plots = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert plots and all(ax.get_xlabel() and ax.get_ylabel() for ax in plots)
    assert bars and all(ax.get_ylabel() or ax.get_xlabel() for ax in bars)
    plt.close(fig)


def _packing():
    rng = np.random.default_rng(1)
    return SimpleNamespace(radius=np.full(20, 0.01), position=rng.uniform(0, [W, H], (20, 2)),
                           walls=np.array([0, W, 0, H]), n=20,
                           spec=SimpleNamespace(width=W, height=H,
                                                material=SimpleNamespace(conductivity=100.0)))


def _maps():
    return SimpleNamespace(porosity=np.full((2, 10), 0.13), scalar_fabric=np.zeros((2, 10)),
                           conductivity=np.full((2, 10, 3), 0.2),
                           x_edges=np.linspace(0, W, 11), y_edges=np.linspace(0, H, 3))


def test_conductivity_figure(monkeypatch, tmp_path):
    fig = _kept(monkeypatch, lambda: report.figure_conductivity(
        tmp_path / "k.png", _packing(), _maps(), np.full((2, 10, 3), 21.0),
        np.ones((2, 10), bool)))
    bars = [ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert bars.count("K (W/(m·K))") == 5
    _check(fig, "Fig. 15")


def test_packing_figure(monkeypatch, tmp_path):
    fig = _kept(monkeypatch, lambda: report.figure_packing(
        tmp_path / "p.png", _packing(), _maps(), {"probes_m": {"A": (1.0, 0.3)}}))
    titles = fig.get_suptitle()
    assert "Figs. 10–11" in titles
    assert [a for a in fig.axes if a.get_label() != "<colorbar>"][0].get_xlabel() == "x (m)"
    plt.close(fig)


def test_dem_and_fvm_maps(monkeypatch, tmp_path):
    heat = SimpleNamespace(snapshots={500.0: np.full(20, 30.0), 1000.0: np.full(20, 60.0)})
    _check(_kept(monkeypatch, lambda: report.figure_dem_maps(tmp_path / "d.png", _packing(),
                                                             heat)), "Fig. 12")
    field = {t: np.full((4, 10), t / 20) for t in (500.0, 1000.0)}
    runs = {name: {"arrays": {"fields": field}} for name in ("without_ml", "with_ml")}
    _check(_kept(monkeypatch, lambda: report.figure_fvm_maps(tmp_path / "f.png", _packing(),
                                                             runs, None)), "Fig. 18")
