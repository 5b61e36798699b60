"""The result of a simulation: time series, descriptions, metrics and exports."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from . import _json
from . import metrics as _metrics
from ._files import atomic_write as _atomic_write
from ._files import atomic_write_text
from .model import PlanarArm

if TYPE_CHECKING:
    from .limits import LimitEvent

if TYPE_CHECKING:
    import pandas
    from matplotlib.animation import FuncAnimation
    from matplotlib.figure import Figure

    from ._files import StrPath

__all__ = ["Result"]


@dataclass(frozen=True, eq=False)
class Result:
    """A simulated run on the output grid.

    Attributes
    ----------
    t : ndarray (N,)
        Output times [s], ``0, dt_out, ..., t_final``.
    q, qd : ndarray (N, n)
        Joint angles [rad] and velocities [rad/s].
    tau : ndarray (N, n)
        Applied joint torques [N m] (after the torque limit).
    q_ref, qd_ref : ndarray (N, n)
        The reference [rad, rad/s].
    x, x_ref : ndarray (N, 3)
        End-effector pose ``(x, y, phi)`` [m, m, rad] of the plant, and the
        desired pose (the task path for task-space references, otherwise the
        forward kinematics of ``q_ref``).
    arm : PlanarArm
        The plant.
    controller, reference : dict
        Their descriptions.
    method : dict
        Integrator and its settings, and statistics (steps taken).
    z : ndarray (N, n)
        The PID error integral (zeros for other controllers).
    force : ndarray (N, 2)
        The environment's force on the end effector [N] (zeros without contact).
    theta : ndarray (N, 3n) or None
        The adaptive controller's parameter estimates (see
        :mod:`planarm.regressor` for their order), else None.
    setpoint : bool
        Whether the reference is a constant set point (``Reference.is_setpoint``;
        the metrics then measure settling).

    Examples
    --------
    The task pose is the forward kinematics of the joint angles, on the output grid:

    >>> import numpy as np, planarm
    >>> res = planarm.experiments.get("circle").run("ctc")
    >>> res.t.shape[0] == res.q.shape[0] == res.tau.shape[0], res.n
    (True, 3)
    >>> bool(np.allclose(res.x, planarm.fk(res.arm, res.q)))
    True
    >>> res.setpoint, res.controller["controller"]
    (False, 'ctc')
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    tau: NDArray[np.float64]
    q_ref: NDArray[np.float64]
    qd_ref: NDArray[np.float64]
    x: NDArray[np.float64]
    x_ref: NDArray[np.float64]
    arm: PlanarArm
    controller: dict[str, Any]
    reference: dict[str, Any]
    method: dict[str, Any]
    z: NDArray[np.float64] | None = field(default=None)
    experiment: str | None = None
    force: NDArray[np.float64] | None = field(default=None)
    theta: NDArray[np.float64] | None = field(default=None)
    setpoint: bool = False

    @property
    def n(self) -> int:
        return int(self.q.shape[1])

    @property
    def limit_events(self) -> list[LimitEvent]:
        """When each joint was beyond a limit of the plant (its stops or speed limit):
        a list of :class:`planarm.limits.LimitEvent` ``(joint, t_start, t_end, which)``,
        see :func:`planarm.limits.limit_events`."""
        from .limits import limit_events

        return limit_events(self)

    @property
    def limit_time(self) -> np.ndarray:
        """Total time [s] each joint spent in a joint stop, shape (n,)."""
        from .limits import limit_time

        return limit_time(self)

    def metrics(self) -> _metrics.Metrics:
        """RMS and the other metrics of :mod:`planarm.metrics` for this run."""
        return _metrics.compute(self.t, self.q, self.q_ref, self.tau, self.x[:, :2],
                                self.x_ref[:, :2],
                                setpoint=self.setpoint)

    def plot(self, **kwargs: Any) -> Figure:
        """A matplotlib Figure: joint angles vs reference, torques, end-effector path.

        Never shows or blocks (works under Agg); see :func:`planarm.plotting.plot_result`.
        """
        from .plotting import plot_result

        return plot_result(self, **kwargs)

    # -- exports ------------------------------------------------------------------------
    def columns(self) -> dict[str, NDArray[np.float64]]:
        """Named 1-D columns (``q1``, ``tau2``, ``x_ref``...) of the time series."""
        cols = {"t": self.t}
        for name in ("q", "qd", "tau", "q_ref", "qd_ref"):
            arr = getattr(self, name)
            for i in range(self.n):
                cols[f"{name}{i + 1}"] = arr[:, i]
        for j, name in enumerate(("x", "y", "phi")):
            cols[name] = self.x[:, j]
            cols[f"{name}_ref"] = self.x_ref[:, j]
        if self.force is not None and np.any(self.force != 0):
            cols["fx"] = self.force[:, 0]
            cols["fy"] = self.force[:, 1]
        return cols

    def describe(self) -> dict[str, Any]:
        return {"experiment": self.experiment, "arm": self.arm.to_dict(),
                "controller": self.controller, "reference": self.reference,
                "method": self.method}

    def to_csv(self, path: StrPath) -> None:
        """Write the time series as CSV with a header row (SI units, radians)."""
        cols = self.columns()
        data = np.column_stack(list(cols.values()))
        _atomic_write(path, lambda p: np.savetxt(p, data, delimiter=",", header=",".join(cols),
                                                 comments="", fmt="%.10g"))

    def to_npz(self, path: StrPath) -> None:
        """Write the arrays and a JSON description (key ``meta``) as a compressed NPZ."""
        def write(p: str) -> None:
            with open(p, "wb") as fh:
                np.savez_compressed(fh, t=self.t, q=self.q, qd=self.qd, tau=self.tau,
                                    q_ref=self.q_ref, qd_ref=self.qd_ref, x=self.x,
                                    x_ref=self.x_ref, z=np.asanyarray(self.z),
                                    force=np.zeros((len(self.t), 2)) if self.force is None
                                    else self.force,
                                    meta=np.array(_json.dumps(self.describe())))
        _atomic_write(path, write)

    def to_json(self, path: StrPath | None = None, *, series: bool = True) -> str:
        """The description, metrics and (with ``series``) the time series as JSON.

        Writes to ``path`` when given; returns the text.
        """
        d = self.describe() | {"metrics": self.metrics().to_dict()}
        if series:
            d["series"] = {k: v.tolist() for k, v in self.columns().items()}
        text = _json.dumps(d)      # strict: null for NaN and inf, never 'Infinity'
        if path is not None:
            atomic_write_text(path, text)
        return text

    def to_pandas(self) -> pandas.DataFrame:
        """The time series as a pandas DataFrame indexed by ``t`` (needs pandas)."""
        import pandas as pd

        cols = self.columns()
        t = cols.pop("t")
        return pd.DataFrame(cols, index=pd.Index(t, name="t"))

    # -- display -----------------------------------------------------------------------
    def animate(self, *, fps: float = 20.0, max_frames: int = 80, size: float = 3.5,
                dpi: float = 64.0, trace: bool = True) -> FuncAnimation:
        """The arm's motion as a :class:`matplotlib.animation.FuncAnimation`.

        Shows itself as a JavaScript player in Jupyter (``to_jshtml()``); ``.save(
        "arm.gif")`` writes a GIF with Pillow, ``.save("arm.mp4")`` an MP4 when ffmpeg
        is installed. At most ``max_frames`` frames, ``fps`` per second of simulated
        time when fewer; ``size`` [in] and ``dpi`` set the picture. Never shows or
        blocks in a script.

        Examples
        --------
        >>> import planarm
        >>> res = planarm.experiments.get("hold").run("gravity", dt_out=0.1)
        >>> res.animate(max_frames=10).to_jshtml().count("<img") <= 1
        True
        """
        from ._display import animate

        return animate(self, fps=fps, max_frames=max_frames, size=size, dpi=dpi, trace=trace)

    def __repr__(self) -> str:
        from ._display import result_repr

        return result_repr(self)

    def _repr_html_(self) -> str:
        from ._display import result_html

        return result_html(self)
