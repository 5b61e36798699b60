r"""Performance metrics of a simulated run.

As in the report (section 4.2), computed on the output grid ``t = 0, dt, ..., T``
with both ends included:

.. math:: \mathrm{RMS}_i = \sqrt{\tfrac1N \textstyle\sum_k e_i(t_k)^2},\qquad
          \mathrm{RMS}_{xy} = \sqrt{\tfrac1N \textstyle\sum_k (e_x(t_k)^2 + e_y(t_k)^2)}

with ``e = q - q_r`` and ``(e_x, e_y)`` the end-effector position error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Metrics", "compute", "rms", "settling_time", "overshoot", "effort",
           "chattering", "chattering_hf", "CHATTER_SKIP", "CHATTER_WINDOW"]

#: what :func:`chattering_hf` leaves out at the start [s]: the initial torque step
CHATTER_SKIP = 0.1
#: the width of :func:`chattering_hf`'s centred moving average [s]
CHATTER_WINDOW = 0.1


def rms(e: np.ndarray) -> np.ndarray:
    """Per-column RMS of ``e`` (N, k) over its rows: ``sqrt(mean(e**2, axis=0))``."""
    return np.sqrt(np.mean(np.asarray(e) ** 2, axis=0))


def settling_time(t, q, q_final, q_start, band: float = 0.02) -> np.ndarray:
    """Per joint, the first time after which ``|q - q_final|`` stays within
    ``band * |q_final - q_start|``; ``nan`` if it never settles, ``0`` for a zero step."""
    t = np.asarray(t)
    out = np.empty(q.shape[1])
    for i in range(q.shape[1]):
        step = abs(q_final[i] - q_start[i])
        if step == 0.0:
            out[i] = 0.0
            continue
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
    as a percentage of the step (0 when it never passes the target or for a zero step)."""
    out = np.zeros(q.shape[1])
    for i in range(q.shape[1]):
        step = q_final[i] - q_start[i]
        if step == 0.0:
            continue
        beyond = (q[:, i] - q_final[i]) * np.sign(step)
        out[i] = max(0.0, float(np.max(beyond))) / abs(step) * 100.0
    return out


def effort(t, tau) -> float:
    """Control effort ``int sum_i tau_i^2 dt`` [N^2 m^2 s] (trapezoidal rule)."""
    f = np.sum(np.asarray(tau) ** 2, axis=1)
    t = np.asarray(t, dtype=np.float64)
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))   # numpy 1.x has no trapezoid


def chattering(t, tau) -> float:
    """Total variation of the torques per second, ``sum_i sum_k |tau_i(k+1) - tau_i(k)| / T``
    [N m/s]; large for a switching law that chatters, and also for an initial torque
    step (a set point's first tick): :func:`chattering_hf` leaves that out."""
    T = float(t[-1] - t[0])
    if T <= 0:
        return 0.0
    return float(np.sum(np.abs(np.diff(tau, axis=0))) / T)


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
    """
    t = np.asarray(t, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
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
    return float(np.sum(np.abs(np.diff(r, axis=0))) / (t[b] - t[a]))


@dataclass(frozen=True)
class Metrics:
    """Metrics of one run. Joint quantities are lists of n floats [rad, N m]."""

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
    e = np.asarray(q) - np.asarray(q_ref)
    exy = np.linalg.norm(np.asarray(xy) - np.asarray(xy_ref), axis=1)
    st = os_ = None
    if setpoint:
        st = settling_time(t, q, q_ref[-1], q[0]).tolist()
        os_ = overshoot(q, q_ref[-1], q[0]).tolist()
    return Metrics(
        rms_joint=rms(e).tolist(),
        rms_task=float(np.sqrt(np.mean(exy**2))),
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
