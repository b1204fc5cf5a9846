"""NPST's content batch and its losses: the visited states' inputs with the content (and style) net's
values for them (:class:`Recent`), G's values on the batch, and the losses the content step minimises and
the ratio and agreement style steps hold (:mod:`npst_robot.policies.npst` runs the loop).

The batch is the most recent ``batch_size`` visited states (the current one last), after the content
net's own greedy episode when anchored; ``advantage`` centres every state's values on their mean over
the actions; a recency half-life weighs the states by age. A DRQN batch is a sequence, re-run through G
from the hidden state G reaches over the episode's earlier frames.
"""

from __future__ import annotations

import numpy as np
import torch

class Recent:
    """The visited states' network inputs and C's targets for them."""

    def __init__(self, device: torch.device | str = "cpu"):
        self.inputs: list[torch.Tensor] = []  # (k, H, W) per state, on the nets' device
        self.q_c: list[torch.Tensor] = []  # (A,) per state, on the nets' device
        self.q_s: list[torch.Tensor] = []  # the style net's values (ratio objective only)
        self.device = torch.device(device)
        self.anchor: tuple[torch.Tensor, torch.Tensor, torch.Tensor | None] | None = None
        """content_anchor: (inputs (T, k, H, W), C's values (T, A), S's values or None) of C's own episode."""
        self.reference_loss: float | None = None
        """ratio_reference content_path: S's content loss on C's own episode (fixed for the run)."""

    def add(self, x: torch.Tensor, q_c: np.ndarray, q_s: np.ndarray | None = None) -> None:
        self.inputs.append(x[0].to(self.device))
        self.q_c.append(torch.as_tensor(q_c, dtype=torch.float32, device=self.device))
        if q_s is not None:
            self.q_s.append(torch.as_tensor(q_s, dtype=torch.float32, device=self.device))


def g_outputs(net, recent: Recent, batch_size: int, recurrent: bool) -> torch.Tensor:
    """G's Q-values on the content batch (with gradients), shape (B, A)."""
    n = len(recent.inputs)
    start = max(0, n - batch_size)
    if not recurrent:
        return net(torch.stack(recent.inputs[start:]))
    hidden = None
    if start > 0:
        with torch.no_grad():
            _, hidden = net(torch.stack(recent.inputs[:start])[None], None)
    q, _ = net(torch.stack(recent.inputs[start:])[None], hidden)
    return q[0]


def centred(q: torch.Tensor, content_loss: str) -> torch.Tensor:
    """advantage: each state's values minus their mean over actions; q: unchanged."""
    return q - q.mean(dim=-1, keepdim=True) if content_loss == "advantage" else q


def batch_values(net, recent: Recent, batch_size: int, recurrent: bool,
           content_loss: str = "q") -> tuple[torch.Tensor, torch.Tensor]:
    """(G's values, C's values) on the content batch: the recent states, after C's own episode if anchored."""
    q, target = g_outputs(net, recent, batch_size, recurrent), torch.stack(recent.q_c[-batch_size:])
    if recent.anchor is not None:
        inputs, q_c, _ = recent.anchor
        q_anchor = net(inputs[None], None)[0][0] if recurrent else net(inputs)
        q, target = torch.cat([q_anchor, q]), torch.cat([q_c, target])
    return centred(q, content_loss), centred(target, content_loss)


def recency_weights(n: int, half_life: float, device=None) -> torch.Tensor | None:
    """The batch's state weights, oldest first, summing to 1: 0.5 ** (age / half_life), the newest
    state's age 0; None (uniform) for half_life 0."""
    if half_life <= 0:
        return None
    age = torch.arange(n - 1, -1, -1, dtype=torch.float32, device=device)
    w = torch.pow(0.5, age / float(half_life))
    return w / w.sum()


def mse(q: torch.Tensor, target: torch.Tensor, half_life: float = 0.0) -> torch.Tensor:
    """MSE over the batch's states and actions; with a half-life, a recency-weighted mean over the
    states of the per-state MSE (uniform weights give the plain MSE)."""
    w = recency_weights(q.shape[0], half_life, q.device)
    if w is None:
        return torch.nn.functional.mse_loss(q, target)
    return torch.sum(w * torch.mean((q - target) ** 2, dim=-1))


def style_net_loss(recent: Recent, batch_size: int, content_loss: str = "q", half_life: float = 0.0) -> float:
    """The content loss of S itself on the content batch (S's values walk alongside G, as C's do);
    with a fixed reference (``recent.reference_loss``, ratio_reference content_path) that number."""
    if recent.reference_loss is not None:
        return recent.reference_loss
    q_s, q_c = torch.stack(recent.q_s[-batch_size:]), torch.stack(recent.q_c[-batch_size:])
    if recent.anchor is not None:
        q_s, q_c = torch.cat([recent.anchor[2], q_s]), torch.cat([recent.anchor[1], q_c])
    return float(mse(centred(q_s, content_loss), centred(q_c, content_loss), half_life))


@torch.no_grad()
def content_loss_now(gen, recent: Recent, batch_size: int, recurrent: bool) -> float:
    """MSE(q_G, q_C) at the newest state with G's current weights."""
    q_now = g_outputs(gen, recent, batch_size, recurrent)[-1]
    return float(torch.mean((q_now - recent.q_c[-1]) ** 2))


@torch.no_grad()
def batch_content_loss(gen, recent: Recent, batch_size: int, recurrent: bool, content_loss: str = "q",
                        half_life: float = 0.0) -> float:
    """The content step's loss over the content batch with G's current weights."""
    return float(mse(*batch_values(gen, recent, batch_size, recurrent, content_loss), half_life))


@torch.no_grad()
def disagreement(gen, recent: Recent, batch_size: int, recurrent: bool) -> float:
    """The share of the content batch's states where G's greedy action is not C's."""
    q, target = batch_values(gen, recent, batch_size, recurrent)
    return float((q.argmax(-1) != target.argmax(-1)).float().mean())


__all__ = ["Recent", "batch_content_loss", "batch_values", "centred", "content_loss_now", "disagreement", "g_outputs",
           "mse", "recency_weights", "style_net_loss"]
