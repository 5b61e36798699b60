r"""Linear-quadratic regulators in the compiled loop: LQR about a set point and
time-varying LQR along a reference.

With the state error :math:`\delta x = (q - q_r, \dot q - \dot q_r)` both laws are

.. math:: \tau = \mathrm{ID}(q_r, \dot q_r, \ddot q_r) - K(t)\, \delta x,
          \qquad \mathrm{ID}(q, \dot q, \ddot q) = M \ddot q + C \dot q + G

on the controller's model: the torque that moves the model along the reference,
plus a linear-quadratic state feedback. For :class:`LQR` the reference is a set
point (``ID = G(q_r)``) and ``K`` is constant, from the continuous algebraic
Riccati equation of the linearisation at :math:`(q_r, 0, G(q_r))`
(:func:`planarm.linear.lqr`); for :class:`TVLQR`, ``K(t)`` comes from the Riccati
differential equation integrated backwards along the linearisation of the
reference (:func:`planarm.linear.tvlqr`), sampled on the control grid and
interpolated linearly between samples.

The weights are diagonal, per joint: :math:`Q = \mathrm{diag}(w_q, w_{\dot q})`,
:math:`R = \mathrm{diag}(w_r)`. Their default design rule makes the LQR of a
decoupled double integrator :math:`M_{ii,\max} \ddot q_i = \tau_i` exactly the
PD design of the other laws (``kp = wn^2 M_ii,max``, ``kd = 2 zeta wn
M_ii,max``): :math:`w_q = (\omega_n^2 M_{ii,\max})^2`,
:math:`w_{\dot q} = \max(0, 4\zeta^2 - 2)(\omega_n M_{ii,\max})^2`, :math:`w_r = 1`
(an LQR of a double integrator is never damped less than ``zeta = 1/sqrt(2)``,
which ``wqd = 0`` gives: a lower ``zeta`` designs that).
On the arm the LQR then accounts for the coupling of the joints and gravity's
stiffness at the set point.

Continuous-time design (``solve_continuous_are``, not the discrete equation of
the control period): the gains do not depend on the integrator, are the ones
``control.lqr`` gives, and at the default 1 kHz control rate the closed-loop
poles (about 10 rad/s) are far below the Nyquist rate, where the discrete and
continuous designs agree to ``O(pole * control_dt)``.

Gains array layout (after the spec's rows ``wq, wqd, wr``): one header row
(``dt`` [s], the number of samples ``N``), then sample k's ``K_k`` (n, 2n) as 2n
rows: ``G[TAB + 2 n k + j, i] = K_k[i, j]``.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._kernels import planar as k
from .._kernels.tables import interval
from ..errors import ConfigError
from .base import Controller, LawArray, law_kernel
from .spec import Design, Gain, LawSpec, Rule

if TYPE_CHECKING:
    from ..linear import Lqr, Tvlqr
    from ..model import PlanarArm
    from ..reference import Reference

__all__ = ["LQR", "TVLQR"]


def _wqd(d: Design) -> NDArray[np.float64]:
    return max(0.0, 4.0 * d.zeta ** 2 - 2.0) * (d.wn * d.m_max) ** 2


_GAINS = (
    Gain("wq", "1/rad^2", "weight of the angle error in Q",
         default=Rule("(wn^2 M_ii,max)^2", lambda d: (d.wn ** 2 * d.m_max) ** 2)),
    Gain("wqd", "s^2/rad^2", "weight of the rate error in Q",
         default=Rule("max(0, 4 zeta^2 - 2) (wn M_ii,max)^2", _wqd)),
    Gain("wr", "1/(N m)^2", "weight of the torque in R", default=1.0, strict=True),
)

LQR_SPEC = LawSpec(
    "lqr", "linear-quadratic regulator",
    "tau = G(q_r) - K (x - x_r), K = R^-1 B^T P, A^T P + P A - P B R^-1 B^T P + Q = 0 "
    "at (q_r, 0)", _GAINS, design=True)
TVLQR_SPEC = LawSpec(
    "tvlqr", "time-varying LQR",
    "tau = ID(q_r, qd_r, qdd_r) - K(t) (x - x_r), K = R^-1 B^T P, "
    "-P' = A^T P + P A - P B R^-1 B^T P + Q along x_r(t)", _GAINS, design=True)
#: the header row (dt, number of samples) and the first row of the gain table
HDR = LQR_SPEC.n_rows
TAB = HDR + 1
#: the law's scratch: the cosines and sines of the reference's absolute angles
_CS = k.MROW


@law_kernel
def lqr_law(G: LawArray, model: Any, t: float, q: LawArray, qd: LawArray,
            cs: LawArray, qr: LawArray, qdr: LawArray, qddr: LawArray, z: LawArray,
            tlim: LawArray, tau: LawArray, zd: LawArray, w: LawArray) -> None:
    # tau = ID(q_r, qd_r, qdd_r) - K(t) (x - x_r), K(t) interpolated in the table
    n = q.shape[0]
    k0, k1, f = interval(t, G[HDR, 0], int(G[HDR, 1]), 0.0)
    csr = w[_CS + n:_CS + n + 2]
    th = 0.0
    for j in range(n):
        th += qr[j]
        csr[0, j] = np.cos(th)
        csr[1, j] = np.sin(th)
    model.rnea(model.P, model.g, csr, qdr, qddr, tau, w)
    r0 = TAB + 2 * n * k0
    r1 = TAB + 2 * n * k1
    for i in range(n):
        acc = 0.0
        for j in range(n):
            eq = q[j] - qr[j]
            ev = qd[j] - qdr[j]
            acc += ((1.0 - f) * G[r0 + j, i] + f * G[r1 + j, i]) * eq
            acc += ((1.0 - f) * G[r0 + n + j, i] + f * G[r1 + n + j, i]) * ev
        tau[i] -= acc


def _table(head: NDArray[np.float64], K: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """The gains array: the spec's rows ``head``, the header row and the table of
    ``K`` (N, n, 2n)."""
    N, n, _ = K.shape
    G = np.zeros((TAB + 2 * n * N, head.shape[1]))
    G[:HDR] = head
    G[HDR, 0] = dt
    G[HDR, 1] = N
    G[TAB:, :n] = np.swapaxes(K, 1, 2).reshape(N * 2 * n, n)
    return G


class _Linear(Controller):
    """What LQR and TVLQR share: weights, the table, the design cache."""

    spec: ClassVar[LawSpec]   # both set theirs

    def weights(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``Q`` (2n, 2n) and ``R`` (n, n) of the spec's diagonal weights."""
        G = self.pack(n)
        r = self.spec.row
        return (np.diag(np.concatenate([G[r("wq"), :n], G[r("wqd"), :n]])),
                np.diag(G[r("wr"), :n]))

    def _cached(self, key: Hashable,
                make: Callable[[], NDArray[np.float64]]) -> NDArray[np.float64]:
        cache: dict[Hashable, NDArray[np.float64]] = self.__dict__.setdefault("_designs", {})
        if key not in cache:
            if len(cache) >= 8:
                cache.pop(next(iter(cache)))
            cache[key] = make()
        return cache[key]

    def torque(self, plant: PlanarArm, t: float, q: ArrayLike, qd: ArrayLike,
               q_ref: ArrayLike, qd_ref: ArrayLike, qdd_ref: ArrayLike,
               z: ArrayLike | None = None,
               torque_limit: ArrayLike | None = None) -> NDArray[np.float64]:
        raise ConfigError(f"{self.name}: its gains are designed on the model and the "
                          f"reference when a simulation starts; evaluate it in "
                          f"planarm.simulate (or design them with {type(self).__name__}"
                          f".design)")


class LQR(_Linear):
    r"""Linear-quadratic regulator about a set point (formulas in the module docstring).

    .. math:: \tau = G(q_r) - K \begin{bmatrix} q - q_r\\ \dot q\end{bmatrix},
              \qquad K = R^{-1} B^T P

    ``K`` is designed when the simulation starts, on the controller's model
    linearised at the reference's set point (:meth:`design`). Only for set-point
    references (:class:`~planarm.reference.Setpoint`); :class:`TVLQR` follows
    trajectories.

    Parameters
    ----------
    wq : array_like (n,) or float
        Weight of the angle errors in ``Q`` [1/rad^2], >= 0.
    wqd : array_like (n,) or float
        Weight of the rate errors in ``Q`` [s^2/rad^2], >= 0.
    wr : array_like (n,) or float
        Weight of the torques in ``R`` [1/(N m)^2], > 0.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> c = planarm.controllers.make("lqr", arm)
    >>> K = c.design(arm, [np.pi / 4, np.pi / 6, -np.pi / 6]).K
    >>> K.shape
    (3, 6)
    """

    spec = LQR_SPEC
    law = staticmethod(lqr_law)

    def design(self, model: PlanarArm, q_ref: ArrayLike) -> Lqr:
        """The :class:`planarm.linear.Lqr` (``K``, ``P``, poles) at the set point
        ``q_ref`` (n,) of ``model``."""
        from .. import _validate as v
        from ..dynamics import gravity_vector
        from ..linear import _lqr, linearize

        v.check_arm(model, f"{self.name}: model")
        q = np.asarray(q_ref, dtype=np.float64)
        A, B = linearize(model, q, np.zeros(model.n), gravity_vector(model, q))
        Q, R = self.weights(model.n)
        return _lqr(A, B, Q, R, f"controller {self.name!r} at q_r = "
                                f"{np.round(q, 6).tolist()}: ")

    def pack_for(self, model: PlanarArm, reference: Reference, t_final: float,
                 control_dt: float | None) -> NDArray[np.float64]:
        if not getattr(reference, "is_setpoint", False):
            raise ConfigError(f"controller {self.name!r}: expected a set-point reference "
                              f"(planarm.reference.Setpoint), got "
                              f"{type(reference).__name__}; 'tvlqr' follows trajectories")
        rp, _ = reference.pack(model)
        key = (model.params.tobytes(), model.gravity, rp.tobytes(), self.pack(model.n).tobytes())
        K = self._cached(key, lambda: self.design(model, rp).K)
        return _table(self.pack(model.n), K[None], 1.0)


class TVLQR(_Linear):
    r"""Time-varying LQR along a reference (formulas in the module docstring).

    .. math:: \tau = \mathrm{ID}(q_r, \dot q_r, \ddot q_r) - K(t)
              \begin{bmatrix} q - q_r\\ \dot q - \dot q_r\end{bmatrix},\qquad
              -\dot P = A^T P + P A - P B R^{-1} B^T P + Q

    ``K(t)`` is designed when the simulation starts (:func:`planarm.linear.tvlqr`),
    on the controller's model along the whole reference up to the run's end,
    with the terminal weight ``P(T)`` the infinite-horizon LQR at the
    reference's end, and sampled every control period (1 ms in continuous
    control), interpolated linearly in between. Designs are cached per model,
    reference, horizon and period (a batch over initial states designs once).
    The table takes ``2 n^2`` numbers per sample: 2.9 MB for the report's 20 s
    circle at 1 kHz.

    Parameters
    ----------
    wq, wqd, wr : array_like (n,) or float
        The weights, as :class:`LQR`'s.

    Examples
    --------
    The design along the first 2 s of the report's circle: a gain ``K (n, 2n)`` and a
    symmetric Riccati solution ``P (2n, 2n)`` per millisecond:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> ctrl = planarm.controllers.make("tvlqr", arm)
    >>> d = ctrl.design(arm, planarm.experiments.get("circle").reference, 2.0)
    >>> d.t.shape, d.K.shape, d.P.shape
    ((2001,), (2001, 3, 6), (2001, 6, 6))
    >>> bool(np.allclose(d.P, np.transpose(d.P, (0, 2, 1))))
    True
    """

    spec = TVLQR_SPEC
    law = staticmethod(lqr_law)

    def design(self, model: PlanarArm, reference: Reference, t_final: float,
               dt: float = 1e-3) -> Tvlqr:
        """The :class:`planarm.linear.Tvlqr` (``t``, ``K``, ``P``) of ``model`` along
        ``reference`` over ``[0, t_final]`` with samples every ``dt`` seconds."""
        from ..linear import tvlqr

        Q, R = self.weights(model.n)
        return tvlqr(model, reference, t_final, Q, R, dt=dt)

    def pack_for(self, model: PlanarArm, reference: Reference, t_final: float,
                 control_dt: float | None) -> NDArray[np.float64]:
        dt = 1e-3 if control_dt is None else float(control_dt)
        rp, rt = reference.pack(model)
        key = (model.params.tobytes(), model.gravity, type(reference).__name__,
               np.asarray(rp).tobytes(), np.asarray(rt).tobytes(), float(t_final), dt,
               self.pack(model.n).tobytes())
        K = self._cached(key, lambda: self.design(model, reference, t_final, dt).K)
        return _table(self.pack(model.n), K, dt)
