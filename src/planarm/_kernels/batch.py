"""Compiled loops over a batch of states, shape (B, n). Private; see ``planar``.

Each entry point allocates one workspace (so it is compiled with NRT) and hands
it to a row loop compiled, like the kernels, without reference counting: a row
then costs the single-state kernel plus a call, with no reference-count traffic
on the row views ``Q[b]`` (which cost as much as the closed-form kernels).
Inlining the kernels into the loops would save another ~5 ns a row and double
the compile time; the rows are C-contiguous, so a row's reads and writes are
sequential.
"""

from __future__ import annotations

import numpy as np

from . import planar as k
from .planar import _jit, _kernel


@_jit
def _work(n):
    return np.empty((k.MROW + n, n + 1))


@_kernel
def _fk_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.fk(P, Q[b], out[b], w)


@_jit
def fk(P, Q, out):
    _fk_rows(P, Q, out, _work(Q.shape[1]))


@_kernel
def _frames_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.frames(P, Q[b], out[b], w)


@_jit
def frames(P, Q, out):
    _frames_rows(P, Q, out, _work(Q.shape[1]))


@_kernel
def _joint_points_rows(P, Q, out, w):
    n = Q.shape[1]
    for b in range(Q.shape[0]):
        k.positions(P, Q[b], w)
        for j in range(n + 1):
            out[b, j, 0] = w[k.PX, j]
            out[b, j, 1] = w[k.PY, j]


@_jit
def joint_points(P, Q, out):
    _joint_points_rows(P, Q, out, _work(Q.shape[1]))


@_kernel
def _jacobian_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.jacobian(P, Q[b], out[b], w)


@_jit
def jacobian(P, Q, out):
    _jacobian_rows(P, Q, out, _work(Q.shape[1]))


@_kernel
def _jacobian_dot_rows(P, Q, QD, out, w):
    for b in range(Q.shape[0]):
        k.jacobian_dot(P, Q[b], QD[b], out[b], w)


@_jit
def jacobian_dot(P, Q, QD, out):
    _jacobian_dot_rows(P, Q, QD, out, _work(Q.shape[1]))


@_kernel
def _com_jacobians_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.com_jacobians(P, Q[b], out[b], w)


@_jit
def com_jacobians(P, Q, out):
    _com_jacobians_rows(P, Q, out, _work(Q.shape[1]))


@_kernel
def _mass_matrix_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.mass_matrix(P, Q[b], out[b], w)


@_jit
def mass_matrix(P, Q, out):
    _mass_matrix_rows(P, Q, out, _work(Q.shape[1]))


@_kernel
def _gravity_rows(P, g, Q, out, w):
    for b in range(Q.shape[0]):
        k.gravity(P, g, Q[b], out[b], w)


@_jit
def gravity(P, g, Q, out):
    _gravity_rows(P, g, Q, out, _work(Q.shape[1]))


@_kernel
def _rnea_rows(P, g, Q, QD, QDD, out, w):
    for b in range(Q.shape[0]):
        k.rnea(P, g, Q[b], QD[b], QDD[b], out[b], w)


@_jit
def rnea(P, g, Q, QD, QDD, out):
    _rnea_rows(P, g, Q, QD, QDD, out, _work(Q.shape[1]))


@_kernel
def _coriolis_matrix_rows(P, Q, QD, out, w):
    for b in range(Q.shape[0]):
        k.coriolis_matrix(P, Q[b], QD[b], out[b], w)


@_jit
def coriolis_matrix(P, Q, QD, out):
    _coriolis_matrix_rows(P, Q, QD, out, _work(Q.shape[1]))


@_kernel
def _forward_dynamics_rows(P, g, Q, QD, TAU, out, w):
    bad = -1
    for b in range(Q.shape[0]):
        if not k.forward_dynamics(P, g, Q[b], QD[b], TAU[b], out[b], w) and bad < 0:
            bad = b
    return bad


@_jit
def forward_dynamics(P, g, Q, QD, TAU, out):
    """Returns the index of the first row whose M is singular, or -1."""
    return _forward_dynamics_rows(P, g, Q, QD, TAU, out, _work(Q.shape[1]))


@_kernel
def _kinetic_energy_rows(P, Q, QD, out, w):
    for b in range(Q.shape[0]):
        out[b] = k.kinetic_energy(P, Q[b], QD[b], w)


@_jit
def kinetic_energy(P, Q, QD, out):
    _kinetic_energy_rows(P, Q, QD, out, _work(Q.shape[1]))


@_kernel
def _potential_energy_rows(P, g, Q, out, w):
    for b in range(Q.shape[0]):
        out[b] = k.potential_energy(P, g, Q[b], w)


@_jit
def potential_energy(P, g, Q, out):
    _potential_energy_rows(P, g, Q, out, _work(Q.shape[1]))
