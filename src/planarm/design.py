r"""Gain design: the report's maximum-inertia method (sections 4.1.1, 4.1.2, 4.1.4).

Each joint is treated as a decoupled second-order system with the largest
inertia it can see, ``M_ii,max = max_q M_ii(q)``, and matched to
``e'' + 2 zeta wn e' + wn^2 e = 0``:

.. math:: K_{d,i} = 2\zeta\omega_n M_{ii,\max},\qquad K_{p,i} = \omega_n^2 M_{ii,\max}

Examples
--------
>>> import planarm
>>> d = planarm.design.max_inertia_gains(planarm.PlanarArm.seed())
>>> [round(float(m), 4) for m in d.m_max]
[9.98, 2.5133, 0.2133]
>>> [round(float(k), 3) for k in d.kp]
[249.5, 62.833, 5.333]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import _validate as v
from .errors import ConfigError
from .dynamics import mass_matrix
from .model import PlanarArm

__all__ = ["InertiaMaxima", "GainDesign", "max_inertia", "max_inertia_gains"]


@dataclass(frozen=True)
class InertiaMaxima:
    """Maxima of the diagonal of ``M(q)`` over the joint workspace.

    Attributes
    ----------
    m_max : ndarray, shape (n,)
        ``max_q M_ii(q)`` [kg m^2].
    q_at_max : ndarray, shape (n, n)
        Row i is a configuration [rad] where ``M_ii`` reaches its maximum.
    samples : int
        Number of configurations searched.

    Examples
    --------
    Two rods of 1 kg and 1 m: ``M_11`` is largest stretched out,
    ``1/3 + 1/12 + (1 + 1/4 + 1) = 8/3``; ``M_22 = 1/3`` does not depend on ``q``:

    >>> import planarm
    >>> mx = max_inertia(planarm.PlanarArm([1.0, 1.0], [1.0, 1.0]))
    >>> mx.m_max.round(12).tolist(), mx.q_at_max[0].tolist()
    ([2.666666666667, 0.333333333333], [0.0, 0.0])
    """

    m_max: NDArray[np.float64]
    q_at_max: NDArray[np.float64]
    samples: int


@dataclass(frozen=True)
class GainDesign:
    """Per-joint gains from the maximum-inertia method.

    Attributes
    ----------
    kp, kd : ndarray, shape (n,)
        Stiffness [N m/rad] and damping [N m s/rad] gains.
    m_max : ndarray, shape (n,)
        The maxima of ``M_ii`` used [kg m^2].
    q_at_max : ndarray, shape (n, n)
        Where each maximum was found [rad].
    zeta, wn : float
        Damping ratio and natural frequency [rad/s] of the design.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> g = max_inertia_gains(planarm.PlanarArm.seed(), zeta=1.0, wn=5.0)
    >>> bool(np.allclose(g.kp, 25.0 * g.m_max) and np.allclose(g.kd, 10.0 * g.m_max))
    True
    """

    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    m_max: NDArray[np.float64]
    q_at_max: NDArray[np.float64]
    zeta: float
    wn: float


def max_inertia(arm: PlanarArm, *, resolution: int = 73, samples: int = 20000,
                seed: int | np.random.Generator = 0) -> InertiaMaxima:
    """Search the joint workspace for the maxima of the diagonal of ``M(q)``.

    ``M`` does not depend on ``q_1``, so the search runs over ``q_2 .. q_n`` in
    ``[-pi, pi]``: a full grid of ``resolution`` points per joint when ``n <= 4``,
    otherwise ``samples`` random configurations plus the straight arm. (For
    links whose centre of mass lies on the link, the maximum is the straight arm
    ``q = 0``, where every distance from joint i to a later centre of mass is
    largest; the search confirms it rather than assuming it.)

    A grid search (``n <= 4``) is remembered per arm parameters and resolution (the
    last :data:`_CACHE_SIZE`), so the report's study, which designs its gains on the
    same arm some 30 times, searches once; each call returns new arrays.

    Examples
    --------
    The seed arm's maxima (the report's Table 5 prints 9.7058, 1.4669, 0.3800: see the
    errata), at the straight arm for the first joint:

    >>> import planarm
    >>> mx = max_inertia(planarm.PlanarArm.seed())
    >>> mx.m_max.round(4).tolist(), mx.q_at_max[0].tolist()
    ([9.98, 2.5133, 0.2133], [0.0, 0.0, 0.0])
    """
    v.check_arm(arm)
    resolution, samples, seed = _search_size(arm, resolution, samples, seed)
    found: _Found | None   # (None: not in the cache)
    if arm.n > 4:   # random samples: the seed may be a generator, whose state moves
        found = _search(arm, resolution, samples, seed)
    else:
        key = (arm.params.tobytes(), int(resolution) if arm.n > 1 else 0)
        found = _searched.pop(key, None)
        if found is None:
            found = _search(arm, resolution, samples, seed)
            if len(_searched) >= _CACHE_SIZE:
                _searched.pop(next(iter(_searched)))
        _searched[key] = found     # the most recently used last
    m_max, q_at_max, count = found
    return InertiaMaxima(m_max=m_max.copy(), q_at_max=q_at_max.copy(), samples=count)


def _search_size(arm: PlanarArm, resolution: object, samples: object,
                 seed: object) -> tuple[int, int, int | np.random.Generator]:
    """:func:`max_inertia`'s ``resolution``, ``samples`` and ``seed``, checked (each,
    whether or not this arm's search uses it), and the search refused before it starts
    when its arrays would not fit in memory."""
    res = v.integer("resolution", resolution, minimum=2,
                    note=" (grid points per joint over [-pi, pi])")
    count = v.integer("samples", samples, minimum=1, note=" (random configurations)")
    if not (isinstance(seed, np.random.Generator) or
            (isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)))):
        raise ConfigError(f"seed: expected an integer >= 0 or a numpy.random.Generator, got "
                          f"{v.shown(seed)}")
    if not isinstance(seed, np.random.Generator):
        seed = v.integer("seed", seed, minimum=0)
    n = arm.n
    if 1 < n <= 4:   # the grid, its configurations and the diagonal of M there
        points = float(res) ** (n - 1)
        v.fits_memory("resolution", f"resolution = {res:,} for a {n}-link arm",
                     points * 8.0 * (n * n + 3 * n + 2),
                     f"grid of resolution^{n - 1} = {points:.4g} configurations")
    elif n > 4:      # the samples and the mass matrices there
        v.fits_memory("samples", f"samples = {count:,} for a {n}-link arm",
                     (count + 1.0) * 8.0 * (3 * n + n * n), "configurations and mass matrices")
    return res, count, seed


#: how many searches :func:`max_inertia` remembers
_CACHE_SIZE = 16
#: (m_max, q_at_max, samples) of a search
_Found = tuple[NDArray[np.float64], NDArray[np.float64], int]
_searched: dict[tuple[bytes, int], _Found] = {}


def _search(arm: PlanarArm, resolution: int, samples: int,
            seed: int | np.random.Generator) -> _Found:
    """:func:`max_inertia`'s search: ``(m_max, q_at_max, samples)``."""
    n = arm.n
    if n == 1:
        Q = np.zeros((1, 1))
    elif n <= 4:
        axis = np.linspace(-np.pi, np.pi, int(resolution))
        grids = np.meshgrid(*([axis] * (n - 1)), indexing="ij")
        Q = np.column_stack([np.zeros(grids[0].size)] + [g.ravel() for g in grids])
    else:
        rng = np.random.default_rng(seed)
        Q = np.column_stack([np.zeros(samples), rng.uniform(-np.pi, np.pi, (samples, n - 1))])
        Q = np.vstack([np.zeros((1, n)), Q])
    if n == 3:
        diag = _diagonal_3(arm.params, axis)
    else:
        diag = np.diagonal(mass_matrix(arm, Q), axis1=1, axis2=2)
    idx = np.argmax(diag, axis=0)
    return diag[idx, np.arange(n)], Q[idx], Q.shape[0]


def _diagonal_3(P: NDArray[np.float64], axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """The diagonal of ``M(q)``, shape (len(axis)**2, 3), of a 3-link arm on the grid
    ``q = (0, axis[i], axis[j])`` (row ``i * len(axis) + j``): the expressions of the
    compiled 3-link kernel (``_kernels.closed.mass_matrix_3``), in its order of
    operations and with the same ``cos`` and ``sin`` (the C library's, through
    :mod:`math`), so the same bits, in NumPy (no kernel to compile or load)."""
    import math

    a0, a1 = P[0, 0], P[0, 1]
    m0, m1, m2 = P[1, 0], P[1, 1], P[1, 2]
    r0, r1, r2 = P[2, 0], P[2, 1], P[2, 2]
    J0, J1, J2 = P[3, 0], P[3, 1], P[3, 2]
    cos = np.array([math.cos(a) for a in axis])
    sin = np.array([math.sin(a) for a in axis])
    c1, s1 = cos[:, None], sin[:, None]          # q2 = axis[i]
    c2, s2 = cos[None, :], sin[None, :]          # q3 = axis[j]
    c12 = c1 * c2 - s1 * s2
    p0 = a1*m2
    p1 = a0*a0
    p2 = J2 + m2*r2*r2
    p3 = p2 + J1 + m1*r1*r1 + m2*a1*a1
    k0 = a0*(p0 + r1*m1)
    k1 = r2*a0*m2
    k2 = p0*r2
    k3 = p3 + J0 + p1*m1 + p1*m2 + m0*r0*r0
    M00 = 2*c1*k0 + 2*c12*k1 + 2*c2*k2 + k3
    M11 = np.broadcast_to(2*c2*k2 + p3, M00.shape)
    M22 = np.full(M00.shape, p2)
    return np.column_stack([M00.ravel(), M11.ravel(), M22.ravel()])


def max_inertia_gains(arm: PlanarArm, zeta: float = 1.0, wn: float = 5.0) -> GainDesign:
    """Gains ``kd = 2 zeta wn M_ii,max`` and ``kp = wn^2 M_ii,max`` (report Tables 5-7).

    The report's printed maxima (9.7058, 1.4669, 0.3800) are not those of its
    own arm; these are computed from ``arm``.

    Examples
    --------
    >>> import planarm
    >>> g = max_inertia_gains(planarm.PlanarArm.seed())
    >>> g.kp.round(4).tolist(), g.kd.round(4).tolist()
    ([249.5, 62.8333, 5.3333], [99.8, 25.1333, 2.1333])
    """
    zeta = v.finite_scalar("zeta", zeta, positive=True)
    wn = v.finite_scalar("wn", wn, positive=True)
    mx = max_inertia(arm)
    with np.errstate(over="ignore"):
        kp = np.float64(wn) ** 2 * mx.m_max
        kd = 2.0 * np.float64(zeta) * wn * mx.m_max
    if not (np.all(np.isfinite(kp)) and np.all(np.isfinite(kd))):
        raise ConfigError(f"zeta, wn: kp = wn^2 M_ii,max and kd = 2 zeta wn M_ii,max with "
                          f"zeta = {zeta:g}, wn = {wn:g} rad/s are not finite numbers; "
                          f"expected a smaller zeta or wn")
    return GainDesign(kp=kp, kd=kd, m_max=mx.m_max, q_at_max=mx.q_at_max, zeta=zeta, wn=wn)
