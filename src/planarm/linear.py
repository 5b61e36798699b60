r"""Linearisation of the arm's dynamics and linear-quadratic regulator design.

The state is :math:`x = (q, \dot q)` (2n,), the input the joint torques
:math:`\tau` (n,):

.. math:: \dot x = f(x, \tau) = \begin{bmatrix}\dot q\\
          M(q)^{-1}\,(\tau - C(q, \dot q)\,\dot q - G(q))\end{bmatrix}.

:func:`linearize` returns :math:`A = \partial f / \partial x` (2n, 2n) and
:math:`B = \partial f / \partial \tau` (2n, n). With the inverse dynamics
:math:`\mathrm{ID}(q, \dot q, \ddot q) = M \ddot q + C \dot q + G`, evaluated at
the acceleration :math:`\ddot q = f_2(x, \tau)` (the identity behind Pinocchio's
``computeABADerivatives``):

.. math:: A = \begin{bmatrix}0 & I\\ -M^{-1}\,\partial\mathrm{ID}/\partial q &
          -M^{-1}\,\partial\mathrm{ID}/\partial \dot q\end{bmatrix},\qquad
          B = \begin{bmatrix}0\\ M^{-1}\end{bmatrix}.

The partial derivatives are analytic, from the closed form of a planar arm's
dynamics in the absolute angles :math:`\theta_a = q_1 + \dots + q_a`
(:math:`\theta = S q`, ``S`` lower triangular ones). With
:math:`\lambda_{ia}` the lever of angle ``a`` in link i's centre of mass
(:math:`a_a` for ``a < i``, :math:`r_i` for ``a = i``, else 0),
:math:`D_{ab} = \sum_i m_i \lambda_{ia} \lambda_{ib}` and
:math:`h_a = \sum_i m_i \lambda_{ia}`:

.. math:: F_a = \sum_b D_{ab}\,(\cos\theta_{ab}\,\ddot\theta_b
          + \sin\theta_{ab}\,\dot\theta_b^2) + I_a \ddot\theta_a
          + g\, h_a \cos\theta_a,\qquad \mathrm{ID} = S^T F,

with :math:`\theta_{ab} = \theta_a - \theta_b`; so :math:`M = S^T (D \circ
\cos\theta_{ab} + \mathrm{diag}\,I)\, S`, and with
:math:`W_{ab} = D_{ab}(\cos\theta_{ab}\,\dot\theta_b^2 - \sin\theta_{ab}\,\ddot\theta_b)`

.. math:: \frac{\partial F_a}{\partial \theta_k} = \delta_{ak} \Big(\sum_b W_{ab}
          - g\, h_a \sin\theta_a\Big) - W_{ak},\qquad
          \frac{\partial F_a}{\partial \dot\theta_k} = 2 D_{ak} \sin\theta_{ak}\,
          \dot\theta_k,

and :math:`\partial\mathrm{ID}/\partial q = S^T (\partial F / \partial\theta) S`,
:math:`\partial\mathrm{ID}/\partial\dot q = S^T (\partial F/\partial\dot\theta) S`.
The tests check them against central finite differences of
:func:`planarm.forward_dynamics` and against SymPy's Jacobian of
:mod:`planarm.symbolic`'s equations. The arm model has no friction (a
:class:`~planarm.uncertainty.Variation` adds it to a simulated plant only), so
none enters ``A``.

:func:`to_control` hands the linearisation at an equilibrium to python-control
(the optional extra ``planarm[control]``); :func:`lqr` solves the continuous
algebraic Riccati equation with clear errors for what has no solution;
:func:`tvlqr` integrates the Riccati differential equation backwards along a
reference. The control laws :class:`planarm.controllers.LQR` and
:class:`~planarm.controllers.TVLQR` run them in the compiled loop (see
docs/linear-control.md).

Examples
--------
>>> import numpy as np, planarm
>>> arm = planarm.PlanarArm.seed()
>>> q = np.array([np.pi / 4, np.pi / 6, -np.pi / 6])
>>> A, B = planarm.linearize(arm, q, np.zeros(3), planarm.gravity_vector(arm, q))
>>> A.shape, B.shape
((6, 6), (6, 3))
>>> K = planarm.linear.lqr(A, B, np.eye(6), np.eye(3)).K
>>> bool(np.all(np.linalg.eigvals(A - B @ K).real < 0))
True
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from ._kernels.riccati import riccati_rk4
from .errors import ConfigError
from .model import PlanarArm

if TYPE_CHECKING:
    from .reference import Reference

#: states and accelerations inside this module (float arrays of any precision)
_Floats = NDArray[np.floating[Any]]

__all__ = ["linearize", "to_control", "lqr", "tvlqr", "Lqr", "Tvlqr", "weights"]


# -- the closed form in absolute angles ---------------------------------------------------------
def _levers(arm: PlanarArm) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``D`` (n, n) and ``h`` (n,) of the module docstring."""
    n = arm.n
    com = arm.com
    assert com is not None   # (PlanarArm fills in the default)
    lam = np.zeros((n, n))                       # lam[i, a]: lever of angle a in link i
    for i in range(n):
        lam[i, :i] = arm.lengths[:i]
        lam[i, i] = com[i]
    m = arm.masses
    return np.einsum("i,ia,ib->ab", m, lam, lam), m @ lam


def _terms(arm: PlanarArm, q: _Floats, qd: _Floats, qdd: _Floats | None = None
           ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None,
                      NDArray[np.float64] | None]:
    """The closed-form pieces at states (B, n): ``M`` (B, n, n), the bias
    ``C qd + G`` (B, n), and when ``qdd`` is given dID/dq and dID/dqd (B, n, n)."""
    n = arm.n
    D, h = _levers(arm)
    S = np.tril(np.ones((n, n)))
    th = q @ S.T
    thd = qd @ S.T
    dth = th[:, :, None] - th[:, None, :]        # theta_a - theta_b
    c, s = np.cos(dth), np.sin(dth)
    assert arm.inertia is not None   # (PlanarArm fills in the default)
    Mabs = D * c + np.diag(arm.inertia)
    M = S.T @ Mabs @ S
    g = arm.gravity
    F0 = np.einsum("kab,kb->ka", D * s, thd ** 2) + g * h * np.cos(th)
    bias = F0 @ S
    if qdd is None:
        return M, bias, None, None
    thdd = qdd @ S.T
    W = D * (c * thd[:, None, :] ** 2 - s * thdd[:, None, :])
    dF = -W
    idx = np.arange(n)
    dF[:, idx, idx] += W.sum(axis=2) - g * h * np.sin(th)
    dFd = 2.0 * D * s * thd[:, None, :]
    return M, bias, S.T @ dF @ S, S.T @ dFd @ S


def _gravity_jacobian(arm: PlanarArm, q: _Floats) -> NDArray[np.float64]:
    """dG/dq (B, n, n) at configurations ``q`` (B, n): dID/dq at rest."""
    zero = np.zeros_like(q)
    dq = _terms(arm, q, zero, zero)[2]
    assert dq is not None   # (given qdd)
    return dq


def _jacobians(arm: PlanarArm, q: _Floats, qd: _Floats,
               qdd: _Floats) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A (B, 2n, 2n), B (B, 2n, n) at states (B, n) with the acceleration ``qdd``."""
    n = arm.n
    M, _, dq, dqd = _terms(arm, q, qd, qdd)
    assert dq is not None and dqd is not None   # (given qdd)
    Minv = np.linalg.inv(M)
    nb = q.shape[0]
    A = np.zeros((nb, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n] = -Minv @ dq
    A[:, n:, n:] = -Minv @ dqd
    B = np.zeros((nb, 2 * n, n))
    B[:, n:, :] = Minv
    return A, B


def linearize(arm: PlanarArm, q: ArrayLike, qd: ArrayLike,
              tau: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""The state-space matrices of the arm's dynamics linearised at ``(q, qd, tau)``.

    .. math:: \delta\dot x = A\,\delta x + B\,\delta\tau,\qquad x = (q, \dot q)

    from the analytic derivatives of ``M, C, G`` (module docstring); no finite
    differences.

    Parameters
    ----------
    arm : PlanarArm
    q, qd : array_like, shape (n,) or (B, n)
        Joint angles [rad] and velocities [rad/s].
    tau : array_like, shape (n,) or (B, n)
        Joint torques [N m] (``gravity_vector(arm, q)`` at an equilibrium).

    Returns
    -------
    A : ndarray, shape (2n, 2n) or (B, 2n, 2n)
        ``d xdot / d x``: blocks [1/s^2] and [1/s] under the identity.
    B : ndarray, shape (2n, n) or (B, 2n, n)
        ``d xdot / d tau`` [1/(kg m^2)].

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm([1.0], [1.0])          # a pendulum, hanging at q = -pi/2
    >>> A, B = planarm.linearize(arm, [-np.pi / 2], [0.0], [0.0])
    >>> np.round(A, 4).tolist(), np.round(B, 4).tolist()   # g r m / (I + m r^2) = 14.715
    ([[0.0, 1.0], [-14.715, 0.0]], [[0.0], [3.0]])
    """
    v.check_arm(arm)
    first = v.states(arm, "q", q)
    QD = v.matching(arm, first, "qd", qd)
    TAU = v.matching(arm, first, "tau", tau)
    Q = first[0]
    with np.errstate(all="ignore"):   # too large a state: refused below, by name
        M, bias, _, _ = _terms(arm, Q, QD)
        qdd = np.linalg.solve(M, (TAU - bias)[..., None])[..., 0]
        A, B = _jacobians(arm, Q, QD, qdd)
    inputs = {"q": Q, "qd": QD, "tau": TAU}
    v.finite_result("linearize: A", A, inputs, first[1])
    v.finite_result("linearize: B", B, inputs, first[1])
    return (A[0], B[0]) if first[1] else (A, B)


# -- python-control -------------------------------------------------------------------------------
def _control() -> Any:
    try:
        import control
    except ImportError:
        raise ConfigError("python-control is not installed: it is an optional dependency "
                          "of planarm; install it with `pip install planarm[control]` (or "
                          "`pip install control`)") from None
    return control


def to_control(arm: PlanarArm, q: ArrayLike, qd: ArrayLike = 0.0, tau: ArrayLike | None = None,
               *, require_equilibrium: bool = True) -> Any:
    r"""The arm linearised at ``(q, qd, tau)`` as a python-control ``StateSpace``.

    States ``q1..qn, qd1..qdn``, inputs ``tau1..taun``, outputs the states
    (``C = I``, ``D = 0``), so that ``control.lqr``, ``control.place``,
    ``control.step_response``, ``control.bode_plot`` and ``control.margin``
    (of one input-output channel, ``sys[i, j]``) apply. Needs the optional
    extra ``planarm[control]``.

    Parameters
    ----------
    arm : PlanarArm
    q : array_like, shape (n,)
        Joint angles [rad].
    qd : array_like, shape (n,) or scalar
        Joint velocities [rad/s]; 0 at an equilibrium.
    tau : array_like, shape (n,), optional
        Joint torques [N m]; default ``G(q)``, which holds ``q`` still.
    require_equilibrium : bool
        Refuse a point that is not an equilibrium (``qd != 0`` or
        ``tau != G(q)``): the linearisation there has an affine term
        ``f(x0, tau0)`` that a ``StateSpace`` leaves out.

    Examples
    --------
    >>> import numpy as np, planarm, control
    >>> sys = planarm.to_control(planarm.PlanarArm.seed(), [np.pi / 4, np.pi / 6, -np.pi / 6])
    >>> sys.nstates, sys.ninputs, sys.noutputs
    (6, 3, 6)
    """
    v.check_arm(arm)
    n = arm.n
    v.flag("to_control: require_equilibrium", require_equilibrium)
    q = _one_state(arm, "q", q)
    if np.ndim(qd) == 0 and not isinstance(qd, (str, bytes)) and qd is not None:
        qd = np.full(n, v.finite_scalar("qd", qd))   # one rate for every joint
    qd = _one_state(arm, "qd", qd)
    from .dynamics import forward_dynamics, gravity_vector

    tau = gravity_vector(arm, q) if tau is None else _one_state(arm, "tau", tau)
    if require_equilibrium:
        if np.any(qd != 0.0):
            raise ConfigError(f"to_control: expected an equilibrium, qd = 0, got qd = "
                              f"{qd.tolist()} (give require_equilibrium=False for the "
                              f"Jacobian linearisation at a moving state)")
        g = gravity_vector(arm, q)
        if np.max(np.abs(tau - g)) > 1e-9 * max(1.0, float(np.max(np.abs(g)))):
            qdd = forward_dynamics(arm, q, qd, tau)
            raise ConfigError(f"to_control: expected an equilibrium, tau = G(q) = "
                              f"{np.round(g, 6).tolist()} N m, got tau = "
                              f"{np.round(tau, 6).tolist()} N m (qdd = "
                              f"{np.round(qdd, 6).tolist()} rad/s^2); leave tau out for G(q)")
    control = _control()
    A, B = linearize(arm, q, qd, tau)
    states = [f"q{i + 1}" for i in range(n)] + [f"qd{i + 1}" for i in range(n)]
    return control.ss(A, B, np.eye(2 * n), np.zeros((2 * n, n)), states=states,
                      inputs=[f"tau{i + 1}" for i in range(n)], outputs=list(states),
                      name=arm.name or "planarm")


def _one_state(arm: PlanarArm, name: str, value: ArrayLike) -> NDArray[np.float64]:
    a, single = v.states(arm, name, value)
    if not single:
        raise ConfigError(f"{name}: expected shape ({arm.n},), got {a.shape}")
    one: NDArray[np.float64] = a[0]
    return one


# -- LQR ----------------------------------------------------------------------------------------
class Lqr(NamedTuple):
    """An infinite-horizon LQR: the gain ``K`` (m, nx), the Riccati solution ``P``
    (nx, nx) and the closed-loop poles (nx,) [1/s], eigenvalues of ``A - B K``."""

    K: NDArray[np.float64]
    P: NDArray[np.float64]
    poles: NDArray[np.inexact[Any]]   # complex, or real when every pole is


def _matrix(name: str, value: ArrayLike, shape: tuple[int, ...], where: str) -> NDArray[np.float64]:
    a = np.array(v.numbers(f"{where}{name}", value, f"a matrix of numbers, shape {shape}"))
    if a.shape != shape:
        raise ConfigError(f"{where}{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise ConfigError(f"{where}{name}: expected finite values, got {a[bad]} at index "
                          f"{list(bad)}")
    return a


def weights(name: str, value: ArrayLike, size: int, *, definite: bool,
            where: str = "") -> NDArray[np.float64]:
    """A weight matrix (size, size) from a matrix, a diagonal (size,) or a scalar,
    checked symmetric and positive semi-definite (``definite``: positive definite)."""
    size = v.integer(f"{where}{name}: size", size, minimum=1)
    v.fits_memory(f"{where}{name}", f"size = {size:,}", 8.0 * size * size,
                 f"({size:,}, {size:,}) matrix")
    a = v.numbers(f"{where}{name}", value,
                  f"a number, {size} numbers or a ({size}, {size}) matrix")
    if a.ndim == 0:
        a = np.full(size, float(a))
    if a.ndim == 1 and a.shape[0] == size:
        a = np.diag(a)
    a = _matrix(name, a, (size, size), where)
    scale = max(1.0, float(np.max(np.abs(a))))
    if np.max(np.abs(a - a.T)) > 1e-12 * scale:
        raise ConfigError(f"{where}{name}: expected a symmetric matrix, got "
                          f"{np.round(a, 6).tolist()}")
    a = 0.5 * a + 0.5 * a.T   # (not 0.5 (a + a.T): that overflows near the float64 limit)
    ev = np.linalg.eigvalsh(a)
    what = "positive definite" if definite else "positive semi-definite"
    if (definite and not ev[0] > 1e-12 * scale) or ev[0] < -1e-12 * scale:
        raise ConfigError(f"{where}{name}: expected a symmetric {what} matrix, got the "
                          f"eigenvalue {ev[0]:.6g}")
    return a


def _uncontrollable_mode(A: NDArray[np.float64], B: NDArray[np.float64]) -> Any:
    """An eigenvalue of ``A`` with Re >= 0 that ``B`` cannot move (PBH test), or None."""
    nx = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(A)), float(np.linalg.norm(B)))
    for lam in np.linalg.eigvals(A):
        if lam.real >= -1e-9 * scale:
            s = np.linalg.svd(np.hstack([A - lam * np.eye(nx), B]), compute_uv=False)
            if s[-1] < 1e-9 * scale:
                return lam
    return None


def lqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> Lqr:
    r"""Continuous-time infinite-horizon LQR: minimise
    :math:`\int_0^\infty x^T Q x + u^T R u\, dt` subject to :math:`\dot x = A x + B u`.

    .. math:: A^T P + P A - P B R^{-1} B^T P + Q = 0,\qquad K = R^{-1} B^T P,
              \qquad u = -K x

    (SciPy's ``solve_continuous_are``; the same as ``control.lqr``).

    Parameters
    ----------
    A : array_like, shape (nx, nx)
    B : array_like, shape (nx, m)
    Q : array_like, shape (nx, nx), (nx,) or scalar
        State weight, symmetric positive semi-definite (a vector: its diagonal).
    R : array_like, shape (m, m), (m,) or scalar
        Input weight, symmetric positive definite.

    Raises
    ------
    ConfigError
        Wrong shapes, ``Q`` not positive semi-definite, ``R`` not positive definite,
        ``(A, B)`` not stabilisable (a mode with Re >= 0 that ``B`` cannot move),
        or ``(A, Q)`` not detectable (the Riccati equation then has no stabilising
        solution: a mode with Re >= 0 that ``Q`` does not weigh).

    Examples
    --------
    >>> import numpy as np
    >>> # a double integrator: K = [sqrt(q), sqrt(2 sqrt(q))] for Q = diag(q, 0), R = 1
    >>> np.round(lqr([[0, 1], [0, 0]], [[0], [1]], [4.0, 0.0], 1.0).K, 6).tolist()
    [[2.0, 2.0]]
    """
    A = v.numbers("lqr: A", A, "a square matrix of numbers")
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ConfigError(f"lqr: A: expected a square matrix (nx, nx), got shape {A.shape}")
    if A.shape[0] == 0:
        raise ConfigError(f"lqr: A: expected at least one state (nx >= 1), got shape "
                          f"{A.shape}")
    nx = A.shape[0]
    A = _matrix("A", A, (nx, nx), "lqr: ")
    Bm = v.numbers("lqr: B", B, f"a matrix of numbers, shape ({nx}, m)")
    if Bm.ndim != 2 or Bm.shape[0] != nx:
        raise ConfigError(f"lqr: B: expected shape ({nx}, m) for A of shape ({nx}, {nx}), "
                          f"got shape {Bm.shape}")
    if Bm.shape[1] == 0:
        raise ConfigError(f"lqr: B: expected at least one input (m >= 1), got shape "
                          f"{Bm.shape}")
    B = _matrix("B", Bm, Bm.shape, "lqr: ")
    m = B.shape[1]
    Q = weights("Q", Q, nx, definite=False, where="lqr: ")
    R = weights("R", R, m, definite=True, where="lqr: ")
    return _lqr(A, B, Q, R, "lqr: ")


def _lqr(A: NDArray[np.float64], B: NDArray[np.float64], Q: NDArray[np.float64],
         R: NDArray[np.float64], where: str) -> Lqr:
    from scipy.linalg import solve_continuous_are

    bad = _uncontrollable_mode(A, B)
    if bad is not None:
        raise ConfigError(f"{where}(A, B) is not stabilisable: the mode at {bad:.6g} 1/s "
                          f"(Re >= 0) cannot be moved by B")
    bad = _uncontrollable_mode(A.T, Q)
    if bad is not None:
        raise ConfigError(f"{where}(A, Q) is not detectable: the mode at {bad:.6g} 1/s "
                          f"(Re >= 0) has no weight in Q")
    try:
        P = solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(f"{where}the Riccati equation has no stabilising solution: "
                          f"{exc}") from None
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(R, B.T @ P)
    poles = np.linalg.eigvals(A - B @ K)
    if not np.all(poles.real < 0):
        raise ConfigError(f"{where}the Riccati solution does not stabilise the loop: "
                          f"closed-loop pole at {poles[np.argmax(poles.real)]:.6g} 1/s")
    return Lqr(K, P, poles)


# -- time-varying LQR -----------------------------------------------------------------------------
class Tvlqr(NamedTuple):
    """A finite-horizon LQR along a reference, sampled at ``t`` (N + 1,) [s]: gains
    ``K`` (N + 1, n, 2n) and Riccati solutions ``P`` (N + 1, 2n, 2n); the law is
    ``tau = ID(q_r, qd_r, qdd_r) - K(t) (x - x_r(t))``."""

    t: NDArray[np.float64]
    K: NDArray[np.float64]
    P: NDArray[np.float64]


def tvlqr(arm: PlanarArm, reference: Reference, t_final: float, Q: ArrayLike, R: ArrayLike, *,
          dt: float = 1e-3, Qf: ArrayLike | None = None) -> Tvlqr:
    r"""Finite-horizon LQR along a reference: the Riccati differential equation
    integrated backwards along the linearisation of the reference trajectory.

    With ``x_r = (q_r, qd_r)``, ``u_r = ID(q_r, qd_r, qdd_r)`` (the torque that
    moves the arm along it) and ``A(t), B(t) = linearize(arm, q_r, qd_r, u_r)``:

    .. math:: -\dot P = A^T P + P A - P B R^{-1} B^T P + Q,\quad P(T) = Q_f,
              \qquad K(t) = R^{-1} B(t)^T P(t),

    which minimises :math:`\delta x(T)^T Q_f \delta x(T) + \int_t^T \delta x^T Q
    \delta x + \delta u^T R \delta u` for the linearised error dynamics. ``T`` is
    ``t_final`` rounded up to a whole number of samples. Integrated by RK4 on
    the sample grid (substeps where the closed loop is fast), from the reference
    evaluated exactly at every stage.

    Parameters
    ----------
    arm : PlanarArm
        The model the gains are designed on.
    reference : planarm.reference.Reference
    t_final : float
        Horizon [s].
    Q, R : array_like
        Weights as :func:`lqr`'s.
    dt : float
        Sample period of the gains [s] (the control period).
    Qf : array_like (2n, 2n), optional
        Terminal weight; default the infinite-horizon ``P`` of the
        linearisation at the reference's end (so that the gains end where an LQR
        about that point would begin).

    Returns
    -------
    Tvlqr
        ``t`` (N + 1,), ``K`` (N + 1, n, 2n), ``P`` (N + 1, 2n, 2n).
    """
    from .reference import Reference

    v.check_arm(arm)
    if not isinstance(reference, Reference):
        raise ConfigError(f"tvlqr: reference: expected a planarm.reference.Reference, got "
                          f"{type(reference).__name__}")
    t_final = v.finite_scalar("tvlqr: t_final", t_final, positive=True)
    dt = v.finite_scalar("tvlqr: dt", dt, positive=True)
    n = arm.n
    Qm = weights("Q", Q, 2 * n, definite=False, where="tvlqr: ")
    Rm = weights("R", R, n, definite=True, where="tvlqr: ")
    samples = max(1.0, np.ceil(t_final / dt - 1e-9)) + 1.0
    v.fits_memory("tvlqr: t_final", f"t_final = {t_final:g} s at dt = {dt:g} s",
                 samples * 8.0 * (4 * n * n + 2 * n * n),
                 f"{samples:.4g} samples of the gains K and Riccati solutions P")
    N = max(1, int(np.ceil(t_final / dt - 1e-9)))
    T = N * dt
    AT, BT = _along(arm, reference, np.array([T]))
    Rinv = np.linalg.inv(Rm)
    ST = BT[0] @ Rinv @ BT[0].T
    end = _lqr(AT[0], BT[0], Qm, Rm, f"tvlqr: at the reference's end (t = {T:g} s): ")
    PT = end.P if Qf is None else weights("Qf", Qf, 2 * n, definite=False, where="tvlqr: ")
    # RK4 substeps: the Riccati equation's rates are sums of two poles of A - S P,
    # between those of P(T) and of the infinite-horizon P
    rate = max(float(np.max(np.abs(end.poles))),
               float(np.max(np.abs(np.linalg.eigvals(AT[0] - ST @ PT)))))
    m = max(1, int(np.ceil(2.0 * rate * dt / 0.1)))
    h = dt / m
    P = np.empty((N + 1, 2 * n, 2 * n))
    K = np.empty((N + 1, n, 2 * n))
    P[N] = PT
    chunk = max(1, _CHUNK // m)                   # samples per block of stages
    W = np.empty((8, 2 * n, 2 * n))               # the integrator's work arrays
    for k1 in range(N, 0, -chunk):                # backwards, block by block
        k0 = max(0, k1 - chunk)
        ts = (2 * k0 * m + np.arange(2 * (k1 - k0) * m + 1)) * (0.5 * h)
        A, B = _along(arm, reference, ts)
        S = np.ascontiguousarray(B @ Rinv @ np.swapaxes(B, 1, 2))
        riccati_rk4(np.ascontiguousarray(A), S, Qm, np.ascontiguousarray(P[k1]), h, m,
                     P[k0:k1 + 1], W)
        if not np.all(np.isfinite(P[k0:k1 + 1])):
            raise ConfigError(f"tvlqr: the Riccati equation diverged along the reference "
                              f"at t = {k0 * dt:g} s (the weights or the horizon {T:g} s "
                              f"are too large for dt = {dt:g} s)")
        K[k0:k1 + 1] = Rinv @ np.swapaxes(B[::2 * m], 1, 2) @ P[k0:k1 + 1]
    return Tvlqr(cast("NDArray[np.float64]", np.arange(N + 1) * dt), K, P)


#: RK4 steps of the Riccati equation per block (bounds the memory of A(t), B(t))
_CHUNK = 20_000


def _along(arm: PlanarArm, reference: Reference, ts: _Floats) -> tuple[NDArray[np.float64],
           NDArray[np.float64]]:
    """A, B of the linearisation along ``reference`` at times ``ts``."""
    q, qd, qdd = reference.evaluate(arm, ts)
    return _jacobians(arm, q, qd, qdd)
