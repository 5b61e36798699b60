"""Compiled kinematics and dynamics of a planar revolute chain, any n.

Private. Every kernel takes plain float64 arrays:

* ``P``  shape (4, n): rows lengths, masses, com distance, inertia about the COM
  (``PlanarArm.params``);
* ``g``  gravity [m/s^2] along -y;
* ``q, qd, qdd, tau`` shape (n,);
* ``w``  a workspace of shape ``work_shape(n)`` owned by the caller.

Outputs are written into arrays passed by the caller; nothing is allocated, so
the simulation loops can call these kernels per step. Public callers go through
:mod:`planarm.kinematics` and :mod:`planarm.dynamics`, which validate input.

Algorithms (all O(n^2) or better, no Python per evaluation):

* positions: absolute angles ``th_k = q_1 + ... + q_k``, joint points ``p_k``,
  centres of mass ``c_k``;
* mass matrix: composite rigid bodies. With ``mb_j, h_j, Ib_j`` the mass, first
  moment about ``p_j`` and inertia about ``p_j`` of links ``j..n``,
  ``M_ij = Ib_j + (p_j - p_i) . h_j`` for ``i <= j``;
* gravity: ``G_i = g * h_i,x``;
* inverse dynamics: planar recursive Newton-Euler, gravity as a base
  acceleration ``(0, g)``;
* Coriolis matrix: ``C = sum_k m_k Jv_k^T dJv_k/dt`` (the Jacobians of the
  angular velocities are constant in the plane), which equals the
  Christoffel-symbol matrix of the report's section 2.1.3; evaluated with
  suffix sums in O(n^2);
* forward dynamics: ``M qdd = tau - (C qd + G)`` by an in-place Cholesky solve.

For n in ``closed.SIZES`` (2, 3, 4) ``mass_matrix``, ``gravity``, ``rnea`` and
``forward_dynamics`` dispatch to the SymPy-generated closed forms of
:mod:`.closed` (same signatures, the same results to rounding); the
``*_general`` kernels are the recursive algorithms above for any n, the fallback
and the cross-check of the closed forms (``tests/test_kernels_generated.py``).
``gravity_cs``, ``rnea_cs`` and ``forward_dynamics_cs`` take the cosines and sines
of the absolute angles (``cs`` (2, n)) instead of ``q``, for callers that have them
already (the simulator shares them between the control law and the plant).

Workspace: ``positions`` fills the rows ``TH, CO, SI, PX, PY, CX, CY`` (and
``fk``, ``frames``, ``jacobian``, ``jacobian_dot``, ``com_jacobians``,
``coriolis_matrix`` and the energies, which call it, leave them so);
``velocities`` fills ``OM, VPX, VPY, VCX, VCY``. The dynamics kernels
(``mass_matrix``, ``gravity``, ``rnea``, ``forward_dynamics``) use ``w`` as
scratch and leave it unspecified: the closed forms do not touch it. Call
``positions`` for the points.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import closed

# workspace rows
TH, CO, SI, PX, PY, CX, CY, OM, VPX, VPY, VCX, VCY = range(12)
APX, APY, ACX, ACY, FX, FY, NZ, MB, HX, HY, IB, AL = range(12, 24)
RHS, SCR = 24, 25
MROW = 26  # rows MROW .. MROW+n-1 hold an n x n scratch matrix

#: options for compiled code that allocates (the batch loops, the simulator)
_jit = nb.njit(cache=True, nogil=True, boundscheck=False)
#: the kernels allocate nothing, so they are compiled without NRT reference
#: counting: with it, numba increfs every array argument on entry and decrefs it
#: on exit, and its pruning pass cannot remove the pairs once a function has a
#: branch around a loop or a call (the dispatch on n below); the atomic updates
#: cost ~10 ns per array, as much as the closed-form arithmetic
_kernel = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False)
#: building blocks, inlined into the kernels that call them
_inline = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False, inline="always")


def work_shape(n: int) -> tuple[int, int]:
    """Shape of the workspace the kernels of an n-link arm need."""
    return (MROW + n, n + 1)


@_kernel
def positions(P, q, w):
    """Absolute angles, joint points p_0..p_n and COM points into ``w``."""
    n = q.shape[0]
    th = 0.0
    for k in range(n):
        th += q[k]
        w[TH, k] = th
        w[CO, k] = np.cos(th)
        w[SI, k] = np.sin(th)
    _points(P, n, w)


@_kernel
def positions_cs(P, q, cs, w):
    """:func:`positions` given ``cs`` (2, n), the cosines and sines of q's absolute
    angles (as a caller computed them, ``cos``/``sin`` of the same sums): the same
    numbers without evaluating them again."""
    n = q.shape[0]
    th = 0.0
    for k in range(n):
        th += q[k]
        w[TH, k] = th
        w[CO, k] = cs[0, k]
        w[SI, k] = cs[1, k]
    _points(P, n, w)


@_inline
def _points(P, n, w):
    """Joint and COM points into ``w`` from the cosines and sines in rows CO, SI."""
    px = 0.0
    py = 0.0
    w[PX, 0] = 0.0
    w[PY, 0] = 0.0
    for k in range(n):
        c = w[CO, k]
        s = w[SI, k]
        w[CX, k] = px + P[2, k] * c
        w[CY, k] = py + P[2, k] * s
        px += P[0, k] * c
        py += P[0, k] * s
        w[PX, k + 1] = px
        w[PY, k + 1] = py


@_kernel
def velocities(P, qd, w):
    """Link angular velocities and point velocities into ``w`` (after positions)."""
    n = qd.shape[0]
    om = 0.0
    vx = 0.0
    vy = 0.0
    w[VPX, 0] = 0.0
    w[VPY, 0] = 0.0
    for k in range(n):
        om += qd[k]
        w[OM, k] = om
        c = w[CO, k]
        s = w[SI, k]
        w[VCX, k] = vx - om * P[2, k] * s
        w[VCY, k] = vy + om * P[2, k] * c
        vx -= om * P[0, k] * s
        vy += om * P[0, k] * c
        w[VPX, k + 1] = vx
        w[VPY, k + 1] = vy


@_kernel
def fk(P, q, out, w):
    """End-effector pose (x, y, phi) into ``out`` (3,)."""
    n = q.shape[0]
    positions(P, q, w)
    out[0] = w[PX, n]
    out[1] = w[PY, n]
    out[2] = w[TH, n - 1]


@_kernel
def frames(P, q, T, w):
    """Homogeneous DH transforms T_0^0 .. T_n^0 into ``T`` (n+1, 4, 4)."""
    n = q.shape[0]
    positions(P, q, w)
    for k in range(n + 1):
        for i in range(4):
            for j in range(4):
                T[k, i, j] = 0.0
        if k == 0:
            c = 1.0
            s = 0.0
        else:
            c = w[CO, k - 1]
            s = w[SI, k - 1]
        T[k, 0, 0] = c
        T[k, 0, 1] = -s
        T[k, 1, 0] = s
        T[k, 1, 1] = c
        T[k, 2, 2] = 1.0
        T[k, 3, 3] = 1.0
        T[k, 0, 3] = w[PX, k]
        T[k, 1, 3] = w[PY, k]


@_kernel
def jacobian(P, q, J, w):
    """End-effector Jacobian (3, n), rows x, y, phi."""
    n = q.shape[0]
    positions(P, q, w)
    ex = w[PX, n]
    ey = w[PY, n]
    for j in range(n):
        J[0, j] = -(ey - w[PY, j])
        J[1, j] = ex - w[PX, j]
        J[2, j] = 1.0


@_kernel
def jacobian_dot(P, q, qd, Jd, w):
    """Time derivative of the end-effector Jacobian (3, n)."""
    n = q.shape[0]
    positions(P, q, w)
    velocities(P, qd, w)
    vex = w[VPX, n]
    vey = w[VPY, n]
    for j in range(n):
        Jd[0, j] = -(vey - w[VPY, j])
        Jd[1, j] = vex - w[VPX, j]
        Jd[2, j] = 0.0


@_kernel
def com_jacobians(P, q, Jc, w):
    """Jacobians of the link centres of mass, (n, 3, n): rows x, y, link angle."""
    n = q.shape[0]
    positions(P, q, w)
    for k in range(n):
        for j in range(n):
            if j <= k:
                Jc[k, 0, j] = -(w[CY, k] - w[PY, j])
                Jc[k, 1, j] = w[CX, k] - w[PX, j]
                Jc[k, 2, j] = 1.0
            else:
                Jc[k, 0, j] = 0.0
                Jc[k, 1, j] = 0.0
                Jc[k, 2, j] = 0.0


@_inline
def composites(P, w):
    """Composite mass, first moment about p_j and inertia about p_j of links j..n."""
    n = P.shape[1]
    mb = 0.0
    hx = 0.0
    hy = 0.0
    ib = 0.0
    for j in range(n - 1, -1, -1):
        c = w[CO, j]
        s = w[SI, j]
        a = P[0, j]
        m = P[1, j]
        r = P[2, j]
        # shift the composite of links j+1..n from p_{j+1} to p_j
        ib = ib + 2.0 * a * (c * hx + s * hy) + mb * a * a
        hx = hx + mb * a * c
        hy = hy + mb * a * s
        # add link j
        ib += P[3, j] + m * r * r
        hx += m * r * c
        hy += m * r * s
        mb += m
        w[MB, j] = mb
        w[HX, j] = hx
        w[HY, j] = hy
        w[IB, j] = ib


@_inline
def _mass_from_composites(P, w, M):
    n = P.shape[1]
    for j in range(n):
        for i in range(j + 1):
            v = w[IB, j] + (w[PX, j] - w[PX, i]) * w[HX, j] + (w[PY, j] - w[PY, i]) * w[HY, j]
            M[i, j] = v
            M[j, i] = v


@_kernel
def mass_matrix(P, q, M, w):
    """Joint-space inertia matrix M(q) (n, n)."""
    n = q.shape[0]
    if n == 2:
        closed.mass_matrix_2(P, q, M, w)
    elif n == 3:
        closed.mass_matrix_3(P, q, M, w)
    elif n == 4:
        closed.mass_matrix_4(P, q, M, w)
    else:
        mass_matrix_general(P, q, M, w)


@_kernel
def mass_matrix_general(P, q, M, w):
    """``mass_matrix`` by composite rigid bodies, any n."""
    positions(P, q, w)
    composites(P, w)
    _mass_from_composites(P, w, M)


@_kernel
def gravity(P, g, q, G, w):
    """Gravity torques G(q) = dV/dq (n,)."""
    n = q.shape[0]
    if n == 2:
        closed.gravity_2(P, g, q, G, w)
    elif n == 3:
        closed.gravity_3(P, g, q, G, w)
    elif n == 4:
        closed.gravity_4(P, g, q, G, w)
    else:
        gravity_general(P, g, q, G, w)


@_kernel
def gravity_general(P, g, q, G, w):
    """``gravity`` from the composite first moments, any n."""
    n = q.shape[0]
    positions(P, q, w)
    composites(P, w)
    for i in range(n):
        G[i] = g * w[HX, i]


@_inline
def _rnea_after_positions(P, g, qd, qdd, tau, w):
    n = qd.shape[0]
    om = 0.0
    al = 0.0
    apx = 0.0
    apy = g
    for k in range(n):
        om += qd[k]
        al += qdd[k]
        c = w[CO, k]
        s = w[SI, k]
        r = P[2, k]
        a = P[0, k]
        om2 = om * om
        w[ACX, k] = apx - al * r * s - om2 * r * c
        w[ACY, k] = apy + al * r * c - om2 * r * s
        w[AL, k] = al
        apx = apx - al * a * s - om2 * a * c
        apy = apy + al * a * c - om2 * a * s
    fx = 0.0
    fy = 0.0
    nz = 0.0
    for k in range(n - 1, -1, -1):
        c = w[CO, k]
        s = w[SI, k]
        r = P[2, k]
        a = P[0, k]
        m = P[1, k]
        mx = m * w[ACX, k]
        my = m * w[ACY, k]
        # moment about joint k of the COM force and of the force passed on to link k+1
        nz = nz + P[3, k] * w[AL, k] + r * (c * my - s * mx) + a * (c * fy - s * fx)
        fx += mx
        fy += my
        tau[k] = nz


@_kernel
def rnea(P, g, q, qd, qdd, tau, w):
    """Inverse dynamics tau = M qdd + C qd + G by recursive Newton-Euler."""
    n = q.shape[0]
    if n == 2:
        closed.rnea_2(P, g, q, qd, qdd, tau, w)
    elif n == 3:
        closed.rnea_3(P, g, q, qd, qdd, tau, w)
    elif n == 4:
        closed.rnea_4(P, g, q, qd, qdd, tau, w)
    else:
        rnea_general(P, g, q, qd, qdd, tau, w)


@_kernel
def rnea_general(P, g, q, qd, qdd, tau, w):
    """``rnea`` by the recursion, any n."""
    positions(P, q, w)
    _rnea_after_positions(P, g, qd, qdd, tau, w)


@_kernel
def coriolis_matrix(P, q, qd, C, w):
    """Christoffel-symbol Coriolis/centrifugal matrix C(q, qd) (n, n)."""
    n = q.shape[0]
    positions(P, q, w)
    velocities(P, qd, w)
    # suffix sums over links k >= s of m, m c, m v_c, m c.v_c
    s4 = 0.0
    s3x = 0.0
    s3y = 0.0
    s2x = 0.0
    s2y = 0.0
    s1 = 0.0
    for k in range(n - 1, -1, -1):
        m = P[1, k]
        s4 += m
        s3x += m * w[CX, k]
        s3y += m * w[CY, k]
        s2x += m * w[VCX, k]
        s2y += m * w[VCY, k]
        s1 += m * (w[CX, k] * w[VCX, k] + w[CY, k] * w[VCY, k])
        # store suffix sums in free rows (accelerations are not needed here)
        w[ACX, k] = s3x
        w[ACY, k] = s3y
        w[APX, k] = s2x
        w[APY, k] = s2y
        w[FX, k] = s1
        w[FY, k] = s4
    for i in range(n):
        pix = w[PX, i]
        piy = w[PY, i]
        for j in range(n):
            s = i if i > j else j
            vjx = w[VPX, j]
            vjy = w[VPY, j]
            C[i, j] = (w[FX, s] - (pix * w[APX, s] + piy * w[APY, s])
                       - (vjx * w[ACX, s] + vjy * w[ACY, s])
                       + (pix * vjx + piy * vjy) * w[FY, s])


@_kernel
def kinetic_energy(P, q, qd, w):
    """Kinetic energy sum_k (m_k |v_ck|^2 + I_k w_k^2) / 2 [J]."""
    n = q.shape[0]
    positions(P, q, w)
    velocities(P, qd, w)
    e = 0.0
    for k in range(n):
        e += P[1, k] * (w[VCX, k] ** 2 + w[VCY, k] ** 2) + P[3, k] * w[OM, k] ** 2
    return 0.5 * e


@_kernel
def potential_energy(P, g, q, w):
    """Gravitational potential energy sum_k m_k g y_ck [J] (zero at y = 0)."""
    n = q.shape[0]
    positions(P, q, w)
    e = 0.0
    for k in range(n):
        e += P[1, k] * w[CY, k]
    return g * e


@_inline
def cholesky_factor(A, n):
    """``A = L L^T`` in place for SPD ``A`` (n, n): ``L`` in the lower triangle and the
    diagonal (the strict upper triangle is not touched). False when ``A`` is not
    numerically positive definite."""
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= A[i, k] * A[j, k]
            A[i, j] = v / d
    return True


@_inline
def cholesky_factor_solve(L, b, x):
    """Solve ``L L^T x = b`` with the factor of :func:`cholesky_factor` (``x`` must not
    be ``b``; it holds the forward substitution, then the solution)."""
    n = b.shape[0]
    for i in range(n):
        v = b[i]
        for k in range(i):
            v -= L[i, k] * x[k]
        x[i] = v / L[i, i]
    for i in range(n - 1, -1, -1):
        v = x[i]
        for k in range(i + 1, n):
            v -= L[k, i] * x[k]
        x[i] = v / L[i, i]


@_kernel
def cholesky_solve(A, b, x):
    """Solve A x = b for SPD ``A`` (n, n). ``A`` is overwritten by its factor.

    Returns False when ``A`` is not numerically positive definite.
    """
    if not cholesky_factor(A, b.shape[0]):
        return False
    cholesky_factor_solve(A, b, x)
    return True


@_kernel
def forward_dynamics(P, g, q, qd, tau, qdd, w):
    """Joint accelerations qdd = M^-1 (tau - C qd - G). Returns False if M is singular."""
    n = q.shape[0]
    if n == 2:
        return closed.forward_dynamics_2(P, g, q, qd, tau, qdd, w)
    if n == 3:
        return closed.forward_dynamics_3(P, g, q, qd, tau, qdd, w)
    if n == 4:
        return closed.forward_dynamics_4(P, g, q, qd, tau, qdd, w)
    return forward_dynamics_general(P, g, q, qd, tau, qdd, w)


@_inline
def _angles_from_cs(P, cs, n, w):
    """What ``positions`` leaves in ``w`` (but the angles themselves), from ``cs``."""
    for k in range(n):
        w[CO, k] = cs[0, k]
        w[SI, k] = cs[1, k]
    _points(P, n, w)


@_kernel
def gravity_cs(P, g, cs, G, w):
    """``gravity`` given ``cs`` (2, n), the cosines and sines of the absolute angles
    (see :func:`forward_dynamics_cs`)."""
    n = G.shape[0]
    if n == 2:
        closed.gravity_cs_2(P, g, cs, G, w)
    elif n == 3:
        closed.gravity_cs_3(P, g, cs, G, w)
    elif n == 4:
        closed.gravity_cs_4(P, g, cs, G, w)
    else:
        gravity_cs_general(P, g, cs, G, w)


@_kernel
def gravity_cs_general(P, g, cs, G, w):
    """``gravity_cs`` from the composite first moments, any n."""
    n = G.shape[0]
    _angles_from_cs(P, cs, n, w)
    composites(P, w)
    for i in range(n):
        G[i] = g * w[HX, i]


@_kernel
def rnea_cs(P, g, cs, qd, qdd, tau, w):
    """``rnea`` given ``cs`` (2, n), the cosines and sines of the absolute angles
    (see :func:`forward_dynamics_cs`)."""
    n = qd.shape[0]
    if n == 2:
        closed.rnea_cs_2(P, g, cs, qd, qdd, tau, w)
    elif n == 3:
        closed.rnea_cs_3(P, g, cs, qd, qdd, tau, w)
    elif n == 4:
        closed.rnea_cs_4(P, g, cs, qd, qdd, tau, w)
    else:
        rnea_cs_general(P, g, cs, qd, qdd, tau, w)


@_kernel
def rnea_cs_general(P, g, cs, qd, qdd, tau, w):
    """``rnea_cs`` by recursive Newton-Euler, any n."""
    _angles_from_cs(P, cs, qd.shape[0], w)
    _rnea_after_positions(P, g, qd, qdd, tau, w)


@_kernel
def forward_dynamics_cs(P, g, cs, qd, tau, qdd, w):
    """``forward_dynamics`` given ``cs`` (2, n), the cosines and sines of the absolute
    angles ``th_k = q_0 + ... + q_k``, instead of ``q`` (the dynamics depend on q only
    through them): for integrators that get a stage's cosines and sines more
    cheaply than by ``sin``/``cos`` (see ``sim._rk4_step_3``)."""
    n = qd.shape[0]
    if n == 2:
        return closed.forward_dynamics_cs_2(P, g, cs, qd, tau, qdd, w)
    if n == 3:
        return closed.forward_dynamics_cs_3(P, g, cs, qd, tau, qdd, w)
    if n == 4:
        return closed.forward_dynamics_cs_4(P, g, cs, qd, tau, qdd, w)
    return forward_dynamics_cs_general(P, g, cs, qd, tau, qdd, w)


@_kernel
def forward_dynamics_cs_general(P, g, cs, qd, tau, qdd, w):
    """``forward_dynamics_cs`` by the recursive algorithms, any n."""
    _angles_from_cs(P, cs, qd.shape[0], w)
    return _forward_dynamics_after_positions(P, g, qd, tau, qdd, w)


@_kernel
def forward_dynamics_general(P, g, q, qd, tau, qdd, w):
    """``forward_dynamics`` by composite rigid bodies, RNEA and Cholesky, any n."""
    positions(P, q, w)
    return _forward_dynamics_after_positions(P, g, qd, tau, qdd, w)


@_inline
def _forward_dynamics_after_positions(P, g, qd, tau, qdd, w):
    n = qd.shape[0]
    composites(P, w)
    M = w[MROW:MROW + n, :n]
    _mass_from_composites(P, w, M)
    # bias = C qd + G: RNEA with qdd = 0 (qdd is used as the zero input, then overwritten)
    for k in range(n):
        qdd[k] = 0.0
    rhs = w[RHS, :n]
    _rnea_after_positions(P, g, qd, qdd, rhs, w)
    for k in range(n):
        rhs[k] = tau[k] - rhs[k]
    return cholesky_solve(M, rhs, qdd)
