"""Early stopping: the fit stops `patience` epochs after the best validation loss and keeps
the best weights (services/training/train.py)."""
import numpy as np
import pytest

from grainheat.services.training.dataset import Split


def test_stops_after_patience_and_keeps_the_best_weights():
    """Validation targets that contradict the training ones (y_val = −y_train's law): the
    validation loss has a minimum early and rises after it, so training stops at
    best + patience + 2 epochs (the loop breaks when epoch − best > patience), long before
    `epochs`; the model returned reproduces the validation loss recorded at the best epoch
    (float32 arithmetic: 1e-5 relative)."""
    torch = pytest.importorskip("torch")
    from grainheat.services.training.train import predict, train

    rng = np.random.default_rng(0)
    x = np.column_stack([rng.uniform(0.1, 0.18, 80), rng.uniform(-0.09, 0.09, 80)])
    law = np.column_stack([0.2 + 2 * x[:, 1], 0.2 - 2 * x[:, 1]])
    xv = np.column_stack([rng.uniform(0.1, 0.18, 20), rng.uniform(-0.09, 0.09, 20)])
    yv = np.column_stack([0.2 - 2 * xv[:, 1], 0.2 + 2 * xv[:, 1]])  # the opposite law
    split = Split(x, law, xv, yv, np.arange(80).astype(str), np.arange(20).astype(str))
    patience, epochs = 30, 3000
    result = train(split, seed=1, epochs=epochs, learning_rate=1e-2, patience=patience)
    m = result.metrics
    assert m["epochs_run"] == m["best_epoch"] + patience + 2 < epochs
    val = np.asarray(result.history["val_loss"])
    assert val[m["best_epoch"]] == val.min() and val[-1] > val.min()
    y_std = law.std(axis=0)
    mse = float(np.mean(((predict(result.model, xv) - yv) / y_std) ** 2))
    assert mse == pytest.approx(val[m["best_epoch"]], rel=1e-5)
    assert torch is not None
