"""The shipped state-aware surrogate against the shipped database (issue 21), with
onnxruntime only: its σ holds the held-out test RVEs about as a standard deviation should, the
card says what the file does, and the inputs are those the card declares."""
import json

import numpy as np
import pytest

from grainheat.db.export import dataset
from grainheat.db.store import Store, default_db_path
from grainheat.services.contracts.card import load_card
from grainheat.services.inference.registry import state_model_path

ort = pytest.importorskip("onnxruntime")


@pytest.fixture(scope="module")
def shipped():
    card = load_card(state_model_path())  # the seal: the card is the file's
    with Store(default_db_path(), create=False) as store:
        data = dataset(store, "rot90", homogenization=card["homogenization"])
    test = np.isin(data["key"], card["split"]["test_rves"])
    columns = card["inputs"]["columns"]
    x = np.column_stack([data[c] for c in columns])[test].astype(np.float32)
    y = np.column_stack([data["kxx"], data["kyy"]])[test]
    session = ort.InferenceSession(str(state_model_path()), providers=["CPUExecutionProvider"])
    mean, sd = session.run(None, {card["inputs"]["name"]: x})
    return card, y, mean.astype(float), sd.astype(float)


def test_the_held_out_rves_lie_within_one_sigma_about_68_percent_of_the_time(shipped):
    card, y, mean, sd = shipped
    inside = np.abs(y - mean) <= sd
    # 33 test RVEs (their 90° twins are not independent of them): the share of a normal
    # error inside ±1σ is 0.683 with a binomial sd of √(0.68·0.32/33) ≈ 0.08; [0.44, 0.92]
    # is three of them, and inside ±2σ at least 0.85 (0.954 − 3·0.036)
    assert 0.44 <= inside.mean() <= 0.92, inside.mean()
    assert (np.abs(y - mean) <= 2 * sd).mean() >= 0.85
    # the card records what the file does on these rows (its float32 evaluation: 1e-9)
    assert card["uncertainty"]["coverage_test"]["within_1sd"] == pytest.approx(
        float(inside.mean()), abs=1e-9)


def test_the_network_reproduces_the_test_rves_and_sigma_is_positive(shipped):
    _, y, mean, sd = shipped
    assert np.all(sd > 0)
    relative = np.abs(mean / y - 1)
    # the test R² ~ 0.999 of the card: a few % at worst, ~1 % typical (the RVE scatter)
    assert np.median(relative) < 0.015 and relative.max() < 0.06, relative.max()


def test_the_state_model_declares_the_state_inputs_and_the_method_model_stays_eta_f():
    from grainheat.services.inference.registry import default_model_path

    state = json.loads(state_model_path().with_name("surrogate_state.card.json").read_text())
    assert state["inputs"]["columns"] == ["porosity", "f", "stress_anisotropy",
                                          "log_mean_stress", "coordination"]
    assert state["uncertainty"]["output"] == "conductivity_sd"
    method = load_card(default_model_path())
    assert method["inputs"]["columns"] == ["porosity", "f"] and "uncertainty" not in method
