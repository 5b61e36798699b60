r"""The environment the end effector can touch: a wall or a round obstacle.

Contact is a stiff spring-damper along the surface normal where the end effector
penetrates by :math:`\delta > 0`,

.. math:: f_n = \max(0,\ k\,\delta - b\,v_n),\qquad
          f_t = -\mu\, f_n \tanh(v_t / v_s),

acting on the plant as :math:`\tau_{env} = J^T F` (``v_s`` = 1 mm/s smooths the
Coulomb friction). The force is recorded in ``Result.force`` and plotted.

A stiff contact is a stiff differential equation. Linearised at a sample in contact,
with :math:`A = J_p M^{-1} J_p^T` the end effector's inverse effective mass (2 x 2),
the contact alone gives

.. math:: \ddot x = -A\,(k\,n n^T x + (b\,n n^T + c\,t t^T)\,\dot x),\qquad
          c = \mu f_n / v_s

(``c`` is the friction's slope while sticking). The fixed-step ``method="rk4"``
is stable only while every eigenvalue :math:`\lambda` of that system gives
:math:`|R(h\lambda)| \le 1`, :math:`R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`, with
``h = control_dt / substeps`` (about :math:`h\lambda > -2.79` on the real axis).
After an rk4 run in contact, :func:`check_rk4_step` warns with a
:class:`ContactStiffnessWarning` saying the smallest ``substeps`` that would be
stable, when the step was not.

Examples
--------
>>> w = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e4)
>>> round(w.penetration(1.85, 0.0), 6)
0.05
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from ._kernels import sim as ks
from .errors import ConfigError

if TYPE_CHECKING:
    from .model import PlanarArm
    from .result import Result

__all__ = ["Environment", "Wall", "Obstacle", "ContactStiffnessWarning", "contact_eigenvalues",
           "rk4_stable", "stable_substeps", "check_rk4_step"]


class Environment:
    """Base class of contact environments: :class:`Wall` and :class:`Obstacle`.

    A subclass packs itself for the compiled contact model (``pack``), says how deep
    a point is inside it (``penetration``) and describes itself for results
    (``describe``).

    Examples
    --------
    >>> [issubclass(c, Environment) for c in (Wall, Obstacle)]
    [True, True]
    """

    # what every environment has (the subclasses' fields)
    stiffness: float
    damping: float
    friction: float

    def pack(self) -> NDArray[np.float64]:
        raise NotImplementedError

    def penetration(self, x: float, y: float) -> float:
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        raise NotImplementedError


def _pair(where: str, value: object) -> NDArray[np.float64]:
    """``value`` as two floats, or a ConfigError naming ``where``."""
    try:
        return np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{where}: expected two finite numbers, got {value!r}") from None


def _common(name: str, stiffness: float, damping: float, friction: float) -> None:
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

    Examples
    --------
    >>> w = Wall(point=(1.8, 0.0), normal=(-2.0, 0.0))
    >>> w.normal                                   # normalised
    (-1.0, 0.0)
    >>> round(w.penetration(1.9, 0.3), 12), round(w.penetration(1.5, 0.0), 12)
    (0.1, -0.3)
    """

    point: tuple[float, float] = (1.8, 0.0)
    normal: tuple[float, float] = (-1.0, 0.0)
    stiffness: float = 1e4
    damping: float = 50.0
    friction: float = 0.0

    def __post_init__(self) -> None:
        p = _pair("Wall: point", self.point)
        nrm = _pair("Wall: normal", self.normal)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"Wall: point: expected two finite numbers, got {self.point!r}")
        if nrm.shape != (2,) or not np.all(np.isfinite(nrm)) or np.hypot(*nrm) == 0:
            raise ConfigError(f"Wall: normal: expected a non-zero 2-vector, got {self.normal!r}")
        nrm = nrm / np.hypot(*nrm)
        object.__setattr__(self, "point", (float(p[0]), float(p[1])))
        object.__setattr__(self, "normal", (float(nrm[0]), float(nrm[1])))
        _common("Wall", self.stiffness, self.damping, self.friction)

    def penetration(self, x: float, y: float) -> float:
        """Depth [m] of (x, y) inside the wall (<= 0 outside)."""
        return float((self.point[0] - x) * self.normal[0] + (self.point[1] - y) * self.normal[1])

    def pack(self) -> NDArray[np.float64]:
        return np.array([ks.ENV_WALL, *self.point, *self.normal, float(self.stiffness),
                         float(self.damping), float(self.friction)])

    def describe(self) -> dict[str, Any]:
        return {"environment": "wall", "point": list(self.point), "normal": list(self.normal),
                "stiffness": self.stiffness, "damping": self.damping,
                "friction": self.friction}


@dataclass(frozen=True)
class Obstacle(Environment):
    """A round obstacle (a disk) of ``radius`` about ``center``; parameters as :class:`Wall`.

    Examples
    --------
    >>> disk = Obstacle(center=(1.5, 0.0), radius=0.2)
    >>> round(disk.penetration(1.5, 0.1), 12), round(disk.penetration(2.0, 0.0), 12)
    (0.1, -0.3)
    """

    center: tuple[float, float] = (1.5, 0.0)
    radius: float = 0.2
    stiffness: float = 1e4
    damping: float = 50.0
    friction: float = 0.0

    def __post_init__(self) -> None:
        c = _pair("Obstacle: center", self.center)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ConfigError(f"Obstacle: center: expected two finite numbers, got "
                              f"{self.center!r}")
        object.__setattr__(self, "center", (float(c[0]), float(c[1])))
        v.finite_scalar("Obstacle: radius", self.radius, positive=True)
        _common("Obstacle", self.stiffness, self.damping, self.friction)

    def penetration(self, x: float, y: float) -> float:
        return float(self.radius - np.hypot(x - self.center[0], y - self.center[1]))

    def pack(self) -> NDArray[np.float64]:
        return np.array([ks.ENV_DISK, *self.center, float(self.radius), 0.0,
                         float(self.stiffness), float(self.damping), float(self.friction)])

    def describe(self) -> dict[str, Any]:
        return {"environment": "obstacle", "center": list(self.center), "radius": self.radius,
                "stiffness": self.stiffness, "damping": self.damping,
                "friction": self.friction}


class ContactStiffnessWarning(RuntimeWarning):
    """A fixed-step (rk4) run whose step is outside RK4's stability region for the
    contact's stiffness, damping or friction: it may chatter and lose accuracy.

    Examples
    --------
    A script that must not run unstable steps can make it an error
    (``warnings.simplefilter("error", ContactStiffnessWarning)``); it is a
    ``RuntimeWarning``:

    >>> issubclass(ContactStiffnessWarning, RuntimeWarning)
    True
    """


#: the largest substeps :func:`stable_substeps` looks for
MAX_SUBSTEPS = 1_000_000
#: the substeps a warning suggests keep ``h lambda`` this factor inside the stability
#: region: the forces of the rerun differ from those the estimate was made from
SUBSTEP_MARGIN = 1.25


def rk4_stable(z: ArrayLike) -> NDArray[np.bool_]:
    """Whether ``z = h lambda`` lies in the classical RK4 stability region,
    ``|1 + z + z^2/2 + z^3/6 + z^4/24| <= 1`` (elementwise; about ``z > -2.785`` on the
    real axis, ``|z| < 2.828`` on the imaginary one).

    Examples
    --------
    >>> rk4_stable([-2.7, -2.9, 2.8j]).tolist()
    [True, False, True]
    """
    try:
        a = np.asarray(z)
    except ValueError:   # ragged
        a = np.empty(0, dtype=object)
    if a.dtype.kind not in "biufc":
        raise ConfigError(f"rk4_stable: z: expected numbers h lambda (real or complex), "
                          f"got {v.shown(z)}")
    z = a.astype(np.complex128)   # NaN: not stable (an eigenvalue of a diverged state)
    r = 1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))
    stable: NDArray[np.bool_] = np.abs(r) <= 1.0 + 1e-12
    return stable


def contact_eigenvalues(environment: Environment, arm: PlanarArm, q: ArrayLike,
                        force: ArrayLike) -> NDArray[np.complex128]:
    """Eigenvalues [1/s] of the contact's linearised dynamics at each sample.

    Parameters
    ----------
    environment : Wall or Obstacle
    arm : PlanarArm
        The plant.
    q : (N, n) array
        Joint angles of the samples.
    force : (N, 2) array
        The contact force at each sample (``Result.force``); zero means no contact.

    Returns
    -------
    (N, 4) complex array
        The eigenvalues of ``[[0, I], [-A k n n^T, -A (b n n^T + c t t^T)]]`` with
        ``A = J_p M^-1 J_p^T`` at ``q``, ``c = mu f_n / v_s`` (the friction's slope
        while sticking) and ``f_n = F . n``; zeros at samples out of contact.

    Examples
    --------
    Without friction or damping, a contact is an undamped spring: a pair of
    imaginary eigenvalues ``+-i sqrt(k a)`` along the normal, ``a = n^T A n``.

    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> q = np.array([[0.3, 0.5, -0.4]])
    >>> wall = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e4, damping=0.0)
    >>> lam = contact_eigenvalues(wall, arm, q, [[-10.0, 0.0]])
    >>> J = planarm.jacobian(arm, q[0])[:2]
    >>> a = (J @ np.linalg.solve(planarm.mass_matrix(arm, q[0]), J.T))[0, 0]
    >>> bool(np.isclose(np.abs(lam).max(), np.sqrt(1e4 * a)) and np.allclose(lam.real, 0))
    True
    """
    from .dynamics import mass_matrix
    from .kinematics import fk, jacobian

    if not isinstance(environment, Environment):
        raise ConfigError(f"environment: expected a planarm.environment.Wall or Obstacle, "
                          f"got {type(environment).__name__}")
    qs, single = v.states(arm, "q", q)
    try:
        F = np.asarray(force, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"force: expected numbers of shape ({qs.shape[0]}, 2), got "
                          f"{force!r}") from None
    if F.shape != (qs.shape[0], 2):
        raise ConfigError(f"force: expected shape ({qs.shape[0]}, 2) to match q, got {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ConfigError(f"force: expected finite values [N], got {F[~np.isfinite(F)][0]}")
    out = np.zeros((qs.shape[0], 4), dtype=np.complex128)
    touching = np.nonzero(np.any(F != 0.0, axis=1))[0]
    if touching.size == 0:
        return out
    qc = qs[touching]
    Jp = jacobian(arm, qc)[:, :2, :]
    Minv_JT = np.linalg.solve(mass_matrix(arm, qc), np.transpose(Jp, (0, 2, 1)))
    A = Jp @ Minv_JT                                                    # (K, 2, 2)
    if isinstance(environment, Wall):
        nrm = np.broadcast_to(np.asarray(environment.normal), (touching.size, 2))
    else:
        d = fk(arm, qc)[:, :2] - np.asarray(cast(Obstacle, environment).center)
        nrm = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)[:, None]
    tan = np.stack([-nrm[:, 1], nrm[:, 0]], axis=1)
    fn = np.maximum(np.einsum("ki,ki->k", F[touching], nrm), 0.0)
    c = environment.friction * fn / ks.V_SLIP
    nn = nrm[:, :, None] * nrm[:, None, :]
    tt = tan[:, :, None] * tan[:, None, :]
    K = environment.stiffness * nn
    B = environment.damping * nn + c[:, None, None] * tt
    S = np.zeros((touching.size, 4, 4))
    S[:, :2, 2:] = np.eye(2)
    S[:, 2:, :2] = -A @ K
    S[:, 2:, 2:] = -A @ B
    if not np.all(np.isfinite(S)):
        raise ConfigError("force: the contact's linearisation overflows float64 for these "
                          "forces; expected smaller values")
    out[touching] = np.linalg.eigvals(S)
    return out


def stable_substeps(lam: ArrayLike, control_dt: float) -> int:
    """The smallest ``substeps`` for which RK4 with step ``control_dt / substeps`` is
    stable for every eigenvalue in ``lam`` [1/s] (see :func:`rk4_stable`); raises a
    ConfigError beyond ``MAX_SUBSTEPS``.

    Examples
    --------
    >>> stable_substeps([-121.0 / 1e-3], 1e-3)      # h lambda = -121: 121 / 2.785
    44
    """
    from . import _validate as v

    control_dt = v.finite_scalar("control_dt", control_dt, positive=True)
    try:
        lam_ = np.asarray(lam, dtype=np.complex128).ravel()
    except (TypeError, ValueError):
        raise ConfigError(f"lam: expected eigenvalues (complex numbers) [1/s], got "
                          f"{lam!r}") from None
    z = lam_ * control_dt
    if not np.all(np.isfinite(z)):
        raise ConfigError(f"lam: expected finite eigenvalues, got {lam_[~np.isfinite(z)][0]}")
    z = z[z != 0]
    if z.size == 0:
        return 1
    if np.max(np.abs(z)) / 2.83 > MAX_SUBSTEPS:   # |z| < 2.83 is necessary
        raise ConfigError(f"control_dt: no substeps up to {MAX_SUBSTEPS} make RK4 stable for "
                          f"h*lambda = {z[np.argmax(np.abs(z))]:.3g}")
    lo = max(1, int(np.floor(np.max(np.abs(z)) / 2.83)))
    for s in range(lo, MAX_SUBSTEPS + 1):
        if np.all(rk4_stable(z / s)):
            return s
    raise ConfigError(f"control_dt: no substeps up to {MAX_SUBSTEPS} make RK4 stable for "
                      f"h*lambda = {z[np.argmax(np.abs(z))]:.3g}")


def check_rk4_step(environment: Environment | None, arm: PlanarArm,
                   result: Result) -> None:
    """Warn (:class:`ContactStiffnessWarning`) when an rk4 run in contact took steps
    outside RK4's stability region, saying the ``substeps`` that would be stable.

    Does nothing for rk45 runs, without an environment, or when the run never touched
    it. The suggested ``substeps`` keep every ``h lambda`` a factor ``SUBSTEP_MARGIN``
    (1.25) inside the region, since the rerun's forces differ from the ones the
    estimate was made from (an unstable run's are too large, so it errs on the safe
    side). The eigenvalues are those of :func:`contact_eigenvalues` at the output samples
    (the controller's own, slower, dynamics are not included).

    Examples
    --------
    ``simulate`` calls it after an rk4 run with an environment; the press
    experiment's stiff wall with friction, at a 1 ms step, is outside RK4's region
    (the friction's slope while sticking is the stiff part):

    >>> import dataclasses, warnings, planarm
    >>> from planarm import experiments as ex
    >>> arm = planarm.PlanarArm.seed()
    >>> wall = dataclasses.replace(ex.PRESS.environment, friction=0.5)
    >>> wall
    Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1000000.0, damping=500.0, friction=0.5)
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     res = planarm.simulate(arm, planarm.controllers.make("cartesian", arm),
    ...                            ex.PRESS.reference, 0.3, q0=ex.PRESS.q0, qd0=ex.PRESS.qd0,
    ...                            environment=wall, method="rk4")
    >>> [w.category.__name__ for w in caught]
    ['ContactStiffnessWarning']
    >>> "substeps = " in str(caught[0].message)
    True
    """
    meth = result.method
    if environment is None or meth.get("method") != "rk4" or result.force is None \
            or not len(result.t):
        return
    control_dt, substeps = float(meth["control_dt"]), int(meth["substeps"])
    h = control_dt / substeps
    lam = contact_eigenvalues(environment, arm, result.q, result.force)
    ok = rk4_stable(h * lam)
    if np.all(ok):
        return
    k, j = np.unravel_index(np.argmax(np.where(ok, 0.0, np.abs(lam))), lam.shape)
    z = h * lam[k, j]
    zs = f"{z.real:.3g}" if abs(z.imag) < 1e-9 * abs(z) else f"{z:.3g}"
    need = stable_substeps(lam * SUBSTEP_MARGIN, control_dt)
    kind = type(environment).__name__.lower()
    import warnings

    warnings.warn(ContactStiffnessWarning(
        f"rk4: the step h = control_dt / substeps = {h:.3g} s is too long for the contact "
        f"with the {kind} (stiffness {environment.stiffness:g} N/m, damping "
        f"{environment.damping:g} N s/m, friction {environment.friction:g}): at t = "
        f"{result.t[k]:.4g} s, h*lambda = {zs}, outside RK4's stability region "
        f"(about -2.79 on the real axis), so the run may chatter and lose accuracy; "
        f"substeps = {need} would be stable at control_dt = {control_dt:g} s, with a "
        f"{SUBSTEP_MARGIN - 1:.0%} margin (or use method='rk45')"), stacklevel=3)
