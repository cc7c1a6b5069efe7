"""Training, export, card and validity region (issue 5). Torch tests skip without torch;
the inference-side tests never import it."""
import json
import subprocess
import sys

import numpy as np
import pytest

from grainheat.services.contracts.card import (
    ModelFileError,
    ValidityRegion,
    load_card,
    sha256_file,
    write_card,
)
from grainheat.services.training.dataset import r_squared, split_by_rve


def _synthetic(n_rves=60, seed=0):
    """A smooth known map, with 90° twins: K̃xx = 0.5 (1 − η)² (1 + f)², K̃yy its twin."""
    rng = np.random.default_rng(seed)
    eta = rng.uniform(0.10, 0.18, n_rves)
    f = rng.uniform(-0.1, 0.1, n_rves)
    kxx = 0.5 * (1 - eta) ** 2 * (1 + f) ** 2
    kyy = 0.5 * (1 - eta) ** 2 * (1 - f) ** 2
    keys = np.array([f"k{i}" for i in range(n_rves)])
    return {"porosity": np.concatenate([eta, eta]), "f": np.concatenate([f, -f]),
            "kxx": np.concatenate([kxx, kyy]), "kyy": np.concatenate([kyy, kxx]),
            "key": np.concatenate([keys, keys])}


def test_split_keeps_each_rve_with_its_twin():
    split = split_by_rve(_synthetic(), 0.2, seed=3)
    assert not set(split.keys_train) & set(split.keys_val)
    assert len(split.keys_val) == 2 * 12  # 20 % of 60 RVEs, each with its twin
    for keys in (split.keys_train, split.keys_val):
        values, counts = np.unique(keys, return_counts=True)
        assert np.all(counts == 2)


def test_a_test_split_is_held_out_from_training_and_validation():
    data = _synthetic()
    data["extra"] = np.arange(len(data["key"]), dtype=float)
    split = split_by_rve(data, 0.2, seed=3, test=0.15, inputs=("porosity", "f", "extra"))
    train, val, test = (set(k.tolist()) for k in (split.keys_train, split.keys_val,
                                                   split.keys_test))
    assert not (train & val or train & test or val & test)
    assert (len(test), len(val), len(train)) == (9, 12, 39)  # 15 % and 20 % of 60 RVEs
    assert split.x_test.shape == (18, 3) and split.inputs == ("porosity", "f", "extra")
    before = np.random.default_rng(3).permutation(np.unique(data["key"]))[:12]
    same = split_by_rve(data, 0.2, seed=3)  # no test split: the shipped card's split rule
    assert set(same.keys_val.tolist()) == set(before.tolist())
    with pytest.raises(ValueError, match="no column"):
        split_by_rve(_synthetic(), 0.2, inputs=("porosity", "stress_anisotropy"))


def test_r_squared_eq_19():
    y = np.array([[1.0, 2.0], [2.0, 4.0], [3.0, 6.0]])
    assert r_squared(y, y) == pytest.approx([1.0, 1.0])
    assert r_squared(y, np.full_like(y, y.mean(axis=0))) == pytest.approx([0.0, 0.0])


def test_validity_region_classifies_known_points():
    square = np.array([[0.1, -0.1], [0.2, -0.1], [0.2, 0.1], [0.1, 0.1], [0.15, 0.0]])
    region = ValidityRegion.from_points(square)
    assert region.contains([[0.15, 0.0], [0.1, 0.1], [0.2, -0.1]]).tolist() == [True] * 3
    assert region.contains([[0.25, 0.0], [0.15, 0.2], [0.05, -0.2]]).tolist() == [False] * 3
    assert region.project([[0.25, 0.0]]) == pytest.approx(np.array([[0.2, 0.0]]))
    assert region.project([[0.15, 0.05]]) == pytest.approx(np.array([[0.15, 0.05]]))


def test_card_detects_corrupt_and_mismatched_files(tmp_path):
    model = tmp_path / "m.onnx"
    model.write_bytes(b"pretend graph bytes")
    write_card(model, {"validity": {}, "metrics": {}, "dataset_sha256": "d", "probes": {},
                       "inputs": {"name": "x"}})
    assert load_card(model)["sha256"] == sha256_file(model)
    card = json.loads((tmp_path / "m.card.json").read_text())
    (tmp_path / "m.card.json").write_text(json.dumps({**card, "metrics": {"r2": 1.0}}))
    with pytest.raises(ModelFileError, match="changed after it was written"):
        load_card(model)  # the card edited: its digest no longer matches
    (tmp_path / "m.card.json").write_text(json.dumps(card))
    model.write_bytes(b"pretend graph bytez")  # one byte changed
    with pytest.raises(ModelFileError, match="does not match its card"):
        load_card(model)
    (tmp_path / "m.card.json").write_text("{not json")
    with pytest.raises(ModelFileError, match="not valid JSON"):
        load_card(model)
    with pytest.raises(ModelFileError, match="no model file"):
        load_card(tmp_path / "missing.onnx")


def test_network_learns_a_known_smooth_function_and_exports_with_parity(tmp_path):
    torch = pytest.importorskip("torch")
    pytest.importorskip("onnxscript")
    from grainheat.services.training.export import ParityError, export_onnx, parity_check
    from grainheat.services.training.onnx_predictor import onnx_predictor
    from grainheat.services.training.train import train

    split = split_by_rve(_synthetic(), 0.2, seed=1)
    result = train(split, seed=0, epochs=3000)
    assert result.metrics["validation"]["r2_kxx"] > 0.99
    assert result.metrics["validation"]["r2_kyy"] > 0.99
    path = export_onnx(result.model, tmp_path / "s.onnx")
    region = ValidityRegion.from_points(np.vstack([split.x_train, split.x_val]))
    parity = parity_check(result.model, path, region.box_min, region.box_max)
    assert parity["max_abs_diff"] < 1e-5
    predict = onnx_predictor(path)
    assert predict(split.x_val).shape == (len(split.x_val), 2)  # dynamic batch axis
    assert predict(split.x_val[:1]).shape == (1, 2)
    other = train(split, seed=5, epochs=10).model  # a different network: parity must fail
    with pytest.raises(ParityError):
        parity_check(other, path, region.box_min, region.box_max)
    again = train(split, seed=0, epochs=3000)  # deterministic for a seed
    for a, b in zip(result.model.state_dict().values(), again.model.state_dict().values()):
        assert torch.equal(a, b)


def test_inference_side_imports_no_torch():
    code = ("import sys, grainheat.services.contracts.card, "
            "grainheat.services.training.onnx_predictor, grainheat.db.store; "
            "print(json.dumps('torch' in sys.modules))")
    out = subprocess.run([sys.executable, "-c", "import json; " + code], capture_output=True,
                         text=True, check=True)
    assert json.loads(out.stdout) is False


def test_rves_without_finite_inputs_are_left_out_with_their_twins():
    from grainheat.services.training.dataset import finite_rows

    data = _synthetic(10)
    data["log_mean_stress"] = np.ones(20)
    data["log_mean_stress"][[3, 13]] = np.nan  # RVE k3 and its twin: a window without load
    data["kyy"][5] = np.inf  # a target that is not finite: RVE k5
    kept, dropped = finite_rows(data, ("porosity", "f", "log_mean_stress"))
    assert dropped == ["k3", "k5"]
    assert len(kept["key"]) == 16 and not set(kept["key"]) & {"k3", "k5"}
    assert finite_rows(_synthetic(10))[1] == []
