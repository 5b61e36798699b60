r"""Performance metrics of a simulated run.

As in the report (section 4.2), computed on the output grid ``t = 0, dt, ..., T``
with both ends included:

.. math:: \mathrm{RMS}_i = \sqrt{\tfrac1N \textstyle\sum_k e_i(t_k)^2},\qquad
          \mathrm{RMS}_{xy} = \sqrt{\tfrac1N \textstyle\sum_k (e_x(t_k)^2 + e_y(t_k)^2)}

with ``e = q - q_r`` and ``(e_x, e_y)`` the end-effector position error.

Every function checks its inputs (finite numbers of matching shapes: a
:class:`~planarm.ConfigError` naming the argument otherwise) and raises a
ConfigError rather than return inf when a result overflows float64 (torques of
1e200 N m, say); the only non-finite value returned is ``settling_time``'s NaN for
a joint that never settles.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from . import _validate as v
from .errors import ConfigError

__all__ = ["Metrics", "compute", "rms", "settling_time", "overshoot", "effort",
           "chattering", "chattering_hf", "CHATTER_SKIP", "CHATTER_WINDOW"]

#: what :func:`chattering_hf` leaves out at the start [s]: the initial torque step
CHATTER_SKIP = 0.1
#: the width of :func:`chattering_hf`'s centred moving average [s]
CHATTER_WINDOW = 0.1


def _array(name, value, ndim, cols=None, rows=None, min_rows=1) -> np.ndarray:
    """``value`` as a finite float array of ``ndim`` dimensions (columns ``cols``, rows
    ``rows`` when given), or a ConfigError naming ``name``."""
    shape = {1: "(N,)", 2: f"(N, {cols if cols is not None else 'k'})"}[ndim]
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name}: expected numbers of shape {shape}, got {value!r}") from None
    if a.ndim != ndim or (cols is not None and a.shape[1] != cols) \
            or (rows is not None and a.shape[0] != rows) or a.shape[0] < min_rows:
        want = shape if rows is None else shape.replace("N", str(rows))
        raise ConfigError(f"{name}: expected shape {want}"
                          f"{f' with N >= {min_rows}' if rows is None else ''}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: expected finite values, got "
                          f"{a[~np.isfinite(a)].ravel()[0]}")
    return a


def _times(t, rows=None) -> np.ndarray:
    t = _array("t", t, 1, rows=rows)
    if np.any(np.diff(t) < 0):
        raise ConfigError(f"t: expected non-decreasing times [s], got a step from "
                          f"{t[:-1][np.diff(t) < 0][0]:g} down to {t[1:][np.diff(t) < 0][0]:g}")
    return t


def _finite(name, value, what):
    """``value`` when finite, else a ConfigError: the result overflows float64."""
    if not np.all(np.isfinite(value)):
        raise ConfigError(f"{name}: the {what} overflows float64 for these inputs; "
                          f"expected smaller values")
    return value


def rms(e: np.ndarray) -> np.ndarray:
    """Per-column RMS of ``e`` (N, k) over its rows: ``sqrt(mean(e**2, axis=0))``
    (computed scaled by the column's largest value, so it overflows only where
    the RMS itself would).

    Examples
    --------
    >>> import numpy as np
    >>> rms(np.array([[3.0, 1.0], [-3.0, 1.0], [3.0, -1.0], [-3.0, -1.0]])).tolist()
    [3.0, 1.0]
    >>> float(rms(np.array([[1e200], [-1e200]]))[0])          # no overflow
    1e+200
    """
    e = _array("e", e, 2)
    scale = np.max(np.abs(e), axis=0)
    safe = np.where(scale > 0, scale, 1.0)
    return scale * np.sqrt(np.mean((e / safe) ** 2, axis=0))


def settling_time(t, q, q_final, q_start, band: float = 0.02) -> np.ndarray:
    """Per joint, the first time after which ``|q - q_final|`` stays within
    ``band * |q_final - q_start|``; ``nan`` if it never settles, ``0`` for a zero step.

    ``t`` (N,), ``q`` (N, n), ``q_final`` and ``q_start`` (n,), ``band`` >= 0.

    Examples
    --------
    A first-order step response ``1 - exp(-t)`` enters the 2 % band at ``ln 50``:

    >>> import numpy as np
    >>> t = np.linspace(0.0, 10.0, 100_001)
    >>> q = (1.0 - np.exp(-t))[:, None]
    >>> round(float(settling_time(t, q, [1.0], [0.0])[0]), 3), round(float(np.log(50.0)), 3)
    (3.912, 3.912)
    """
    q = _array("q", q, 2)
    t = _times(t, rows=q.shape[0])
    q_final = _array("q_final", q_final, 1, rows=q.shape[1], min_rows=0)
    q_start = _array("q_start", q_start, 1, rows=q.shape[1], min_rows=0)
    if not v.is_number(band) or not (np.isfinite(band) and band >= 0):
        raise ConfigError(f"band: expected a finite number >= 0, got {band!r}")
    out = np.empty(q.shape[1])
    for i in range(q.shape[1]):
        step = abs(q_final[i] - q_start[i])
        if step == 0.0:
            out[i] = 0.0
            continue
        with np.errstate(over="ignore", invalid="ignore"):
            outside = np.nonzero(np.abs(q[:, i] - q_final[i]) > band * step)[0]
        if outside.size == 0:
            out[i] = t[0]
        elif outside[-1] == q.shape[0] - 1:
            out[i] = np.nan
        else:
            out[i] = t[outside[-1] + 1]
    return out


def overshoot(q, q_final, q_start) -> np.ndarray:
    """Per joint, the largest excursion beyond ``q_final`` in the direction of the step,
    as a percentage of the step (0 when it never passes the target or for a zero step).

    ``q`` (N, n), ``q_final`` and ``q_start`` (n,).

    Examples
    --------
    A step from 0 to 2 that peaks at 2.5 overshoots by 25 %; a downward step that never
    passes its target, by none:

    >>> import numpy as np
    >>> q = np.array([[0.0, 1.0], [2.5, 0.5], [2.0, 0.2]])
    >>> overshoot(q, [2.0, 0.0], [0.0, 1.0]).tolist()
    [25.0, 0.0]
    """
    q = _array("q", q, 2)
    q_final = _array("q_final", q_final, 1, rows=q.shape[1], min_rows=0)
    q_start = _array("q_start", q_start, 1, rows=q.shape[1], min_rows=0)
    out = np.zeros(q.shape[1])
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(q.shape[1]):
            step = q_final[i] - q_start[i]
            if step == 0.0:
                continue
            beyond = (q[:, i] - q_final[i]) * np.sign(step)
            out[i] = max(0.0, float(np.max(beyond))) / abs(step) * 100.0
    return _finite("overshoot", out, "overshoot")


def effort(t, tau) -> float:
    """Control effort ``int sum_i tau_i^2 dt`` [N^2 m^2 s] (trapezoidal rule);
    ``t`` (N,), ``tau`` (N, n).

    Examples
    --------
    Torques of 3 and 4 N m held for 2 s: ``(9 + 16) * 2``.

    >>> import numpy as np
    >>> effort(np.array([0.0, 1.0, 2.0]), np.tile([3.0, 4.0], (3, 1)))
    50.0
    """
    tau = _array("tau", tau, 2)
    t = _times(t, rows=tau.shape[0])
    with np.errstate(over="ignore", invalid="ignore"):
        f = np.sum(tau ** 2, axis=1)
        e = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))   # numpy 1.x has no trapezoid
    return _finite("effort", e, "effort")


def chattering(t, tau) -> float:
    """Total variation of the torques per second, ``sum_i sum_k |tau_i(k+1) - tau_i(k)| / T``
    [N m/s]; large for a switching law that chatters, and also for an initial torque
    step (a set point's first tick): :func:`chattering_hf` leaves that out. ``t`` (N,),
    ``tau`` (N, n).

    Examples
    --------
    A torque switching between +1 and -1 N m every 0.1 s for 1 s: 10 jumps of 2 N m.

    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> chattering(t, np.where(np.arange(11) % 2 == 0, 1.0, -1.0)[:, None])
    20.0
    """
    tau = _array("tau", tau, 2)
    t = _times(t, rows=tau.shape[0])
    with np.errstate(over="ignore", invalid="ignore"):
        T = float(t[-1] - t[0])
        if T <= 0:
            return 0.0
        c = float(np.sum(np.abs(np.diff(tau, axis=0))) / T)
    return _finite("chattering", c, "total variation")


def chattering_hf(t, tau, *, skip: float = CHATTER_SKIP,
                  window: float = CHATTER_WINDOW) -> float:
    r"""Chattering without the initial step: the total variation per second of the
    torque's high-frequency part after the first ``skip`` seconds [N m/s].

    .. math:: r_i(k) = \tau_i(k) - \frac1w \sum_{|j - k| \le h} \tau_i(j),\qquad
              \mathrm{chattering_{hf}} = \frac{1}{t_b - t_a}
              \sum_i \sum_{a \le k < b} |r_i(k+1) - r_i(k)|

    with ``w = 2h + 1`` samples spanning ``window`` seconds (a centred moving
    average: its residual ``r`` is the high-pass part, about ``window^2 tau'' / 24``
    for a smooth torque and nearly all of a sample-to-sample oscillation), ``a`` the
    first sample at or after ``t[0] + skip`` and at least ``h + 1`` (so no average
    reaches back to the step between the first two samples), and ``b`` the last sample
    whose window is complete. A torque step at the start, or any smooth transient,
    contributes almost nothing; a switching law that chatters keeps its full
    variation: for ``tau = c (-1)^k`` it is ``2 c (1 - (-1)^h / w)`` per sample interval.
    :func:`chattering` is the plain total variation, step included.

    ``t`` is a uniform grid (N,); ``tau`` (N, n). Returns 0 when fewer samples remain
    than one interval.

    Examples
    --------
    A torque step at the start counts in :func:`chattering`, not here:

    >>> t = np.arange(1001) * 1e-3
    >>> step = np.where(t > 0, 100.0, 0.0)[:, None]
    >>> round(chattering(t, step), 1), round(chattering_hf(t, step), 6)
    (100.0, 0.0)
    """
    tau = _array("tau", tau, 2)
    t = _times(t, rows=tau.shape[0])
    N = t.shape[0]
    if N < 3:
        return 0.0
    dt = float(t[1] - t[0])
    if dt <= 0:
        return 0.0
    h = max(1, int(round(window / dt)) // 2)
    w = 2 * h + 1
    a = max(int(np.searchsorted(t, t[0] + skip - 1e-9 * dt)), h + 1)
    b = N - 1 - h
    if b - a < 1:
        return 0.0
    c = np.cumsum(np.vstack([np.zeros((1, tau.shape[1])), tau]), axis=0)
    k = np.arange(a, b + 1)
    ma = (c[k + h + 1] - c[k - h]) / w
    r = tau[a:b + 1] - ma
    with np.errstate(over="ignore", invalid="ignore"):
        tv = float(np.sum(np.abs(np.diff(r, axis=0))) / (t[b] - t[a]))
    return _finite("chattering_hf", tv, "total variation")


@dataclass(frozen=True)
class Metrics:
    """Metrics of one run. Joint quantities are lists of n floats [rad, N m].

    Examples
    --------
    >>> import planarm
    >>> m = planarm.experiments.get("setpoint").run("pd").metrics()
    >>> len(m.rms_joint), m.settling_time is not None
    (3, True)
    >>> sorted(m.to_dict())[:3]
    ['chattering', 'chattering_hf', 'effort']
    """

    rms_joint: list
    rms_task: float
    max_joint: list
    max_task: float
    final_joint: list
    final_task: float
    settling_time: list | None
    overshoot: list | None
    effort: float
    peak_torque: list
    chattering: float
    #: :func:`chattering_hf`: chattering without the initial step [N m/s]
    chattering_hf: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)

    def __repr__(self):
        from ._display import metrics_repr

        return metrics_repr(self)

    def _repr_html_(self):
        from ._display import metrics_html

        return metrics_html(self)


def compute(t, q, q_ref, tau, xy, xy_ref, *, setpoint: bool = False) -> Metrics:
    """All metrics from time series on the output grid.

    Parameters
    ----------
    t : (N,) ; q, q_ref, tau : (N, n) ; xy, xy_ref : (N, 2)
    setpoint : bool
        Also compute settling time (2 %) and overshoot, relative to the step
        from ``q[0]`` to the final reference.

    Examples
    --------
    >>> t = np.linspace(0, 1, 3)
    >>> m = compute(t, np.zeros((3, 1)), np.ones((3, 1)), np.ones((3, 1)),
    ...             np.zeros((3, 2)), np.zeros((3, 2)))
    >>> m.rms_joint, m.effort
    ([1.0], 1.0)
    """
    q = _array("q", q, 2)
    N, n = q.shape
    t = _times(t, rows=N)
    q_ref = _array("q_ref", q_ref, 2, cols=n, rows=N)
    tau = _array("tau", tau, 2, cols=n, rows=N)
    xy = _array("xy", xy, 2, cols=2, rows=N)
    xy_ref = _array("xy_ref", xy_ref, 2, cols=2, rows=N)
    with np.errstate(over="ignore", invalid="ignore"):
        e = q - q_ref
        dxy = xy - xy_ref
    _finite("q - q_ref", e, "joint error")
    _finite("xy - xy_ref", dxy, "task error")
    scale = max(float(np.max(np.abs(dxy))), 1e-300)
    exy = np.hypot(dxy[:, 0] / scale, dxy[:, 1] / scale) * scale
    _finite("xy - xy_ref", exy, "task error")
    st = os_ = None
    if setpoint:
        st = settling_time(t, q, q_ref[-1], q[0]).tolist()
        os_ = overshoot(q, q_ref[-1], q[0]).tolist()
    return Metrics(
        rms_joint=rms(e).tolist(),
        rms_task=float(rms(exy[:, None])[0]),
        max_joint=np.max(np.abs(e), axis=0).tolist(),
        max_task=float(np.max(exy)),
        final_joint=np.abs(e[-1]).tolist(),
        final_task=float(exy[-1]),
        settling_time=st,
        overshoot=os_,
        effort=effort(t, tau),
        peak_torque=np.max(np.abs(tau), axis=0).tolist(),
        chattering=chattering(t, tau),
        chattering_hf=chattering_hf(t, tau),
    )
