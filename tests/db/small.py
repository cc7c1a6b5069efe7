"""Small real databases for the db tests: 40-disk RVEs, stored through the Store."""
import shutil
import sqlite3
from pathlib import Path

from grainheat.db.store import Store
from grainheat.services.rve.protocol import ProtocolSettings, RveSpec, run_rve


def filled_database(path: Path, porosities: list[float], stored: int) -> Path:
    """A database at ``path`` with one isotropic RVE spec per porosity, the first ``stored``
    of them run and stored (the rest pending)."""
    specs = [RveSpec(particles=40, porosity=eta, ratio=1.0, seed=seed,
                     protocol=ProtocolSettings(wall_speed=0.02))
             for seed, eta in enumerate(porosities)]
    with Store(path) as store:
        store.enqueue(specs, "t")
        for spec in specs[:stored]:
            store.put_result(run_rve(spec), store.mark_running(spec.key(), "test"))
    return path


def copy_database(source: Path, target: Path) -> Path:
    """A private copy of ``source`` (one file: SQLite's backup, no WAL) and its arrays."""
    src, dst = sqlite3.connect(source), sqlite3.connect(target)
    try:
        src.backup(dst)
    finally:
        src.close()
        dst.close()
    shutil.copytree(source.with_suffix(".arrays"), target.with_suffix(".arrays"))
    return target
