"""Proof against a peer: the validation box packed by LAMMPS, imported and validated.

LAMMPS (``lmp``, one rank) runs ``benchmarks/peers/dem/lammps/in.validation_box`` on the layout
of ``benchmarks/peers/dem/gen_validation_box.py`` (N disks of the reference material, the
paper's 5 : 1 box sized to the shipped packing's box porosity, 13.22 %, grainheat's own
placement, margins, wall speeds and time step; docs/validation_peer.md says what differs from
our DEM); its ``write_dump`` (``id type x y z radius …``, SI, 12 digits, the box shrunk onto
the walls) is read with grainheat's importer and run through ``grainheat homogenize`` and
``grainheat validate --packing … --format lammps-dump --json``. With ``ours``, grainheat's DEM
packs the same box from the same layout (``make_packing`` of the same spec) and is validated
the same way: the two packings side by side, and the shipped 13 500-disk reference
(docs/validation.json) for scale. The files are kept in ``directory`` (None: a temporary
folder); without ``lmp`` the LAMMPS rows are left out.

    python benchmarks/suite.py lammps-packing --write     # ~3.5 min (3000 disks)
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT / "benchmarks" / "peers" / "dem"
RECIPE = PEER / "lammps" / "in.validation_box"
DIRECTORY = ROOT / "out" / "lammps_packing"
SHIPPED = ROOT / "docs" / "validation.json"
if str(PEER) not in sys.path:
    sys.path.insert(0, str(PEER))

from gen_validation_box import box_of, generate  # noqa: E402


def _cli(*args: str) -> dict:
    """``grainheat ARGS --json``: its JSON object."""
    done = subprocess.run([sys.executable, "-m", "grainheat.clients.cli", *args, "--json"],
                          capture_output=True, text=True, cwd=ROOT)
    if done.returncode != 0:
        raise RuntimeError(f"grainheat {' '.join(args)} failed ({done.returncode}):\n"
                           f"{done.stderr[-3000:]}")
    return json.loads(done.stdout)


def _loops(text: str) -> list[tuple[float, int]]:
    return [(float(m.group(1)), int(m.group(2))) for m in re.finditer(
        r"Loop time of ([\d.eE+-]+) on \d+ procs for (\d+) steps", text)]


def timed_steps(work: Path, steps: int) -> float:
    """Loop time of the recipe's first ``steps`` compression steps in ``work``, s."""
    done = subprocess.run(["lmp", "-in", str(RECIPE), "-log", "none", "-var", "nsteps",
                           str(steps)], cwd=work, capture_output=True, text=True)
    if done.returncode != 0 or "PARTIAL" not in done.stdout:
        raise RuntimeError(f"LAMMPS failed ({done.returncode}): {done.stdout[-1500:]}")
    return _loops(done.stdout)[0][0]


def extrapolated(scene: dict, lmp: dict, work: Path, full: Path, steps: int) -> dict:
    """The whole recipe at 13 500 disks, s, by measurement: the first ``steps`` compression
    steps timed at N and at 13 500 disks (their cost ratio per step), times the full run's
    steps over N's (the wall travel, so the steps, grow as √N), times N's measured run."""
    big = generate(13_500, scene["seed"], full)
    t_small, t_big = timed_steps(work, steps), timed_steps(full, steps)
    step_ratio = (big["compression_steps"] + lmp["relaxation_steps"]) / lmp["steps"]
    return {"steps_timed": steps, "per_step_small_s": t_small / steps,
            "per_step_full_s": t_big / steps, "full_steps": big["compression_steps"]
            + lmp["relaxation_steps"], "estimate_s": lmp["loop_time_s"] * t_big / t_small
            * step_ratio}


def run_lammps(work: Path) -> dict:
    """The recipe in ``work`` (layout.data, coeffs.in there): its loop times and the
    COMPRESSED / RELAXED lines it prints."""
    t0 = time.perf_counter()
    done = subprocess.run(["lmp", "-in", str(RECIPE), "-log", "none"], cwd=work,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    (work / "lmp.out").write_text(done.stdout + done.stderr)
    if done.returncode != 0 or "DUMPED" not in done.stdout:
        raise RuntimeError(f"LAMMPS failed ({done.returncode}): {done.stdout[-1500:]}"
                           f"{done.stderr[-500:]}")
    loops = _loops(done.stdout)
    relaxed = re.search(r"RELAXED step (\d+) .* contacts (\d+) kinetic/elastic ([\d.eE+-]+) "
                        r"converged (\d)", done.stdout)
    compressed = re.search(r"COMPRESSED step (\d+)", done.stdout)
    return {"wall_time_s": wall, "loop_time_s": sum(t for t, _ in loops),
            "compression_loop_s": loops[0][0], "steps": sum(n for _, n in loops),
            "compression_steps": int(compressed.group(1)) if compressed else None,
            "relaxation_steps": sum(n for _, n in loops[1:]),
            "kinetic_elastic": float(relaxed.group(3)) if relaxed else None,
            "converged": bool(int(relaxed.group(4))) if relaxed else False,
            "version": (re.search(r"LAMMPS \(([^)]*)\)", done.stdout) or [None, "?"])[1]}


def packing_figures(path: Path, scene: dict | None = None) -> dict:
    """Box porosity, coordination, rattlers and (LAMMPS: from the wall overlaps and the
    recipe's bin stiffnesses; ours: its saved wall loads) the wall stresses of a packing."""
    from grainheat.services.rve.importers import read_packing
    from grainheat.services.rve.packing import mechanical_summary

    packing = read_packing(path)
    out = {"particles": packing.n, "box_m": (packing.spec.width, packing.spec.height),
           "box_porosity": packing.box_porosity(), **mechanical_summary(packing)}
    if scene is not None:  # the recipe's wall springs: σ = Σ k_w δ / side
        bins = np.asarray(scene["bin_radii_m"])
        kw = np.asarray(scene["wall_stiffness_n_per_m"])
        k = kw[np.abs(packing.radius[:, None] - bins[None, :]).argmin(axis=1)]
        x, r, w = packing.position, packing.radius, packing.walls
        gaps = np.column_stack([x[:, 0] - w[0], w[1] - x[:, 0], x[:, 1] - w[2],
                                w[3] - x[:, 1]])
        load = np.sum(np.clip(r[:, None] - gaps, 0.0, None) * k[:, None], axis=0)
        sxx = 0.5 * (load[0] + load[1]) / (w[3] - w[2])
        syy = 0.5 * (load[2] + load[3]) / (w[1] - w[0])
        out.update(wall_stress_xx_pa=float(sxx), wall_stress_yy_pa=float(syy),
                   wall_stress_ratio_yy_xx=float(syy / sxx) if sxx > 0 else None)
    return out


def run_ours(particles: int, seed: int, path: Path) -> float:
    """grainheat's DEM on the same spec (box, radii, layout): the packing at ``path``."""
    from grainheat.services.rve.packing import make_packing, save_packing

    t0 = time.perf_counter()
    save_packing(make_packing(box_of(particles, seed), command="benchmarks/"
                              "lammps_packing.py"), path)
    return time.perf_counter() - t0


def validated(path: Path, fmt: str) -> tuple[dict, dict]:
    """``grainheat homogenize`` and ``grainheat validate --packing`` of one file; a file of
    another code states the recipe's Young's modulus (the Love–Weber stress the state-aware
    surrogate takes), our HDF5 carries its own."""
    stated = () if fmt == "h5" else ("--young-modulus", "6e8")
    maps = _cli("homogenize", str(path), "--format", fmt, *stated)
    report = _cli("validate", "--packing", str(path), "--format", fmt, *stated)
    for key in ("porosity", "f"):  # the same 10 × 2 maps by the same rules (validate's JSON
        # keeps 5 digits)
        if not np.allclose(maps[key], report["subregions"][key], rtol=0, atol=1e-4):
            raise RuntimeError(f"{path}: homogenize and validate disagree on {key}")
    return maps, report


def _range(values) -> str:
    a = np.asarray(values, float)
    a = a[np.isfinite(a)]
    return f"{a.min():.3g} … {a.max():.3g}" if a.size else "—"


def _full(e: dict, particles: int) -> str:
    return (f" The 13 500-disk box would take ≈ {e['estimate_s'] / 60:.0f} min: its first "
            f"{e['steps_timed']} steps cost {e['per_step_full_s'] * 1e3:.2f} ms a step against "
            f"{e['per_step_small_s'] * 1e3:.2f} ms at {particles} disks, over "
            f"{e['full_steps']} steps (the wall travel grows as √N; the relaxation counted as "
            f"{particles} disks').")


def _kpa(v) -> str:
    return "—" if v is None else f"{v / 1e3:.1f}"


def measure(particles: int = 3000, seed: int = 1, ours: bool = True,
            directory: Path | None = DIRECTORY, shipped: bool = True,
            extrapolate_steps: int = 3000) -> str:
    if directory is None:
        with tempfile.TemporaryDirectory(prefix="grainheat-lammps-packing-") as tmp:
            return measure(particles, seed, ours, Path(tmp), shipped, extrapolate_steps)
    directory = Path(directory)
    work = directory / "lammps"
    scene = generate(particles, seed, work)
    rows: list[tuple[str, dict, dict, dict]] = []  # name, packing figures, maps, report
    notes = []
    lmp = None
    if shutil.which("lmp"):
        lmp = run_lammps(work)
        if extrapolate_steps > 0:
            lmp["full"] = extrapolated(scene, lmp, work, directory / "lammps_13500",
                                       extrapolate_steps)
        dump = work / "packing.dump"
        maps, report = validated(dump, "lammps-dump")
        rows.append((f"LAMMPS {lmp['version']}", packing_figures(dump, scene), maps, report))
    else:
        notes.append("LAMMPS (`lmp`) is not installed here: its rows are left out.")
    our_time = None
    if ours:
        h5 = directory / "grainheat.h5"
        our_time = run_ours(particles, seed, h5)
        maps, report = validated(h5, "h5")
        rows.append(("grainheat DEM, same layout", packing_figures(h5), maps, report))
    if shipped and SHIPPED.is_file():
        report = json.loads(SHIPPED.read_text())
        mech = report["packing"]["provenance"]["mechanics"]
        figures = {"particles": report["packing"]["particles"],
                   "box_m": (report["packing"]["width_m"], report["packing"]["height_m"]),
                   "box_porosity": report["packing"]["box_porosity"], **mech}
        rows.append(("grainheat DEM, shipped reference", figures, {}, report))

    out = [f"Layout: {particles} disks, seed {seed}, box {scene['width_m']:.4f} m × "
           f"{scene['height_m']:.4f} m (box porosity {scene['box_porosity']:.4f}); walls "
           f"{scene['approach_speed_m_s']:g} m/s to box porosity "
           f"{scene['approach_porosity']:g}, then {scene['wall_speed_m_s']:g} m/s; "
           f"dt = {scene['time_step_s']:.4g} s, {scene['compression_steps']} compression "
           f"steps.", ""]
    if lmp is not None:
        per = lmp["steps"] * particles / lmp["loop_time_s"]
        out += [f"LAMMPS {lmp['version']} (1 rank): {lmp['loop_time_s']:.1f} s of loops "
                f"({lmp['wall_time_s']:.1f} s wall) for {lmp['compression_steps']} compression "
                f"+ {lmp['relaxation_steps']} relaxation steps, {per:.3g} particle-steps/s; "
                f"relaxed: kinetic/elastic {lmp['kinetic_elastic']:.2g}, "
                f"{'converged' if lmp['converged'] else 'NOT converged'} (contacts unchanged "
                "over 2000 steps, kinetic/elastic < 1e-5)."
                + (_full(lmp["full"], particles) if "full" in lmp else "")
                + (f" grainheat's DEM on the same spec: {our_time:.0f} s." if our_time else ""),
                ""]
    out += ["| packing | disks | box (m) | box porosity | coordination | rattlers | "
            "σxx (kPa) | σyy (kPa) | σyy/σxx | sub-region η | Kyy (W/(m·K)) |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, fig, _maps, report in rows:
        sub = report.get("subregions", {})
        ratio = fig.get("wall_stress_ratio_yy_xx")
        out.append(f"| {name} | {fig['particles']} | {fig['box_m'][0]:.4f} × "
                   f"{fig['box_m'][1]:.4f} | {fig['box_porosity']:.4f} | "
                   f"{fig['coordination']:.3f} | {fig['rattlers']} | "
                   f"{_kpa(fig.get('wall_stress_xx_pa'))} | "
                   f"{_kpa(fig.get('wall_stress_yy_pa'))} | "
                   f"{'—' if ratio is None else f'{ratio:.2f}'} | "
                   f"{_range(sub.get('porosity', [np.nan]))} | "
                   f"{_range(sub.get('kyy', [np.nan]))} |")
    out += ["", "Errors of `grainheat validate --packing FILE --format lammps-dump` (the h5 for "
            "ours), max over time of |T_FVM − T_DEM| / 100 K, %: over all 5000 s, and after "
            "one cell's diffusion time (`errors_percent_resolved`):", "",
            "| packing | K | A | B | mean | after (s) | A | B | mean |",
            "|---|---|---|---|---|---|---|---|---|"]
    for name, _, _, report in rows:
        for kind in ("without_ml", "with_ml"):
            e = report["errors_percent"][kind]
            res = report["errors_percent_resolved"]
            r = res[kind]
            out.append(f"| {name} | {kind.replace('_', ' ')} | {e['A']:.3f} | {e['B']:.3f} | "
                       f"{e['mean']:.3f} | {res['after_s']:.1f} | {r['A']:.3f} | "
                       f"{r['B']:.3f} | {r['mean']:.3f} |")
    out += notes
    return "\n".join(out)


if __name__ == "__main__":
    from suite import script_main

    script_main("lammps-packing")
