r"""The environment the end effector can touch: a wall or a round obstacle.

Contact is a stiff spring-damper along the surface normal where the end effector
penetrates by :math:`\delta > 0`,

.. math:: f_n = \max(0,\ k\,\delta - b\,v_n),\qquad
          f_t = -\mu\, f_n \tanh(v_t / v_s),

acting on the plant as :math:`\tau_{env} = J^T F` (``v_s`` = 1 mm/s smooths the
Coulomb friction). The force is recorded in ``Result.force`` and plotted.

Examples
--------
>>> w = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e4)
>>> round(w.penetration(1.85, 0.0), 6)
0.05
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validate as v
from ._kernels import sim as ks
from .errors import ConfigError

__all__ = ["Environment", "Wall", "Obstacle"]


class Environment:
    """Base class of contact environments."""

    def pack(self) -> np.ndarray:
        raise NotImplementedError

    def penetration(self, x: float, y: float) -> float:
        raise NotImplementedError

    def describe(self) -> dict:
        raise NotImplementedError


def _common(name, stiffness, damping, friction):
    v.finite_scalar(f"{name}: stiffness", stiffness, positive=True)
    v.finite_scalar(f"{name}: damping", damping, minimum=0.0)
    v.finite_scalar(f"{name}: friction", friction, minimum=0.0)


@dataclass(frozen=True)
class Wall(Environment):
    """A straight wall through ``point`` whose free side is along ``normal``.

    Parameters
    ----------
    point : (float, float)
        A point of the wall's surface [m].
    normal : (float, float)
        Outward normal (towards free space), normalised here.
    stiffness : float
        [N/m], > 0.
    damping : float
        [N s/m], >= 0.
    friction : float
        Coulomb coefficient, >= 0.
    """

    point: tuple = (1.8, 0.0)
    normal: tuple = (-1.0, 0.0)
    stiffness: float = 1e4
    damping: float = 50.0
    friction: float = 0.0

    def __post_init__(self):
        p = np.asarray(self.point, dtype=np.float64).reshape(-1)
        nrm = np.asarray(self.normal, dtype=np.float64).reshape(-1)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"Wall: point: expected two finite numbers, got {self.point!r}")
        if nrm.shape != (2,) or not np.all(np.isfinite(nrm)) or np.hypot(*nrm) == 0:
            raise ConfigError(f"Wall: normal: expected a non-zero 2-vector, got {self.normal!r}")
        nrm = nrm / np.hypot(*nrm)
        object.__setattr__(self, "point", (float(p[0]), float(p[1])))
        object.__setattr__(self, "normal", (float(nrm[0]), float(nrm[1])))
        _common("Wall", self.stiffness, self.damping, self.friction)

    def penetration(self, x, y) -> float:
        """Depth [m] of (x, y) inside the wall (<= 0 outside)."""
        return float((self.point[0] - x) * self.normal[0] + (self.point[1] - y) * self.normal[1])

    def pack(self):
        return np.array([ks.ENV_WALL, *self.point, *self.normal, float(self.stiffness),
                         float(self.damping), float(self.friction)])

    def describe(self):
        return {"environment": "wall", "point": list(self.point), "normal": list(self.normal),
                "stiffness": self.stiffness, "damping": self.damping,
                "friction": self.friction}


@dataclass(frozen=True)
class Obstacle(Environment):
    """A round obstacle (a disk) of ``radius`` about ``center``; parameters as :class:`Wall`."""

    center: tuple = (1.5, 0.0)
    radius: float = 0.2
    stiffness: float = 1e4
    damping: float = 50.0
    friction: float = 0.0

    def __post_init__(self):
        c = np.asarray(self.center, dtype=np.float64).reshape(-1)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ConfigError(f"Obstacle: center: expected two finite numbers, got "
                              f"{self.center!r}")
        object.__setattr__(self, "center", (float(c[0]), float(c[1])))
        v.finite_scalar("Obstacle: radius", self.radius, positive=True)
        _common("Obstacle", self.stiffness, self.damping, self.friction)

    def penetration(self, x, y) -> float:
        return float(self.radius - np.hypot(x - self.center[0], y - self.center[1]))

    def pack(self):
        return np.array([ks.ENV_DISK, *self.center, float(self.radius), 0.0,
                         float(self.stiffness), float(self.damping), float(self.friction)])

    def describe(self):
        return {"environment": "obstacle", "center": list(self.center), "radius": self.radius,
                "stiffness": self.stiffness, "damping": self.damping,
                "friction": self.friction}
