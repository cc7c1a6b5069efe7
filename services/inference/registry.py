"""The database's ``models`` table as the service reads it: read-only, never migrating or
creating anything (the store's own connection would)."""
from __future__ import annotations

import json
import sqlite3
from pathlib import Path


def registered_models(db: Path) -> list[dict]:
    """Newest first: {"sha256", "file" (absolute: the row's is relative to the database's
    folder), "card"}. Raises sqlite3.Error if the file is no readable database."""
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as conn:
        rows = conn.execute("SELECT sha256, file, card FROM models "
                            "ORDER BY created DESC").fetchall()
    return [{"sha256": sha, "file": Path(db).parent / file, "card": json.loads(card)}
            for sha, file, card in rows]
