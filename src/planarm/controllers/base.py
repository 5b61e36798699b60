"""The controller interface shared by the built-in laws and users' own controllers."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from .. import _validate as v
from .._kernels import sim as ks
from ..errors import ConfigError
from ..model import PlanarArm

__all__ = ["Controller", "gain"]


def gain(owner: str, name: str, value, *, minimum: float = 0.0, positive: bool = False):
    """A per-joint gain as a read-only float64 array (a scalar is kept as shape ())."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{owner}: {name}: expected a number or one number per joint, "
                          f"got {value!r}") from None
    if a.ndim > 1:
        raise ConfigError(f"{owner}: {name}: expected one number per joint, got shape {a.shape}")
    flat = a.reshape(-1)
    for i, x in enumerate(flat):
        where = f"joint {i + 1}" if a.ndim else "value"
        if not np.isfinite(x):
            raise ConfigError(f"{owner}: {name}: expected finite values, got {x} at {where}")
        if positive and not x > 0:
            raise ConfigError(f"{owner}: {name}: expected values > 0, got {x} at {where}")
        if x < minimum:
            raise ConfigError(f"{owner}: {name}: expected values >= {minimum}, got {x} at {where}")
    a.setflags(write=False)
    return a


class Controller:
    """Base class of controllers: ``tau = law(t, q, qd, q_ref, qd_ref, qdd_ref)``.

    Built-in laws run inside the compiled simulation loop (``code`` is set). A
    user's controller subclasses this class and overrides :meth:`compute`; it is
    then simulated by a Python loop (slower, same results semantics)::

        class MyPD(planarm.controllers.Controller):
            name = "my-pd"
            def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
                return 50.0 * (q_ref - q) + 10.0 * (qd_ref - qd)

    Parameters
    ----------
    model : PlanarArm, optional
        The controller's own model of the arm (for model-based laws and for
        solving task-space references). Default: the plant being simulated.
    """

    name: ClassVar[str] = "custom"
    code: ClassVar[int | None] = None
    _gains: ClassVar[tuple[str, ...]] = ()

    def __init__(self, *, model: PlanarArm | None = None):
        if model is not None:
            v.check_arm(model, f"{self.name}: model")
        self.model = model

    # -- what subclasses provide ---------------------------------------------------
    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):  # pragma: no cover - interface
        """Joint torques [N m] for one state (user controllers override this)."""
        raise NotImplementedError(f"{type(self).__name__} must implement compute()")

    def _pack_gains(self, K: np.ndarray, opt: np.ndarray, n: int) -> None:
        """Fill the compiled gain rows (kp, kd, ki, lam, ks) and options."""

    # -- shared machinery ----------------------------------------------------------
    @property
    def compiled(self) -> bool:
        """True when the law runs in the compiled loop."""
        return self.code is not None

    def _per_joint(self, name: str, n: int) -> np.ndarray:
        a = getattr(self, name)
        if a.ndim == 0:
            return np.full(n, float(a))
        if a.shape[0] != n:
            raise ConfigError(f"{self.name}: {name}: expected {n} values (one per joint), "
                              f"got {a.shape[0]}")
        return a

    def pack(self, n: int):
        """Gains ``K`` and options ``opt`` for the compiled loop (layout in
        :mod:`planarm._kernels.sim`)."""
        K = np.zeros((ks.K_ROWS, max(n, 3)))
        opt = np.array([1.0, 0.0, np.inf, 3.0, 0.0, 0.0])
        self._pack_gains(K, opt, n)
        return K, opt

    def extra_state(self, model: PlanarArm) -> np.ndarray:
        """Initial values of the law's own states beyond the PID integral (the
        adaptive law's parameter estimates); empty for the others."""
        return np.zeros(0)

    def model_for(self, plant: PlanarArm) -> PlanarArm:
        """The controller's model of ``plant`` (its own ``model``, or the plant)."""
        m = plant if self.model is None else self.model
        if m.n != plant.n:
            raise ConfigError(f"{self.name}: model has {m.n} links but the plant has {plant.n}")
        return m

    def torque(self, plant: PlanarArm, t, q, qd, q_ref, qd_ref, qdd_ref, z=None,
               torque_limit=None) -> np.ndarray:
        """Evaluate the law once (the same compiled code the simulator runs).

        Returns tau [N m], shape (n,). ``z`` is the PID integral of the error.
        """
        if not self.compiled:
            return np.asarray(self.compute(t, q, qd, q_ref, qd_ref, qdd_ref), dtype=np.float64)
        n = plant.n
        model = self.model_for(plant)
        K, opt = self.pack(n)
        arrs = [np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(n))
                for a in (q, qd, q_ref, qd_ref, qdd_ref)]
        zz = (np.concatenate([np.zeros(n), self.extra_state(model)]) if z is None
              else np.ascontiguousarray(z, dtype=np.float64))
        tlim = (np.full(n, np.inf) if torque_limit is None
                else np.broadcast_to(np.asarray(torque_limit, float), (n,)).copy())
        tau = np.empty(n)
        zd = np.empty(4 * n)
        cs = np.empty((2, n))
        ks.angles_cs(arrs[0], n, cs)
        ks.control(self.code, K, opt, model.params, model.gravity, arrs[0], arrs[1], cs,
                   *arrs[2:], zz, tlim, tau, zd, np.zeros(ks.control_work_shape(n)),
                   np.empty(n))
        return tau

    def describe(self) -> dict:
        """Name and parameters, for results and reports."""
        d = {"controller": self.name}
        for g in self._gains:
            val = getattr(self, g)
            d[g] = val.tolist() if isinstance(val, np.ndarray) else val
        if self.model is not None:
            d["model"] = self.model.to_dict()
        return d

    def __repr__(self):
        parts = []
        for g in self._gains:
            val = getattr(self, g)
            parts.append(f"{g}={np.round(val, 6).tolist() if isinstance(val, np.ndarray) else val!r}")
        return f"{type(self).__name__}({', '.join(parts)})"
