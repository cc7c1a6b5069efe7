"""Fit the surrogate: RMSprop on MSE, full batch, up to ``epochs``, early stop on the
validation loss (patience, the best weights kept and the stop epoch reported). Deterministic
for a seed on one machine (one thread, deterministic algorithms)."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from .dataset import Split, r_squared, rmse
from .model import SurrogateNet


@dataclass
class TrainingResult:
    model: SurrogateNet
    history: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    wall_time_s: float = 0.0


def predict(model: SurrogateNet, x: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return model(torch.tensor(np.asarray(x), dtype=torch.float32)).double().numpy()


def train(split: Split, seed: int = 0, epochs: int = 5000, learning_rate: float = 3e-3,
          patience: int = 1000, hidden: int = 16) -> TrainingResult:
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    model = SurrogateNet(split.x_train.min(axis=0), split.x_train.max(axis=0), hidden)
    # targets scaled to unit variance for the loss; the scale is folded back into the output
    y_mean = split.y_train.mean(axis=0)
    y_std = split.y_train.std(axis=0)
    y_std = np.where(y_std > 0, y_std, 1.0)
    with torch.no_grad():
        model.out.bias.zero_()
    xt = torch.tensor(split.x_train, dtype=torch.float32)
    yt = torch.tensor((split.y_train - y_mean) / y_std, dtype=torch.float32)
    xv = torch.tensor(split.x_val, dtype=torch.float32)
    yv = torch.tensor((split.y_val - y_mean) / y_std, dtype=torch.float32)
    optimizer = torch.optim.RMSprop(model.parameters(), lr=learning_rate)
    loss_fn = torch.nn.MSELoss()
    history: dict[str, list[float]] = {"train_loss": [], "val_loss": []}
    best, best_state, best_epoch = np.inf, None, 0
    for epoch in range(epochs):
        optimizer.zero_grad()
        loss = loss_fn(model(xt), yt)
        loss.backward()
        optimizer.step()
        with torch.no_grad():
            val = float(loss_fn(model(xv), yv))
        history["train_loss"].append(float(loss.detach()))
        history["val_loss"].append(val)
        if val < best:
            best, best_epoch = val, epoch
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
        elif epoch - best_epoch > patience:
            break
    assert best_state is not None  # the first epoch always improves on inf
    model.load_state_dict(best_state)
    with torch.no_grad():  # fold the target scaling into the last layer
        scale = torch.tensor(y_std, dtype=torch.float32)
        model.out.weight.mul_(scale[:, None])
        model.out.bias.mul_(scale).add_(torch.tensor(y_mean, dtype=torch.float32))
    metrics: dict[str, Any] = {}
    parts = [("train", split.x_train, split.y_train), ("validation", split.x_val, split.y_val)]
    if len(split.y_test):  # RVEs that neither the fit nor its early stop ever saw
        parts.append(("test", split.x_test, split.y_test))
    for name, x, y in parts:
        y_hat = predict(model, x)
        r2, err = r_squared(y, y_hat), rmse(y, y_hat)
        metrics[name] = {"r2_kxx": float(r2[0]), "r2_kyy": float(r2[1]),
                         "rmse_kxx": float(err[0]), "rmse_kyy": float(err[1]),
                         "rows": int(len(y))}
    metrics["best_epoch"] = best_epoch
    metrics["epochs_run"] = len(history["train_loss"])
    metrics["final_train_loss"] = history["train_loss"][best_epoch]
    metrics["final_val_loss"] = history["val_loss"][best_epoch]
    return TrainingResult(model=model, history=history, metrics=metrics,
                          settings={"seed": seed, "epochs": epochs, "learning_rate": learning_rate,
                                    "patience": patience, "hidden": hidden,
                                    "optimizer": "RMSprop", "loss": "MSE (targets standardized)",
                                    "batch": "full"},
                          wall_time_s=time.perf_counter() - t0)
