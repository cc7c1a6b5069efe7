"""Which model to serve: the database's ``models`` table as the service reads it (read-only,
never migrating or creating anything, as the store's own connection would) and the shipped
model."""
from __future__ import annotations

import json
import sqlite3
from pathlib import Path

from grainheat.db.store import default_db_path


def registered_models(db: Path) -> list[dict]:
    """Newest first: {"sha256", "file" (absolute: the row's is relative to the database's
    folder), "card"}. Raises sqlite3.Error if the file is no readable database."""
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as conn:
        rows = conn.execute("SELECT sha256, file, card FROM models "
                            "ORDER BY created DESC").fetchall()
    return [{"sha256": sha, "file": Path(db).parent / file, "card": json.loads(card)}
            for sha, file, card in rows]


def default_model_path() -> Path:
    """The shipped model (db/data/surrogate.onnx)."""
    return default_db_path().parent / "surrogate.onnx"


def choose_model(model: Path | None, db: Path | None) -> Path:
    """``model`` if given, else the newest registered model of the database (``db`` or the
    shipped one) whose file exists, else the shipped model."""
    if model is not None:
        return model
    path = Path(db or default_db_path())
    if path.exists():
        try:  # read-only: serving never creates or changes a database
            rows = registered_models(path)
        except sqlite3.Error:
            rows = []
        for row in rows:  # newest first
            if row["file"].exists():
                return row["file"]
    return default_model_path()
