"""The planar serial arm model: link geometry and inertia, immutable and validated.

Conventions (report section 2.1.1, Table 1): n revolute joints about z, all links
in the XY plane, DH parameters ``d_i = 0, alpha_i = 0, a_i = lengths[i]``, joint
angles relative to the previous link, gravity along -y.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from .errors import ConfigError

__all__ = ["PlanarArm"]


_SINGULAR = {"lengths": "length", "masses": "mass", "com": "com", "inertia": "inertia"}


def _as_vector(name: str, value: Any, n: int | None) -> NDArray[np.float64]:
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


#: the joint limits, in their order: field, unit, what an absent limit is
LIMIT_FIELDS = (("q_min", "rad", -np.inf), ("q_max", "rad", np.inf),
                ("qd_max", "rad/s", np.inf), ("tau_max", "N m", np.inf))


def _limit_vector(name: str, value: Any, n: int, absent: float) -> NDArray[np.float64]:
    """A joint limit as a read-only (n,) array: None is no limit (``absent``, +-inf),
    a number applies to every joint, else one value per joint; NaN is refused."""
    if value is None:
        arr = np.full(n, absent)
    else:
        a = v.numbers(name, value, "a number or one number per joint")
        if a.ndim == 0:
            arr = np.full(n, float(a))
        elif a.ndim == 1 and a.shape[0] == n:
            arr = np.array(a, dtype=np.float64)
        else:
            raise ConfigError(f"{name}: expected a number or {n} values (one per joint), "
                              f"got shape {a.shape}")
    unit = dict((f, u) for f, u, _ in LIMIT_FIELDS)[name]
    for k, x in enumerate(arr):
        if np.isnan(x):
            raise ConfigError(f"joint {k + 1}: {name} must be a number [{unit}], got nan")
        if name in ("qd_max", "tau_max") and not x > 0:
            raise ConfigError(f"joint {k + 1}: {name} must be > 0 {unit} (inf for none), "
                              f"got {x}")
        if x == -absent:
            raise ConfigError(f"joint {k + 1}: {name} must be finite or {absent} (no limit), "
                              f"got {x}")
    arr.setflags(write=False)
    return arr


def _check_scale(lengths: NDArray[np.float64], masses: NDArray[np.float64],
                 inertia: NDArray[np.float64], g: float) -> None:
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
    q_min, q_max : float or array_like, shape (n,), optional
        Joint position limits [rad], ``q_min < q_max`` per joint; ``-inf`` / ``inf``
        (or None, the default) for none. A number applies to every joint.
    qd_max : float or array_like, shape (n,), optional
        Joint speed limits ``|qd| <= qd_max`` [rad/s], > 0; ``inf`` for none.
    tau_max : float or array_like, shape (n,), optional
        Actuator torque limits ``|tau| <= tau_max`` [N m], > 0; ``inf`` for none.
        :func:`planarm.simulate` saturates at them when its ``torque_limit`` is not given.

    Limits are stored as float64 arrays of shape (n,) with ``+-inf`` where a joint
    has none (``has_position_limits`` and the like say whether any is finite).
    Kinematics and trajectories check them (see the "Joint limits" docs page);
    :func:`planarm.simulate` models position limits as joint stops.

    Raises
    ------
    ConfigError
        For a value that is not a real number (a string, None, a bool, a complex
        number), a wrong count or shape, a value out of its bounds (a limit that is
        NaN, ``q_min >= q_max``, ``qd_max`` or ``tau_max <= 0``), a default inertia
        that overflows float64, or an arm so large or heavy that ``M(q)`` or ``G(q)``
        would overflow (``sum(m) reach^2 + sum(I)`` or ``g sum(m) reach`` beyond float64).

    Examples
    --------
    >>> arm = PlanarArm.seed()
    >>> arm.n, arm.reach
    (3, 2.8)
    >>> PlanarArm([1.0, 0.5], [1.0, 1.0]).com.tolist()
    [0.5, 0.25]
    >>> limited = arm.replace(q_min=[-3.0, -2.5, -2.0], q_max=[3.0, 2.5, 2.0], qd_max=3.0)
    >>> limited.q_max.tolist(), limited.has_position_limits, limited.has_torque_limits
    ([3.0, 2.5, 2.0], True, False)
    """

    # The fields hold what __post_init__ stores: read-only float64 (n,) arrays. A default
    # None is the constructor's "not given", replaced there (hence the ignores).
    lengths: NDArray[np.float64]
    masses: NDArray[np.float64]
    com: NDArray[np.float64] = None  # type: ignore[assignment]  # None: lengths / 2
    inertia: NDArray[np.float64] = None  # type: ignore[assignment]  # None: m a^2 / 12
    gravity: float = 9.81
    name: str = field(default="planar arm")
    q_min: NDArray[np.float64] = None  # type: ignore[assignment]  # None: -inf, no limit
    q_max: NDArray[np.float64] = None  # type: ignore[assignment]  # None: inf, no limit
    qd_max: NDArray[np.float64] = None  # type: ignore[assignment]  # None: inf, no limit
    tau_max: NDArray[np.float64] = None  # type: ignore[assignment]  # None: inf, no limit

    if TYPE_CHECKING:
        # The constructor mypy sees: it takes array_like values (None for a default),
        # which __post_init__ validates and converts. The dataclass's own __init__ is the
        # one that runs (tests/test_typing_model.py checks that the two agree).
        def __init__(self, lengths: ArrayLike, masses: ArrayLike,
                     com: ArrayLike | None = None, inertia: ArrayLike | None = None,
                     gravity: float = 9.81, name: str = "planar arm",
                     q_min: ArrayLike | None = None, q_max: ArrayLike | None = None,
                     qd_max: ArrayLike | None = None,
                     tau_max: ArrayLike | None = None) -> None: ...

        # the kernels' (4, n) parameter block, set in __post_init__ (not a field)
        _params: NDArray[np.float64] = field(init=False)

    def __post_init__(self) -> None:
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
        limits = {f: _limit_vector(f, getattr(self, f), n, absent)
                  for f, _, absent in LIMIT_FIELDS}
        for k in range(n):
            if not limits["q_min"][k] < limits["q_max"][k]:
                raise ConfigError(f"joint {k + 1}: q_min must be < q_max, got q_min "
                                  f"{limits['q_min'][k]} and q_max {limits['q_max'][k]} rad")
        for f, arr in limits.items():
            object.__setattr__(self, f, arr)

    # -- constructors -----------------------------------------------------------
    @classmethod
    def seed(cls) -> "PlanarArm":
        """The report's 3-DOF RRR arm (Table 2): a = (1.0, 1.0, 0.8) m,
        m = (2.0, 1.5, 1.0) kg, homogeneous links, g = 9.81 m/s^2."""
        return cls([1.0, 1.0, 0.8], [2.0, 1.5, 1.0], gravity=9.81, name="report RRR arm")

    def replace(self, **changes: Any) -> "PlanarArm":
        """A copy with some fields changed (the model itself is immutable).

        ``com`` and ``inertia`` keep their given values; pass ``None`` to
        recompute the homogeneous-link defaults from new lengths or masses.
        """
        fields = [f.name for f in dataclasses.fields(self) if f.init]
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise ConfigError(f"PlanarArm.replace: unknown field {unknown[0]!r}; expected "
                              f"{', '.join(fields)}")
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
    def has_position_limits(self) -> bool:
        """Whether any joint has a finite ``q_min`` or ``q_max``."""
        return bool(np.isfinite(self.q_min).any() or np.isfinite(self.q_max).any())

    @property
    def has_velocity_limits(self) -> bool:
        """Whether any joint has a finite ``qd_max``."""
        return bool(np.isfinite(self.qd_max).any())

    @property
    def has_torque_limits(self) -> bool:
        """Whether any joint has a finite ``tau_max``."""
        return bool(np.isfinite(self.tau_max).any())

    @property
    def has_limits(self) -> bool:
        """Whether the arm has any finite joint limit."""
        return self.has_position_limits or self.has_velocity_limits or self.has_torque_limits

    def limits(self) -> dict[str, NDArray[np.float64]]:
        """The limits as ``{"q_min": (n,), "q_max": ..., "qd_max": ..., "tau_max": ...}``
        (copies; +-inf where a joint has none)."""
        return {f: getattr(self, f).copy() for f, _, _ in LIMIT_FIELDS}

    def without_limits(self) -> "PlanarArm":
        """A copy with no joint limits (the same geometry and inertia)."""
        return self.replace(q_min=None, q_max=None, qd_max=None, tau_max=None)

    @property
    def params(self) -> NDArray[np.float64]:
        """Read-only float64 array, shape (4, n): rows lengths, masses, com, inertia.

        This is the layout the compiled kernels take.
        """
        return self._params

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python description (the TOML arm schema, see :mod:`planarm.io`): a
        link's joint limits (``q_min``, ``q_max``, ``qd_max``, ``tau_max``) appear in
        its table only where finite."""
        links = []
        for k, (a, m, c, i) in enumerate(zip(self.lengths, self.masses, self.com,
                                              self.inertia)):
            link = {"length": float(a), "mass": float(m), "com": float(c), "inertia": float(i)}
            for f, _, _ in LIMIT_FIELDS:
                x = float(getattr(self, f)[k])
                if np.isfinite(x):
                    link[f] = x
            links.append(link)
        return {"name": self.name, "gravity": self.gravity, "links": links}

    def _limit_stack(self) -> NDArray[np.float64]:
        return np.stack([getattr(self, f) for f, _, _ in LIMIT_FIELDS])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PlanarArm):
            return NotImplemented
        return (self.n == other.n and self.gravity == other.gravity
                and bool(np.array_equal(self.params, other.params))
                and bool(np.array_equal(self._limit_stack(), other._limit_stack())))

    def __hash__(self) -> int:
        return hash(((self.params + 0.0).tobytes(), self.gravity + 0.0,   # -0.0 == 0.0
                     (self._limit_stack() + 0.0).tobytes()))

    def __repr__(self) -> str:
        def fmt(a: NDArray[np.float64]) -> str:
            return "[" + ", ".join(f"{v:g}" for v in a) + "]"
        lim = "".join(f", {f}={fmt(getattr(self, f))}" for f, _, _ in LIMIT_FIELDS
                      if np.isfinite(getattr(self, f)).any())
        return (f"PlanarArm(lengths={fmt(self.lengths)}, masses={fmt(self.masses)}, "
                f"com={fmt(self.com)}, inertia={fmt(self.inertia)}, gravity={self.gravity:g}"
                f"{lim})")

    def _repr_html_(self) -> str:
        from ._display import arm_html

        return arm_html(self)
