"""A/B of the DEM kernel before and after its named-state refactor, in one process.

The old kernel (``advance`` with 26 positional arrays and a float slot vector) is taken from
git at ``--old-rev`` into a temporary module beside the new one; both run the 500-disk
compression scene from the same state for ``--steps`` steps, interleaved ``--repeats`` times.
Reports the median times, their ratio and whether the trajectories are bit for bit the same.

    python benchmarks/kernel_refactor_ab.py --old-rev 2f1c0de   # the commit before the change
"""
from __future__ import annotations

import argparse
import importlib
import subprocess
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old-rev", required=True)
    parser.add_argument("--steps", type=int, default=60_000)
    parser.add_argument("--repeats", type=int, default=12)
    args = parser.parse_args()
    source = subprocess.run(["git", "show", f"{args.old_rev}:services/dem/integrate.py"],
                            cwd=ROOT, capture_output=True, text=True, check=True).stdout
    path = ROOT / "services" / "dem" / "_old_integrate.py"
    path.write_text(source)
    try:
        old = importlib.import_module("grainheat.services.dem._old_integrate")
        from grainheat.services.dem import integrate as new
        from grainheat.services.rve.compression import compression_scene

        def scene():
            sim = compression_scene(n=500, initial_porosity=0.575, seed=12345)
            sim.rebuild_list()
            return sim

        def run_new(steps):
            sim = scene()
            p = sim._kernel_params(0)
            t0 = time.perf_counter()
            assert new.advance(steps, sim._kernel_state(), p, sim.info) == 0
            return time.perf_counter() - t0, sim.particles.position.copy()

        def run_old(steps):
            sim = scene()
            m, s = sim.material, sim.settings
            p = np.zeros(old.N_PARAMS)
            for slot, value in ((old.P_DT, sim.dt), (old.P_YOUNG, m.young_modulus),
                                (old.P_STIFFNESS_RATIO, m.stiffness_ratio),
                                (old.P_FRICTION, m.friction_coefficient),
                                (old.P_WALL_FRICTION, m.wall_friction),
                                (old.P_DAMPING, m.damping),
                                (old.P_DAMP_ROTATION, float(s.damp_rotation)),
                                (old.P_WALL_FACTOR, s.wall_stiffness_factor),
                                (old.P_MAX_OVERLAP, s.max_overlap_fraction),
                                (old.P_SKIN, s.skin), (old.P_CONDUCTIVITY, m.conductivity),
                                (old.P_HEAT_CAPACITY, m.heat_capacity),
                                (old.P_THERMAL_EVERY, 0.0)):
                p[slot] = value
            q, w, c = sim.particles, sim.walls, sim.lists
            t0 = time.perf_counter()
            status = old.advance(steps, q.position, q.velocity, q.spin, q.radius, q.mass,
                                 q.inertia, sim.force, sim.torque, c.start, c.nbr, c.ft,
                                 c.start_new, c.nbr_new, c.ft_new, c.x_build, w.position,
                                 w.velocity, c.wall_ft, sim.wall_load, q.temperature,
                                 sim._heat_flow, w.temperature, sim._wall_fixed, p, sim.info)
            assert status == 0
            return time.perf_counter() - t0, q.position.copy()

        run_new(10), run_old(10)  # compile both
        times = {"new": [], "old": []}
        for k in range(args.repeats):
            order = (("new", run_new), ("old", run_old))
            for name, run in order if k % 2 else order[::-1]:
                seconds, final = run(args.steps)
                times[name].append(seconds)
                times[name + "_x"] = final
        same = np.array_equal(times["new_x"], times["old_x"])
        new_s, old_s = np.median(times["new"]), np.median(times["old"])
        print(f"500 disks, {args.steps} steps, {args.repeats} interleaved repeats: new "
              f"{new_s:.3f} s, old {old_s:.3f} s, new/old {new_s / old_s:.3f}; "
              f"trajectories identical: {same}")
    finally:
        path.unlink()


if __name__ == "__main__":
    main()
