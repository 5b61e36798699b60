"""Compiled loops over a batch of states, shape (B, n). Private; see ``planar``.

Each loop allocates one workspace and calls the single-state kernel per row.
"""

from __future__ import annotations

import numpy as np

from . import planar as k
from .planar import _jit


@_jit
def _work(n):
    return np.empty((k.MROW + n, n + 1))


@_jit
def fk(P, Q, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        k.fk(P, Q[b], out[b], w)


@_jit
def frames(P, Q, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        k.frames(P, Q[b], out[b], w)


@_jit
def joint_points(P, Q, out):
    n = Q.shape[1]
    w = _work(n)
    for b in range(Q.shape[0]):
        k.positions(P, Q[b], w)
        for j in range(n + 1):
            out[b, j, 0] = w[k.PX, j]
            out[b, j, 1] = w[k.PY, j]


@_jit
def jacobian(P, Q, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        k.jacobian(P, Q[b], out[b], w)


@_jit
def jacobian_dot(P, Q, QD, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        k.jacobian_dot(P, Q[b], QD[b], out[b], w)


@_jit
def com_jacobians(P, Q, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        k.com_jacobians(P, Q[b], out[b], w)


@_jit
def mass_matrix(P, Q, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        k.mass_matrix(P, Q[b], out[b], w)


@_jit
def gravity(P, g, Q, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        k.gravity(P, g, Q[b], out[b], w)


@_jit
def rnea(P, g, Q, QD, QDD, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        k.rnea(P, g, Q[b], QD[b], QDD[b], out[b], w)


@_jit
def coriolis_matrix(P, Q, QD, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        k.coriolis_matrix(P, Q[b], QD[b], out[b], w)


@_jit
def forward_dynamics(P, g, Q, QD, TAU, out):
    """Returns the index of the first row whose M is singular, or -1."""
    w = _work(Q.shape[1])
    bad = -1
    for b in range(Q.shape[0]):
        if not k.forward_dynamics(P, g, Q[b], QD[b], TAU[b], out[b], w) and bad < 0:
            bad = b
    return bad


@_jit
def kinetic_energy(P, Q, QD, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        out[b] = k.kinetic_energy(P, Q[b], QD[b], w)


@_jit
def potential_energy(P, g, Q, out):
    w = _work(Q.shape[1])
    for b in range(Q.shape[0]):
        out[b] = k.potential_energy(P, g, Q[b], w)
