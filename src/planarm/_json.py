"""Strict JSON (RFC 8259): what the command line's ``--json`` and the report write."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def strict(value: Any) -> Any:
    """``value`` with every non-finite float (NaN, inf: a settling time never reached,
    a metric of a failed scenario) as None, and numpy scalars and arrays as Python
    values."""
    if isinstance(value, dict):
        return {str(k): strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(data: Any, **options: Any) -> str:
    """``json.dumps`` of :func:`strict` ``data``: ``null`` for NaN and infinities, never
    ``NaN`` or ``Infinity``."""
    return json.dumps(strict(data), allow_nan=False, **options)
