"""An ensemble of M surrogates and the standard deviation of its answer (docs/method.md §4).

The M members are the method's d–16–2 network trained on the same split from M seeds. Their
mean is the answer; it is one d–(16·M)–2 network (the hidden layers side by side, the output
weights divided by M), so the exported graph keeps the one tanh layer the service's
positivity proof reads. The standard deviation of K̃ (dimensionless, per output) is

    σ² = σ_ens² + (r · K̃)²,

σ_ens the members' spread at that point (what the data do not pin down: large away from the
RVEs, where the members disagree) and r the relative RVE-to-RVE scatter that no input explains:
the root mean square of (K̃_RVE − K̃)/K̃ over the **validation** RVEs, less the spread's share
(a residual the fit cannot know, calibrated where early stopping looks, never on the test
split). The test split checks it: about 68 % of the held-out RVEs lie inside ±1σ when the σ is
right (the card records the fraction). Imports torch: training only.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .dataset import Split
from .model import SurrogateNet
from .train import TrainingResult, predict, train


class EnsembleNet(nn.Module):
    """Inputs [batch, d] (raw) → (K̃ mean [batch, 2], σ of K̃ [batch, 2])."""

    x_centre: torch.Tensor
    x_half_span: torch.Tensor
    residual: torch.Tensor

    def __init__(self, members: list[SurrogateNet], residual: np.ndarray):
        super().__init__()
        first = members[0]
        for m in members[1:]:
            if not (torch.equal(m.x_centre, first.x_centre)
                    and torch.equal(m.x_half_span, first.x_half_span)):
                raise ValueError("ensemble members must share one input scaling (one split)")
        self.size = len(members)
        self.register_buffer("x_centre", first.x_centre.clone())
        self.register_buffer("x_half_span", first.x_half_span.clone())
        self.register_buffer("residual", torch.tensor(np.asarray(residual, float),
                                                      dtype=torch.float32))
        width = sum(m.hidden.out_features for m in members)
        self.hidden = nn.Linear(first.hidden.in_features, width)
        self.out = nn.Linear(width, 2)  # the mean: output weights / M, biases averaged
        self.members_out = nn.Linear(width, 2 * self.size)  # block-diagonal: each member
        with torch.no_grad():
            self.hidden.weight.copy_(torch.cat([m.hidden.weight for m in members]))
            self.hidden.bias.copy_(torch.cat([m.hidden.bias for m in members]))
            self.out.weight.copy_(torch.cat([m.out.weight for m in members], dim=1)
                                  / self.size)
            self.out.bias.copy_(torch.stack([m.out.bias for m in members]).mean(0))
            self.members_out.weight.zero_()
            start = 0
            for i, m in enumerate(members):
                h = m.hidden.out_features
                self.members_out.weight[2 * i:2 * i + 2, start:start + h] = m.out.weight
                self.members_out.bias[2 * i:2 * i + 2] = m.out.bias
                start += h

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = torch.tanh(self.hidden((x - self.x_centre) / self.x_half_span))
        mean = self.out(h)
        each = self.members_out(h).reshape(-1, self.size, 2)
        spread = ((each - mean[:, None, :]) ** 2).sum(1) / max(self.size - 1, 1)
        return mean, torch.sqrt(spread + (self.residual * mean) ** 2)


def evaluate(model: EnsembleNet, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K̃ mean, σ) at x [m, d], float64 [m, 2] each."""
    with torch.no_grad():
        mean, sd = model(torch.tensor(np.asarray(x), dtype=torch.float32))
    return mean.double().numpy(), sd.double().numpy()


def calibrate_residual(members: list[SurrogateNet], x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """r per output (module docstring) from the validation rows x [m, d], y [m, 2]."""
    each = np.stack([predict(m, x) for m in members])  # [M, m, 2]
    mean = each.mean(0)
    spread2 = each.var(0, ddof=1) if len(members) > 1 else np.zeros_like(mean)
    excess = ((y - mean) ** 2 - spread2) / mean ** 2
    return np.sqrt(np.maximum(excess.mean(0), 0.0))


def coverage(model: EnsembleNet, x: np.ndarray, y: np.ndarray) -> dict:
    """Share of rows with |K̃_RVE − K̃| ≤ σ, per output and both (about 0.68 when σ is right
    for a normal error), and the mean |error|/σ."""
    mean, sd = evaluate(model, x)
    inside = np.abs(y - mean) <= sd
    return {"within_1sd_kxx": float(inside[:, 0].mean()),
            "within_1sd_kyy": float(inside[:, 1].mean()),
            "within_1sd": float(inside.mean()),
            "within_2sd": float((np.abs(y - mean) <= 2 * sd).mean()),
            "rows": int(len(y))}


def train_ensemble(split: Split, members: int = 5, seed: int = 0, epochs: int = 5000
                   ) -> tuple[EnsembleNet, list[TrainingResult]]:
    """M members from seeds seed … seed + M − 1 on ``split``, fused with their residual."""
    if members < 1:
        raise ValueError(f"an ensemble needs at least 1 member, got {members}")
    results = [train(split, seed=seed + i, epochs=epochs) for i in range(members)]
    nets = [r.model for r in results]
    residual = calibrate_residual(nets, split.x_val, split.y_val)
    return EnsembleNet(nets, residual).eval(), results
