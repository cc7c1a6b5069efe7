"""Which model to serve: the database's ``models`` table as the service reads it (read-only,
never migrating or creating anything, as the store's own connection would) and the shipped
model."""
from __future__ import annotations

import sqlite3
from pathlib import Path

import pydantic_core

from grainheat.db.store import default_db_path


def registered_models(db: Path, timeout: float = 5.0) -> list[dict]:
    """Newest first: {"sha256", "file" (absolute: the row's is relative to the database's
    folder), "card" (None if the row's card is not JSON, or nests deeper than the parser
    allows)}. Raises sqlite3.Error if the file is no readable database, or if another
    program holds it locked for longer than ``timeout`` seconds (a blocking call: run it off
    the event loop)."""
    conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=timeout)
    try:
        rows = conn.execute("SELECT sha256, file, card FROM models "
                            "ORDER BY created DESC").fetchall()
    finally:
        conn.close()
    return [{"sha256": sha, "file": Path(db).parent / str(file), "card": _card(card)}
            for sha, file, card in rows]


def _card(text) -> dict | None:
    try:
        card = pydantic_core.from_json(text)
    except (ValueError, TypeError):
        return None
    return card if isinstance(card, dict) else None


def default_model_path() -> Path:
    """The shipped model of the method (db/data/surrogate.onnx): (η, f) → K̃, what every
    request and scene can give."""
    return default_db_path().parent / "surrogate.onnx"


def state_model_path() -> Path:
    """The shipped state-aware model (db/data/surrogate_state.onnx): (η, f, s, ln p, z) → K̃
    with its σ (docs/method.md §4); it needs each item's stress and coordination, which the
    validation scene measures."""
    return default_db_path().parent / "surrogate_state.onnx"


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
