"""The paper's three Q-network architectures (docs/architecture.md, "The paper's parts"; docs/learning.md).

- DQN:  conv(32, 8, s4) conv(64, 4, s2) conv(64, 3, s1) fc512 fc|A|  (Mnih et al. 2015)
- SQN:  conv(32, 8, s4) fc512 fc|A|                                   (the paper's shallow net)
- DRQN: conv(32, 8, s4) conv(64, 4, s2) conv(64, 3, s1) LSTM256 fc|A|, one frame in

Keras "same" padding: PyTorch refuses ``padding='same'`` for strided
convolutions, and Keras' "same" for these kernels on 80x80 and 16x16 inputs
equals symmetric padding 2 / 1 / 1 (feature maps 20-10-10 and 4-2-2).
ReLU activations; weights drawn from a normal distribution (He-normal scale;
the paper says only "Normal distribution"), biases zero.

Inputs are channels-first float tensors: (B, C, H, W) for DQN/SQN with C the
stacked frames, (B, T, 1, H, W) for DRQN sequences.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from npst_robot.vocab import ARCHS as ARCHITECTURES, check_arch

CONV_SPECS = ((32, 8, 4, 2), (64, 4, 2, 1), (64, 3, 1, 1))  # channels, kernel, stride, padding


def conv_out(size: int, kernel: int, stride: int, padding: int) -> int:
    return (size + 2 * padding - kernel) // stride + 1


def _conv_stack(in_channels: int, n_layers: int) -> nn.Sequential:
    layers, c = [], in_channels
    for out, k, s, p in CONV_SPECS[:n_layers]:
        layers += [nn.Conv2d(c, out, k, stride=s, padding=p), nn.ReLU()]
        c = out
    return nn.Sequential(*layers)


def feature_map_sizes(input_size: int, n_layers: int = 3) -> list[int]:
    sizes, s = [], input_size
    for _, k, st, p in CONV_SPECS[:n_layers]:
        s = conv_out(s, k, st, p)
        sizes.append(s)
    return sizes


def _init(module: nn.Module) -> None:
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
            nn.init.zeros_(m.bias)
        elif isinstance(m, nn.LSTM):
            for name, p in m.named_parameters():
                if "weight" in name:
                    nn.init.normal_(p, std=1.0 / math.sqrt(m.hidden_size))
                else:
                    nn.init.zeros_(p)


class ConvQNet(nn.Module):
    """DQN (3 conv layers) or SQN (1 conv layer) on a stack of frames."""

    recurrent = False

    def __init__(self, in_channels: int, input_size: int, n_actions: int, n_conv: int):
        super().__init__()
        self.convs = _conv_stack(in_channels, n_conv)
        side = feature_map_sizes(input_size, n_conv)[-1]
        flat = CONV_SPECS[n_conv - 1][0] * side * side
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(flat, 512), nn.ReLU(), nn.Linear(512, n_actions))
        _init(self)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.convs(x))


def kept_rows(lengths, t: int) -> torch.Tensor:
    """Rows of a (B*T)-flattened batch of windows that are real: step k of window b for k <= lengths[b].

    Computed where ``lengths`` lives (a NumPy array counts as CPU), so CPU lengths
    need no wait on a GPU.
    """
    lengths = torch.as_tensor(lengths)
    steps = torch.arange(t, device=lengths.device)
    return (steps[None, :] <= lengths[:, None]).reshape(-1).nonzero().squeeze(1)


class DRQN(nn.Module):
    """Conv stack on one frame per step, then an LSTM(256) and a linear head."""

    recurrent = True

    def __init__(self, input_size: int, n_actions: int, hidden: int = 256):
        super().__init__()
        self.convs = _conv_stack(1, 3)
        side = feature_map_sizes(input_size, 3)[-1]
        self.flat = CONV_SPECS[2][0] * side * side
        self.lstm = nn.LSTM(self.flat, hidden, batch_first=True)
        self.head = nn.Linear(hidden, n_actions)
        _init(self)

    def forward(self, x: torch.Tensor, hidden=None):
        """x: (B, T, 1, H, W) -> (q (B, T, A), hidden). A 4-D (B, 1, H, W) input is one step."""
        single = x.dim() == 4
        if single:
            x = x.unsqueeze(1)
        b, t = x.shape[:2]
        feats = self.convs(x.reshape(b * t, *x.shape[2:])).reshape(b, t, self.flat)
        out, hidden = self.lstm(feats, hidden)
        q = self.head(out)
        return (q[:, 0] if single else q), hidden

    def unroll(self, x: torch.Tensor, lengths: torch.Tensor | np.ndarray | None = None) -> torch.Tensor:
        """Q-values of windows from the zero state: x (B, T, 1, H, W) -> (B, T, A); the training path.

        The same function as :meth:`forward`. When the LSTM's input is wider than its
        state (catch: 6400 features into 256), the input projection of all B*T steps is
        one matrix product (in bf16 under autocast) and only the small recurrence runs
        step by step, in fp32; otherwise (grid: 256 into 256) nn.LSTM's own kernel is faster.

        ``lengths`` (B,): window b's frames after ``lengths[b]`` are padding. The convs
        and the input projection then skip them, and their features are zero: the
        Q-values at every step up to ``lengths[b]`` are unchanged (the LSTM runs
        forward in time), those after it are not meaningful and must be masked out.
        Lengths on the CPU (as the training path passes them) keep a GPU from waiting
        in mid-update for the count of kept frames.
        """
        b, t = x.shape[:2]
        frames = x.reshape(b * t, *x.shape[2:])
        keep = None
        if lengths is None:
            feats = self.convs(frames).reshape(b * t, self.flat)
        else:
            keep = kept_rows(lengths, t).to(x.device, non_blocking=True)
            feats = self.convs(frames.index_select(0, keep)).reshape(len(keep), self.flat)
        if self.lstm.input_size <= self.lstm.hidden_size:
            if keep is not None:
                feats = feats.new_zeros(b * t, self.flat).index_copy(0, keep, feats)
            out, _ = self.lstm(feats.reshape(b, t, self.flat))
            return self.head(out)
        lstm = self.lstm
        gates_x = F.linear(feats, lstm.weight_ih_l0, lstm.bias_ih_l0 + lstm.bias_hh_l0)
        if keep is not None:
            gates_x = gates_x.new_zeros(b * t, gates_x.shape[1]).index_copy(0, keep, gates_x)
        gates_x = gates_x.reshape(b, t, -1).float()
        device_type = gates_x.device.type
        with torch.autocast(device_type, enabled=False):
            h = gates_x.new_zeros(b, lstm.hidden_size)
            c = torch.zeros_like(h)
            w_hh = lstm.weight_hh_l0.float()
            outs = []
            for step in range(t):
                i, f, g, o = (gates_x[:, step] + F.linear(h, w_hh)).chunk(4, 1)
                c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
                h = torch.sigmoid(o) * torch.tanh(c)
                outs.append(h)
        return self.head(torch.stack(outs, 1))


def build_qnet(arch: str, obs_shape: tuple[int, ...], n_actions: int) -> nn.Module:
    """A Q-network for observations of shape (C, H, W) (C = stacked frames; 1 for DRQN)."""
    check_arch(arch)
    if len(obs_shape) != 3 or obs_shape[1] != obs_shape[2]:
        raise ValueError(f"obs_shape must be (frames, size, size), got {tuple(obs_shape)}")
    c, size, _ = obs_shape
    if arch == "drqn":
        if c != 1:
            raise ValueError(f"DRQN takes one frame per step (obs_shape (1, H, W)), got {c} frames")
        return DRQN(size, n_actions)
    return ConvQNet(c, size, n_actions, 3 if arch == "dqn" else 1)


def n_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


def default_frames(arch: str) -> int:
    """The paper's input: 4 stacked frames, 1 for DRQN."""
    return 1 if check_arch(arch) == "drqn" else 4
