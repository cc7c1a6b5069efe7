"""The ensemble surrogate and its σ (issue 21, item 4): the fused network is the members' mean
exactly, the σ is the stated formula, it covers ~68 % of held-out points when the noise is
known, and the exported ONNX graph answers both outputs as torch does."""
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from grainheat.services.training.dataset import split_by_rve  # noqa: E402
from grainheat.services.training.ensemble import (  # noqa: E402
    calibrate_residual,
    coverage,
    evaluate,
    train_ensemble,
)
from grainheat.services.training.train import predict  # noqa: E402


def _noisy(n_rves=160, noise=0.02, seed=0):
    """K̃xx = 0.5 (1 − η)² (1 + f)² (1 + s/2), K̃yy its 90° twin (f, s → −f, −s), times a
    relative noise of ``noise`` (normal): the RVE-to-RVE scatter that no input explains,
    known here."""
    rng = np.random.default_rng(seed)
    eta, f = rng.uniform(0.10, 0.18, n_rves), rng.uniform(-0.1, 0.1, n_rves)
    s = rng.uniform(-0.2, 0.2, n_rves)
    base = 0.5 * (1 - eta) ** 2
    kxx = base * (1 + f) ** 2 * (1 + s / 2) * (1 + noise * rng.standard_normal(n_rves))
    kyy = base * (1 - f) ** 2 * (1 - s / 2) * (1 + noise * rng.standard_normal(n_rves))
    keys = np.array([f"k{i}" for i in range(n_rves)])
    return {"porosity": np.r_[eta, eta], "f": np.r_[f, -f], "stress_anisotropy": np.r_[s, -s],
            "kxx": np.r_[kxx, kyy], "kyy": np.r_[kyy, kxx], "key": np.r_[keys, keys]}


INPUTS = ("porosity", "f", "stress_anisotropy")


@pytest.fixture(scope="module")
def fitted():
    split = split_by_rve(_noisy(), 0.2, seed=1, test=0.25, inputs=INPUTS)
    model, results = train_ensemble(split, members=3, seed=0, epochs=1500)
    return split, model, results


def test_the_fused_network_is_the_members_mean_and_sigma_the_stated_formula(fitted):
    split, model, results = fitted
    x = split.x_test
    each = np.stack([predict(r.model, x) for r in results])  # an independent evaluation
    mean, sd = evaluate(model, x)
    # float32 sums in another order: 1e-6 relative of K̃ ~ 0.3
    np.testing.assert_allclose(mean, each.mean(0), rtol=0, atol=2e-6)
    residual = model.residual.numpy().astype(float)
    expected = np.sqrt(each.var(0, ddof=1) + (residual * each.mean(0)) ** 2)
    np.testing.assert_allclose(sd, expected, rtol=1e-4, atol=1e-7)


def test_the_residual_recovers_a_known_scatter_and_sigma_covers_about_68_percent(fitted):
    split, model, _ = fitted
    r = model.residual.numpy()
    # the fit is smooth and the data's relative noise is 2 %: r estimates it from 32 RVEs'
    # 64 rows (the sampling error of an rms of n normals is ~1/√(2n) ≈ 9 %, so ±30 % is
    # well beyond chance), less what the fit itself misses
    assert np.all((0.014 < r) & (r < 0.026)), r
    got = coverage(model, split.x_test, split.y_test)
    # 80 held-out rows: the share inside ±1σ of a normal error is 0.683 with a binomial sd
    # of 0.05; [0.53, 0.83] is three of them
    assert 0.53 <= got["within_1sd"] <= 0.83, got
    assert got["within_2sd"] >= 0.85, got


def test_residual_of_a_perfect_fit_is_zero():
    class Exact(torch.nn.Module):
        def forward(self, x):
            return torch.stack([x[:, 0] + 1, x[:, 1] + 2], 1)

    x = np.random.default_rng(0).uniform(0, 1, (20, 2))
    y = np.column_stack([x[:, 0] + 1, x[:, 1] + 2])
    np.testing.assert_allclose(calibrate_residual([Exact(), Exact()], x, y), 0.0, atol=1e-6)


def test_the_exported_graph_answers_mean_and_sigma_as_torch(fitted, tmp_path):
    ort = pytest.importorskip("onnxruntime")
    from grainheat.services.training.export import OUTPUT, SD_OUTPUT, export_onnx, input_name

    split, model, _ = fitted
    path = export_onnx(model, tmp_path / "ensemble.onnx")
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [o.name for o in session.get_outputs()] == [OUTPUT, SD_OUTPUT]
    assert session.get_inputs()[0].name == input_name(3)
    x = split.x_test.astype(np.float32)
    mean, sd = session.run(None, {input_name(3): x})
    ref_mean, ref_sd = evaluate(model, x)
    np.testing.assert_allclose(mean, ref_mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(sd, ref_sd, rtol=1e-4, atol=1e-6)


def test_members_must_share_one_split():
    from grainheat.services.training.ensemble import EnsembleNet
    from grainheat.services.training.model import SurrogateNet

    a = SurrogateNet(np.zeros(2), np.ones(2))
    b = SurrogateNet(np.zeros(2), 2 * np.ones(2))
    with pytest.raises(ValueError, match="one input scaling"):
        EnsembleNet([a, b], np.zeros(2))
