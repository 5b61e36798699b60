"""Random arm parameters for the kernel tests (imported by path: pytest runs in
importlib mode)."""

from __future__ import annotations

import numpy as np


def random_arm(rng: np.random.Generator, n: int) -> tuple[np.ndarray, float]:
    """``(P, g)``: the kernels' parameter array (4, n) of a random arm (lengths, masses,
    centres of mass within the links, inertias about the centre of mass) and gravity."""
    a = rng.uniform(0.3, 1.5, n)
    m = rng.uniform(0.3, 3.0, n)
    r = a * rng.uniform(0.05, 0.95, n)
    J = m * a * a / 12.0 * rng.uniform(0.2, 2.0, n)
    return np.ascontiguousarray(np.stack([a, m, r, J])), float(rng.uniform(0.0, 20.0))
