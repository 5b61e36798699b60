"""The planar serial arm model: link geometry and inertia, immutable and validated.

Conventions (report section 2.1.1, Table 1): n revolute joints about z, all links
in the XY plane, DH parameters ``d_i = 0, alpha_i = 0, a_i = lengths[i]``, joint
angles relative to the previous link, gravity along -y.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from . import _validate as v
from .errors import ConfigError

__all__ = ["PlanarArm"]


_SINGULAR = {"lengths": "length", "masses": "mass", "com": "com", "inertia": "inertia"}


def _as_vector(name: str, value, n: int | None) -> np.ndarray:
    if not isinstance(value, (list, tuple, np.ndarray)) and not hasattr(value, "__array__") \
            or isinstance(value, np.ndarray) and value.ndim == 0:
        raise ConfigError(f"{name}: expected a sequence of numbers, got the scalar {value!r}")
    try:
        arr = np.array(v.numbers(name, value, "a sequence of numbers"))   # a copy of its own
    except ConfigError:   # a string, None, a bool, a complex number or ragged nesting
        raise ConfigError(f"{name}: expected a sequence of numbers, got "
                          f"{v.shown(value, 200)}") from None
    if arr.ndim == 0:   # a NumPy scalar
        raise ConfigError(f"{name}: expected a sequence of numbers, got the scalar {value!r}")
    if arr.ndim != 1:
        raise ConfigError(f"{name}: expected one number per link (a flat sequence), got "
                          f"shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ConfigError(f"{name}: expected {n} values (one per link), got {arr.shape[0]}")
    for k, x in enumerate(arr):
        if not np.isfinite(x):
            raise ConfigError(f"link {k + 1}: {_SINGULAR.get(name, name)} must be finite, "
                              f"got {x}")
    arr.setflags(write=False)
    return arr


def _check_scale(lengths, masses, inertia, g) -> None:
    """Refuse an arm whose dynamics overflow float64 at rest: the bounds
    ``|M_ij| <= sum(m) reach^2 + sum(I)`` and ``|G_i| <= g sum(m) reach`` must be
    finite, so that ``M(q)`` and ``G(q)`` are finite for every ``q``."""
    with np.errstate(over="ignore", invalid="ignore"):
        reach = float(np.sum(lengths))
        mass = float(np.sum(masses))
        m_bound = mass * reach * reach + float(np.sum(inertia))
        g_bound = g * mass * reach
    if not np.isfinite(reach):
        raise ConfigError(f"lengths: expected lengths whose sum (the reach) fits in float64, "
                          f"got a sum of {reach} from {v.shown(lengths.tolist())}")
    if not np.isfinite(mass):
        raise ConfigError(f"masses: expected masses whose sum fits in float64, got a sum of "
                          f"{mass} from {v.shown(masses.tolist())}")
    if not np.isfinite(m_bound):
        raise ConfigError(f"masses, lengths, inertia: expected an arm whose inertia bound "
                          f"sum(masses) reach^2 + sum(inertia) fits in float64, got {m_bound} "
                          f"(total mass {mass:g} kg, reach {reach:g} m)")
    if not np.isfinite(g_bound):
        raise ConfigError(f"gravity: expected gravity torques that fit in float64, got the "
                          f"bound g sum(masses) reach = {g_bound} (g {g:g} m/s^2, total mass "
                          f"{mass:g} kg, reach {reach:g} m)")


@dataclass(frozen=True, eq=False)
class PlanarArm:
    """A planar serial arm of ``n >= 1`` revolute links.

    Parameters
    ----------
    lengths : array_like, shape (n,)
        Link lengths ``a_k`` [m] (DH ``a_i``), all > 0.
    masses : array_like, shape (n,)
        Link masses ``m_k`` [kg], all > 0.
    com : array_like, shape (n,), optional
        Distance [m] of link k's centre of mass from joint k along the link,
        in ``[0, lengths[k]]``. Default ``lengths / 2`` (homogeneous links).
    inertia : array_like, shape (n,), optional
        Moment of inertia [kg m^2] of link k about its centre of mass, about z,
        ``>= 0``. Default the uniform slender rod ``m_k a_k^2 / 12``.
    gravity : float, optional
        Gravitational acceleration [m/s^2] along -y, ``>= 0``. Default 9.81.
    name : str, optional
        A label used in reports and exports.

    Raises
    ------
    ConfigError
        For a value that is not a real number (a string, None, a bool, a complex
        number), a wrong count or shape, a value out of its bounds, a default inertia
        that overflows float64, or an arm so large or heavy that ``M(q)`` or ``G(q)``
        would overflow (``sum(m) reach^2 + sum(I)`` or ``g sum(m) reach`` beyond float64).

    Examples
    --------
    >>> arm = PlanarArm.seed()
    >>> arm.n, arm.reach
    (3, 2.8)
    >>> PlanarArm([1.0, 0.5], [1.0, 1.0]).com.tolist()
    [0.5, 0.25]
    """

    lengths: np.ndarray
    masses: np.ndarray
    com: np.ndarray | None = None
    inertia: np.ndarray | None = None
    gravity: float = 9.81
    name: str = field(default="planar arm")

    def __post_init__(self):
        lengths = _as_vector("lengths", self.lengths, None)
        n = lengths.shape[0]
        if n < 1:
            raise ConfigError("lengths: expected at least one link, got 0")
        masses = _as_vector("masses", self.masses, n)
        com = lengths / 2.0 if self.com is None else _as_vector("com", self.com, n)
        with np.errstate(over="ignore"):   # an overflow is refused below, naming the link
            inertia = (masses * lengths**2 / 12.0 if self.inertia is None
                       else _as_vector("inertia", self.inertia, n))
        for k in range(n):
            if lengths[k] <= 0:
                raise ConfigError(f"link {k + 1}: length must be > 0 m, got {lengths[k]}")
            if masses[k] <= 0:
                raise ConfigError(f"link {k + 1}: mass must be > 0 kg, got {masses[k]}")
            if not 0.0 <= com[k] <= lengths[k]:
                raise ConfigError(f"link {k + 1}: com must lie in [0, {lengths[k]}] m "
                                  f"(the link's length), got {com[k]}")
            if inertia[k] < 0:
                raise ConfigError(f"link {k + 1}: inertia must be >= 0 kg m^2, got {inertia[k]}")
        if self.inertia is None:
            for k in range(n):
                if not np.isfinite(inertia[k]):
                    raise ConfigError(
                        f"link {k + 1}: inertia: the default m L^2 / 12 of mass {masses[k]:g} "
                        f"kg and length {lengths[k]:g} m overflows float64 (got "
                        f"{inertia[k]}); expected a length and mass whose product fits, or "
                        f"give inertia")
        if not v.is_real(self.gravity) and not (isinstance(self.gravity, np.ndarray)
                                                and self.gravity.ndim == 0):
            raise ConfigError(f"gravity: expected a number, got {v.shown(self.gravity)}")
        try:
            g = float(self.gravity)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(f"gravity: expected a number, got {self.gravity!r}") from None
        if not np.isfinite(g) or g < 0:
            raise ConfigError(f"gravity: expected a finite value >= 0 m/s^2, got {self.gravity}")
        _check_scale(lengths, masses, inertia, g)
        for arr in (com, inertia):
            arr.setflags(write=False)
        params = np.ascontiguousarray(np.stack([lengths, masses, com, inertia]))
        params.setflags(write=False)
        object.__setattr__(self, "lengths", lengths)
        object.__setattr__(self, "masses", masses)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "gravity", g)
        if not isinstance(self.name, str):
            raise ConfigError(f"name: expected a string, got {self.name!r}")
        object.__setattr__(self, "_params", params)

    # -- constructors -----------------------------------------------------------
    @classmethod
    def seed(cls) -> "PlanarArm":
        """The report's 3-DOF RRR arm (Table 2): a = (1.0, 1.0, 0.8) m,
        m = (2.0, 1.5, 1.0) kg, homogeneous links, g = 9.81 m/s^2."""
        return cls([1.0, 1.0, 0.8], [2.0, 1.5, 1.0], gravity=9.81, name="report RRR arm")

    def replace(self, **changes) -> "PlanarArm":
        """A copy with some fields changed (the model itself is immutable).

        ``com`` and ``inertia`` keep their given values; pass ``None`` to
        recompute the homogeneous-link defaults from new lengths or masses.
        """
        return dataclasses.replace(self, **changes)

    # -- derived quantities -----------------------------------------------------
    @property
    def n(self) -> int:
        """Number of links (and joints)."""
        return int(self.lengths.shape[0])

    @property
    def reach(self) -> float:
        """Maximum reach ``sum(lengths)`` [m]."""
        return float(self.lengths.sum())

    @property
    def params(self) -> np.ndarray:
        """Read-only float64 array, shape (4, n): rows lengths, masses, com, inertia.

        This is the layout the compiled kernels take.
        """
        return self._params

    def to_dict(self) -> dict:
        """Plain-Python description (the TOML arm schema, see :mod:`planarm.io`)."""
        return {
            "name": self.name,
            "gravity": self.gravity,
            "links": [
                {"length": float(a), "mass": float(m), "com": float(c), "inertia": float(i)}
                for a, m, c, i in zip(self.lengths, self.masses, self.com, self.inertia)
            ],
        }

    def __eq__(self, other):
        if not isinstance(other, PlanarArm):
            return NotImplemented
        return (self.n == other.n and self.gravity == other.gravity
                and bool(np.array_equal(self.params, other.params)))

    def __hash__(self):
        return hash(((self.params + 0.0).tobytes(), self.gravity + 0.0))  # -0.0 == 0.0

    def __repr__(self):
        def fmt(a):
            return "[" + ", ".join(f"{v:g}" for v in a) + "]"
        return (f"PlanarArm(lengths={fmt(self.lengths)}, masses={fmt(self.masses)}, "
                f"com={fmt(self.com)}, inertia={fmt(self.inertia)}, gravity={self.gravity:g})")
