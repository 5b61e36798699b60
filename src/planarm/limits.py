r"""Joint stops in simulation, and when a run reached its joint limits.

An arm's position limits (``PlanarArm(q_min=..., q_max=...)``) are, in
:func:`planarm.simulate`, joint stops: where joint ``i`` is beyond its stop by
``delta > 0`` (``delta = q_i - q_max,i`` or ``q_min,i - q_i``), a stiff unilateral
spring-damper pushes it back,

.. math:: \tau_{stop,i} = \mp \max(0,\; k\,\delta + b\,\dot\delta),

added to the joint's torque (like the environment's ``J^T F``). It only pushes,
never pulls the joint into the stop, so a joint leaving its stop is released. At
rest against a stop under a constant load ``tau_load`` the joint penetrates by
``delta = tau_load / k``.

The defaults ``k = 1e4`` N m/rad and ``b = 50`` N m s/rad keep RK4 at the default
1 ms step well inside its stability region for the report's arm (the largest
``|h lambda|`` of a stop, with the smallest effective inertia ``1 / max (M^-1)_jj``
of 0.052 kg m^2 for joint 3, is about 0.7, against about 2.8 at the region's edge),
while a 55 N m load (joint 1 holding the outstretched arm) penetrates 5.5 mrad.
A stiffer stop may be too stiff for the rk4 step: :func:`check_stop_step` warns
before the run, with the ``substeps`` that would be (linearly) stable, as for
contact. Entering and leaving a stop within a step costs accuracy even inside the
region; a step several times inside it (as the defaults') keeps the error small.

Examples
--------
>>> import numpy as np, planarm
>>> arm = planarm.PlanarArm.seed().replace(q_min=[-3.0, -2.5, -0.5], q_max=[3.0, 2.5, 0.5])
>>> q0 = [0.0, 0.0, 0.3]
>>> res = planarm.simulate(arm, planarm.controllers.OpenLoop(), planarm.reference.Hold(q0),
...                        2.0, method="rk4")
>>> ev = res.limit_events[0]
>>> ev.joint, ev.which, bool(ev.t_start < 0.5)      # joint 3 swings onto its upper stop
(3, 'q_max', True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from .model import PlanarArm
    from .result import Result

from . import _validate as v
from .errors import ConfigError

__all__ = ["JointStops", "LimitEvent", "limit_events", "limit_time", "check_stop_step",
           "DEFAULT_STIFFNESS", "DEFAULT_DAMPING"]

#: the joint stops' default stiffness [N m/rad]
DEFAULT_STIFFNESS = 1e4
#: the joint stops' default damping [N m s/rad]
DEFAULT_DAMPING = 50.0


@dataclass(frozen=True)
class JointStops:
    """How :func:`planarm.simulate` models the arm's position limits: a stiff
    unilateral spring-damper per joint (see this module's docstring).

    Parameters
    ----------
    stiffness : float
        ``k`` [N m/rad], > 0. Default :data:`DEFAULT_STIFFNESS` (1e4).
    damping : float
        ``b`` [N m s/rad], >= 0. Default :data:`DEFAULT_DAMPING` (50).

    Examples
    --------
    >>> JointStops(stiffness=2e4).damping
    50.0
    """

    stiffness: float = DEFAULT_STIFFNESS
    damping: float = DEFAULT_DAMPING

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", v.finite_scalar("joint_stops: stiffness",
                                                              self.stiffness, positive=True))
        object.__setattr__(self, "damping", v.finite_scalar("joint_stops: damping",
                                                            self.damping, minimum=0.0))

    def pack(self, arm: PlanarArm) -> NDArray[np.float64]:
        """``js`` (4, n) for the compiled loops: q_min, q_max, stiffness, damping."""
        js = np.empty((4, arm.n))
        js[0], js[1] = arm.q_min, arm.q_max
        js[2], js[3] = self.stiffness, self.damping
        return js

    def describe(self) -> dict[str, Any]:
        return {"stiffness": self.stiffness, "damping": self.damping}


def resolve(joint_stops: bool | JointStops | None, arm: PlanarArm) -> JointStops | None:
    """The stops a run models: None without position limits or with ``joint_stops``
    False; the defaults for True; a :class:`JointStops` as given."""
    if isinstance(joint_stops, bool) or isinstance(joint_stops, np.bool_):
        stops = JointStops() if joint_stops else None
    elif isinstance(joint_stops, JointStops):
        stops = joint_stops
    else:
        raise ConfigError(f"joint_stops: expected True, False or a planarm.limits.JointStops, "
                          f"got {v.shown(joint_stops)}")
    return stops if arm.has_position_limits else None


def _limit(arm: PlanarArm, name: str) -> NDArray[np.float64]:
    """The arm's limit ``name`` (n,) (``PlanarArm`` fills in +-inf where a joint has none)."""
    return np.asarray(getattr(arm, name), dtype=np.float64)


def check_start(arm: PlanarArm, q0: ArrayLike) -> None:
    """Refuse a run with joint stops that starts beyond one (the stop would kick)."""
    q0 = np.asarray(q0, dtype=np.float64)
    q_min, q_max = _limit(arm, "q_min"), _limit(arm, "q_max")
    for j in range(arm.n):
        for side, bad in (("q_min", q0[j] < q_min[j]), ("q_max", q0[j] > q_max[j])):
            if bad:
                raise ConfigError(
                    f"q0: joint {j + 1} starts at {q0[j]:.6g} rad, "
                    f"{'below' if side == 'q_min' else 'above'} its limit {side} = "
                    f"{getattr(arm, side)[j]:.6g} rad, inside the joint stop; start within "
                    f"the limits (or pass joint_stops=False)")


class LimitEvent(NamedTuple):
    """A stretch of a run that a joint spent beyond one of its limits.

    ``joint`` is 1-based; ``which`` is ``"q_min"``, ``"q_max"`` (in a joint stop) or
    ``"qd_max"`` (faster than its speed limit); times [s] are where the recorded
    trajectory crosses the limit, linearly interpolated between output samples
    (the run's start or end where it was beyond the limit then).

    Examples
    --------
    >>> e = LimitEvent(2, 0.25, 0.75, "q_max")
    >>> e.joint, e.which, e.duration
    (2, 'q_max', 0.5)
    """

    joint: int
    t_start: float
    t_end: float
    which: str

    @property
    def duration(self) -> float:
        """``t_end - t_start`` [s]."""
        return self.t_end - self.t_start


def _crossings(t: NDArray[np.float64], g: NDArray[np.float64]) -> list[tuple[float, float]]:
    """Intervals where ``g`` (N,) > 0, with linearly interpolated ends."""
    over = g > 0.0
    out: list[tuple[float, float]] = []
    N = t.shape[0]
    i = 0
    while i < N:
        if not over[i]:
            i += 1
            continue
        j = i
        while j + 1 < N and over[j + 1]:
            j += 1
        if i == 0:
            t0 = float(t[0])
        else:
            t0 = float(t[i - 1] + (t[i] - t[i - 1]) * (-g[i - 1]) / (g[i] - g[i - 1]))
        if j == N - 1:
            t1 = float(t[-1])
        else:
            t1 = float(t[j] + (t[j + 1] - t[j]) * g[j] / (g[j] - g[j + 1]))
        out.append((t0, t1))
        i = j + 1
    return out


def limit_events(result: Result) -> list[LimitEvent]:
    """When each joint of ``result`` was beyond a limit of its arm, and for how long.

    Computed from the recorded trajectory (``result.q``, ``result.qd`` on the output
    grid) against the plant's ``q_min``, ``q_max`` and ``qd_max``: a contact shorter
    than an output step between two samples is not seen. Sorted by start time.

    Returns
    -------
    list of LimitEvent

    Examples
    --------
    >>> import planarm
    >>> arm = planarm.PlanarArm([1.0], [2.0], q_min=[-0.5])    # falls onto its stop
    >>> res = planarm.simulate(arm, planarm.controllers.OpenLoop(),
    ...                        planarm.reference.Hold([0.0]), 1.0)
    >>> first = limit_events(res)[0]
    >>> first.joint, first.which, round(first.t_start, 2)
    (1, 'q_min', 0.26)
    """
    arm = result.arm
    t = np.asarray(result.t, dtype=np.float64)
    events: list[LimitEvent] = []
    if not len(t):
        return events
    q_min, q_max, qd_max = (_limit(arm, f) for f in ("q_min", "q_max", "qd_max"))
    for j in range(arm.n):
        q = result.q[:, j]
        for which, g in (("q_max", q - q_max[j]), ("q_min", q_min[j] - q),
                         ("qd_max", np.abs(result.qd[:, j]) - qd_max[j])):
            if not np.isfinite(g).any():
                continue
            for t0, t1 in _crossings(t, g):
                events.append(LimitEvent(j + 1, t0, t1, which))
    events.sort(key=lambda e: (e.t_start, e.joint))
    return events


def limit_time(result: Result) -> NDArray[np.float64]:
    """Total time [s] each joint spent in a joint stop (beyond ``q_min`` or ``q_max``),
    shape (n,), from :func:`limit_events`.

    Examples
    --------
    >>> import planarm
    >>> arm = planarm.PlanarArm([1.0], [2.0], q_min=[-0.5])
    >>> res = planarm.simulate(arm, planarm.controllers.OpenLoop(),
    ...                        planarm.reference.Hold([0.0]), 3.0)
    >>> bool(2.0 < limit_time(res)[0] < 3.0)     # it bounces, then rests on the stop
    True
    """
    out = np.zeros(result.arm.n)
    for e in limit_events(result):
        if e.which != "qd_max":
            out[e.joint - 1] += e.duration
    return out


def _inverse_inertia_bound(arm: PlanarArm, q0: ArrayLike | None = None,
                           samples: int = 512) -> NDArray[np.float64]:
    """The largest ``(M(q)^-1)_jj`` per joint (n,) over ``samples`` configurations
    drawn (seeded) within the position limits (one turn of them), and ``q0``."""
    from .dynamics import mass_matrix

    rng = np.random.default_rng(0)
    q_min, q_max = _limit(arm, "q_min"), _limit(arm, "q_max")
    lo = np.maximum(q_min, -np.pi)
    hi = np.minimum(q_max, np.pi)
    lo, hi = np.where(lo < hi, lo, q_min), np.where(lo < hi, hi, q_min + 1.0)
    Q = rng.uniform(lo, hi, (samples, arm.n))
    if q0 is not None:
        Q = np.vstack([Q, np.asarray(q0, dtype=np.float64)[None, :]])
    Minv = np.linalg.inv(mass_matrix(arm, Q))
    out: NDArray[np.float64] = np.max(np.diagonal(Minv, axis1=1, axis2=2), axis=0)
    return out


def check_stop_step(stops: JointStops | None, arm: PlanarArm, control_dt: float,
                    substeps: int, q0: ArrayLike | None = None, *,
                    otherwise: str = "use method='rk45' or a softer stop",
                    stacklevel: int = 4) -> None:
    """Warn (:class:`planarm.environment.ContactStiffnessWarning`) before an rk4 run
    whose step ``control_dt / substeps`` is outside RK4's stability region for a
    joint pressed into its stop, saying the ``substeps`` that would be stable
    (``otherwise``: the other remedies the message offers; ``stacklevel`` as
    :func:`warnings.warn`'s, counted from here).

    The stop of joint j is ``s^2 + a b s + a k`` with ``a = (M^-1)_jj`` at its
    largest over 512 seeded configurations within the limits (and ``q0``); the
    suggested ``substeps`` keep ``h lambda`` a factor ``SUBSTEP_MARGIN`` (1.25)
    inside the region. Does nothing without stops.

    Examples
    --------
    >>> import warnings, planarm
    >>> arm = planarm.PlanarArm([1.0], [2.0], q_min=[-0.5])
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     check_stop_step(JointStops(), arm, 1e-3, 1)            # the default: stable
    ...     check_stop_step(JointStops(stiffness=1e7), arm, 1e-3, 1)
    >>> len(w), "substeps = 2 would be stable" in str(w[0].message)
    (1, True)
    """
    from .environment import SUBSTEP_MARGIN, ContactStiffnessWarning, rk4_stable, \
        stable_substeps

    if stops is None:
        return
    a = _inverse_inertia_bound(arm, q0)
    k, b = stops.stiffness, stops.damping
    disc = np.sqrt((a * b) ** 2 - 4.0 * a * k + 0j)
    lam = np.stack([(-a * b + disc) / 2.0, (-a * b - disc) / 2.0], axis=-1)   # (n, 2)
    mask = np.isfinite(_limit(arm, "q_min")) | np.isfinite(_limit(arm, "q_max"))
    lam = np.where(mask[:, None], lam, 0.0)
    h = float(control_dt) / int(substeps)
    ok = rk4_stable(h * lam)
    if np.all(ok):
        return
    j, r = np.unravel_index(np.argmax(np.where(ok, 0.0, np.abs(lam))), lam.shape)
    z = h * lam[j, r]
    need = stable_substeps(lam[lam != 0] * SUBSTEP_MARGIN, control_dt)
    import warnings

    warnings.warn(ContactStiffnessWarning(
        f"rk4: the step h = control_dt / substeps = {h:.3g} s is too long for joint "
        f"{j + 1}'s stop (stiffness {k:g} N m/rad, damping {b:g} N m s/rad): pressed into "
        f"it, h*lambda reaches {z:.3g}, outside RK4's stability region, so the run may "
        f"chatter, bounce off the stop and lose accuracy; substeps = {need} would be "
        f"stable at control_dt = {control_dt:g} s, with a {SUBSTEP_MARGIN - 1:.0%} margin "
        f"(or {otherwise})"), stacklevel=stacklevel)
