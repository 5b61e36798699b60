r"""Learning-based control: iterative learning control (a feedforward torque learned
trial after trial, :func:`ilc`) and a policy trained on ``planarm/Track-v0`` by the
cross-entropy method (:class:`ResidualPolicy`, :func:`train_cem`,
:func:`evaluate_policy`; they need ``planarm[gym]``).

A repetitive task (the report's circle) is run ``trials`` times from the same
initial state. Each trial runs a PD law (or PD + gravity) plus a feedforward
torque ``u_j(t)`` sampled on the control grid, in the compiled digital-control
loop (``method="rk4"``, zero-order hold):

.. math:: \tau_j = K_p e_j + K_d \dot e_j\ [+\, \hat G(q)] + u_j(t_k),
          \qquad e = q_r - q

After trial ``j`` the feedforward of trial ``j + 1`` is learned from its errors,
shifted ``lead`` control ticks ahead (the torque at tick ``k`` first shows in the
state at tick ``k + 1``):

.. math:: u_{j+1}(k) = Q\bigl[u_j(k) + \gamma\, \delta u_j(k)\bigr]

with the learning gain :math:`\gamma`, the optional Q-filter ``Q`` and one of the
updates (:math:`d_j(k) = \delta(k + \ell)` is the shift by ``lead``):

* ``update="norm-optimal"`` (the default): the inverse-model step ``d`` of
  ``"inverse"`` below, plus the norm-optimal correction of the error the
  controller's model says that step leaves (Amann, Owens and Rogers 1996;
  Bristow, Tharayil and Alleyne 2006, section on norm-optimal ILC):

  .. math:: \delta u_j = d_j + C_j + c_j,\qquad
            c_j = \mathrm{arg\,min}_{c}\ \lVert e_j - P(d_j + C_j + c) \rVert^2
            + r\,\lVert c \rVert^2
            = (P^\mathsf{T}P + rI)^{-1} P^\mathsf{T}\bigl(e_j - P (d_j + C_j)\bigr),
            \qquad C_{j+1} = C_j + \gamma c_j,\ C_1 = 0

  (the inverse-model step sets the feedforward to the model's torque along the
  reference plus its torque error along the trial, which would forget the earlier
  corrections; :math:`C_j`, their sum, adds them back), where :math:`P` is the
  lifted (trial-long, lower-triangular) response of the joint angles to the
  feedforward: the controller's model under the same digital
  feedback law, linearised along the reference and discretised exactly on the
  control grid (:func:`closed_loop_model`), solved in O(N) by a Riccati recursion
  (:class:`NormOptimal`), and ``r = input_weight`` [rad^2/(N m)^2]. The
  inverse-model step learns the model's error in one step, gravity's and
  Coriolis' nonlinear terms included, far from the reference as well; the
  norm-optimal term learns what no low-pass PD-type update can, the impulse-like
  torque that takes the arm from rest to the reference's velocity in the first
  milliseconds, and the dynamics of the closed loop. No Q-filter is needed
  (``q_cutoff=None``): ``r`` bounds the correction instead.
* ``update="pd"`` (PD-type): :math:`\delta u = K_p e + K_d \dot e`, the
  feedback law's own gains as learning gains;
* ``update="model"`` (PD-type plus the model's inertia):
  :math:`\delta u = K_p e + K_d \dot e + \hat M(q_r) \ddot e`, the inverse of the
  closed loop's error dynamics :math:`\hat M \ddot e + K_d \dot e + K_p e` on the
  controller's model (gravity's and Coriolis' linear terms left out);
  :math:`\ddot e` is the central difference of :math:`\dot e` on the control grid;
* ``update="inverse"`` (PD-type plus the inverse model):
  :math:`\delta u = K_p e + K_d \dot e + \mathrm{ID}(q_r, \dot q_r, \ddot q_r)
  - \mathrm{ID}(q, \dot q, \ddot q)`, ``ID = M qdd + C qd + G`` of the controller's
  model and :math:`\ddot q` the central difference of the trial's :math:`\dot q`:
  the torque the model says the trial lacked, gravity's and Coriolis' nonlinear
  terms included (so a trial far from the reference, an arm sagging under
  gravity, is corrected in one step rather than through the linear terms).

``Q`` (with ``q_cutoff`` [Hz] given) is a zero-phase low-pass filter: a
Butterworth filter of order ``q_order`` and cut-off ``q_cutoff`` run forwards and
backwards over the trial (``scipy.signal.filtfilt``), so it delays nothing; it
bounds what is learned to the frequencies the model describes, which is what
keeps the PD-type updates from amplifying high-frequency error (robust monotone
convergence; 20 Hz suits them on the report's circle).

The feedforward table is carried in the law's gains array after the PD rows
(as :class:`~planarm.controllers.TVLQR` carries its gains): one header row
(``dt`` [s], the number of samples ``N``, the gravity flag) and then sample
``k``'s ``n`` torques in row ``TAB + k``.

:class:`ResidualPolicy` is computed torque plus a learned linear residual, and
:func:`train_cem` trains it in one :class:`planarm.gym.VectorTrack` per iteration
(their docstrings, and docs/learning-control.md for the measured result).

Examples
--------
>>> import planarm
>>> from planarm.learning import ilc
>>> circle = planarm.experiments.get("circle").replace(t_final=2.0)
>>> arm = planarm.PlanarArm.seed()
>>> out = ilc(arm, planarm.controllers.make("pd", arm), circle, trials=3)
>>> len(out.results), out.feedforward.shape
(3, (2001, 3))
>>> bool(out.rms_task[2] < out.rms_task[0])
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from ._kernels import planar as k
from ._kernels.tables import interval
from .controllers.base import Controller, LawArray, law_kernel
from .controllers.laws import KD_MAX, KP_MAX, PD, PDGravity
from .controllers.spec import Gain, LawSpec
from .errors import ConfigError
from .model import PlanarArm
from .reference import Reference
from .uncertainty import Variation

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .result import Result

_F = NDArray[np.float64]

__all__ = ["ilc", "Ilc", "LearnedFeedforward", "NormOptimal", "closed_loop_model", "plot_trials",
           "ResidualPolicy", "train_cem",
           "Cem", "evaluate_policy"]

Update = Literal["norm-optimal", "pd", "model", "inverse"]

FF_SPEC = LawSpec(
    "ilc", "PD + learned feedforward",
    "tau = Kp e + Kd e' [+ G(q)] + u_ff(t), u_ff sampled on the control grid",
    (Gain("kp", "N m/rad", "stiffness", default=KP_MAX),
     Gain("kd", "N m s/rad", "damping", default=KD_MAX)), design=True, model=False)
_KP, _KD = FF_SPEC.row("kp"), FF_SPEC.row("kd")
#: the header row (dt, number of samples, gravity flag) and the first table row
HDR = FF_SPEC.n_rows
TAB = HDR + 1


@law_kernel
def feedforward_law(G: LawArray, model: Any, t: float, q: LawArray, qd: LawArray,
                    cs: LawArray, qr: LawArray, qdr: LawArray, qddr: LawArray, z: LawArray,
                    tlim: LawArray, tau: LawArray, zd: LawArray, w: LawArray) -> None:
    # tau = Kp e + Kd e' [+ G(q)] + u_ff(t), u_ff interpolated linearly in the table
    n = q.shape[0]
    # a control tick's own sample, not its neighbour's: snap 1e-9 sample
    k0, k1, f = interval(t, G[HDR, 0], int(G[HDR, 1]), 1e-9)
    if G[HDR, 2] != 0.0:
        g = w[k.MROW + n, :n]
        model.gravity(model.P, model.g, cs, g, w)
        for i in range(n):
            tau[i] = g[i]
    else:
        for i in range(n):
            tau[i] = 0.0
    for i in range(n):
        tau[i] += (G[_KP, i] * (qr[i] - q[i]) + G[_KD, i] * (qdr[i] - qd[i])
                   + (1.0 - f) * G[TAB + k0, i] + f * G[TAB + k1, i])


class LearnedFeedforward(Controller):
    r"""PD (optionally + gravity) plus a feedforward torque table (module docstring).

    .. math:: \tau = K_p e + K_d \dot e\ [+\, \hat G(q)] + u(t)

    Parameters
    ----------
    kp, kd : array_like (n,) or float
        The PD gains [N m/rad, N m s/rad], >= 0.
    feedforward : array_like (N, n), optional
        ``u`` [N m] at ``t_k = k dt`` (default none: zeros).
    dt : float
        The table's sample period [s] (default 1 ms, the control period).
    gravity : bool
        Add the model's gravity torque ``G(q)`` (PD + gravity).
    model : PlanarArm, optional
        The controller's model (used for its gravity).
    """

    spec = FF_SPEC
    law = staticmethod(feedforward_law)
    #: the gains, validated (set by Controller's constructor from the spec)
    kp: _F
    kd: _F

    def __init__(self, kp: ArrayLike, kd: ArrayLike, *, feedforward: ArrayLike | None = None,
                 dt: float = 1e-3, gravity: bool = False,
                 model: PlanarArm | None = None) -> None:
        super().__init__(kp, kd, model=model)
        self.dt = v.finite_scalar(f"{self.name}: dt", dt, positive=True)
        self.gravity = bool(gravity)
        self.feedforward: _F | None = (None if feedforward is None else
                                       np.asarray(feedforward, dtype=np.float64))
        if self.feedforward is not None and (self.feedforward.ndim != 2 or
                                             not np.all(np.isfinite(self.feedforward))):
            raise ConfigError(f"{self.name}: feedforward: expected a finite (N, n) array, "
                              f"got shape {self.feedforward.shape}")

    def pack_for(self, model: PlanarArm, reference: Reference, t_final: float,
                 control_dt: float | None) -> _F:
        n = model.n
        head = self.pack(n)
        u = np.zeros((1, n)) if self.feedforward is None else self.feedforward
        if u.shape[1] != n:
            raise ConfigError(f"{self.name}: feedforward: expected {n} columns (one per "
                              f"joint), got {u.shape[1]}")
        G = np.zeros((TAB + u.shape[0], head.shape[1]))
        G[:HDR] = head
        G[HDR, :3] = (self.dt, u.shape[0], 1.0 if self.gravity else 0.0)
        G[TAB:, :n] = u
        return G

    def torque(self, plant: PlanarArm, t: float, q: ArrayLike, qd: ArrayLike,
               q_ref: ArrayLike, qd_ref: ArrayLike, qdd_ref: ArrayLike,
               z: ArrayLike | None = None, torque_limit: ArrayLike | None = None) -> _F:
        raise ConfigError(f"{self.name}: its feedforward table is packed when a simulation "
                          f"starts; evaluate it in planarm.simulate")

    def describe(self) -> dict[str, Any]:
        d = super().describe()
        d["gravity"] = self.gravity
        d["feedforward_samples"] = 0 if self.feedforward is None else int(self.feedforward.shape[0])
        return d


@dataclass(frozen=True)
class Ilc:
    """What :func:`ilc` returns.

    Attributes
    ----------
    results : list of Result
        Every trial's run (trial 1 is the feedback law alone), on the control grid.
    feedforward : ndarray (N, n)
        The feedforward learned from the last trial [N m] (what trial
        ``trials + 1`` would apply), at ``t_k = k control_dt``.
    rms_task : ndarray (trials,)
        Each trial's task-space RMS error [m].
    rms_joint : ndarray (trials, n)
        Each trial's joint RMS errors [rad].
    settings : dict
        The learning settings (update, gain, lead, filter; the input weight of
        ``"norm-optimal"``).
    """

    results: list[Result]
    feedforward: _F
    rms_task: _F
    rms_joint: _F
    settings: dict[str, Any]

    def plot(self, *, compare: dict[str, float] | None = None,
             ax: Axes | None = None) -> Figure:
        """:func:`plot_trials` of this result."""
        return plot_trials(self, compare=compare, ax=ax)

    def to_dict(self) -> dict[str, Any]:
        return {"rms_task": self.rms_task.tolist(), "rms_joint": self.rms_joint.tolist(),
                "settings": self.settings}


def _shift(x: _F, lead: int) -> _F:
    if lead == 0:
        return x
    return np.vstack([x[lead:], np.repeat(x[-1:], lead, axis=0)])


def closed_loop_model(model: PlanarArm, q: _F, qd: _F, qdd: _F, kp: ArrayLike,
                      kd: ArrayLike, *, gravity: bool = False,
                      control_dt: float = 1e-3) -> tuple[_F, _F]:
    r"""The digital feedback loop of ``model`` linearised along a trajectory, on the
    control grid: :math:`\delta x_{k+1} = A_k\,\delta x_k + B_k\,\delta u_k`.

    ``x = (q, qd)`` and ``u`` the feedforward torque held over tick ``k`` (zero-order
    hold). The plant's linearisation :math:`(A_c, B_c)` at :math:`(q_k, \dot q_k,
    \tau_k = \mathrm{ID}(q_k, \dot q_k, \ddot q_k))` (:func:`planarm.linearize`) is
    discretised exactly, :math:`[\Phi_k\ \Gamma_k] = [I\ 0]\exp\bigl(\begin{smallmatrix}
    A_c & B_c \\ 0 & 0\end{smallmatrix}\bigr)\Delta t`, and closed by the feedback
    law sampled at tick ``k``: :math:`\delta\tau = -K_p\,\delta q - K_d\,\delta\dot q
    [+\,\partial G/\partial q\,\delta q] + \delta u`, so
    :math:`A_k = \Phi_k - \Gamma_k [K_p - \partial G/\partial q\ \ K_d]`,
    :math:`B_k = \Gamma_k`.

    Parameters
    ----------
    model : PlanarArm
        The controller's model.
    q, qd, qdd : ndarray (N, n)
        The trajectory [rad, rad/s, rad/s^2] (the reference, in :func:`ilc`).
    kp, kd : array_like (n,) or float
        The feedback gains [N m/rad, N m s/rad].
    gravity : bool
        The feedback law adds the model's gravity torque (PD + gravity).
    control_dt : float
        The control period [s].

    Returns
    -------
    A : ndarray (N, 2n, 2n)
    B : ndarray (N, 2n, n)
        [s^2/(kg m^2) and s/(kg m^2)].

    Examples
    --------
    >>> import numpy as np, planarm
    >>> from planarm.learning import closed_loop_model
    >>> arm = planarm.PlanarArm.seed()
    >>> q, qd, qdd = planarm.experiments.CIRCLE.reference.evaluate(arm, np.arange(5) * 1e-3)
    >>> A, B = closed_loop_model(arm, q, qd, qdd, kp=100.0, kd=20.0)
    >>> A.shape, B.shape
    ((5, 6, 6), (5, 6, 3))
    """
    from scipy.linalg import expm

    from .dynamics import inverse_dynamics
    from .linear import _gravity_jacobian, linearize

    n = model.n
    kp = np.broadcast_to(np.asarray(kp, dtype=np.float64), (n,))
    kd = np.broadcast_to(np.asarray(kd, dtype=np.float64), (n,))
    Ac, Bc = linearize(model, q, qd, inverse_dynamics(model, q, qd, qdd))
    aug = np.zeros((q.shape[0], 3 * n, 3 * n))
    aug[:, :2 * n, :2 * n] = Ac * control_dt
    aug[:, :2 * n, 2 * n:] = Bc * control_dt
    E = expm(aug)
    Phi, Gam = E[:, :2 * n, :2 * n], E[:, :2 * n, 2 * n:]
    Kfb = np.zeros((q.shape[0], n, 2 * n))
    Kfb[:, :, :n] = np.diag(kp)
    Kfb[:, :, n:] = np.diag(kd)
    if gravity:   # the law's gravity term, linearised: dG/dq
        Kfb[:, :, :n] -= _gravity_jacobian(model, q)
    return Phi - Gam @ Kfb, Gam


class NormOptimal:
    r"""Norm-optimal learning on a linear time-varying model (:func:`ilc`'s
    ``update="norm-optimal"``).

    For the model :math:`\delta x_{k+1} = A_k \delta x_k + B_k \delta u_k`,
    :math:`\delta x_0 = 0`, :meth:`solve` returns the correction minimising

    .. math:: J(\delta u) = \sum_{k=0}^{N-1} \lVert y_k - \delta q_k \rVert^2
              + r \sum_{k=0}^{N-2} \lVert \delta u_k \rVert^2

    (:math:`\delta q` the first ``n`` entries of :math:`\delta x`; Amann, Owens
    and Rogers 1996): the regularised least-squares solution
    :math:`(P^\mathsf{T} P + r I)^{-1} P^\mathsf{T} y` of the lifted model
    :math:`\delta q = P \delta u`, computed in O(N) by a backward Riccati
    recursion (whose gains depend on the model only, computed here once) and a
    backward pass for ``y``'s feedforward term. :meth:`response` is
    :math:`P \delta u`.

    Parameters
    ----------
    A : ndarray (N, 2n, 2n)
    B : ndarray (N, 2n, n)
        The model (:func:`closed_loop_model`).
    input_weight : float
        ``r`` (> 0) [rad^2/(N m)^2].

    Examples
    --------
    >>> import numpy as np, planarm
    >>> from planarm.learning import NormOptimal, closed_loop_model
    >>> arm = planarm.PlanarArm.seed()
    >>> t = np.arange(201) * 1e-3
    >>> q, qd, qdd = planarm.experiments.CIRCLE.reference.evaluate(arm, t)
    >>> lq = NormOptimal(*closed_loop_model(arm, q, qd, qdd, 100.0, 20.0), 1e-12)
    >>> y = np.tile([1e-3, 0.0, 0.0], (201, 1))          # 1 mrad more on joint 1
    >>> du = lq.solve(y)                                  # the feedforward change [N m]
    >>> bool(np.abs(lq.response(du) - y)[20:].max() < 1e-5)   # reached within 20 ms
    True
    """

    def __init__(self, A: _F, B: _F, input_weight: float) -> None:
        A, B = np.asarray(A, dtype=np.float64), np.asarray(B, dtype=np.float64)
        if B.ndim != 3 or B.shape[1] != 2 * B.shape[2] or B.shape[0] < 2:
            raise ConfigError(f"B: expected shape (N, 2n, n) with N >= 2, got shape {B.shape}")
        if A.shape != (B.shape[0], B.shape[1], B.shape[1]):
            raise ConfigError(f"A: expected shape {(B.shape[0], B.shape[1], B.shape[1])} "
                              f"(B's N and 2n), got shape {A.shape}")
        input_weight = v.finite_scalar("input_weight", input_weight, positive=True)
        self.A, self.B = A, B
        N, m, n = B.shape
        self.n = n
        W = np.zeros((m, m))
        W[:n, :n] = np.eye(n)
        P = W.copy()
        self.K = np.zeros((N - 1, n, m))
        self.L = np.zeros((N - 1, n, m))
        self.F = np.zeros((N - 1, m, m))
        R = input_weight * np.eye(n)
        for i in range(N - 2, -1, -1):
            a, b = A[i], B[i]
            bp = b.T @ P
            S = R + bp @ b
            self.K[i] = np.linalg.solve(S, bp @ a)
            self.L[i] = np.linalg.solve(S, b.T)
            self.F[i] = a - b @ self.K[i]
            P = W + a.T @ P @ self.F[i]
            P = 0.5 * (P + P.T)

    def response(self, du: _F) -> _F:
        """``dq`` (N, n): the model's joint response to the correction ``du`` (N, n)
        (its last row unused)."""
        x = np.zeros(self.A.shape[1])
        dq = np.zeros((du.shape[0], self.n))
        for i in range(du.shape[0] - 1):
            x = self.A[i] @ x + self.B[i] @ du[i]
            dq[i + 1] = x[:self.n]
        return dq

    def solve(self, y: _F) -> _F:
        """The minimiser ``du`` (N, n) [N m] of ``J`` for the target ``y`` (N, n)
        [rad] (its last row zero: the torque at the last sample acts after the trial)."""
        N, n = y.shape
        s = np.zeros(self.A.shape[1])
        s[:n] = -y[-1]
        kf = np.zeros((N, n))
        for i in range(N - 2, -1, -1):
            kf[i] = self.L[i] @ s
            s = self.F[i].T @ s
            s[:n] -= y[i]
        x = np.zeros(self.A.shape[1])
        du = np.zeros((N, n))
        for i in range(N - 1):
            du[i] = -self.K[i] @ x - kf[i]
            x = self.A[i] @ x + self.B[i] @ du[i]
        return du


def ilc(arm: PlanarArm, controller: Controller, reference: Any, trials: int = 10, *,
        t_final: float | None = None, q0: ArrayLike | None = None,
        qd0: ArrayLike | None = None, learning_gain: float = 1.0,
        update: Update = "norm-optimal", lead: int = 1, q_cutoff: float | None = None,
        q_order: int = 2, input_weight: float = 1e-6, control_dt: float = 1e-3,
        variation: Variation | None = None, torque_limit: ArrayLike | None = None) -> Ilc:
    r"""Run ``trials`` trials of iterative learning control (module docstring).

    Parameters
    ----------
    arm : PlanarArm
        The nominal arm: the plant (with ``variation``) and the controller's
        default model.
    controller : PD, PDGravity or LearnedFeedforward
        The feedback law; its gains (and ``model=``) are kept.
    reference : Reference or Experiment
        The task; an :class:`~planarm.experiments.Experiment` also gives
        ``t_final``, ``q0`` and ``qd0``.
    trials : int
        Number of trials (>= 1).
    t_final : float, optional
        Duration of a trial [s] (required with a Reference).
    q0, qd0 : array_like (n,), optional
        The initial state of every trial (as :func:`planarm.simulate`).
    learning_gain : float
        :math:`\gamma` (> 0).
    update : {"norm-optimal", "pd", "model", "inverse"}
        The learning update (module docstring): the inverse-model step plus the
        norm-optimal correction on the linearised closed loop, PD-type, PD-type
        plus the model's inertia, or PD-type plus the inverse model's torque error.
    lead : int
        Control ticks the error is shifted ahead (>= 0); with ``"norm-optimal"``
        it shifts the inverse-model step (the correction is causal by construction).
    q_cutoff : float, optional
        Cut-off of the zero-phase Q-filter [Hz], below the Nyquist frequency
        ``1 / (2 control_dt)``; default none: no Q-filter.
    q_order : int
        Order of the Butterworth Q-filter (>= 1).
    input_weight : float
        ``r`` of the norm-optimal update [rad^2/(N m)^2] (> 0): the weight of the
        correction's torque against the joint errors (unit weight) in its cost.
    control_dt : float
        Control period [s] (1 ms); the feedforward is sampled on it.
    variation : Variation, optional
        How the plant differs from ``arm`` (unknown to the controller). Its
        measurement noise reaches the feedback law; the learning update reads
        the recorded states of each trial (its ``Result``), not the noisy
        measurements.
    torque_limit : float or array_like (n,), optional
        Actuator saturation [N m], as :func:`planarm.simulate`'s.

    Returns
    -------
    Ilc
    """
    from scipy.signal import butter, filtfilt

    from .dynamics import inverse_dynamics, mass_matrix
    from .simulate import simulate

    v.check_arm(arm)
    if hasattr(reference, "reference") and hasattr(reference, "t_final"):   # an Experiment
        exp = reference
        reference = exp.reference
        t_final = exp.t_final if t_final is None else t_final
        q0 = exp.q0 if q0 is None else q0
        qd0 = exp.qd0 if qd0 is None else qd0
    if not isinstance(reference, Reference):
        raise ConfigError(f"reference: expected a planarm.reference.Reference or an "
                          f"Experiment, got {type(reference).__name__}")
    if t_final is None:
        raise ConfigError("t_final: required when reference is a Reference (the length of a "
                          "trial [s])")
    t_final = v.finite_scalar("t_final", t_final, positive=True)
    trials = v.integer("trials", trials, minimum=1)
    gain = v.finite_scalar("learning_gain", learning_gain, positive=True)
    how = v.choice("update", update, ("norm-optimal", "pd", "model", "inverse"))
    input_weight = v.finite_scalar("input_weight", input_weight, positive=True)
    lead = v.integer("lead", lead, minimum=0)
    q_order = v.integer("q_order", q_order, minimum=1)
    control_dt = v.finite_scalar("control_dt", control_dt, positive=True)
    nyq = 0.5 / control_dt
    if q_cutoff is not None:
        q_cutoff = v.finite_scalar("q_cutoff", q_cutoff, positive=True)
    if q_cutoff is not None and q_cutoff >= nyq:
        raise ConfigError(f"q_cutoff: expected a cut-off below the Nyquist frequency "
                          f"{nyq:g} Hz of control_dt = {control_dt:g} s, got {q_cutoff:g} Hz")
    if isinstance(controller, LearnedFeedforward):
        kp, kd, grav, cmodel = controller.kp, controller.kd, controller.gravity, controller.model
    elif type(controller) in (PD, PDGravity):
        g = controller.gains()
        kp, kd, cmodel = g["kp"], g["kd"], controller.model
        grav = type(controller) is PDGravity
    else:
        raise ConfigError(f"controller: expected the feedback law PD or PDGravity "
                          f"(planarm.controllers.PD, PDGravity), got "
                          f"{type(controller).__name__}")
    steps = t_final / control_dt
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ConfigError(f"control_dt: expected t_final ({t_final:g} s) to be a whole "
                          f"number of control periods, got {steps:.6g}")
    N = int(round(steps)) + 1
    n = arm.n
    if lead > N - 1:
        raise ConfigError(f"lead: expected at most {N - 1} control ticks (a trial of "
                          f"{t_final:g} s at control_dt = {control_dt:g} s has {N} samples), "
                          f"got {lead}")
    _trials_fit(trials, t_final, control_dt, n, N, how == "norm-optimal")
    law = LearnedFeedforward(kp, kd, feedforward=np.zeros((N, n)), dt=control_dt,
                             gravity=grav, model=cmodel)
    model = law.model_for(arm)
    ba = None if q_cutoff is None else butter(q_order, q_cutoff / nyq)
    results, Mr, IDr, lq = [], None, None, None
    u = np.zeros((N, n))
    corr = np.zeros((N, n))   # the norm-optimal corrections learned so far
    for _ in range(trials):
        law.feedforward = u
        res = simulate(arm, law, reference, t_final, q0=q0, qd0=qd0, method="rk4",
                       control_dt=control_dt, dt_out=control_dt, variation=variation,
                       torque_limit=torque_limit)
        results.append(res)
        e = res.q_ref - res.q
        ed = res.qd_ref - res.qd
        du = np.broadcast_to(law.kp, (n,)) * e + np.broadcast_to(law.kd, (n,)) * ed
        if how == "model":
            if Mr is None:
                Mr = mass_matrix(model, res.q_ref)
            edd = np.gradient(ed, control_dt, axis=0)
            du = du + np.einsum("kij,kj->ki", Mr, edd)
        elif how in ("inverse", "norm-optimal"):
            if IDr is None:
                qddr = reference.evaluate(model, res.t)[2]
                IDr = inverse_dynamics(model, res.q_ref, res.qd_ref, qddr)
                if how == "norm-optimal":
                    lq = NormOptimal(*closed_loop_model(
                        model, res.q_ref, res.qd_ref, qddr, law.kp, law.kd, gravity=grav,
                        control_dt=control_dt), input_weight)
            qdd = np.gradient(res.qd, control_dt, axis=0)
            du = _shift(du + IDr - inverse_dynamics(model, res.q, res.qd, qdd), lead)
            if lq is not None:   # keep the corrections so far, add what the model says is left
                du = du + corr
                c = lq.solve(e - lq.response(du))
                du = du + c
                corr = corr + gain * c
        if how not in ("inverse", "norm-optimal"):
            du = _shift(du, lead)
        u = u + gain * du
        if ba is not None:
            u = filtfilt(ba[0], ba[1], u, axis=0)
    metrics = [r.metrics() for r in results]
    settings = {"update": how, "learning_gain": gain, "lead": lead,
                "q_filter": "no Q-filter" if q_cutoff is None else
                            f"zero-phase Butterworth (filtfilt), order {q_order}, "
                            f"cut-off {q_cutoff:g} Hz", "control_dt": control_dt,
                "feedback": "pd+gravity" if grav else "pd", "trials": trials}
    if how == "norm-optimal":
        settings["input_weight"] = input_weight
    return Ilc(results, u, np.array([m.rms_task for m in metrics]),
               np.array([m.rms_joint for m in metrics]), settings)


def _trials_fit(trials: int, t_final: float, control_dt: float, n: int, N: int,
                model: bool) -> None:
    """Refuse an :func:`ilc` request that could not finish, before it starts: a trial whose
    run :func:`planarm.simulate` would refuse (its output past ``MAX_OUTPUT_BYTES``), or
    ``trials`` results (every trial's run is kept) that would not fit in memory."""
    from .simulate import MAX_OUTPUT_BYTES, _check_output, _output_size, _size

    _check_output(t_final, control_dt, n, MAX_OUTPUT_BYTES, step="control_dt",
                  what=" per trial (each a planarm.simulate run)",
                  advice="lengthen control_dt or shorten t_final")
    _, per = _output_size(t_final, control_dt, n)
    work = 8.0 * N * (34 * n * n if model else 4 * n)   # the update's model and tables
    v.fits_memory("trials", f"trials = {trials:,} of {t_final:g} s", trials * per + work,
                 f"results ({_size(per)} per trial, every trial kept)")


def _gains(name: str, value: ArrayLike, n: int, unit: str) -> _F:
    """``value`` as n joint gains [``unit``] >= 0: a number (every joint) or one per joint."""
    a = v.numbers(name, value, f"a number or {n} numbers (one per joint) [{unit}]")
    if a.ndim > 1 or (a.ndim == 1 and a.shape[0] != n):
        raise ConfigError(f"{name}: expected a number or {n} numbers (one per joint) "
                          f"[{unit}], got shape {a.shape}")
    g = np.broadcast_to(a, (n,)).copy()
    for i, x in enumerate(g):
        if not (np.isfinite(x) and x >= 0.0):
            at = f" at joint {i + 1}" if a.ndim else ""
            raise ConfigError(f"{name}: expected finite values >= 0 [{unit}], got {x}{at}")
    return g


def _figure(ax: Axes | None) -> Figure:
    """A new 6 x 3.6 in Figure when ``ax`` is None, else the Figure ``ax`` is drawn in."""
    from matplotlib.figure import Figure

    if ax is None:
        return Figure(figsize=(6.0, 3.6))
    parent = ax.figure
    return parent if isinstance(parent, Figure) else parent.figure   # a SubFigure's root


def plot_trials(out: Ilc, *, compare: dict[str, float] | None = None,
                ax: Axes | None = None) -> Figure:
    """The task RMS error per trial (log scale), with horizontal lines for the
    laws in ``compare`` (label -> RMS [m]). Returns the Figure (never shows)."""
    import matplotlib

    fig = _figure(ax)
    if ax is None:
        ax = fig.add_subplot()
    k = np.arange(1, len(out.rms_task) + 1)
    ax.semilogy(k, out.rms_task, "o-", label=f"PD + ILC ({out.settings['update']})")
    for i, (label, val) in enumerate((compare or {}).items()):
        ax.axhline(val, ls="--", color=matplotlib.colormaps["tab10"](i + 1), label=label)
    ax.set_xlabel("trial")
    ax.set_ylabel("task RMS error [m]")
    ax.set_xticks(k)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return fig


# -- a policy learned on planarm/Track-v0 -------------------------------------------------

class ResidualPolicy:
    r"""A linear residual on top of computed torque, for ``planarm/Track-v0``.

    From a Track observation (``[cos q, sin q, qd, q_r - q, qd_r - qd, p - p_r]``)
    at control tick ``k``:

    .. math:: \tau = \hat M(q)\,(\ddot q_r + K_d \dot e + K_p e) + \hat C(q, \dot q)\,\dot q
              + \hat G(q) + s\,(W \phi + k_e \circ e + k_{\dot e} \circ \dot e),
              \qquad \phi = [\cos\vartheta, \sin\vartheta]

    with :math:`e = q_r - q`, :math:`\vartheta_i = q_1 + \dots + q_i` the links'
    absolute angles, the computed-torque law of the controller's model ``arm``
    (:class:`~planarm.controllers.ComputedTorque`, the report's gains by default)
    and the learned parameters ``theta = [W (n, 2n) row by row, k_e (n), k_ed (n)]``
    (``n_params = 2 n^2 + 2 n``), scaled by ``scale`` [N m]. A gravity or payload
    error is linear in :math:`\cos\vartheta, \sin\vartheta`, so ``W`` can
    represent it exactly; ``k_e, k_ed`` add joint stiffness and damping.
    ``W = 0`` is computed torque itself (to 1e-9 rad of
    :func:`planarm.simulate`'s ``"ctc"``, ``tests/test_learning.py``).

    Parameters
    ----------
    arm : PlanarArm
        The controller's model (the nominal arm).
    reference : Reference, optional
        The task's reference (default the report's circle, Track-v0's).
    steps : int
        Control ticks of ``qdd_r`` to tabulate (>= the episodes' length).
    kp, kd : array_like (n,), optional
        Computed torque's gains (default ``planarm.controllers.make("ctc", arm)``'s).
    control_dt : float
        The environment's control period [s].
    scale : float
        ``s`` [N m] (> 0): the torque of a unit entry of ``W`` per unit feature.
    """

    def __init__(self, arm: PlanarArm, reference: Reference | None = None, *,
                 steps: int = 20000, kp: ArrayLike | None = None,
                 kd: ArrayLike | None = None, control_dt: float = 1e-3,
                 scale: float = 10.0) -> None:
        from . import controllers
        from .experiments import CIRCLE

        self.arm = v.check_arm(arm)
        n = arm.n
        self.reference = CIRCLE.reference if reference is None else reference
        if not isinstance(self.reference, Reference):
            raise ConfigError(f"reference: expected a planarm.reference.Reference, got "
                              f"{type(self.reference).__name__}")
        self.steps = v.integer("steps", steps, minimum=1)
        # the reference's q, qd, qdd evaluated at every tick, qdd kept
        v.fits_memory("steps", f"steps = {self.steps:,}", (self.steps + 1.0) * 8.0 * (4 * n + 1),
                     "reference table (q, qd, qdd at every control tick)")
        self.control_dt = v.finite_scalar("control_dt", control_dt, positive=True)
        self.scale = v.finite_scalar("scale", scale, positive=True)
        ctc = controllers.make("ctc", arm).gains()
        self.kp = (np.broadcast_to(ctc["kp"], (n,)).copy() if kp is None else
                   _gains("kp", kp, n, "N m/rad"))
        self.kd = (np.broadcast_to(ctc["kd"], (n,)).copy() if kd is None else
                   _gains("kd", kd, n, "N m s/rad"))
        t = np.arange(self.steps + 1) * self.control_dt
        self.qddr = self.reference.evaluate(arm, t)[2]
        self.n_params = 2 * n * n + 2 * n

    def features(self, obs: np.ndarray) -> np.ndarray:
        """``phi`` (B, 2n) of the observations ``obs`` (B, 5n + 2)."""
        n = self.arm.n
        th = np.cumsum(np.arctan2(obs[:, n:2 * n], obs[:, :n]), axis=1)
        return np.concatenate([np.cos(th), np.sin(th)], axis=1)

    def __call__(self, obs: ArrayLike, k: int, theta: ArrayLike) -> _F:
        """Torques (B, n) [N m] of the observations ``obs`` (B, 5n + 2) at tick ``k``
        under the parameters ``theta`` (B, n_params), one row per environment; a row
        whose state is so large that its torque overflows is not finite."""
        from ._kernels import batch as kb

        n = self.arm.n
        obs = v.numbers("obs", obs, f"Track observations of shape (B, {5 * n + 2})",
                        strict=False)
        theta = v.numbers("theta", theta, f"parameters of shape (B, {self.n_params})",
                          strict=False)
        k = v.integer("k", k, minimum=0, what="a control tick")
        if obs.ndim != 2 or obs.shape[1] != 5 * n + 2:
            raise ConfigError(f"obs: expected Track observations of shape (B, {5 * n + 2}), "
                              f"got shape {obs.shape}")
        B = obs.shape[0]
        if theta.shape != (B, self.n_params):
            raise ConfigError(f"theta: expected parameters of shape ({B}, {self.n_params}) "
                              f"(one row per observation), got shape {theta.shape}")
        q = np.arctan2(obs[:, n:2 * n], obs[:, :n])
        qd = obs[:, 2 * n:3 * n]
        e, ed = obs[:, 3 * n:4 * n], obs[:, 4 * n:5 * n]
        a = self.qddr[min(k, self.steps)] + self.kd * ed + self.kp * e
        tau = np.empty((B, n))
        with np.errstate(all="ignore"):   # a diverging state gives a non-finite row
            kb.rnea(self.arm.params, self.arm.gravity, np.ascontiguousarray(q),
                    np.ascontiguousarray(qd), np.ascontiguousarray(a), tau)
            W = theta[:, :2 * n * n].reshape(B, n, 2 * n)
            res = (np.einsum("bij,bj->bi", W, self.features(obs))
                   + theta[:, 2 * n * n:2 * n * n + n] * e + theta[:, 2 * n * n + n:] * ed)
            out: _F = tau + self.scale * res
            return out


@dataclass(frozen=True)
class Cem:
    """What :func:`train_cem` returns.

    Attributes
    ----------
    theta : ndarray (n_params,)
        The learned parameters: the sampling distribution's final mean.
    returns : ndarray (iterations + 1,)
        The training curve: the return of the distribution's mean before each
        iteration and after the last (entry 0 is ``theta0``'s).
    elite_returns : ndarray (iterations,)
        The mean return of each iteration's elite.
    sigma : ndarray (iterations + 1,)
        The mean standard deviation of the sampling distribution.
    settings : dict
        The training settings.
    """

    theta: np.ndarray
    returns: _F
    elite_returns: _F
    sigma: _F
    settings: dict[str, Any]

    def plot(self, ax: Axes | None = None) -> Figure:
        """The training curve: the mean policy's and the elite's return per
        iteration. Returns the Figure (never shows)."""
        fig = _figure(ax)
        if ax is None:
            ax = fig.add_subplot()
        it = np.arange(len(self.returns))
        ax.plot(it, self.returns, "o-", label="mean of the distribution")
        ax.plot(it[1:], self.elite_returns, "s--", ms=4, label="elite (mean)")
        ax.set_xlabel("iteration")
        ax.set_ylabel("episode return")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return fig

    def to_dict(self) -> dict[str, Any]:
        return {"theta": self.theta.tolist(), "returns": self.returns.tolist(),
                "elite_returns": self.elite_returns.tolist(), "sigma": self.sigma.tolist(),
                "settings": self.settings}


def _episodes(policy: ResidualPolicy, thetas: _F, steps: int, seed: int,
              env_kw: dict[str, Any]) -> tuple[_F, _F]:
    """Run one Track episode of ``steps`` ticks per row of ``thetas`` in one vector
    environment; returns (returns (B,), distances (B, steps + 1))."""
    from . import gym as pg

    B = thetas.shape[0]
    env = pg.VectorTrack(B, policy.arm, max_steps=steps, reference=policy.reference,
                         control_dt=policy.control_dt, **env_kw)
    obs, _ = env.reset(seed=seed)
    dist = np.zeros((B, steps + 1))
    p0 = env._plant.ee(env._b.X) - env._t.pr[0]   # the true start, not its noisy observation
    dist[:, 0] = np.hypot(p0[:, 0], p0[:, 1])
    ret = np.zeros(B)
    alive = np.ones(B, dtype=bool)
    for tick in range(steps):
        tau = policy(obs, tick, thetas)
        alive &= np.all(np.isfinite(tau), axis=1)   # a diverged run has failed
        tau[~alive] = 0.0
        obs, r, term, trunc, info = env.step(tau)
        ret += np.where(alive, r, -10.0)   # a failed run scores -10 per remaining tick
        dist[:, tick + 1] = np.where(alive, info["distance"], np.inf)
        alive &= ~term
    return ret, dist


def _check_theta(policy: ResidualPolicy, name: str, theta: ArrayLike | None) -> _F:
    if theta is None:
        return np.zeros(policy.n_params)
    t = np.array(v.numbers(name, theta, f"{policy.n_params} finite parameters"))
    if t.shape != (policy.n_params,):
        raise ConfigError(f"{name}: expected {policy.n_params} finite parameters, got "
                          f"shape {t.shape}")
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ConfigError(f"{name}: expected {policy.n_params} finite parameters, got "
                          f"{t[i]} at index {i}")
    return t


def _check_policy(policy: object) -> ResidualPolicy:
    if not isinstance(policy, ResidualPolicy):
        raise ConfigError(f"policy: expected a planarm.learning.ResidualPolicy, got "
                          f"{type(policy).__name__}")
    return policy


#: bytes of one environment of an episode batch besides its distances and parameters
#: (its generator, about 1 KB, and its rows of the vector environment's arrays)
_ENV_BYTES = 2048


def train_cem(policy: ResidualPolicy, *, iterations: int = 20, population: int = 24,
              elite: float = 0.25, sigma: float = 1.0, steps: int = 2000, seed: int = 0,
              theta0: ArrayLike | None = None, variation: Variation | None = None,
              torque_limit: ArrayLike | None = None, ctrl_cost: float = 0.0) -> Cem:
    r"""Train ``policy`` on ``planarm/Track-v0`` by the cross-entropy method.

    Each iteration samples ``population`` parameter vectors from a diagonal
    Gaussian :math:`\mathcal N(\mu, \mathrm{diag}\,\sigma^2)`, runs one episode
    of ``steps`` control ticks for each and for the mean :math:`\mu` (all in one
    :class:`planarm.gym.VectorTrack`, one compiled call per tick), and refits
    :math:`\mu, \sigma` to the best ``elite`` fraction:
    :math:`\mu \leftarrow \mathrm{mean}(\mathrm{elite})`,
    :math:`\sigma \leftarrow \mathrm{std}(\mathrm{elite}) + 0.02\,\sigma_0`
    (the floor keeps it exploring). The return is Track-v0's reward summed
    over the episode: :math:`-\sum_k \|p_k - p_{r,k}\| - c_\tau \|\tau_k\|^2`,
    with a failed run (a non-finite state or torque) scoring -10 for every tick
    it has left.

    Parameters
    ----------
    policy : ResidualPolicy
        The policy to train (its model is the controller's; the plant is
        ``policy.arm`` with ``variation``, unknown to the policy).
    iterations : int
        Number of iterations (>= 1).
    population : int
        Samples per iteration (>= 2).
    elite : float
        Fraction of the population kept, in (0, 1]; at least 2 samples.
    sigma : float
        The initial standard deviation of every parameter (> 0).
    steps : int
        Control ticks per episode (1 <= steps <= policy.steps).
    seed : int
        Seeds the sampling and the environments' resets (their observation
        noise): the same seed gives the same result.
    theta0 : array_like (n_params,), optional
        The initial mean (default zeros: computed torque alone).
    variation : Variation, optional
        How the plant differs from the policy's model.
    torque_limit : float or array_like (n,), optional
        The environment's torque limits [N m] (default None: the arm's ``tau_max``,
        unbounded where it has none, as :func:`planarm.simulate`'s; Track-v0's own
        default is 100 N m where the arm has no ``tau_max``).
    ctrl_cost : float
        Track-v0's :math:`c_\tau` (default 0: the return is the task error alone).

    Returns
    -------
    Cem

    Examples
    --------
    >>> import planarm
    >>> from planarm.learning import ResidualPolicy, train_cem
    >>> from planarm.uncertainty import Variation
    >>> pol = ResidualPolicy(planarm.PlanarArm.seed(), steps=300)
    >>> out = train_cem(pol, iterations=2, population=6, steps=300,
    ...                 variation=Variation(payload=1.0))
    >>> out.returns.shape, out.theta.shape
    ((3,), (24,))
    """
    policy = _check_policy(policy)
    iterations = v.integer("iterations", iterations, minimum=1)
    population = v.integer("population", population, minimum=2)
    elite = v.finite_scalar("elite", elite, positive=True)
    if elite > 1.0:
        raise ConfigError(f"elite: expected a fraction of the population in (0, 1], got "
                          f"{elite:g}")
    n_elite = max(2, int(round(elite * population)))
    sigma0 = v.finite_scalar("sigma", sigma, positive=True)
    steps = v.integer("steps", steps, minimum=1)
    if steps > policy.steps:
        raise ConfigError(f"steps: expected at most the policy's {policy.steps} tabulated "
                          f"ticks, got {steps}")
    seed = v.integer("seed", seed, minimum=0)
    v.fits_memory("population", f"population = {population:,} with steps = {steps:,}",
                 (population + 1.0) * (8.0 * (steps + 1 + 3 * policy.n_params) + _ENV_BYTES),
                 "episodes (one environment per sample, each with its distances and "
                 "parameters)")
    # the training curve: three Python floats (32 bytes each, 3 lists) per iteration
    v.fits_memory("iterations", f"iterations = {iterations:,}", 96.0 * (iterations + 1),
                 "training curve (returns, elite returns and sigma per iteration)")
    mu = _check_theta(policy, "theta0", theta0)
    ctrl_cost = v.finite_scalar("ctrl_cost", ctrl_cost, minimum=0.0)
    variation = Variation() if variation is None else variation
    if not isinstance(variation, Variation):
        raise ConfigError(f"variation: expected a planarm.uncertainty.Variation, got "
                          f"{type(variation).__name__}")
    env_kw = dict(variation=variation, torque_limit=torque_limit, ctrl_cost=ctrl_cost)
    rng = np.random.default_rng(seed)
    sd = np.full(policy.n_params, sigma0)
    returns, elites, sigmas = [], [], [float(sd.mean())]
    for _ in range(iterations):
        samples = mu + sd * rng.standard_normal((population, policy.n_params))
        ret, _ = _episodes(policy, np.vstack([mu, samples]), steps, seed, env_kw)
        returns.append(float(ret[0]))
        best = np.argsort(-ret[1:], kind="stable")[:n_elite]
        elites.append(float(ret[1:][best].mean()))
        mu = samples[best].mean(axis=0)
        sd = samples[best].std(axis=0) + 0.02 * sigma0
        sigmas.append(float(sd.mean()))
    ret, _ = _episodes(policy, mu[None], steps, seed, env_kw)
    returns.append(float(ret[0]))
    settings = {"method": "cross-entropy", "iterations": iterations, "population": population,
                "elite": n_elite, "sigma": sigma0, "steps": steps, "seed": seed,
                "ctrl_cost": ctrl_cost, "scale": policy.scale}
    return Cem(mu, np.array(returns), np.array(elites), np.array(sigmas), settings)


def evaluate_policy(policy: ResidualPolicy, theta: ArrayLike | None = None, *,
                    steps: int | None = None, variation: Variation | None = None,
                    torque_limit: ArrayLike | None = None, seed: int = 0) -> dict[str, Any]:
    """One Track episode of ``steps`` ticks (default ``policy.steps``) under the
    parameters ``theta`` (default zeros: computed torque), with the plant's
    ``variation`` and the environment's ``torque_limit`` [N m] (as
    :func:`train_cem`'s).

    Returns a dict: ``t`` (steps + 1,) [s], ``distance`` (steps + 1,) the
    end effector's distance to the reference [m] at every tick, and ``rms_task``,
    its RMS [m] (the task RMS of :meth:`planarm.Result.metrics` on the control
    grid; ``inf`` if the run failed).
    """
    policy = _check_policy(policy)
    steps = policy.steps if steps is None else v.integer("steps", steps, minimum=1)
    if steps > policy.steps:
        raise ConfigError(f"steps: expected at most the policy's {policy.steps} tabulated "
                          f"ticks, got {steps}")
    theta = _check_theta(policy, "theta", theta)
    env_kw = dict(variation=variation, torque_limit=torque_limit, ctrl_cost=0.0)
    _, dist = _episodes(policy, theta[None], steps, v.integer("seed", seed, minimum=0), env_kw)
    d = dist[0]
    return {"t": np.arange(steps + 1) * policy.control_dt, "distance": d,
            "rms_task": float(np.sqrt(np.mean(d ** 2)))}
