"""Figures of a trained surrogate: learning curves (Fig. 8b), parity plots (Fig. 8c–d), the
K̃xx surface over the f–η plane with the validity region (Fig. 9a), isolines (Fig. 9b–c)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib  # noqa: PLC0415 (the plots extra)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    return plt


def plot_all(out: Path, history: dict, split, predict, region, metrics: dict) -> list[str]:
    """``predict(x [m, 2]) -> y [m, 2]`` is the exported model (onnxruntime)."""
    plt = _plt()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(history["train_loss"], label="training")
    ax.semilogy(history["val_loss"], label="validation")
    ax.axvline(metrics["best_epoch"], color="0.5", ls=":", label="kept (best validation)")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (standardized targets)")
    ax.legend()
    ax.grid(alpha=0.3)
    files.append(_save(fig, out / "surrogate_learning_curves.png"))

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for c, (ax, name) in enumerate(zip(axes, ("K̃xx", "K̃yy"))):
        for x, y, label, colour in ((split.x_train, split.y_train, "training", "#9ecae1"),
                                    (split.x_val, split.y_val, "validation", "#08306b")):
            ax.scatter(y[:, c], predict(x)[:, c], s=12, label=label, color=colour)
        lo, hi = min(split.y_train[:, c].min(), split.y_val[:, c].min()), max(
            split.y_train[:, c].max(), split.y_val[:, c].max())
        ax.plot([lo, hi], [lo, hi], "k--", lw=1)
        r2 = metrics["validation"][f"r2_{'kxx' if c == 0 else 'kyy'}"]
        ax.set_title(f"{name}: validation R² = {r2:.4f}")
        ax.set_xlabel(f"DEM {name}")
        ax.set_ylabel(f"ANN {name}")
        ax.legend()
        ax.set_aspect("equal")
    files.append(_save(fig, out / "surrogate_parity.png"))

    x_all = np.vstack([split.x_train, split.x_val])
    at = ""
    if x_all.shape[1] > 2:  # the (η, f) plane at the data's median of the other inputs
        rest = np.median(x_all[:, 2:], axis=0)
        full = predict
        at = " (" + ", ".join(f"{c} = {v:.3g}" for c, v in zip(split.inputs[2:], rest)) + ")"

        def predict(x, full=full, rest=rest):
            x = np.asarray(x)
            if x.shape[1] == 2:
                x = np.column_stack([x, np.tile(rest, (len(x), 1))])
            return full(x)
    eta = np.linspace(x_all[:, 0].min() - 0.02, x_all[:, 0].max() + 0.02, 120)
    f = np.linspace(x_all[:, 1].min() - 0.05, x_all[:, 1].max() + 0.05, 120)
    ff, ee = np.meshgrid(f, eta)
    grid = np.column_stack([ee.ravel(), ff.ravel()])
    kxx = predict(grid)[:, 0].reshape(ee.shape)
    inside = region.contains(grid).reshape(ee.shape)
    fig, ax = plt.subplots(figsize=(7, 5))
    mesh = ax.pcolormesh(ff, ee, kxx, cmap="viridis", shading="auto")
    ax.contourf(ff, ee, (~inside).astype(float), levels=[0.5, 1.5], colors="white", alpha=0.55)
    hull = np.vstack([region.hull, region.hull[:1]])
    ax.plot(hull[:, 1], hull[:, 0], "w-", lw=1.5, label="validity region (data hull)")
    ax.scatter(x_all[:, 1], x_all[:, 0], s=8, c="k", label="data")
    fig.colorbar(mesh, ax=ax, label="K̃xx (ANN)")
    ax.set_xlabel("f = Fxx − Fyy")
    ax.set_ylabel("porosity η")
    ax.set_title("K̃xx prediction; shaded: extrapolation" + at, fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    files.append(_save(fig, out / "surrogate_surface_kxx.png"))

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for value in np.linspace(x_all[:, 0].min(), x_all[:, 0].max(), 5):
        x = np.column_stack([np.full_like(f, value), f])
        axes[0].plot(f, predict(x)[:, 0], label=f"η = {value:.3f}")
    axes[0].set_xlabel("f")
    axes[0].set_ylabel("K̃xx")
    axes[0].set_title("K̃xx at fixed η")
    axes[0].legend(fontsize=8)
    for value in np.linspace(x_all[:, 1].min(), x_all[:, 1].max(), 5):
        x = np.column_stack([eta, np.full_like(eta, value)])
        axes[1].plot(eta, predict(x)[:, 0], label=f"f = {value:+.3f}")
    axes[1].set_xlabel("η")
    axes[1].set_ylabel("K̃xx")
    axes[1].set_title("K̃xx at fixed f")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    files.append(_save(fig, out / "surrogate_isolines.png"))
    return files


def _save(fig, path: Path) -> str:
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return str(path)
