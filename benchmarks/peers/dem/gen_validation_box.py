#!/usr/bin/env python3
"""Generate the LAMMPS inputs of the validation box (docs/method.md §6) for
``lammps/in.validation_box``: N disks of the reference material (radii U[3, 7] mm,
ρs = 2650 kg/m³, E = 600 MPa, ν = 0.8, tan φ = tan 0.5) in the paper's 5 : 1 box scaled to N
sized so that the box porosity is the shipped reference packing's, 13.22 % (``--porosity``;
W = 2.5384 m · s, H = 0.5077 m · s), placed at random in the margins of grainheat's own
protocol (box porosity 55 %, equal margins): the radii, the layout and the time step are the
ones grainheat's ``make_packing`` starts from for the spec of :func:`box_of` (same seed).

Writes into OUT (default: out/lammps_validation_box under the repository root, which git
ignores):

- ``layout.data``: the initial layout, a LAMMPS data file of ``atom_style sphere`` with
  NT radius-bin atom types (the density column makes LAMMPS' sphere mass 4/3 π r³ d equal the
  rod's mass π r² · 1 m · ρs, as ``gen_packing.py`` does);
- ``coeffs.in``: the pair coefficients of every type pair (hooke, s_n = 2E r1 r2/(r1 + r2) from
  the bins' centre radii, s_t = ν s_n, μ = tan φ, a normal dashpot of damping ratio ζ) and
  the scene's variables (box, margins, wall speeds and times, time step, step counts);
- ``scene.json``: the same numbers for the benchmark.

    .venv/bin/python benchmarks/peers/dem/gen_validation_box.py --particles 3000 --seed 1
    cd out/lammps_validation_box && lmp -in ../../benchmarks/peers/dem/lammps/in.validation_box

Needs grainheat (the placement and the critical time step are its own, so the layout and
the time step are the ones our DEM uses).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
PAPER_N, PAPER_W, PAPER_H = 13_500, 2.5384, 0.5077
BOX_POROSITY = 0.1322  # the shipped reference packing's (13 500 disks, seed 1: 0.13217)
TDRAG = 0.01  # s: the relaxation's drag F = -m v / TDRAG (the disks' velocity decays in 10 ms)
ZETA = 0.1  # normal damping ratio of the dashpot (LAMMPS has no non-viscous damping)


def box_of(particles: int, seed: int = 1, porosity: float | None = BOX_POROSITY):
    """grainheat's PackingSpec of the box: the paper's 5 : 1 shape, sized so that its box
    porosity is ``porosity`` for this seed's radii (None: the paper's sides × √(N/13 500),
    what ``grainheat validate --regenerate --particles N`` takes, whose box porosity varies
    with the radii drawn: 14.0 % for N = 3000, seed 1)."""
    from grainheat.services.rve.packing import PackingSpec

    spec = PackingSpec(particles=particles, seed=seed)
    if porosity is None:
        scale = math.sqrt(particles / PAPER_N)
    else:
        radius = spec.sizes.sample(particles, np.random.default_rng(seed))
        solid = float(np.sum(np.pi * radius**2))
        scale = math.sqrt(solid / (1.0 - porosity) / (PAPER_W * PAPER_H))
    return spec.model_copy(update={"width": PAPER_W * scale, "height": PAPER_H * scale})


def generate(particles: int, seed: int = 1, out: Path | None = None, types: int = 20,
             relax_steps: int = 60_000, relax_check: int = 2000,
             porosity: float | None = BOX_POROSITY) -> dict:
    """Write layout.data, coeffs.in and scene.json into ``out``; returns the scene."""
    from grainheat.services.dem.integrate import critical_time_step
    from grainheat.services.rve.packing import margins
    from grainheat.services.rve.placement import random_placement

    out = Path(out) if out is not None else ROOT / "out" / "lammps_validation_box"
    out.mkdir(parents=True, exist_ok=True)
    spec = box_of(particles, seed, porosity)
    m, sizes, w, h = spec.material, spec.sizes, spec.width, spec.height
    # grainheat's make_packing, step 1: the same radii, margins and layout
    radius = sizes.sample(particles, np.random.default_rng(seed))
    solid = float(np.sum(np.pi * radius**2))
    d0 = float(margins(w, h, solid, spec.initial_porosity, spec.preparation)[0])
    d1 = float(margins(w, h, solid, spec.approach_porosity, spec.preparation)[0])
    position = random_placement(radius, w + 2 * d0, seed, height=h + 2 * d0) \
        + np.array([0.5 * w, 0.5 * h])
    dt = spec.run.safety_factor * critical_time_step(m, sizes.r_min, sizes.r_max,
                                                     spec.run.wall_stiffness_factor)
    t_approach = (d0 - d1) / spec.approach_speed
    t_end = t_approach + d1 / spec.wall_speed
    n_compress = int(math.ceil(t_end / dt))

    edges = np.linspace(sizes.r_min, sizes.r_max, types + 1)
    rc = 0.5 * (edges[:-1] + edges[1:])
    typ = np.clip(np.searchsorted(edges, radius, side="right"), 1, types)
    pad = d0 + 0.05
    with open(out / "layout.data", "w") as f:
        f.write(f"grainheat validation box: {particles} disks, seed {seed}, radii U[3,7] mm; "
                "density column set so that LAMMPS' sphere mass 4/3 pi r^3 d equals the disk "
                f"mass pi r^2 * 1 m * {m.density:g}\n\n")
        f.write(f"{particles} atoms\n{types} atom types\n\n")
        f.write(f"{-pad:.10g} {w + pad:.10g} xlo xhi\n{-pad:.10g} {h + pad:.10g} ylo yhi\n"
                "-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n")
        for i in range(particles):
            dens = m.density * 3.0 / (4.0 * radius[i])  # -> mass = pi r^2 rho per unit length
            f.write(f"{i + 1} {typ[i]} {2 * radius[i]:.12e} {dens:.12e} {position[i, 0]:.12e} "
                    f"{position[i, 1]:.12e} 0.0\n")
    mu = m.friction_coefficient
    rod = m.density * math.pi
    with open(out / "coeffs.in", "w") as f:
        f.write(f"# generated by gen_validation_box.py --particles {particles} --seed {seed}: "
                f"linear (hooke) contact, s_n = 2E r1r2/(r1+r2) from the {types} bins' centre "
                f"radii, s_t = {m.stiffness_ratio:g} s_n, mu = tan({m.friction_angle:g}) = "
                f"{mu:.6g}, normal dashpot (mass_velocity) of damping ratio {ZETA:g}\n")
        for a in range(types):
            for b in range(a, types):
                r1, r2 = rc[a], rc[b]
                kn = 2 * m.young_modulus * r1 * r2 / (r1 + r2)
                m1, m2 = rod * r1**2, rod * r2**2
                eta = 2 * ZETA * math.sqrt(kn / (m1 * m2 / (m1 + m2)))  # F_d = eta meff v_n
                f.write(f"pair_coeff {a + 1} {b + 1} hooke {kn:.6e} {eta:.6e} tangential "
                        f"linear_history {m.stiffness_ratio * kn:.6e} 0.5 {mu:.6f} "
                        "damping mass_velocity\n")
        variables = {
            "ntypes": types, "W": w, "H": h, "d0": d0, "d1": d1,
            "vA": spec.approach_speed, "vB": spec.wall_speed, "tA": t_approach,
            "tend": t_end, "dt": dt, "ncompress": n_compress, "nrelax": relax_steps,
            "ncheck": relax_check, "E": m.young_modulus, "wallfactor":
                spec.run.wall_stiffness_factor, "rmin": sizes.r_min,
            "dr": (sizes.r_max - sizes.r_min) / types, "rho": m.density, "zeta": ZETA,
            "tdrag": TDRAG, "kmean": m.young_modulus * sizes.r_mean,  # s_n of two 5 mm disks
            "kinratio": spec.kinetic_ratio,
            "mass": float(np.sum(rod * radius**2))}
        for k, v in variables.items():
            f.write(f"variable {k} equal {v:.12g}\n")
    scene = dict(particles=particles, seed=seed, width_m=w, height_m=h,
                 box_porosity=1.0 - solid / (w * h), solid_area_m2=solid,
                 initial_margin_m=d0, approach_margin_m=d1,
                 initial_porosity=spec.initial_porosity,
                 approach_porosity=spec.approach_porosity,
                 approach_speed_m_s=spec.approach_speed, wall_speed_m_s=spec.wall_speed,
                 approach_time_s=t_approach, compression_time_s=t_end, time_step_s=dt,
                 compression_steps=n_compress, max_relax_steps=relax_steps,
                 relax_check_steps=relax_check, types=types,
                 bin_radii_m=rc.tolist(), friction_coefficient=mu, damping_ratio=ZETA,
                 relax_drag_time_s=TDRAG,
                 wall_stiffness_n_per_m=[spec.run.wall_stiffness_factor * m.young_modulus * r
                                         for r in rc],
                 material=m.model_dump())
    (out / "scene.json").write_text(json.dumps(scene, indent=1) + "\n")
    return scene


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--particles", type=int, default=3000, help="number of disks")
    p.add_argument("--seed", type=int, default=1, help="seed of the radii and the layout")
    p.add_argument("--types", type=int, default=20, help="radius bins (LAMMPS atom types)")
    p.add_argument("--relax-steps", type=int, default=60_000,
                   help="cap on the relaxation with the walls fixed, steps")
    p.add_argument("--porosity", type=float, default=BOX_POROSITY,
                   help="box porosity the box is sized for; a negative value: the paper's "
                        "sides × √(N/13 500), as validate --regenerate --particles N")
    p.add_argument("--out", type=Path, default=None,
                   help="folder (default: out/lammps_validation_box)")
    args = p.parse_args(argv)
    scene = generate(args.particles, args.seed, args.out, args.types, args.relax_steps,
                     porosity=None if args.porosity < 0 else args.porosity)
    json.dump({k: v for k, v in scene.items() if k not in ("bin_radii_m",
                                                           "wall_stiffness_n_per_m")},
              sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
