"""Pictures of RVEs: the packing (source's Fig. 4), rose diagrams (Fig. 5), the
representativeness curve (Fig. 6). matplotlib is imported inside the functions (Agg)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def rose_histogram(normals: np.ndarray, bins: int = 18) -> tuple[np.ndarray, np.ndarray]:
    """Contact-normal counts over orientation θ ∈ [0, π) (n and −n are one orientation).

    Returns (bin edges, rad, [bins + 1]; counts, [bins]).
    """
    theta = np.mod(np.arctan2(normals[:, 1], normals[:, 0]), np.pi)
    edges = np.linspace(0.0, np.pi, bins + 1)
    counts, _ = np.histogram(theta, bins=edges)
    return edges, counts


def _pyplot():
    import matplotlib  # noqa: PLC0415 (the plots extra)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    return plt


def plot_rve(result, path: Path) -> Path:
    """Internal and peripheral disks, considered and discarded contacts, the hull."""
    from matplotlib.collections import LineCollection, PatchCollection  # noqa: PLC0415 (the plots extra)
    from matplotlib.patches import Circle  # noqa: PLC0415 (the plots extra)

    plt = _pyplot()
    h = result.homogenized
    x, r, w = result.position, result.radius, result.walls
    fig, ax = plt.subplots(figsize=(7, 7))
    for mask, colour, label in ((h.internal, "#9ecae1", "internal"),
                                (~h.internal, "#fdae6b", "peripheral")):
        disks = [Circle(p, q) for p, q in zip(x[mask], r[mask])]
        ax.add_collection(PatchCollection(disks, facecolor=colour, edgecolor="0.4",
                                          linewidth=0.3, label=label))
    pairs = h.contacts
    for mask, colour, label, width in ((~h.considered, "#d62728", "discarded contact", 0.8),
                                       (h.considered, "#08306b", "considered contact", 0.8)):
        segs = np.stack([x[pairs[mask, 0]], x[pairs[mask, 1]]], axis=1)
        ax.add_collection(LineCollection(list(segs), colors=colour, linewidths=width,
                                         label=label))
    hull = np.vstack([h.hull, h.hull[:1]])
    ax.plot(hull[:, 0], hull[:, 1], "-", color="#2ca02c", lw=1.5, label="hull")
    ax.plot([w[0], w[1], w[1], w[0], w[0]], [w[2], w[2], w[3], w[3], w[2]], "k-", lw=2)
    ax.set_aspect("equal")
    ax.set_xlim(w[0] - 0.01, w[1] + 0.01)
    ax.set_ylim(w[2] - 0.01, w[3] + 0.01)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    s = result.summary()
    ax.set_title(f"N = {s['particles']}, η = {s['porosity']:.4f}, f = {s['f']:+.3f}, "
                 f"K̃xx = {s['conductivity_dimensionless']['xx']:.3f}, "
                 f"K̃yy = {s['conductivity_dimensionless']['yy']:.3f}", fontsize=9)
    handles = [plt.Line2D([], [], color=c, lw=width, marker=m, ls=ls, markersize=8)
               for c, width, m, ls in (("#9ecae1", 0, "o", ""), ("#fdae6b", 0, "o", ""),
                                   ("#08306b", 1, None, "-"), ("#d62728", 1, None, "-"),
                                   ("#2ca02c", 1.5, None, "-"))]
    ax.legend(handles, ["internal", "peripheral", "considered contact", "discarded contact",
                        "hull"], loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=5,
              fontsize=7, frameon=False)
    return _save(fig, path)


def plot_roses(columns: list[tuple[str, np.ndarray, np.ndarray]], path: Path) -> Path:
    """Rose diagrams, one column per entry (title, all-contact counts, considered counts):
    all contacts on the top row, considered contacts only on the bottom row."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, len(columns), subplot_kw={"projection": "polar"},
                             figsize=(3 * len(columns), 6.2), squeeze=False)
    for c, (title, counts_all, counts_considered) in enumerate(columns):
        for row, counts in enumerate((counts_all, counts_considered)):
            bins = len(counts)
            edges = np.linspace(0, np.pi, bins + 1)
            share = counts / max(counts.sum(), 1)
            ax = axes[row, c]
            for offset in (0.0, np.pi):  # n and −n
                ax.bar(edges[:-1] + offset, share, width=np.pi / bins, align="edge",
                       color="#4292c6" if row == 0 else "#08306b", edgecolor="white", lw=0.5)
            ax.set_yticklabels([])
            ax.set_title(f"{title}\n{'all contacts' if row == 0 else 'considered only'}",
                         fontsize=9)
    return _save(fig, path)


def plot_representativeness(table: list[dict], path: Path) -> Path:
    """Mean ± std of the volumetric conductivity (K_xx + K_yy)/2 versus N (Fig. 6)."""
    plt = _pyplot()
    n = np.array([row["particles"] for row in table])
    mean = np.array([row["mean_k"] for row in table])
    std = np.array([row["std_k"] for row in table])
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.errorbar(n, mean, yerr=std, fmt="o-", capsize=4, color="#08306b")
    ax.fill_between(n, mean - std, mean + std, color="#9ecae1", alpha=0.4, lw=0)
    ax.set_xlabel("particles per RVE, N")
    ax.set_ylabel("volumetric K = (Kxx + Kyy)/2  (W/(m·K))")
    ax.set_title(f"mean ± std over {table[0]['seeds']} seeds, η target "
                 f"{table[0]['target_porosity']:.2f}, isotropic", fontsize=9)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    import matplotlib.pyplot as plt  # noqa: PLC0415 (the plots extra)

    plt.close(fig)
    return path
