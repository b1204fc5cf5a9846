"""Turning numpy-laden values into plain JSON values (shared by every layer)."""

from __future__ import annotations

import math

import numpy as np


def to_jsonable(value):
    """dicts, lists, tuples, numpy arrays and scalars -> plain JSON values.

    Non-finite floats become None, so the result always serialises as valid JSON.
    """
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
