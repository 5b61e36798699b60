r"""Workspace analysis: the reachable set, manipulability and condition-number maps.

Reachable set
-------------
With free revolute joints the distance of
the tip of an n-link chain from its base takes every value in the annulus

.. math:: r_{\min} = \max\Bigl(0,\ \max_k a_k - \sum_{j \ne k} a_j\Bigr)
          = \max\bigl(0,\ 2\max_k a_k - \textstyle\sum_j a_j\bigr),\qquad
          r_{\max} = \sum_j a_j .

(The distance is continuous on the connected joint torus, so its image is an
interval; the outer end is the stretched arm; if the longest link is longer than
all the others together the triangle inequality bounds the distance below by
their difference, reached by folding the others back; otherwise the links close
a polygon and the tip reaches the base.) The position set for *any* orientation
is that annulus about the base.

For a *fixed* orientation ``phi`` the last joint absorbs the orientation
(``q_n = phi - theta_{n-1}``) and the first ``n - 1`` links are free, so the set
is the annulus of links ``1..n-1`` shifted by ``a_n (cos phi, sin phi)``: for three
links the wrist-centre annulus ``[|a_1 - a_2|, a_1 + a_2]`` shifted by ``a_3``
along ``phi``. This is exact for every ``n >= 2`` (no sampling is needed); for
two links it is a circle and for one link a point (zero area).

Maps
----
Over a grid of ``(x, y)`` the maps solve inverse kinematics and evaluate the
Yoshikawa manipulability ``w = sqrt(det(J J^T))`` and the condition number
``kappa = sigma_max / sigma_min`` of the task Jacobian (``task="position"``: the
x, y rows; ``task="pose"``: x, y, phi). The configuration used at each point is:

* 2 links, ``phi=None``: the analytic two-link solution (both elbow branches give
  the same ``w`` and ``kappa``, by mirror symmetry);
* 3 links, fixed ``phi``: the analytic solution of :func:`planarm.ik` on the
  ``elbow`` branch;
* 3 links, ``phi=None``: the position is redundant (a one-parameter self-motion),
  so the map uses the configuration that **maximises the manipulability** over
  ``phi``: ``phi_samples`` orientations plus the orientations where the wrist
  centre meets its annulus boundary (where the two elbow branches join), both
  branches, then a golden-section refinement around the best sample. The
  condition map uses this same configuration (it is not the minimum of kappa);
* 4 or more links: damped least squares (the iteration of :func:`planarm.ik_numeric`,
  run for the whole grid at once) from ``q0 = 0.3`` rad per joint with each step
  limited to 0.3 rad, then :func:`planarm.ik_numeric` for any point left over.
  This is *one* point of the self-motion, not an optimum; points where neither
  converges are NaN and counted in ``settings["unsolved"]``.

On the boundary circles the configuration is unique (the free links stretched
towards the point, or on the inner circle the longest link towards it and the
others folded back) and is used directly.

Joint limits
------------
Everything here is for free joints: an arm with position limits (``q_min``,
``q_max``) narrower than a whole turn is refused with a
:class:`~planarm.errors.ConfigError` (its reachable set is a subset of the annulus
that no closed form above describes); limits that span a whole turn (a URDF's
``[-pi, pi]``) leave a joint free (the configurations are still wrapped to
``(-pi, pi]``). Analyse
``arm.without_limits()`` for the free joints' workspace, which contains it; whether
one pose is reachable within the limits is :func:`planarm.ik`'s question (it honours
them). Velocity and torque limits do not change the kinematic workspace, and an arm
with only those is analysed as it is.

Points outside the reachable set are NaN. Units: ``w`` in m^2 for both tasks (the
phi row is dimensionless); ``kappa`` is dimensionless, but for ``task="pose"`` it
depends on measuring the orientation in rad against positions in m.

Examples
--------
>>> import numpy as np, planarm
>>> from planarm.workspace import reachable, is_reachable, manipulability_map
>>> arm = planarm.PlanarArm([1.0, 0.5], [1.0, 1.0])
>>> ws = reachable(arm)
>>> ws.annulus.r_inner, ws.annulus.r_outer
(0.5, 1.5)
>>> bool(np.isclose(ws.area, np.pi * (1.5**2 - 0.5**2)))
True
>>> is_reachable(arm, 1.0, 0.0), is_reachable(arm, 0.2, 0.0)
(True, False)
>>> m = manipulability_map(arm, resolution=21)
>>> best = m.extremes()["max"]
>>> round(best["value"], 3)        # a1 a2 |sin q2| <= a1 a2 = 0.5
0.5
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from .errors import ConfigError, ConvergenceError
from .kinematics import _two_link, _wrist_centre_ik, fk, ik_numeric, jacobian, manipulability, \
    wrap_angle
from .model import PlanarArm

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: arrays inside this module (float or bool, of any precision)
_Arr = NDArray[Any]

__all__ = [
    "Annulus",
    "Reachable",
    "WorkspaceMap",
    "inner_radius",
    "annulus",
    "reachable",
    "is_reachable",
    "configurations",
    "manipulability_map",
    "condition_map",
    "condition_number",
]

Task = Literal["position", "pose"]
Measure = Literal["manipulability", "condition"]
MEASURES = ("manipulability", "condition")
#: relative tolerance (of the outer radius) on membership of the annulus boundary
REACH_TOL = 1e-9
#: relative distance from a boundary circle below which a point is taken to lie on it
_SNAP = 64 * np.finfo(float).eps
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_CHUNK = 1_000_000  # configurations evaluated per block (memory bound)


def _positions(name: str, value: ArrayLike, what: str | None = None) -> NDArray[np.float64]:
    """``value`` as a float array of finite numbers [m], or a ConfigError naming it
    (``what``: the name the non-finite message gives, default ``name``)."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name}: expected finite numbers [m], got {value!r}") from None
    if not np.all(np.isfinite(a)):
        bad = a[~np.isfinite(a)].ravel()[0]
        if what is None:
            raise ConfigError(f"{name}: expected finite numbers [m], got {bad}")
        raise ConfigError(f"{what}: expected finite positions [m], got {bad} in {name}")
    return a


def _broadcast(x: ArrayLike, y: ArrayLike) -> tuple[_Arr, ...]:
    """Finite positions ``x, y`` [m] broadcast together."""
    X, Y = _positions("x", x, "x, y"), _positions("y", y, "x, y")
    try:
        return np.broadcast_arrays(X, Y)
    except ValueError:
        raise ConfigError(f"x, y: expected shapes that broadcast together, got {X.shape} "
                          f"and {Y.shape}") from None


# -- the reachable set -------------------------------------------------------------
def inner_radius(lengths: ArrayLike) -> float:
    r"""Inner radius ``max(0, max_k a_k - sum_{j != k} a_j)`` [m] of a free chain.

    Parameters
    ----------
    lengths : array_like, shape (n,)
        Link lengths [m], each finite and > 0 (as a :class:`~planarm.PlanarArm`'s);
        none gives 0.0.

    Raises
    ------
    ConfigError
        For anything else, naming ``lengths``: e.g. ``lengths: expected link lengths
        > 0 [m], got -3.0 at index [1]``.

    Examples
    --------
    >>> inner_radius([3.0, 1.0, 0.5]), inner_radius([1.0, 0.8, 0.6, 0.4])
    (1.5, 0.0)
    """
    a = v.numbers("lengths", lengths, "finite numbers [m]").reshape(-1)   # none: 0.0
    for k, x in enumerate(a):
        if not np.isfinite(x):
            raise ConfigError(f"lengths: expected finite numbers [m], got {x} at index [{k}]")
        if not x > 0:
            raise ConfigError(f"lengths: expected link lengths > 0 [m], got {x} at index [{k}]")
    return _inner_radius(a)


def _inner_radius(a: NDArray[np.float64]) -> float:
    """:func:`inner_radius` of checked lengths (an arm's, or a sub-chain of them: 0.0
    for none)."""
    if a.size == 0:
        return 0.0
    k = int(np.argmax(a))
    with np.errstate(over="ignore"):   # the others' sum beyond float64: inf, radius 0
        others = float(np.delete(a, k).sum())
    return float(max(0.0, a[k] - others))


@dataclass(frozen=True)
class Annulus:
    """A closed annulus ``r_inner <= |p - centre| <= r_outer`` in the plane [m].

    Examples
    --------
    With the orientation fixed, the seed arm's wrist (the first two links, 1 m each)
    sweeps a disk of radius 2 m about a centre 0.8 m (the last link) behind the
    target:

    >>> import planarm
    >>> ann = annulus(planarm.PlanarArm.seed(), phi=0.0)
    >>> ann
    Annulus(centre=(0.8, 0.0), r_inner=0.0, r_outer=2.0)
    >>> round(ann.area, 6) == round(3.141592653589793 * 4, 6), ann.contains(2.8, 0.0)
    (True, True)
    """

    centre: tuple[float, float]
    r_inner: float
    r_outer: float

    @property
    def area(self) -> float:
        """``pi (r_outer^2 - r_inner^2)`` [m^2]."""
        return float(np.pi * (self.r_outer**2 - self.r_inner**2))

    def contains(self, x: ArrayLike, y: ArrayLike,
                 tol: float = REACH_TOL) -> bool | NDArray[np.bool_]:
        """Membership of points ``(x, y)`` [m] (broadcast), boundary included.

        ``tol`` is relative to ``r_outer``. A bool for scalars, else a bool array.
        """
        x, y = _broadcast(x, y)
        tol = v.finite_scalar("tol", tol, minimum=0.0)
        d = np.hypot(x - self.centre[0], y - self.centre[1])
        eps = tol * max(self.r_outer, 1.0)
        inside = (d >= self.r_inner - eps) & (d <= self.r_outer + eps)
        return bool(inside) if inside.ndim == 0 else inside

    def boundary(self, num: int = 361) -> list[np.ndarray]:
        """The bounding circles, each shape (num, 2): outer first, then the inner
        one when ``r_inner > 0``.

        ``num`` is the number of points per circle, an integer ``>= 2`` (the first
        and the last are the same point, closing the curve); a ConfigError otherwise,
        or when the circles would not fit in memory.
        """
        n = _num(num)
        t = np.linspace(0.0, 2.0 * np.pi, n)
        c = np.array(self.centre)
        circles = [c + self.r_outer * np.column_stack([np.cos(t), np.sin(t)])]
        if self.r_inner > 0:
            circles.append(c + self.r_inner * np.column_stack([np.cos(t), np.sin(t)]))
        return circles

    def to_dict(self) -> dict[str, Any]:
        return {"centre": [float(self.centre[0]), float(self.centre[1])],
                "r_inner": float(self.r_inner), "r_outer": float(self.r_outer),
                "area": self.area}


def _num(num: object) -> int:
    """The points per circle of :meth:`Annulus.boundary`."""
    n = v.integer("num", num, minimum=2, note=" (points per circle)", whole_floats=True)
    # t, its cosine and sine, and the (num, 2) circles with their temporaries
    v.fits_memory("num", f"num = {n:,}", 8.0 * 16 * float(n), f"circles of {n:,} points")
    return n


def _figsize(figsize: object) -> tuple[Any, ...]:
    """A figure's ``(width, height)``: two finite numbers > 0 (inches), or with a unit
    as matplotlib takes it (``(10, 8, "cm")``), which matplotlib checks."""
    what = "(width, height): two finite numbers > 0 [inches], or (width, height, unit)"
    unit: tuple[Any, ...] = ()
    if isinstance(figsize, (tuple, list)) and len(figsize) == 3:
        seq = cast("Sequence[Any]", figsize)
        if isinstance(seq[2], str):
            figsize, unit = seq[:2], (seq[2],)
    a = v.numbers("figsize", figsize, what)
    if a.shape != (2,):
        raise ConfigError(f"figsize: expected {what}, got {v.shown(figsize)}")
    for k, x in enumerate(a):
        if not (np.isfinite(x) and x > 0):
            raise ConfigError(f"figsize: expected {what}, got {v.shown(figsize)}, whose "
                              f"{'width' if k == 0 else 'height'} is {x}")
    return (float(a[0]), float(a[1])) + unit


def _free_joints(arm: PlanarArm) -> None:
    """Refuse an arm whose position limits narrow a joint's turn: the reachable set and
    the configurations here are those of free joints (this module's docstring). A
    joint whose limits span a whole turn (``q_max - q_min >= 2 pi``: a URDF's +-pi)
    reaches every angle, and is free."""
    v.check_arm(arm)
    span = np.asarray(arm.q_max, dtype=float) - np.asarray(arm.q_min, dtype=float)
    limited = [str(j + 1) for j in range(arm.n) if span[j] < 2.0 * np.pi]
    if limited:
        raise ConfigError(f"workspace: expected an arm with free joints (the reachable set "
                          f"and the maps' configurations are those of free revolute joints), "
                          f"got position limits (q_min, q_max) narrower than a whole turn on "
                          f"joint{'s' * (len(limited) > 1)} {', '.join(limited)}; analyse the "
                          f"arm without them (PlanarArm.without_limits) for the free joints' "
                          f"workspace, which contains the limited one")


def _phi(phi: object) -> float | None:
    return None if phi is None else v.finite_scalar("phi", phi)


def annulus(arm: PlanarArm, phi: float | None = None) -> Annulus:
    r"""The reachable positions of the end effector as an :class:`Annulus`.

    ``phi=None``: any orientation, the annulus ``[r_min, r_max]`` of all links about
    the base. ``phi`` given [rad]: the annulus of links ``1..n-1`` about
    ``a_n (cos phi, sin phi)``; for one link, the single point ``a_1 (cos phi, sin phi)``.

    Examples
    --------
    >>> import planarm
    >>> a = annulus(planarm.PlanarArm.seed(), 0.0)   # a = (1, 1, 0.8)
    >>> a.centre, a.r_inner, a.r_outer
    ((0.8, 0.0), 0.0, 2.0)
    """
    _free_joints(arm)
    phi = _phi(phi)
    a = arm.lengths
    if phi is None:
        return Annulus((0.0, 0.0), _inner_radius(a), float(a.sum()))
    c = (float(a[-1] * np.cos(phi)), float(a[-1] * np.sin(phi)))
    sub = a[:-1]
    return Annulus(c, _inner_radius(sub), float(sub.sum()))


def _resolution(resolution: object) -> int:
    r = v.integer("resolution", resolution, minimum=2, note=" (grid points per axis)")
    # a map's grids and its per-point arrays (positions, configurations, measures)
    v.fits_memory("resolution", f"resolution = {r:,}", 8.0 * 32 * float(r) ** 2,
                  f"{r:,} x {r:,} grid")
    return r


def _extent(extent: Sequence[float] | None, ann: Annulus) -> tuple[float, ...]:
    if extent is None:
        h = ann.r_outer if ann.r_outer > 0 else 1.0
        cx, cy = ann.centre
        return (cx - h, cx + h, cy - h, cy + h)
    what = "(xmin, xmax, ymin, ymax) in m"
    try:   # any iterable of real numbers (a generator, Fractions); not text or bools
        items = tuple(extent)
        if any(isinstance(t, (str, bytes, bool, np.bool_)) for t in items):
            raise TypeError
        e = tuple(float(t) for t in items)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"extent: expected {what}, got {v.shown(extent)}") from None
    if len(e) != 4 or not all(np.isfinite(e)) or not (e[0] < e[1] and e[2] < e[3]):
        raise ConfigError(f"extent: expected finite (xmin, xmax, ymin, ymax) with "
                          f"xmin < xmax and ymin < ymax, got {v.shown(extent)}")
    for side, lo, hi in (("width xmax - xmin", e[0], e[1]), ("height ymax - ymin", e[2], e[3])):
        if not math.isfinite(hi - lo):   # the grid's spacing would be inf, its points NaN
            raise ConfigError(f"extent: expected a box whose {side} fits in float64, got "
                              f"{v.shown(extent)} ({side} = {hi - lo})")
    return e


def _grid(extent: Sequence[float], n: int) -> tuple[_Arr, _Arr]:
    xs = np.linspace(extent[0], extent[1], n)
    ys = np.linspace(extent[2], extent[3], n)
    X, Y = np.meshgrid(xs, ys, indexing="xy")
    return X, Y


@dataclass(frozen=True, eq=False)
class Reachable:
    """The reachable set: its exact :class:`Annulus` and a grid mask.

    Attributes
    ----------
    arm : PlanarArm
    phi : float or None
        Fixed orientation [rad], or None for any orientation.
    annulus : Annulus
        The exact set.
    x, y : ndarray, shape (N, N)
        Grid coordinates [m] (``numpy.meshgrid`` "xy" indexing: ``x[i, j] = xs[j]``).
    mask : ndarray of bool, shape (N, N)
        ``mask[i, j]`` is True when ``(x[i, j], y[i, j])`` is reachable.

    Examples
    --------
    The grid estimate of the area approaches the exact one as the grid is refined:

    >>> import planarm
    >>> ws = reachable(planarm.PlanarArm.seed(), resolution=401)
    >>> round(ws.area, 3), abs(ws.grid_area / ws.area - 1.0) < 0.01
    (24.63, True)
    """

    arm: PlanarArm
    phi: float | None
    annulus: Annulus
    x: np.ndarray
    y: np.ndarray
    mask: np.ndarray

    @property
    def area(self) -> float:
        """Exact area of the set [m^2]."""
        return self.annulus.area

    @property
    def grid_area(self) -> float:
        """Area estimated from the mask, reachable points times the cell area [m^2]."""
        dx = self.x[0, 1] - self.x[0, 0]
        dy = self.y[1, 0] - self.y[0, 0]
        return float(self.mask.sum() * dx * dy)

    def boundary(self, num: int = 361) -> list[np.ndarray]:
        """See :meth:`Annulus.boundary`."""
        return self.annulus.boundary(num)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python description (the mask as rows of 0/1, ``mask[iy][ix]``)."""
        return {"arm": self.arm.to_dict(), "phi": self.phi, "annulus": self.annulus.to_dict(),
                "area": self.area, "grid_area": self.grid_area,
                "x": self.x[0].tolist(), "y": self.y[:, 0].tolist(),
                "mask": self.mask.astype(int).tolist()}

    def plot(self, *, figsize: tuple[float, float] = (5.6, 5.0)) -> Figure:
        """The set (shaded grid mask) and its boundary circles; returns a ``Figure``.

        ``figsize`` is ``(width, height)`` in inches, two finite numbers > 0, or
        matplotlib's ``(width, height, unit)``.
        """
        from matplotlib.figure import Figure

        fig = Figure(figsize=_figsize(figsize), layout="constrained")
        ax = fig.add_subplot()
        ax.pcolormesh(self.x, self.y, np.where(self.mask, 1.0, np.nan), shading="nearest",
                      cmap="Blues", vmin=0.0, vmax=1.6)
        _decorate(ax, self.arm, self.annulus, self.phi, f"reachable set, {_phi_label(self.phi)}")
        return fig


def reachable(arm: PlanarArm, phi: float | None = None, *, resolution: int = 201,
              extent: Sequence[float] | None = None) -> Reachable:
    r"""The reachable workspace for a fixed orientation ``phi`` or for any orientation.

    Parameters
    ----------
    arm : PlanarArm
    phi : float or None
        End-effector orientation [rad]; None leaves it free.
    resolution : int
        Grid points per axis of the mask, ``>= 2``.
    extent : (xmin, xmax, ymin, ymax), optional
        Grid box [m]; default the square circumscribing the annulus.

    Returns
    -------
    Reachable
        The exact annulus (see :func:`annulus`; area ``pi (r_max^2 - r_min^2)``) and
        the grid mask.

    Examples
    --------
    >>> import planarm
    >>> ws = reachable(planarm.PlanarArm.seed(), resolution=11)
    >>> ws.mask.shape, ws.annulus.r_inner, round(ws.area, 4)
    ((11, 11), 0.0, 24.6301)
    """
    ann = annulus(arm, phi)
    n = _resolution(resolution)
    X, Y = _grid(_extent(extent, ann), n)
    mask = cast("NDArray[np.bool_]", ann.contains(X, Y))   # (an array for a grid)
    return Reachable(arm, _phi(phi), ann, X, Y, mask)


def is_reachable(arm: PlanarArm, x: ArrayLike, y: ArrayLike,
                 phi: float | None = None) -> bool | NDArray[np.bool_]:
    """Whether positions ``(x, y)`` [m] are reachable (at orientation ``phi`` [rad]).

    Broadcasts ``x`` and ``y``; a bool for scalars, else a bool array. The boundary
    counts as reachable (within a relative ``1e-9``).

    Examples
    --------
    >>> import planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> is_reachable(arm, [1.0, 2.8, 3.0], 0.0).tolist()     # 2.8 m: stretched out
    [True, True, False]
    >>> is_reachable(arm, 2.8, 0.0, phi=1.0)                 # not pointing up there
    False
    """
    return annulus(arm, phi).contains(x, y)


# -- Jacobian measures ---------------------------------------------------------------
def condition_number(arm: PlanarArm, q: ArrayLike,
                     task: Task = "position") -> float | NDArray[np.float64]:
    r"""Condition number ``kappa = sigma_max / sigma_min`` of the task Jacobian.

    ``inf`` where the Jacobian is numerically rank deficient, ``sigma_min <=
    max(rows, n) eps sigma_max`` (the tolerance of ``numpy.linalg.matrix_rank``),
    and wherever the arm has fewer joints than the task has rows. Otherwise equal
    to ``numpy.linalg.cond(J)``. A float for ``q`` of shape (n,), shape (B,) for (B, n).

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm([1.0, 1.0], [1.0, 1.0])
    >>> round(condition_number(arm, [0.0, np.pi / 2]), 6)   # J = [[-1, -1], [1, 0]]
    2.618034
    """
    v.choice("task", task, ("position", "pose"))
    J = jacobian(arm, q)
    if task == "position":
        J = J[..., :2, :]
    return _condition(J)


def _condition(J: _Arr) -> float | NDArray[np.float64]:
    s = np.linalg.svd(J, compute_uv=False)
    if s.shape[-1] < J.shape[-2]:
        out = np.full(s.shape[:-1], np.inf)
    else:
        tol = s[..., 0] * max(J.shape[-2:]) * np.finfo(float).eps
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.where(s[..., -1] > tol, s[..., 0] / s[..., -1], np.inf)
    return float(out) if out.ndim == 0 else out


# -- configurations for the maps -------------------------------------------------------
def _check_task(arm: PlanarArm, task: str, phi: float | None) -> None:
    v.choice("task", task, ("position", "pose"))
    if arm.n == 1:
        raise ConfigError("arm: a 1-link arm reaches only a circle (any phi) or a point "
                          "(fixed phi), no area to map; expected n >= 2 links")
    if arm.n == 2 and phi is not None:
        raise ConfigError(f"phi: a 2-link arm at a fixed orientation reaches only a circle "
                          f"(radius {arm.lengths[0]:g} m), no area to map; omit phi")
    if task == "pose" and arm.n < 3:
        raise ConfigError(f"task: 'pose' needs at least 3 joints for a non-singular "
                          f"(x, y, phi) Jacobian, this arm has {arm.n}; use 'position'")


def _method(arm: PlanarArm, phi: float | None) -> str:
    if arm.n == 2:
        return "analytic (two links)"
    if arm.n == 3 and phi is not None:
        return "analytic (wrist centre)"
    if arm.n == 3:
        return "maximum manipulability over phi (sampled, both elbows, golden-section refined)"
    return "damped least squares from q0 = 0.3 rad per joint, steps <= 0.3 rad"


def _wrist_ik(arm: PlanarArm, px: _Arr, py: _Arr, phi: _Arr | float, sign: _Arr | float
              ) -> tuple[_Arr, _Arr, _Arr, _Arr, _Arr]:
    """Wrist centre (wx, wy) of 3-link poses and the first two joints reaching it:
    ``(wx, wy, q1, q2, valid)``, arrays (B,)."""
    a1, a2 = arm.lengths[:2]
    wx, wy, q1, q2, c2 = _wrist_centre_ik(arm, px, py, phi, sign)
    tol = 1e-9 * max(1.0, (a1 + a2) ** 2 / (a1 * a2))
    valid = np.isfinite(c2) & (np.abs(c2) <= 1.0 + tol)
    return wx, wy, q1, q2, valid


def _three(arm: PlanarArm, px: _Arr, py: _Arr, phi: _Arr | float,
           sign: _Arr | float) -> tuple[_Arr, _Arr]:
    """3-link configurations for positions (B,) at orientations phi (B,); (B, 3), valid."""
    _, _, q1, q2, valid = _wrist_ik(arm, px, py, phi, sign)
    Q = np.stack([q1, q2, phi - q1 - q2], axis=-1)
    Q[~valid] = 0.0
    return Q, valid


def _three_w2(arm: PlanarArm, px: _Arr, py: _Arr, phi: _Arr | float, sign: _Arr | float,
              rows: int) -> _Arr:
    """``det(J J^T)`` of 3-link configurations, in closed form; -inf where infeasible.

    Position rows (Cauchy-Binet): the Jacobian column of joint i is the vector from
    joint i to the tip turned by 90 degrees, so ``det(J_v J_v^T)`` is the sum of the
    squared cross products of the vectors ``r_i = p - o_i`` from joints 1, 2, 3.
    Pose rows: ``det J = a1 a2 sin q2``.
    """
    a1, a2 = arm.lengths[:2]
    wx, wy, q1, q2, valid = _wrist_ik(arm, px, py, phi, sign)
    if rows == 3:
        w2 = (a1 * a2 * np.sin(q2)) ** 2
    else:
        r1x, r1y = px - a1 * np.cos(q1), py - a1 * np.sin(q1)
        r2x, r2y = px - wx, py - wy
        w2 = ((px * r1y - py * r1x) ** 2 + (px * r2y - py * r2x) ** 2
              + (r1x * r2y - r1y * r2x) ** 2)
    return np.where(valid, w2, -np.inf)


def _best_over_phi(arm: PlanarArm, px: _Arr, py: _Arr, rows: int, samples: int) -> _Arr:
    """3 links, free phi: the configuration of maximum manipulability; (G, 3)."""
    a1, a2, a3 = arm.lengths
    G = px.shape[0]
    base = np.linspace(-np.pi, np.pi, samples, endpoint=False)
    # orientations where the wrist centre is on its annulus boundary: |p - a3 e(phi)| = rho
    rad = np.hypot(px, py)
    beta = np.arctan2(py, px)
    junc = []
    for rho in (abs(a1 - a2), a1 + a2):
        with np.errstate(divide="ignore", invalid="ignore"):
            arg = (rad * rad + a3 * a3 - rho * rho) / (2.0 * a3 * rad)
        ok = np.abs(arg) <= 1.0
        d = np.arccos(np.clip(arg, -1.0, 1.0))
        for s in (1.0, -1.0):
            junc.append(np.where(ok, wrap_angle(beta + s * d), np.nan))
    phis = np.sort(np.concatenate([np.broadcast_to(base, (G, samples)),
                                   np.column_stack(junc)], axis=1), axis=1)  # NaN last
    K = phis.shape[1]
    finite = np.isfinite(phis)
    m = finite.sum(axis=1)
    w2 = np.full((2, G, K), -np.inf)
    signs = (1.0, -1.0)
    step = max(1, _CHUNK // (2 * K))
    for lo in range(0, G, step):
        sl = slice(lo, min(G, lo + step))
        ph = np.where(finite[sl], phis[sl], 0.0)
        bx = np.broadcast_to(px[sl, None], ph.shape).ravel()
        by = np.broadcast_to(py[sl, None], ph.shape).ravel()
        for b, s in enumerate(signs):
            w = _three_w2(arm, bx, by, ph.ravel(), s, rows)
            w2[b, sl] = np.where(finite[sl].ravel(), w, -np.inf).reshape(ph.shape)
    flat = w2.transpose(1, 0, 2).reshape(G, 2 * K)
    best = np.argmax(flat, axis=1)
    bb, kk = np.divmod(best, K)
    gi = np.arange(G)
    phi_best = phis[gi, kk]
    wbest = flat[gi, best]
    # golden-section refinement between the neighbouring samples, when both are feasible
    # on the same branch (junctions are samples, so the interval between is feasible)
    km = np.where(kk == 0, m - 1, kk - 1)
    kp = np.where(kk >= m - 1, 0, kk + 1)
    lo_phi = phis[gi, km] - np.where(kk == 0, 2.0 * np.pi, 0.0)
    hi_phi = phis[gi, kp] + np.where(kk >= m - 1, 2.0 * np.pi, 0.0)
    refine = (np.isfinite(w2[bb, gi, km]) & np.isfinite(w2[bb, gi, kp])
              & np.isfinite(wbest))
    sgn = np.where(bb == 0, 1.0, -1.0)

    def f(ph: _Arr) -> _Arr:
        return _three_w2(arm, px, py, ph, sgn, rows)

    lo_, hi_ = lo_phi.copy(), hi_phi.copy()
    lo_[~refine] = phi_best[~refine]
    hi_[~refine] = phi_best[~refine]
    c = hi_ - _GOLDEN * (hi_ - lo_)
    d = lo_ + _GOLDEN * (hi_ - lo_)
    fc, fd = f(c), f(d)
    for _ in range(60):
        left = fc > fd            # the maximum is in [lo, d]
        hi_ = np.where(left, d, hi_)
        lo_ = np.where(left, lo_, c)
        nc = hi_ - _GOLDEN * (hi_ - lo_)
        nd = lo_ + _GOLDEN * (hi_ - lo_)
        new = np.where(left, nc, nd)
        fn = f(new)
        d, fd, c, fc = (np.where(left, c, nd), np.where(left, fc, fn),
                        np.where(left, nc, d), np.where(left, fn, fd))
    mid = 0.5 * (lo_ + hi_)
    fm = f(mid)
    better = refine & (fm > wbest)
    phi_best = np.where(better, mid, phi_best)
    return _three(arm, px, py, phi_best, sgn)[0]


def _dls(arm: PlanarArm, px: _Arr, py: _Arr, phi: float | None, *, damping: float = 1e-3,
         tol: float = 1e-10, max_iter: int = 500,
         max_step: float = 0.3) -> tuple[_Arr, _Arr]:
    """Damped least squares for a batch of targets from ``q0 = 0.3`` rad per joint,
    each step scaled down to at most ``max_step`` rad (norm); returns (G, n), solved.

    The step limit makes the result a well-behaved function of the target: full
    steps from a far start jump chaotically and the solution then depends on
    rounding. Unconverged points are retried with :func:`planarm.ik_numeric`.
    """
    G, n = px.shape[0], arm.n
    rows = 2 if phi is None else 3
    target = np.column_stack([px, py] if phi is None else [px, py, np.full(G, phi)])
    Q = np.full((G, n), 0.3)
    done = np.zeros(G, dtype=bool)
    active = np.arange(G)
    lam2 = damping * damping
    for _ in range(max_iter):
        if active.size == 0:
            break
        Qa = Q[active]
        e = target[active] - fk(arm, Qa)[:, :rows]
        if rows == 3:
            e[:, 2] = wrap_angle(e[:, 2])
        conv = np.linalg.norm(e, axis=1) < tol
        done[active[conv]] = True
        keep = ~conv
        active, Qa, e = active[keep], Qa[keep], e[keep]
        if active.size == 0:
            break
        J = jacobian(arm, Qa)[:, :rows, :]
        A = np.einsum("bij,bkj->bik", J, J) + lam2 * np.eye(rows)
        dq = np.einsum("bji,bj->bi", J, np.linalg.solve(A, e[..., None])[..., 0])
        norm = np.linalg.norm(dq, axis=1)
        scale = np.where(norm > max_step, max_step / np.maximum(norm, 1e-300), 1.0)
        Q[active] = Qa + dq * scale[:, None]
    for i in np.flatnonzero(~done):
        try:
            Q[i] = ik_numeric(arm, px[i], py[i], phi, q0=Q[i], damping=damping, tol=tol,
                              max_iter=max_iter)
            done[i] = True
        except ConvergenceError:
            pass
    return wrap_angle(Q), done


def _on_boundary(arm: PlanarArm, px: _Arr, py: _Arr,
                 phi: float | None) -> tuple[_Arr, _Arr]:
    """Points on the annulus boundary (to rounding) and their unique
    configurations: the free chain stretched towards the point (outer circle) or its
    longest link towards it and the others folded back (inner circle, when > 0)."""
    ann = annulus(arm, phi)
    chain = arm.lengths if phi is None else arm.lengths[:-1]
    dx, dy = px - ann.centre[0], py - ann.centre[1]
    d = np.hypot(dx, dy)
    alpha = np.arctan2(dy, dx)
    eps = _SNAP * ann.r_outer       # and points in the REACH_TOL band outside
    outer = d >= ann.r_outer - eps
    inner = (d <= ann.r_inner + eps) & (ann.r_inner > 0) & ~outer
    m = chain.shape[0]
    theta = np.repeat(alpha[:, None], m, axis=1)            # absolute link angles
    if ann.r_inner > 0:
        k = int(np.argmax(chain))
        fold = np.ones(m, dtype=bool)
        fold[k] = False
        theta = np.where(inner[:, None] & fold[None, :], theta + np.pi, theta)
    if phi is not None:
        theta = np.column_stack([theta, np.full(px.shape[0], phi)])
    Q = np.diff(theta, axis=1, prepend=0.0)
    return Q, outer | inner


def _solve(arm: PlanarArm, px: _Arr, py: _Arr, phi: float | None, task: str, elbow: str,
           samples: int) -> tuple[_Arr, _Arr]:
    """Configurations (G, n) for reachable points, and a solved mask.

    On the boundary circles the configuration is unique (see :func:`_on_boundary`)
    and is set directly: there the law of cosines loses half its digits (arccos
    near +-1) and damped least squares stalls at a residual of the order of the
    damping.
    """
    G = px.shape[0]
    if G == 0:
        return np.empty((0, arm.n)), np.zeros(0, dtype=bool)
    Q, edge = _on_boundary(arm, px, py, phi)
    ok = np.ones(G, dtype=bool)
    free = ~edge
    if free.any():
        Q[free], ok[free] = _interior(arm, px[free], py[free], phi, task, elbow, samples)
    return wrap_angle(Q), ok


def _interior(arm: PlanarArm, px: _Arr, py: _Arr, phi: float | None, task: str, elbow: str,
              samples: int) -> tuple[_Arr, _Arr]:
    rows = 2 if task == "position" else 3
    sign = 1.0 if elbow == "down" else -1.0
    G = px.shape[0]
    if arm.n == 2:
        a1, a2 = arm.lengths
        q1, q2, _ = _two_link(a1, a2, px, py, sign)
        return np.column_stack([q1, q2]), np.ones(G, dtype=bool)
    if arm.n == 3 and phi is not None:
        return _three(arm, px, py, np.full(G, phi), sign)[0], np.ones(G, dtype=bool)
    if arm.n == 3:
        return _best_over_phi(arm, px, py, rows, samples), np.ones(G, dtype=bool)
    return _dls(arm, px, py, phi)


def _samples(phi_samples: object) -> int:
    s = v.integer("phi_samples", phi_samples, minimum=8)
    v.fits_memory("phi_samples", f"phi_samples = {s:,}", 8.0 * 64 * s,
                  "orientations and their configurations")
    return s


def configurations(arm: PlanarArm, x: ArrayLike, y: ArrayLike, phi: float | None = None, *,
                   task: Task = "position", elbow: Literal["down", "up"] = "down",
                   phi_samples: int = 360) -> NDArray[np.float64]:
    """The joint configurations the maps use at positions ``(x, y)`` [m].

    See the module docstring for the choice in each case (analytic, maximum
    manipulability over phi, or damped least squares).

    Parameters
    ----------
    x, y : array_like
        Positions [m], broadcast together to a shape S.
    phi : float or None
        Fixed orientation [rad], or None.
    task : {"position", "pose"}
        The Jacobian rows whose manipulability selects the configuration when the
        position is redundant (3 links, ``phi=None``).
    elbow : {"down", "up"}
        Branch of the analytic solutions (``"down"``: ``q_2 >= 0``), as :func:`planarm.ik`.
    phi_samples : int
        Orientations sampled for 3 links with ``phi=None``.

    Returns
    -------
    ndarray, shape S + (n,)
        Joint angles [rad] wrapped to (-pi, pi]; NaN where unreachable (or unsolved).

    Examples
    --------
    The configuration reaches the position (and the orientation, when fixed):

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q = configurations(arm, 1.2, 0.5, phi=0.0)
    >>> bool(np.allclose(planarm.fk(arm, q), [1.2, 0.5, 0.0]))
    True
    >>> bool(np.all(np.isnan(configurations(arm, 3.0, 0.0))))
    True
    """
    _free_joints(arm)
    phi = _phi(phi)
    _check_task(arm, task, phi)
    v.choice("elbow", elbow, ("down", "up"))
    samples = _samples(phi_samples)
    X, Y = _broadcast(x, y)
    return _configurations(arm, X, Y, phi, task, elbow, samples)[0]


def _configurations(arm: PlanarArm, X: _Arr, Y: _Arr, phi: float | None, task: str,
                    elbow: str, samples: int) -> tuple[_Arr, _Arr, int]:
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):
        raise ConfigError("x, y: expected finite positions")
    inside = annulus(arm, phi).contains(X, Y)
    inside = np.asarray(inside, dtype=bool)
    Q = np.full(X.shape + (arm.n,), np.nan)
    sol, ok = _solve(arm, X[inside].ravel(), Y[inside].ravel(), phi, task, elbow, samples)
    sol[~ok] = np.nan
    Q[inside] = sol
    unsolved = int((~ok).sum())
    return Q, inside, unsolved


# -- maps -----------------------------------------------------------------------------
def _json_num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


@dataclass(frozen=True, eq=False)
class WorkspaceMap:
    """A measure of the Jacobian over a grid of end-effector positions.

    Attributes
    ----------
    arm : PlanarArm
    measure : {"manipulability", "condition"}
    task : {"position", "pose"}
    phi : float or None
        Fixed orientation [rad], or None (free).
    elbow : str
    x, y : ndarray, shape (N, N)
        Grid coordinates [m] (``meshgrid`` "xy" indexing).
    values : ndarray, shape (N, N)
        ``w`` [m^2] or ``kappa`` [-]; NaN outside the reachable set (or unsolved).
    q : ndarray, shape (N, N, n)
        The joint configuration [rad] at each point (NaN where ``values`` is).
    annulus : Annulus
        The exact reachable set.
    settings : dict
        ``resolution``, ``extent``, ``method``, ``phi_samples``, ``unsolved``.

    Examples
    --------
    Each value is the measure at the map's own configuration there:

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> m = manipulability_map(arm, phi=0.0, resolution=9)
    >>> m.measure, m.unit, m.values.shape
    ('manipulability', 'm^2', (9, 9))
    >>> i, j = 4, 6                                   # a point inside the set
    >>> bool(np.isclose(m.values[i, j], planarm.manipulability(arm, m.q[i, j], "position")))
    True
    """

    arm: PlanarArm
    measure: str
    task: str
    phi: float | None
    elbow: str
    x: np.ndarray
    y: np.ndarray
    values: np.ndarray
    q: np.ndarray
    annulus: Annulus
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def unit(self) -> str:
        """``"m^2"`` for manipulability, ``"1"`` (dimensionless) for the condition number."""
        return "m^2" if self.measure == "manipulability" else "1"

    def extremes(self) -> dict[str, Any]:
        """Largest and smallest finite values and where: ``{"max": {...}, "min": {...},
        "singular": count of points with kappa = inf}``; each entry has ``value``,
        ``x``, ``y`` [m] and ``q`` [rad] (None when the map has no finite value)."""
        vals = self.values
        finite = np.isfinite(vals)
        out: dict[str, Any] = {"singular": int(np.sum(np.isposinf(vals)))}
        for key, pick in (("max", np.argmax), ("min", np.argmin)):
            if not finite.any():
                out[key] = None
                continue
            idx = int(pick(np.where(finite, vals, -np.inf if key == "max" else np.inf)))
            i, j = np.unravel_index(idx, vals.shape)
            out[key] = {"value": float(vals[i, j]), "x": float(self.x[i, j]),
                        "y": float(self.y[i, j]), "q": self.q[i, j].tolist()}
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python, JSON-safe description; ``values[iy][ix]`` with None for NaN/inf."""
        return {"measure": self.measure, "unit": self.unit, "task": self.task,
                "phi": self.phi, "elbow": self.elbow, "arm": self.arm.to_dict(),
                "annulus": self.annulus.to_dict(), "settings": dict(self.settings),
                "x": self.x[0].tolist(), "y": self.y[:, 0].tolist(),
                "values": [[_json_num(t) for t in row] for row in self.values],
                "extremes": self.extremes()}

    def plot(self, *, figsize: tuple[float, float] = (6.4, 5.2),
             kappa_max: float = 1e3) -> Figure:
        """The map with a colour bar, the reachable-set boundary and the base.

        The condition number is drawn on a log scale, saturating at ``kappa_max``
        (a number > 1). ``figsize`` is ``(width, height)`` in inches, two finite
        numbers > 0, or matplotlib's ``(width, height, unit)``. Returns a matplotlib
        ``Figure`` (no pyplot: nothing is shown).
        """
        from matplotlib.colors import LogNorm
        from matplotlib.figure import Figure

        size = _figsize(figsize)
        if self.measure == "condition":   # (the manipulability map does not use it)
            if not v.is_number(kappa_max) or not float(kappa_max) > 1.0:
                raise ConfigError(f"kappa_max: expected a number > 1 (kappa >= 1), got "
                                  f"{v.shown(kappa_max)}")
        fig = Figure(figsize=size, layout="constrained")
        ax = fig.add_subplot()
        vals = np.ma.masked_invalid(self.values)
        if self.measure == "condition":
            top = float(vals.max()) if vals.count() else 10.0
            norm = LogNorm(vmin=1.0, vmax=max(min(top, kappa_max), 1.0 + 1e-9))
            mesh = ax.pcolormesh(self.x, self.y, vals, shading="nearest", cmap="viridis_r",
                                 norm=norm)
            label = (r"condition number $\kappa = \sigma_{max}/\sigma_{min}$ [-]"
                     f" ({self.task} Jacobian, log scale)")
            extend = "max" if top > kappa_max else "neither"
        else:
            mesh = ax.pcolormesh(self.x, self.y, vals, shading="nearest", cmap="viridis",
                                 vmin=0.0)
            label = rf"manipulability $w = \sqrt{{\det J J^T}}$ [m$^2$] ({self.task} Jacobian)"
            extend = "neither"
        fig.colorbar(mesh, ax=ax, label=label, extend=extend)
        name = "manipulability" if self.measure == "manipulability" else "condition number"
        _decorate(ax, self.arm, self.annulus, self.phi, f"{name}, {_phi_label(self.phi)}")
        return fig


def _phi_label(phi: float | None) -> str:
    return "any orientation" if phi is None else rf"$\phi$ = {np.rad2deg(phi):.4g} deg"


def _decorate(ax: Axes, arm: PlanarArm, ann: Annulus, phi: float | None, what: str) -> None:
    for k, curve in enumerate(ann.boundary()):
        ax.plot(curve[:, 0], curve[:, 1], "k-" if k == 0 else "k--", lw=1.0,
                label="workspace boundary" if k == 0 else None)
    ax.plot([0.0], [0.0], "k+", ms=10, mew=1.5, label="base")
    if phi is not None:
        ax.plot([ann.centre[0]], [ann.centre[1]], "kx", ms=6, label=r"$a_n(\cos\phi, \sin\phi)$")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="box")
    ax.set_title(f"{arm.name}: {what}", fontsize="medium")
    ax.legend(fontsize="small", loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3,
              frameon=False)
    ax.grid(True, alpha=0.3)


def _map(arm: PlanarArm, measure: str, phi: float | None, task: Task, resolution: int,
         elbow: str, phi_samples: int, extent: Sequence[float] | None) -> WorkspaceMap:
    _free_joints(arm)
    v.choice("measure", measure, MEASURES)
    phi = _phi(phi)
    _check_task(arm, task, phi)
    v.choice("elbow", elbow, ("down", "up"))
    n = _resolution(resolution)
    samples = _samples(phi_samples)
    ann = annulus(arm, phi)
    ext = _extent(extent, ann)
    X, Y = _grid(ext, n)
    Q, inside, unsolved = _configurations(arm, X, Y, phi, task, elbow, samples)
    ok = inside & np.all(np.isfinite(Q), axis=-1)
    vals = np.full(X.shape, np.nan)
    if ok.any():
        Qok = Q[ok]
        if measure == "manipulability":
            vals[ok] = manipulability(arm, Qok, task)
        else:
            vals[ok] = condition_number(arm, Qok, task)
    settings = {"resolution": n, "extent": list(ext), "method": _method(arm, phi),
                "phi_samples": samples if (arm.n == 3 and phi is None) else None,
                "unsolved": unsolved}
    return WorkspaceMap(arm, measure, task, phi, elbow, X, Y, vals, Q, ann, settings)


def manipulability_map(arm: PlanarArm, *, phi: float | None = None, task: Task = "position",
                       resolution: int = 101, elbow: Literal["down", "up"] = "down",
                       phi_samples: int = 360,
                       extent: Sequence[float] | None = None) -> WorkspaceMap:
    r"""Yoshikawa manipulability over a grid of the workspace.

    .. math:: w(x, y) = \sqrt{\det\bigl(J(q) J(q)^T\bigr)} = \prod_i \sigma_i(J),
              \qquad q = q(x, y[, \phi])

    with ``J`` the task rows of :func:`planarm.jacobian`. For two links
    ``w = a_1 a_2 |sin q_2|``, zero on the boundary circles. The configuration
    ``q`` at each point is chosen as described in the module docstring.

    Parameters
    ----------
    arm : PlanarArm
        At least 2 links (3 for a fixed ``phi`` or ``task="pose"``).
    phi : float or None
        Fixed orientation [rad]; None: free (the best configuration for 3 links).
    task : {"position", "pose"}
        Jacobian rows: x, y, or x, y, phi.
    resolution : int
        Grid points per axis, ``>= 2``.
    elbow : {"down", "up"}
        Branch of the analytic 3-link solution at a fixed ``phi``.
    phi_samples : int
        Orientations sampled for 3 links with ``phi=None`` (then refined).
    extent : (xmin, xmax, ymin, ymax), optional
        Grid box [m]; default the square circumscribing the reachable annulus.

    Returns
    -------
    WorkspaceMap
        ``values`` in m^2, NaN outside the reachable set.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm([1.0, 0.5], [1.0, 1.0])
    >>> m = manipulability_map(arm, resolution=5)
    >>> m.values.shape, int(np.isfinite(m.values).sum())
    ((5, 5), 12)
    """
    return _map(arm, "manipulability", phi, task, resolution, elbow, phi_samples, extent)


def condition_map(arm: PlanarArm, *, phi: float | None = None, task: Task = "position",
                  resolution: int = 101, elbow: Literal["down", "up"] = "down",
                  phi_samples: int = 360,
                  extent: Sequence[float] | None = None) -> WorkspaceMap:
    r"""Condition number of the task Jacobian over a grid of the workspace.

    .. math:: \kappa(x, y) = \frac{\sigma_{\max}(J(q))}{\sigma_{\min}(J(q))} \ge 1,

    ``inf`` where the Jacobian is exactly singular, at the same configurations as
    :func:`manipulability_map` (for 3 links with ``phi=None``: those of maximum
    manipulability, not of minimum ``kappa``). Parameters as :func:`manipulability_map`.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> m = condition_map(planarm.PlanarArm([1.0, 1.0], [1.0, 1.0]), resolution=9)
    >>> bool(np.nanmin(m.values) >= 1.0)
    True
    """
    return _map(arm, "condition", phi, task, resolution, elbow, phi_samples, extent)
