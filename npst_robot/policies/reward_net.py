"""The IRL reward network R_theta and its per-state input (phi, optionally the description)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from npst_robot.envs.latent import LatentSpace


class RewardNet(nn.Module):
    """R_theta: a small MLP from the per-state input (phi, optionally description) to a scalar."""

    def __init__(self, n_inputs: int, hidden=(32, 32)):
        super().__init__()
        self.n_inputs = int(n_inputs)
        self.hidden = tuple(int(h) for h in hidden)
        layers: list[nn.Module] = []
        width = self.n_inputs
        for h in self.hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, 1))
        self.mlp = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, n_inputs) -> (N,) rewards."""
        return self.mlp(x).squeeze(-1)


def net_inputs(latent: LatentSpace, use_description: bool) -> np.ndarray:
    """The reward network's input for every latent state: (S, k) or (S, k + d) float32."""
    x = np.asarray(latent.features, dtype=np.float32)
    if use_description:
        x = np.concatenate([x, np.asarray(latent.description, dtype=np.float32)], axis=1)
    return np.ascontiguousarray(x)


__all__ = ["RewardNet", "net_inputs"]
