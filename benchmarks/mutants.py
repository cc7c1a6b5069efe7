"""Mutation testing of the numerical core and the storage layer: does the suite notice?

Each mutant is one small edit (a factor, a sign, a swapped field, a dropped term) in one
module. The runner applies it, runs the tests that guard that module, and restores the file
byte for byte with its modification time, so numba's cache of the real code stays valid.
Every mutant compiles into a fresh throw-away cache: numba keys a cached kernel on its own
file only, so a kernel that inlines a mutated function from another module (contact_laws
into forces) would otherwise be reused stale. A mutant is *killed* when those tests fail.

    python benchmarks/suite.py mutants --write           # the kill table (~10 min)
    python benchmarks/suite.py mutants --only fvm        # the mutants of one area
    python benchmarks/suite.py mutants --dry true        # list them, check each applies
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    area: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]
    what: str


DEM = ("tests/dem",)
MUTANTS = [
    # ---- DEM kernels (services/dem)
    Mutant("dem", "services/dem/contact_laws.py",
           "return 2.0 * young_modulus * r1 * r2 / (r1 + r2)",
           "return young_modulus * r1 * r2 / (r1 + r2)", ("tests/dem/test_collisions.py",),
           "pair stiffness (Eq. 7) halved"),
    Mutant("dem", "services/dem/contact_laws.py", "cap = friction_coefficient * normal",
           "cap = 2.0 * friction_coefficient * normal", ("tests/dem/test_collisions.py",),
           "Coulomb cap (Eq. 6) doubled"),
    Mutant("dem", "services/dem/contact_laws.py", "return math.sqrt(max(s, 0.0)) / distance",
           "return 0.5 * math.sqrt(max(s, 0.0)) / distance",
           ("tests/dem/test_heat.py", "tests/dem/test_kernels.py"), "contact chord halved"),
    Mutant("dem", "services/dem/contact_laws.py", "return conductivity * width / length",
           "return conductivity * width * length", ("tests/dem/test_heat.py",),
           "pipe conductance (Eq. 11) × l² "),
    Mutant("dem", "services/dem/contact_laws.py",
           "return 2.0 * math.sqrt(radius * radius - h * h)",
           "return math.sqrt(radius * radius - h * h)", ("tests/dem/test_heat.py",),
           "wall chord halved"),
    Mutant("dem", "services/dem/forces.py", "ai = ri - 0.5 * overlap", "ai = ri",
           ("tests/dem/test_kernels.py", "tests/dem/test_collisions.py"),
           "lever arm ignores the overlap"),
    Mutant("dem", "services/dem/forces.py", "force[j, 1] -= fy", "force[j, 1] += fy", DEM,
           "reaction on j has the wrong sign in y"),
    Mutant("dem", "services/dem/integrate.py", "vx += dt * fx / mass[i]",
           "vx += 0.5 * dt * fx / mass[i]", ("tests/dem/test_collisions.py",),
           "leapfrog kick halved in x"),
    Mutant("dem", "services/dem/walls.py", "fx -= f_t * ey", "fx += f_t * ey",
           ("tests/dem/test_collisions.py",), "wall friction force turned"),
    Mutant("dem", "services/dem/neighbors.py", "reach = ri + radius[j] + skin",
           "reach = ri + radius[j]", ("tests/dem/test_kernels.py",),
           "Verlet list without its skin"),
    Mutant("dem", "services/dem/thermal.py",
           "self.laplacian = (csgraph.laplacian(adjacency) + sp.diags(wall_diag)).tocsc()",
           "self.laplacian = csgraph.laplacian(adjacency).tocsc()", ("tests/dem/test_heat.py",),
           "frozen network drops the wall conductances"),
    Mutant("dem", "services/dem/thermal.py",
           "t_next = bdf2.solve(c * (2.0 * t_now - 0.5 * t_prev) + dt * self.source)",
           "t_next = bdf2.solve(c * (2.0 * t_now - 0.4 * t_prev) + dt * self.source)",
           ("tests/dem/test_heat.py",), "BDF2 coefficient"),
    # ---- RVE protocol and homogenization (services/rve)
    Mutant("rve", "services/rve/homogenize.py",
           "return _symmetric_sum(np.full(len(normals), 1.0 / len(normals)), normals)",
           "return _symmetric_sum(np.full(len(normals), 1.0 / (len(normals) + 1)), normals)",
           ("tests/rve/test_homogenize.py",), "fabric (Eq. 12) normalized by n_c + 1"),
    Mutant("rve", "services/rve/homogenize.py",
           "return _symmetric_sum(widths * lengths / volume, normals)",
           "return _symmetric_sum(widths / volume, normals)", ("tests/rve/test_homogenize.py",),
           "Eq. 17 without l_p"),
    Mutant("rve", "services/rve/classify.py",
           "return internal[pairs[:, 0]] | internal[pairs[:, 1]]",
           "return internal[pairs[:, 0]] & internal[pairs[:, 1]]",
           ("tests/rve/test_homogenize.py",), "considered contacts need two internal disks"),
    Mutant("rve", "services/rve/hull.py",
           "return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))",
           "return float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))",
           ("tests/rve/test_homogenize.py",), "hull area doubled"),
    Mutant("rve", "services/rve/placement.py", "if dx * dx + dy * dy < reach * reach:",
           "if dx * dx + dy * dy < 0.81 * reach * reach:", ("tests/rve/test_placement.py",),
           "placement lets disks overlap by 10 %"),
    Mutant("rve", "services/rve/subregions.py", "return x[i] + (a / d)[:, None] * delta",
           "return x[i] + 0.5 * delta", ("tests/validation/test_subregions.py",),
           "contact point at the mid-point of the centres"),
    Mutant("rve", "services/rve/subregions.py", "& (point[:, 1] < y1))",
           "& (point[:, 1] <= y1))", ("tests/validation/test_subregions.py",),
           "sub-regions not half-open at the top"),
    # ---- storage (db/) and the validation packing file
    Mutant("storage", "services/contracts/result_row.py", 'kxx=k["xx"], kyy=k["yy"],',
           'kxx=k["yy"], kyy=k["yy"],', ("tests/db/test_stored_values.py",),
           "stored K̃xx is K̃yy"),
    Mutant("storage", "services/rve/h5.py", "with h5py.File(partial, \"w\") as f:",
           "partial = path\n    with h5py.File(partial, \"w\") as f:",
           ("tests/db/test_stored_values.py",), "HDF5 written in place, not atomically"),
    Mutant("storage", "db/export.py",
           '"fyy": base["fxx"], "fxy": -base["fxy"], "kxx": base["kyy"], "kyy": base["kxx"],',
           '"fyy": base["fxx"], "fxy": -base["fxy"], "kxx": base["kxx"], "kyy": base["kyy"],',
           ("tests/db/test_store_and_export.py",),
           "90° twin keeps K̃xx, K̃yy"),
    Mutant("storage", "db/export.py", "*(repr(float(data[c][i])) for c in COLUMNS)",
           '*(f"{float(data[c][i]):.6g}" for c in COLUMNS)',
           ("tests/db/test_store_and_export.py",),
           "CSV floats rounded to 6 digits"),
    Mutant("storage", "services/rve/packing.py", '"radius": (packing.radius, "m"),',
           '"radius": (packing.radius.astype("f4"), "m"),',
           ("tests/rve/test_packing.py",), "packing radii stored in float32"),
    # ---- surrogate and its validity region
    Mutant("surrogate", "services/contracts/card.py",
           "return np.all(p @ normal.T >= offset - tolerance, axis=1)",
           "return np.all((p >= self.box_min) & (p <= self.box_max), axis=1)",
           ("tests/training/test_validity_region.py",), "validity region = its bounding box"),
    Mutant("surrogate", "services/inference/surrogate.py", "out[2] = c * s * (k1 - k2)",
           "out[2] = c * s * (k2 - k1)", ("tests/inference/test_surrogate.py",),
           "rotation back from the principal frame"),
    Mutant("surrogate", "services/inference/surrogate.py",
           "x = self.region.clamped(point).astype(np.float32)",
           "x = point.astype(np.float32)",
           ("tests/inference/test_surrogate.py",), "clamp does not clamp"),
    Mutant("surrogate", "services/inference/kernels.py",
           "        if normal[e, 0] * eta + normal[e, 1] * f < offset[e]:",
           "        if normal[e, 0] * eta + normal[e, 1] * f > offset[e]:",
           ("tests/inference/test_surrogate.py",), "hot-path hull test inverted"),
    Mutant("service", "services/inference/route.py",
           "                        commas += chunk.count(b\",\")",
           "                        commas += 0",
           ("tests/inference/test_requests_and_connections.py",),
           "a JSON body's item bound not counted while it arrives"),
    Mutant("surrogate", "services/training/train.py", "    model.load_state_dict(best_state)\n",
           "", ("tests/training/test_early_stopping.py",),
           "early stop keeps the last weights, not the best"),
    # ---- FVM operators and solver (clients/fvm)
    Mutant("fvm", "clients/fvm/operators.py",
           "g_n = area / (hp / (2 * kyy[:-1, :].ravel()) + he / (2 * kyy[1:, :].ravel()))",
           "g_n = area * 0.5 * (kyy[:-1, :].ravel() + kyy[1:, :].ravel()) / (0.5 * (hp + he))",
           ("tests/fvm/test_exact_answers.py",), "arithmetic face mean instead of harmonic"),
    Mutant("fvm", "clients/fvm/operators.py", "g = area / (0.5 * h / k_nn)",
           "g = area / (h / k_nn)", ("tests/fvm/test_exact_answers.py",),
           "Dirichlet side over a whole cell"),
    Mutant("fvm", "clients/fvm/operators.py", "source[cells] += values[side] * area",
           "source[cells] -= values[side] * area", ("tests/fvm/test_exact_answers.py",),
           "flux side with the wrong sign"),
    Mutant("fvm", "clients/fvm/operators.py",
           "matrix = matrix - d.T @ sp.diags(w) @ avg @ grad",
           "matrix = matrix + d.T @ sp.diags(w) @ avg @ grad",
           ("tests/fvm/test_solver.py", "tests/fvm/test_exact_answers.py"),
           "cross term (K_xy) with the wrong sign"),
    Mutant("fvm", "clients/fvm/solver.py",
           "q = np.broadcast_to(np.asarray(heat_source, dtype=float), (grid.n,)) * grid.volumes",
           "q = np.broadcast_to(np.asarray(heat_source, dtype=float), (grid.n,))",
           ("tests/fvm/test_exact_answers.py",), "steady source not times the cell volume"),
    Mutant("fvm", "clients/fvm/solver.py",
           "t_next = self._solver(1.5)(c_dt * (2.0 * t_now - 0.5 * previous) + b)",
           "t_next = self._solver(1.5)(c_dt * (2.0 * t_now - 0.6 * previous) + b)",
           ("tests/fvm/test_solver.py",), "FVM BDF2 coefficient"),
    # ---- the online coupling
    Mutant("coupling", "clients/fvm/coupling.py",
           "                | np.any(np.abs(self.fabric - other.fabric) > tolerance, axis=1)\n",
           "", ("tests/fvm/test_exact_answers.py", "tests/fvm/test_evolution.py"),
           "changed cells compare porosity (and k) only"),
    Mutant("coupling", "clients/fvm/coupling.py",
           "return density * heat_capacity * (1.0 - micro.porosity)",
           "return density * heat_capacity", ("tests/fvm/test_scene_and_coupling.py",),
           "ρc_p without (1 − η)"),
    # ---- the validation scene
    Mutant("validation", "services/rve/heating.py",
           "+ 1.5 * (energy[-1] - energy[1])", "+ 1.4 * (energy[-1] - energy[1])",
           ("tests/rve/test_heating.py",), "BDF2 energy identity"),
    Mutant("validation", "clients/scenes/validation/sampling.py",
           "self.weight = np.where(active, np.asarray(weight, float), 0.0)",
           "self.weight = np.where(active, 1.0, 0.0)",
           ("tests/validation/test_sampling.py",),
           "cell means not volume-weighted"),
    Mutant("validation", "services/rve/heating.py",
           "    active[graph.wall_links[:, 0]] = True\n", "",
           ("tests/rve/test_heating.py",),
           "disks touching only the heated wall left out"),
]


def applies(m: Mutant) -> str:
    """"" if the mutant applies (its text once in its file, its tests there), else why not."""
    path = ROOT / m.file
    if not path.exists():
        return f"{m.file} is gone"
    count = path.read_text().count(m.old)
    missing = [t for t in m.tests if not (ROOT / t).exists()]
    return "; ".join(([f"its text occurs {count} times in {m.file}"] if count != 1 else [])
                     + ([f"no {', '.join(missing)}"] if missing else []))


def run_mutant(m: Mutant, cache: str) -> tuple[bool, float, str]:
    """Apply ``m``, run its tests, restore the file (contents and mtime)."""
    path = ROOT / m.file
    original = path.read_bytes()
    stat = path.stat()
    text = original.decode()
    if text.count(m.old) != 1:
        raise SystemExit(f"{m.file}: the mutant's text occurs {text.count(m.old)} times: "
                         f"{m.old!r}")
    t0 = time.perf_counter()
    try:
        path.write_text(text.replace(m.old, m.new))
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-n", "0",
                              "-p", "no:cacheprovider",
                              *m.tests], cwd=ROOT, env=env, capture_output=True, text=True,
                             timeout=900)
    finally:
        path.write_bytes(original)
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    last = out.stdout.strip().splitlines()[-1] if out.stdout.strip() else out.stderr[-200:]
    return out.returncode != 0, time.perf_counter() - t0, last


def _row(m: Mutant, outcome: str, seconds: str) -> str:
    return (f"| {m.area} | `{m.file}` | {m.what} | {', '.join(f'`{t}`' for t in m.tests)} "
            f"| {outcome} | {seconds} |")


def measure(only: str | None = None, dry: bool = False) -> str:
    """Run the mutants (of area ``only``); ``dry``: list them and check that each applies,
    running nothing."""
    chosen = [m for m in MUTANTS if only in (None, m.area)]
    header = ["| area | module | mutation | killed by | killed | s |", "|---|---|---|---|---|---|"]
    if dry:
        problems = {m.what: applies(m) for m in chosen}
        broken = {k: v for k, v in problems.items() if v}
        if broken:
            raise RuntimeError("mutants that no longer apply: " + "; ".join(
                f"{k} ({v})" for k, v in broken.items()))
        return "\n".join([f"{len(chosen)} mutants, each applies (not run).", "", *header,
                          *(_row(m, "not run", "") for m in chosen)])
    # a SIGTERM must still run the restore in run_mutant's ``finally``
    previous = signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    rows = []
    try:
        for k, m in enumerate(chosen, 1):
            with tempfile.TemporaryDirectory() as cache:
                killed, seconds, last = run_mutant(m, cache)
            rows.append((m, killed, seconds))
            print(f"[{k}/{len(chosen)}] {'killed ' if killed else 'SURVIVED'} {m.file}: "
                  f"{m.what} ({seconds:.0f} s; {last})", flush=True)
    finally:
        signal.signal(signal.SIGTERM, previous)
    kills = sum(r[1] for r in rows)
    if kills != len(rows):
        print(f"{len(rows) - kills} mutants SURVIVED", file=sys.stderr)
    return "\n".join([f"{kills} of {len(rows)} mutants killed "
                      f"({100 * kills / max(len(rows), 1):.0f} %).", "", *header,
                      *(_row(m, "yes" if k else "**no**", f"{s:.0f}") for m, k, s in rows)])


if __name__ == "__main__":
    from suite import script_main

    script_main("mutants")
