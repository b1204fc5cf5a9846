"""Test-wide settings: one torch thread (2-core machines), deterministic numpy."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

try:  # torch is a dependency, but keep collection working without it
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover
    pass
