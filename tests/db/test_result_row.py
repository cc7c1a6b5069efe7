"""The typed result row is the database's ``results`` table, field for field."""
import sqlite3

from grainheat.db.store import Store
from grainheat.services.contracts.result_row import RESULT_COLUMNS, ResultRow

# columns of the table that the store fills itself, not from the RVE's measurements
STORE_COLUMNS = {"key", "arrays", "summary", "created", "arrays_sha256"}


def test_the_row_has_the_results_tables_columns_in_order(tmp_path):
    path = tmp_path / "db.sqlite"
    Store(path).close()
    with sqlite3.connect(path) as c:
        table = [row[1] for row in c.execute("PRAGMA table_info(results)")]
    assert [c for c in table if c not in STORE_COLUMNS] == list(RESULT_COLUMNS)


def test_the_row_reads_every_field_from_its_place_in_the_summary():
    """Each field from a distinct value, so a swapped pair of fields cannot pass."""
    summary = {"porosity": 1.0, "porosity_at_stop": 2.0,
               "fabric": {"xx": 3.0, "yy": 4.0, "xy": 5.0}, "f": 6.0,
               "conductivity_dimensionless": {"xx": 7.0, "yy": 8.0, "xy": 9.0},
               "counts": {"particles": 10, "internal": 11, "contacts": 12, "considered": 13},
               "hull_area_m2": 14.0, "steps": {"compression": 15, "relaxation": 16},
               "converged": True,
               "equilibrium": {"kinetic_ratio": 18.0, "unbalanced_ratio": 19.0},
               "time_step_s": 20.0, "wall_time_s": {"total": 21.0}}
    row = ResultRow.from_summary(summary, "v22")
    assert row.values() == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10, 11, 12, 13, 14.0,
                            15, 16, 1, 18.0, 19.0, 20.0, 21.0, "v22")
