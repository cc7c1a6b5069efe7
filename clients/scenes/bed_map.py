"""The bed-map scene: a non-uniform bed from the database, heated without and with ML.

The validation box of docs/method.md §6 (80 × 16 cells, bottom at 100 K, other sides insulated,
dt = 1 s, 5000 s) is split into 10 × 2 sub-regions. Each takes the microstructure of a
database RVE (or of its 90° twin): denser and more vertically oriented (f < 0) towards the
lateral walls, looser and isotropic in the middle, like the reference DEM box. The FVM runs
twice: with each sub-region's directly homogenized K ("without ML"), and with K from the
inference service fed the sub-regions' (η, f) ("with ML") — the command starts the real
service on a free loopback port and stops it after.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING

from grainheat.services.cli_common import add_json_flag

if TYPE_CHECKING:
    import numpy as np

BASE_SCENE = Path(__file__).with_name("baseline_isotropic.toml")
COLUMNS, ROWS = 10, 2


def register(scene_sub: argparse._SubParsersAction) -> None:
    p = scene_sub.add_parser("bed-map", help="a 10 × 2 sub-region bed from the database, FVM "
                                             "with direct K and with K from the service")
    p.add_argument("--db", type=Path, default=None,
                   help="the database the RVEs are picked from (default: $GRAINHEAT_DB or the "
                        "shipped one)")
    p.add_argument("--model", type=Path, default=None,
                   help="the .onnx the service serves for the run with ML (default: the "
                        "database's newest model, else the shipped one)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for the two FVM runs' files (without_ml/, with_ml/)")
    add_json_flag(p)
    p.set_defaults(func=cmd_bed_map)


def target_map() -> tuple[np.ndarray, np.ndarray]:
    """Wanted (η, f) per sub-region, [rows, columns] (row 0 at the bottom)."""
    import numpy as np  # noqa: PLC0415 (start-up of --help)

    x = (np.arange(COLUMNS) + 0.5) / COLUMNS
    wall = np.abs(2 * x - 1) ** 3  # 0 in the middle, 1 at the lateral walls
    eta = 0.15 - 0.04 * wall
    f = -0.08 * wall
    return np.tile(eta, (ROWS, 1)), np.tile(f, (ROWS, 1))


def pick_rves(data: dict, eta: np.ndarray, f: np.ndarray) -> dict:
    """For each sub-region the dataset row (RVE or twin) nearest to the wanted (η, f)."""
    import numpy as np  # noqa: PLC0415 (start-up of --help)

    scale = np.array([0.08, 0.18])  # the data's spans in η and f
    points = np.column_stack([data["porosity"], data["f"]]) / scale
    wanted = np.column_stack([eta.ravel(), f.ravel()]) / scale
    index = np.argmin(np.linalg.norm(points[None] - wanted[:, None], axis=2), axis=1)
    shape = eta.shape
    pick = {c: data[c][index].reshape(shape) for c in ("porosity", "f", "kxx", "kyy", "kxy")}
    pick["key"] = data["key"][index].reshape(shape)
    pick["rotation"] = data["rotation"][index].reshape(shape)
    return pick


def cmd_bed_map(args: argparse.Namespace) -> dict:
    # the dispatcher imports this module at --help to register the command: numpy, the FVM,
    # the database (h5py) and the service's launcher (httpx) are imported here
    from grainheat.clients.fvm.scene import ConductivitySpec, MicrostructureSpec, load_scene  # noqa: PLC0415 (start-up of --help)
    from grainheat.clients.fvm.simulation import run_scene  # noqa: PLC0415 (start-up of --help)
    from grainheat.db.export import dataset  # noqa: PLC0415 (start-up of --help)
    from grainheat.db.store import Store, default_db_path  # noqa: PLC0415 (start-up of --help)
    from grainheat.services.inference.registry import default_model_path  # noqa: PLC0415 (start-up of --help)

    t0 = time.perf_counter()
    db = args.db or default_db_path()
    model = args.model or default_model_path()
    if not Path(db).exists() or not Path(model).exists():
        raise ValueError(f"needs the database ({db}) and the model ({model})")
    with Store(db) as store:
        data = dataset(store, "rot90")
        k = store.material_conductivity()
        # the method's grid only (the paper campaign, where the database has it): the turning
        # paths are there for the state-aware surrogate, whose stress an invented map of
        # (η, f) does not say; the (η, f) model is compared with the RVEs it can know
        paper = {r["key"] for r in store.results() if r["campaign"] == "paper"}
    if paper:
        import numpy as np  # noqa: PLC0415 (start-up of --help)

        keep = np.isin(data["key"], sorted(paper))
        data = {c: v[keep] for c, v in data.items()}
    pick = pick_rves(data, *target_map())
    micro = MicrostructureSpec(kind="subregions", porosity=pick["porosity"].tolist(),
                               fabric=pick["f"].tolist())
    scene, base = load_scene(BASE_SCENE)
    direct = scene.model_copy(update={
        "microstructure": micro,
        "conductivity": ConductivitySpec(provider="field", kxx=(k * pick["kxx"]).tolist(),
                                         kyy=(k * pick["kyy"]).tolist(),
                                         kxy=(k * pick["kxy"]).tolist())})
    out = args.out
    without_ml = run_scene(direct, base, out / "without_ml" if out else None)
    from grainheat.services.inference.launch import start_service, stop_service  # noqa: PLC0415 (start-up of --help; httpx)

    proc, url = start_service(model)
    try:
        t_ml = time.perf_counter()
        ml_scene = scene.model_copy(update={
            "microstructure": micro, "conductivity": ConductivitySpec(provider="http", url=url)})
        with_ml = run_scene(ml_scene, base, out / "with_ml" if out else None)
        t_ml = time.perf_counter() - t_ml
    finally:
        stop_service(proc)
    diffs = {"mean": max(abs(with_ml["mean_temperature_k"][t] - without_ml["mean_temperature_k"][t])
                         for t in without_ml["mean_temperature_k"])}
    for probe in without_ml["probes_k"]:
        diffs[probe] = max(abs(with_ml["probes_k"][probe][t] - without_ml["probes_k"][probe][t])
                           for t in without_ml["probes_k"][probe])
    return {
        "subregions": {"porosity": pick["porosity"].round(4).tolist(),
                       "f": pick["f"].round(4).tolist(),
                       "kxx_w_per_m_k": (k * pick["kxx"]).round(3).tolist(),
                       "kyy_w_per_m_k": (k * pick["kyy"]).round(3).tolist(),
                       "rve_keys": [[key[:12] for key in row] for row in pick["key"]],
                       "rotated_90": (pick["rotation"] == 90).tolist()},
        "without_ml": without_ml, "with_ml": with_ml, "service": url,
        "max_abs_difference_k": diffs,
        "wall_time_s": {"with_ml_including_service_queries": t_ml,
                        "total": time.perf_counter() - t0},
    }

