"""The surrogate Ψ: (η, f, …) → (K̃xx, K̃yy), d–16–2 for d inputs (the method's 2–16–2 on
(η, f)), tanh hidden layer, linear outputs (docs/method.md §4).

The input scaling (to [−1, 1] over the training ranges) is part of the module, so the
exported graph takes raw (η, f). Imports torch: training only.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn


class SurrogateNet(nn.Module):
    x_centre: torch.Tensor  # registered buffers: the input scaling travels with the graph
    x_half_span: torch.Tensor

    def __init__(self, x_min: np.ndarray, x_max: np.ndarray, hidden: int = 16):
        super().__init__()
        span = np.where(np.asarray(x_max) > np.asarray(x_min),
                        np.asarray(x_max) - np.asarray(x_min), 1.0)
        self.register_buffer("x_centre", torch.tensor((np.asarray(x_max) + np.asarray(x_min)) / 2,
                                                      dtype=torch.float32))
        self.register_buffer("x_half_span", torch.tensor(span / 2, dtype=torch.float32))
        self.hidden = nn.Linear(len(span), hidden)
        self.out = nn.Linear(hidden, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        z = (x - self.x_centre) / self.x_half_span
        return self.out(torch.tanh(self.hidden(z)))
