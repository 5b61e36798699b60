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
           "chattering"]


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
    [N m/s]; large for a switching law that chatters."""
    T = float(t[-1] - t[0])
    if T <= 0:
        return 0.0
    return float(np.sum(np.abs(np.diff(tau, axis=0))) / T)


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
    )
