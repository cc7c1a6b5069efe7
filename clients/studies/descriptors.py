"""``grainheat study descriptors``: which inputs the surrogate needs (docs/validation.md).

(η, f) counts contacts; at equal fabric a packing held in a vertical stress anisotropy loads
its vertical contacts harder, and they conduct more. This study measures what each candidate
input set buys. For every candidate (:data:`CANDIDATES`) the method's network (d–16–2, the
same training job as the shipped model) is fitted on one split of the database's RVEs by key
(with the 90° twins): training, validation (early stopping) and a **test** split that no part
of the fit sees. It reports

- R² of K̃xx and K̃yy on the test split (Eq. 19);
- on each packing given, the validation scene's errors with K from that network at the
  sub-regions' inputs (the FVM with the answers as a field: the service is not involved, so
  the candidates compare on the network alone), next to the run without ML.

The stress inputs are the Love–Weber stress of the contacts' elastic normal forces
(:func:`grainheat.services.rve.stress.stress_descriptors`), by the same rule for an RVE (its
considered contacts over its hull) and a sub-region (its contacts over its square). Needs
the train extra (torch).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from grainheat.clients.fvm.scene import ConductivitySpec
from grainheat.clients.scenes.validation.scene import (
    COLUMNS,
    ROWS,
    ValidationSettings,
    compare,
    dem_reference,
    direct_conductivity,
    run_fvm,
)
from grainheat.db.export import dataset
from grainheat.db.store import Store
from grainheat.services.rve.packing import Packing, load_packing
from grainheat.services.rve.subregions import homogenize_subregions
from grainheat.services.training.dataset import finite_rows, r_squared, split_by_rve

STATE = ("porosity", "f", "stress_anisotropy", "log_mean_stress")
# name: (inputs, how the RVEs are measured (db.export.HOMOGENIZATIONS), ensemble members)
CANDIDATES = {
    "η, f": (("porosity", "f"), "hull", 1),
    "η, f, s": (("porosity", "f", "stress_anisotropy"), "hull", 1),
    "η, f, ln p": (("porosity", "f", "log_mean_stress"), "hull", 1),
    "η, f, s, ln p": (STATE, "hull", 1),
    "η, f (window)": (("porosity", "f"), "window", 1),
    "η, f, s (window)": (("porosity", "f", "stress_anisotropy"), "window", 1),
    "η, f, s, ln p (window)": (STATE, "window", 1),
    "η, f, s, ln p (window, ensemble of 5)": (STATE, "window", 5),
    "η, f, s, ln p, z (window)": (STATE + ("coordination",), "window", 1),
    "η, f, s, ln p, z (window, ensemble of 5)": (STATE + ("coordination",), "window", 5),
}


def subregion_inputs(packing: Packing) -> dict:
    """The candidate inputs of each of the scene's 10 × 2 sub-regions, arrays [ROWS·COLUMNS]
    in the order of the maps (row 0 at the bottom): the stress from the elastic normal forces
    alone, as for the RVEs (:func:`grainheat.services.rve.stress.stress_descriptors`)."""
    spec = packing.spec
    maps = homogenize_subregions(packing.position, packing.radius, packing.pairs, spec.box,
                                 ROWS, COLUMNS, young_modulus=spec.material.young_modulus)
    assert maps.stress is not None and maps.stress_anisotropy is not None  # E was given
    mean = 0.5 * (maps.stress[..., 0] + maps.stress[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        log_mean = np.where(mean > 0, np.log(mean), np.nan)
    return {"porosity": maps.porosity.ravel(), "f": maps.scalar_fabric.ravel(),
            "stress_anisotropy": maps.stress_anisotropy.ravel(),
            "log_mean_stress": log_mean.ravel(),
            "coordination": maps.coordination.ravel()}


def run_descriptor_study(db: Path, packings: list[Path], seed: int = 0, epochs: int = 5000,
                         test: float = 0.15, validation: float = 0.15,
                         progress=None) -> dict:
    """The table of the module docstring as JSON-able rows, one per candidate."""
    from grainheat.services.training.ensemble import evaluate, train_ensemble  # noqa: PLC0415 (torch)
    from grainheat.services.training.train import predict, train  # noqa: PLC0415 (torch)

    say = progress or (lambda message: None)
    t0 = time.perf_counter()
    with Store(db) as store:
        datasets = {rule: dataset(store, "rot90", descriptors=True, homogenization=rule)
                    for rule in ("hull", "window")}
    settings = ValidationSettings(fvm_tolerance=0.1, checks=False)
    scenes = []
    for path in packings:
        say(f"DEM reference of {path}")
        packing = load_packing(path)
        reference = dem_reference(packing, settings)
        without = compare(packing, reference,
                          run_fvm(packing, reference, direct_conductivity(packing,
                                                                          reference.maps)))
        direct = reference.maps.conductivity.reshape(-1, 3)[:, :2]
        scenes.append((path, packing, reference, subregion_inputs(packing), without, direct))
    rows = []
    for name, (inputs, rule, members) in CANDIDATES.items():
        say(f"training on ({name})")
        data, _ = finite_rows(datasets[rule], inputs)  # (none in the shipped database)
        split = split_by_rve(data, validation, seed, test=test, inputs=inputs)
        if members > 1:
            ensemble, _ = train_ensemble(split, members, seed, epochs)

            def model(x, ensemble=ensemble):
                return evaluate(ensemble, x)[0]
        else:
            fitted = train(split, seed=seed, epochs=epochs)

            def model(x, net=fitted.model):
                return predict(net, x)
        r2 = r_squared(split.y_test, model(split.x_test))
        r2_val = r_squared(split.y_val, model(split.x_val))
        row: dict[str, Any] = {"inputs": name, "columns": list(inputs), "homogenization": rule,
               "members": members, "test_rves": int(len(set(split.keys_test.tolist()))),
               "r2_test_kxx": float(r2[0]), "r2_test_kyy": float(r2[1]),
               "r2_validation_kxx": float(r2_val[0]), "r2_validation_kyy": float(r2_val[1]),
               "packings": []}
        for path, packing, reference, sub, without, direct in scenes:
            x = np.column_stack([sub[c] for c in inputs])
            k_tilde = model(x)
            k = packing.spec.material.conductivity * k_tilde
            deviation = 100.0 * (k_tilde / direct - 1.0)  # against the squares' own Eq. 17
            field = ConductivitySpec(provider="field",
                                     kxx=k[:, 0].reshape(ROWS, COLUMNS).tolist(),
                                     kyy=k[:, 1].reshape(ROWS, COLUMNS).tolist(), kxy=0.0)
            c = compare(packing, reference, run_fvm(packing, reference, field))
            row["packings"].append({
                "packing": str(path), "errors_percent": c["errors"],
                "errors_percent_resolved": c["errors_resolved"],
                "without_ml_percent": without["errors"],
                "k_minus_direct_percent": {
                    axis: {"mean": float(deviation[:, c].mean()),
                           "sd": float(deviation[:, c].std())}
                    for c, axis in enumerate(("kxx", "kyy"))},
                "inputs_outside_data": _outside(data, inputs, x)})
        rows.append(row)
    return {"candidates": rows, "seed": seed, "epochs": epochs,
            "split": {"test": test, "validation": validation},
            "rves": int(len(set(datasets["hull"]["key"].tolist()))),
            "wall_time_s": time.perf_counter() - t0}


def _outside(data: dict, inputs: tuple, x: np.ndarray) -> int:
    """Sub-regions with an input outside the range of the training data (a warning)."""
    lo = np.array([np.nanmin(data[c]) for c in inputs])
    hi = np.array([np.nanmax(data[c]) for c in inputs])
    return int(np.count_nonzero(np.any((x < lo) | (x > hi), axis=1)))


def markdown(result: dict) -> str:
    """The input-selection table: per candidate the test R², and per packing the scene's
    errors (max over time, % of 100 K) and K̃ against the squares' own Eq. 17 (mean ± sd
    over the 20 squares, %)."""
    names = [Path(p["packing"]).stem for p in result["candidates"][0]["packings"]]
    head = ["inputs", "R² test K̃xx", "R² test K̃yy"] + [
        f"{n}: A / B / mean %; K̃xx, K̃yy − Eq. 17 %" for n in names]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    first = result["candidates"][0]["packings"]
    lines.append("| without ML (Eq. 17 directly) | | | " + " | ".join(
        "{A:.2f} / {B:.2f} / {mean:.2f}".format(**p["without_ml_percent"]) for p in first)
        + " |")
    for row in result["candidates"]:
        cells = [row["inputs"], f"{row['r2_test_kxx']:.4f}", f"{row['r2_test_kyy']:.4f}"]
        cells += ["{A:.2f} / {B:.2f} / {mean:.2f}".format(**p["errors_percent"])
                  + "; {:+.1f} ± {:.1f}, {:+.1f} ± {:.1f}".format(
                      p["k_minus_direct_percent"]["kxx"]["mean"],
                      p["k_minus_direct_percent"]["kxx"]["sd"],
                      p["k_minus_direct_percent"]["kyy"]["mean"],
                      p["k_minus_direct_percent"]["kyy"]["sd"])
                  + (f" ({p['inputs_outside_data']} outside the data)"
                     if p["inputs_outside_data"] else "") for p in row["packings"]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write(result: dict, out: Path, command: str) -> dict:
    """``out/descriptors.md`` (the table, the command that made it) and ``descriptors.json``."""
    import json  # noqa: PLC0415 (only when writing)

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "descriptors.json").write_text(json.dumps(result, indent=1) + "\n")
    (out / "descriptors.md").write_text(
        f"# Which inputs the surrogate needs\n\nMade by `{command}` in "
        f"{result['wall_time_s']:.0f} s: {result['rves']} RVEs (with their 90° twins), split "
        f"by RVE {1 - result['split']['test'] - result['split']['validation']:.0%} train / "
        f"{result['split']['validation']:.0%} validation (early stopping) / "
        f"{result['split']['test']:.0%} test (never seen by the fit), seed "
        f"{result['seed']}. s = (σxx − σyy)/(σxx + σyy) and ln p (p the mean stress, Pa) of "
        "the contacts' elastic normal forces.\n\n" + markdown(result) + "\n")
    return {"table": str(out / "descriptors.md"), "json": str(out / "descriptors.json")}
