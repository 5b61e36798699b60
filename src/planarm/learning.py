r"""Iterative learning control: a feedforward torque learned trial after trial.

A repetitive task (the report's circle) is run ``trials`` times from the same
initial state. Each trial runs a PD law (or PD + gravity) plus a feedforward
torque ``u_j(t)`` sampled on the control grid, in the compiled digital-control
loop (``method="rk4"``, zero-order hold):

.. math:: \tau_j = K_p e_j + K_d \dot e_j\ [+\, \hat G(q)] + u_j(t_k),
          \qquad e = q_r - q

After trial ``j`` the feedforward of trial ``j + 1`` is learned from its errors,
shifted ``lead`` control ticks ahead (the torque at tick ``k`` first shows in the
state at tick ``k + 1``):

.. math:: u_{j+1}(k) = Q\bigl[u_j(k) + \gamma\, \delta u_j(k + \ell)\bigr]

with the learning gain :math:`\gamma` and either update

* ``update="pd"`` (PD-type): :math:`\delta u = K_p e + K_d \dot e`, the
  feedback law's own gains as learning gains;
* ``update="model"`` (PD-type plus the model's inertia, the default):
  :math:`\delta u = K_p e + K_d \dot e + \hat M(q_r) \ddot e`, the inverse of the
  closed loop's error dynamics :math:`\hat M \ddot e + K_d \dot e + K_p e` on the
  controller's model (gravity's and Coriolis' linear terms left out);
  :math:`\ddot e` is the central difference of :math:`\dot e` on the control grid.

``Q`` is a zero-phase low-pass filter: a Butterworth filter of order
``q_order`` and cut-off ``q_cutoff`` [Hz] run forwards and backwards over the
trial (``scipy.signal.filtfilt``), so it delays nothing; it bounds what is
learned to the frequencies the model describes, which is what keeps the
learning from amplifying high-frequency error (robust monotone convergence).

The feedforward table is carried in the law's gains array after the PD rows
(as :class:`~planarm.controllers.TVLQR` carries its gains): one header row
(``dt`` [s], the number of samples ``N``, the gravity flag) and then sample
``k``'s ``n`` torques in row ``TAB + k``.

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
from typing import Literal

import numpy as np

from . import _validate as v
from ._kernels import planar as k
from ._kernels.tables import interval
from .controllers.base import Controller, law_kernel
from .controllers.laws import KD_MAX, KP_MAX, PD, PDGravity
from .controllers.spec import Gain, LawSpec
from .errors import ConfigError
from .model import PlanarArm
from .reference import Reference
from .result import Result
from .uncertainty import Variation

__all__ = ["ilc", "Ilc", "LearnedFeedforward", "plot_trials"]

Update = Literal["pd", "model"]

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
def feedforward_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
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

    def __init__(self, kp, kd, *, feedforward=None, dt: float = 1e-3, gravity: bool = False,
                 model: PlanarArm | None = None):
        super().__init__(kp, kd, model=model)
        self.dt = v.finite_scalar(f"{self.name}: dt", dt, positive=True)
        self.gravity = bool(gravity)
        self.feedforward = None if feedforward is None else np.asarray(feedforward, float)
        if self.feedforward is not None and (self.feedforward.ndim != 2 or
                                             not np.all(np.isfinite(self.feedforward))):
            raise ConfigError(f"{self.name}: feedforward: expected a finite (N, n) array, "
                              f"got shape {self.feedforward.shape}")

    def pack_for(self, model, reference, t_final, control_dt):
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

    def torque(self, plant, t, q, qd, q_ref, qd_ref, qdd_ref, z=None, torque_limit=None):
        raise ConfigError(f"{self.name}: its feedforward table is packed when a simulation "
                          f"starts; evaluate it in planarm.simulate")

    def describe(self) -> dict:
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
        The learning settings (update, gain, lead, filter).
    """

    results: list
    feedforward: np.ndarray
    rms_task: np.ndarray
    rms_joint: np.ndarray
    settings: dict

    def plot(self, **kwargs):
        """:func:`plot_trials` of this result."""
        return plot_trials(self, **kwargs)

    def to_dict(self) -> dict:
        return {"rms_task": self.rms_task.tolist(), "rms_joint": self.rms_joint.tolist(),
                "settings": self.settings}


def _shift(x: np.ndarray, lead: int) -> np.ndarray:
    if lead == 0:
        return x
    return np.vstack([x[lead:], np.repeat(x[-1:], lead, axis=0)])


def ilc(arm: PlanarArm, controller, reference, trials: int = 10, *, t_final=None, q0=None,
        qd0=None, learning_gain: float = 0.8, update: Update = "model", lead: int = 1,
        q_cutoff: float = 20.0, q_order: int = 2, control_dt: float = 1e-3,
        variation: Variation | None = None, torque_limit=None) -> Ilc:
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
    update : {"model", "pd"}
        The learning update: PD-type plus the model's inertia, or PD-type.
    lead : int
        Control ticks the error is shifted ahead (>= 0).
    q_cutoff : float
        Cut-off of the zero-phase Q-filter [Hz], below the Nyquist frequency
        ``1 / (2 control_dt)``.
    q_order : int
        Order of the Butterworth Q-filter (>= 1).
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

    from .dynamics import mass_matrix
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
    update = v.choice("update", update, ("model", "pd"))
    lead = v.integer("lead", lead, minimum=0)
    q_order = v.integer("q_order", q_order, minimum=1)
    control_dt = v.finite_scalar("control_dt", control_dt, positive=True)
    nyq = 0.5 / control_dt
    q_cutoff = v.finite_scalar("q_cutoff", q_cutoff, positive=True)
    if q_cutoff >= nyq:
        raise ConfigError(f"q_cutoff: expected a cut-off below the Nyquist frequency "
                          f"{nyq:g} Hz of control_dt = {control_dt:g} s, got {q_cutoff:g} Hz")
    if isinstance(controller, LearnedFeedforward):
        kp, kd, grav, cmodel = controller.kp, controller.kd, controller.gravity, controller.model
    elif type(controller) in (PD, PDGravity):
        kp, kd, cmodel = controller.kp, controller.kd, controller.model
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
    law = LearnedFeedforward(kp, kd, feedforward=np.zeros((N, n)), dt=control_dt,
                             gravity=grav, model=cmodel)
    model = law.model_for(arm)
    b, a = butter(q_order, q_cutoff / nyq)
    results, Mr = [], None
    u = np.zeros((N, n))
    for _ in range(trials):
        law.feedforward = u
        res = simulate(arm, law, reference, t_final, q0=q0, qd0=qd0, method="rk4",
                       control_dt=control_dt, dt_out=control_dt, variation=variation,
                       torque_limit=torque_limit)
        results.append(res)
        e = res.q_ref - res.q
        ed = res.qd_ref - res.qd
        du = np.broadcast_to(law.kp, (n,)) * e + np.broadcast_to(law.kd, (n,)) * ed
        if update == "model":
            if Mr is None:
                Mr = mass_matrix(model, res.q_ref)
            edd = np.gradient(ed, control_dt, axis=0)
            du = du + np.einsum("kij,kj->ki", Mr, edd)
        u = filtfilt(b, a, u + gain * _shift(du, lead), axis=0)
    metrics = [r.metrics() for r in results]
    settings = {"update": update, "learning_gain": gain, "lead": lead,
                "q_filter": f"zero-phase Butterworth (filtfilt), order {q_order}, "
                            f"cut-off {q_cutoff:g} Hz", "control_dt": control_dt,
                "feedback": "pd+gravity" if grav else "pd", "trials": trials}
    return Ilc(results, u, np.array([m.rms_task for m in metrics]),
               np.array([m.rms_joint for m in metrics]), settings)


def plot_trials(out: Ilc, *, compare: dict | None = None, ax=None):
    """The task RMS error per trial (log scale), with horizontal lines for the
    laws in ``compare`` (label -> RMS [m]). Returns the Figure (never shows)."""
    import matplotlib

    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6.0, 3.6))
        ax = fig.add_subplot()
    else:
        fig = ax.figure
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
