"""Test-wide settings: one torch thread (2-core machines), deterministic numpy."""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("OMP_NUM_THREADS", "1")
# the tests' core claims (policies/compute.claim_cores) stay apart from the machine's other commands
os.environ.setdefault("NPST_ROBOT_CORE_LOCKS", tempfile.mkdtemp(prefix="npst-robot-test-cores-"))

try:  # torch is a dependency, but keep collection working without it
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover
    pass
