"""The 3-link row loops of :mod:`planarm._kernels.batch` (which call the closed forms
directly) give the bits of the loops over ``planar``'s dispatching kernels, on random
arms and states, and a batch of another size still takes the dispatching loop."""

from __future__ import annotations

import numpy as np
import pytest

from planarm._kernels import batch as kb
from planarm import PlanarArm


def random_case(rng, B=64):
    L = rng.uniform(0.1, 2.0, 3)
    arm = PlanarArm(lengths=L, masses=rng.uniform(0.1, 5.0, 3), com=L * rng.uniform(0, 1, 3),
                    inertia=rng.uniform(0.01, 1.0, 3))
    Q, QD, X = (rng.uniform(-np.pi, np.pi, (B, 3)) for _ in range(3))
    return arm.params, 9.81, Q, QD, X


def both(name, *args, shape):
    """(3-link loop, dispatching loop) outputs of kernel ``name`` on ``args``."""
    outs = []
    for rows in (getattr(kb, f"_{name}_rows_3"), getattr(kb, f"_{name}_rows")):
        out = np.full(shape, np.nan)
        ret = rows(*args, out, kb._work(3))
        outs.append((out, ret))
    return outs


@pytest.mark.parametrize("seed", range(5))
def test_the_3_link_loops_equal_the_dispatching_ones_bit_for_bit(seed):
    P, g, Q, QD, X = random_case(np.random.default_rng(seed))
    B = Q.shape[0]
    cases = [("mass_matrix", (P, Q), (B, 3, 3)), ("gravity", (P, g, Q), (B, 3)),
             ("rnea", (P, g, Q, QD, X), (B, 3)),
             ("forward_dynamics", (P, g, Q, QD, X), (B, 3))]
    for name, args, shape in cases:
        (a, ra), (b, rb) = both(name, *args, shape=shape)
        assert np.isfinite(a).all(), name
        np.testing.assert_array_equal(a, b, err_msg=name)
        assert ra == rb


def test_the_public_functions_take_the_3_link_loop_and_others_the_dispatching_one():
    P, g, Q, _, _ = random_case(np.random.default_rng(9), B=4)
    out = np.empty((4, 3, 3))
    kb.mass_matrix(P, Q, out)
    assert kb._mass_matrix_rows_3.signatures
    P2 = P[:, :2].copy()
    out2 = np.empty((4, 2, 2))
    kb.mass_matrix(P2, Q[:, :2].copy(), out2)
    ref = np.empty((4, 2, 2))
    kb._mass_matrix_rows(P2, Q[:, :2].copy(), ref, kb._work(2))
    np.testing.assert_array_equal(out2, ref)
