"""Compiled loops over a batch of states, shape (B, n). Private; see ``planar``.

Each entry point (plain Python) allocates one workspace and hands it to a row loop
compiled, like the kernels, without reference counting: a row
then costs the single-state kernel plus a call, with no reference-count traffic
on the row views ``Q[b]`` (which cost as much as the closed-form kernels).
Inlining the kernels into the loops would save another ~5 ns a row and double
the compile time; the rows are C-contiguous, so a row's reads and writes are
sequential.

``mass_matrix``, ``gravity``, ``rnea`` and ``forward_dynamics`` of a 3-link arm
(the report's, the default) run a row loop that calls the 3-link closed form
directly: ``planar``'s kernels dispatch on ``n`` to the same closed forms, so the
numbers are the same bits, but compiling them compiles every branch (2, 3 and 4
links and the recursive algorithm), several times the compile of a first use.
"""

from __future__ import annotations

import numpy as np

from . import closed
from . import planar as k
from .fn import compiling
from .planar import _kernel


def _call(rows, label, n, *args):
    """``rows(*args, w)`` with a workspace ``w`` for ``n`` links; its first use in a
    process, if compiling takes more than a second, is announced on stderr
    (:func:`.fn.compiling`)."""
    if rows.signatures:
        return rows(*args, _work(n))
    with compiling(label):
        return rows(*args, _work(n))


def _work(n):
    """The planar kernels' workspace, allocated here: a compiled allocation needs
    NRT, and compiling it costs about a second of an entry point's first use."""
    return np.empty((k.MROW + n, n + 1))


@_kernel
def _fk_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.fk(P, Q[b], out[b], w)


def fk(P, Q, out):
    _call(_fk_rows, "the forward kinematics kernel", Q.shape[1], P, Q, out)


@_kernel
def _frames_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.frames(P, Q[b], out[b], w)


def frames(P, Q, out):
    _call(_frames_rows, "the frames kernel", Q.shape[1], P, Q, out)


@_kernel
def _joint_points_rows(P, Q, out, w):
    n = Q.shape[1]
    for b in range(Q.shape[0]):
        k.positions(P, Q[b], w)
        for j in range(n + 1):
            out[b, j, 0] = w[k.PX, j]
            out[b, j, 1] = w[k.PY, j]


def joint_points(P, Q, out):
    _call(_joint_points_rows, "the joint positions kernel", Q.shape[1], P, Q, out)


@_kernel
def _jacobian_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.jacobian(P, Q[b], out[b], w)


def jacobian(P, Q, out):
    _call(_jacobian_rows, "the Jacobian kernel", Q.shape[1], P, Q, out)


@_kernel
def _jacobian_dot_rows(P, Q, QD, out, w):
    for b in range(Q.shape[0]):
        k.jacobian_dot(P, Q[b], QD[b], out[b], w)


def jacobian_dot(P, Q, QD, out):
    _call(_jacobian_dot_rows, "the Jacobian-derivative kernel", Q.shape[1], P, Q, QD, out)


@_kernel
def _com_jacobians_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.com_jacobians(P, Q[b], out[b], w)


def com_jacobians(P, Q, out):
    _call(_com_jacobians_rows, "the centre-of-mass Jacobians kernel", Q.shape[1], P, Q, out)


@_kernel
def _mass_matrix_rows(P, Q, out, w):
    for b in range(Q.shape[0]):
        k.mass_matrix(P, Q[b], out[b], w)


@_kernel
def _mass_matrix_rows_3(P, Q, out, w):
    for b in range(Q.shape[0]):
        closed.mass_matrix_3(P, Q[b], out[b], w)


def mass_matrix(P, Q, out):
    rows = _mass_matrix_rows_3 if Q.shape[1] == 3 else _mass_matrix_rows
    _call(rows, "the mass-matrix kernel", Q.shape[1], P, Q, out)


@_kernel
def _gravity_rows(P, g, Q, out, w):
    for b in range(Q.shape[0]):
        k.gravity(P, g, Q[b], out[b], w)


@_kernel
def _gravity_rows_3(P, g, Q, out, w):
    for b in range(Q.shape[0]):
        closed.gravity_3(P, g, Q[b], out[b], w)


def gravity(P, g, Q, out):
    rows = _gravity_rows_3 if Q.shape[1] == 3 else _gravity_rows
    _call(rows, "the gravity kernel", Q.shape[1], P, g, Q, out)


@_kernel
def _rnea_rows(P, g, Q, QD, QDD, out, w):
    for b in range(Q.shape[0]):
        k.rnea(P, g, Q[b], QD[b], QDD[b], out[b], w)


@_kernel
def _rnea_rows_3(P, g, Q, QD, QDD, out, w):
    for b in range(Q.shape[0]):
        closed.rnea_3(P, g, Q[b], QD[b], QDD[b], out[b], w)


def rnea(P, g, Q, QD, QDD, out):
    rows = _rnea_rows_3 if Q.shape[1] == 3 else _rnea_rows
    _call(rows, "the inverse-dynamics kernel", Q.shape[1], P, g, Q, QD, QDD, out)


@_kernel
def _coriolis_matrix_rows(P, Q, QD, out, w):
    for b in range(Q.shape[0]):
        k.coriolis_matrix(P, Q[b], QD[b], out[b], w)


def coriolis_matrix(P, Q, QD, out):
    _call(_coriolis_matrix_rows, "the Coriolis-matrix kernel", Q.shape[1], P, Q, QD, out)


@_kernel
def _forward_dynamics_rows(P, g, Q, QD, TAU, out, w):
    bad = -1
    for b in range(Q.shape[0]):
        if not k.forward_dynamics(P, g, Q[b], QD[b], TAU[b], out[b], w) and bad < 0:
            bad = b
    return bad


@_kernel
def _forward_dynamics_rows_3(P, g, Q, QD, TAU, out, w):
    bad = -1
    for b in range(Q.shape[0]):
        if not closed.forward_dynamics_3(P, g, Q[b], QD[b], TAU[b], out[b], w) and bad < 0:
            bad = b
    return bad


def forward_dynamics(P, g, Q, QD, TAU, out):
    """Returns the index of the first row whose M is singular, or -1."""
    rows = _forward_dynamics_rows_3 if Q.shape[1] == 3 else _forward_dynamics_rows
    return _call(rows, "the forward-dynamics kernel", Q.shape[1], P, g, Q, QD, TAU, out)


@_kernel
def _kinetic_energy_rows(P, Q, QD, out, w):
    for b in range(Q.shape[0]):
        out[b] = k.kinetic_energy(P, Q[b], QD[b], w)


def kinetic_energy(P, Q, QD, out):
    _call(_kinetic_energy_rows, "the kinetic-energy kernel", Q.shape[1], P, Q, QD, out)


@_kernel
def _potential_energy_rows(P, g, Q, out, w):
    for b in range(Q.shape[0]):
        out[b] = k.potential_energy(P, g, Q[b], w)


def potential_energy(P, g, Q, out):
    _call(_potential_energy_rows, "the potential-energy kernel", Q.shape[1], P, g, Q, out)
