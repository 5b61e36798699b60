r"""System identification: an arm's base inertial parameters, armature and friction from data.

From a log of joint angles ``q`` and joint torques ``tau`` (and, optionally, joint
velocities ``qd``), :func:`identify` fits, by weighted least squares on planarm's
regressor (:mod:`planarm.regressor`),

.. math:: \tau_i = Y_i(q, \dot q, \ddot q)\,\theta + I_{a,i} \ddot q_i + b_i \dot q_i
          + f_{c,i} \operatorname{sign}(\dot q_i)

with, per link k, :math:`\theta_k = (m_k, h_k = m_k r_k, J_k = I_k + m_k r_k^2)`, per
joint i the armature (rotor inertia reflected through the gear) :math:`I_{a,i}`, the
viscous friction :math:`b_i` and the Coulomb friction :math:`f_{c,i}`.

The pipeline, in order:

1. **Checks.** ``t`` finite, strictly increasing and uniformly sampled (within 1 %);
   ``q``, ``qd``, ``tau`` finite with one column per joint and one row per sample; at
   least :data:`MIN_SAMPLES` samples; every error a :class:`~planarm.errors.ConfigError`
   naming the argument, the row and the time.
2. **Torque timing.** By default ``tau[i]`` is taken to be a controller's command,
   held from ``t[i]`` to ``t[i+1]``: its mean with ``tau[i-1]`` is the torque at
   ``t[i]`` (without this, a 1 kHz log lags its angles by half a millisecond, which
   at the excitation's frequencies biases the inertias by about 0.2 %).
3. **Filtering.** A zero-phase 4th-order Butterworth low-pass (``scipy.signal.butter``
   and ``filtfilt``) on ``q`` (and ``qd`` when given); then the regressor, evaluated on
   the filtered motion at the full rate, and ``tau`` are filtered again by the same
   filter, column by column ("parallel filtering"): a linear filter applied to both
   sides of ``tau = Phi p`` keeps the equation exact, the step of ``sign(qd)`` included.
   The cut-off,
   unless given, is chosen from the signal: :math:`f_c = 10 f_{99.99}`, with
   :math:`f_{99.99}` the frequency below which 99.99 % of the power of the
   (mean-removed, Hann-windowed) spectrum of ``q`` lies, the largest over the joints,
   and at most 0.2 times the Nyquist frequency.
4. **Differentiation.** Central differences (``numpy.gradient``, second order) of the
   filtered ``q`` (or ``qd``), before the regressor is evaluated.
5. **Decimation.** Every k-th sample is kept, :math:`k = \lfloor f_s / (2 f_c)
   \rfloor`, after dropping :math:`6 / f_c` seconds at each end (the filter's start-up and the
   one-sided differences at the ends):
   the filtered noise has a bandwidth of :math:`f_c`, so the kept samples are about
   independent, which the standard deviations assume.
6. **Base parameters.** The regressor's columns that are linear combinations of others
   are removed by a rank-revealing QR factorisation (``scipy.linalg.qr`` with column
   pivoting) of the regressor at random states, columns taken in the order of
   :data:`PREFERENCE` (so that the kept ones are the classical base parameters); each
   removed column's combination is reported in words (``m1 (link 1's mass) does not
   appear in the dynamics``, ``joint 1's armature lumps with J1``).
7. **Weighted least squares.** Ordinary least squares, then each joint's rows weighted
   by the inverse of that joint's residual standard deviation, and solved again. Rows of
   joint i with :math:`|\dot q_i|` below ``qd_threshold`` (default 0.05 rad/s) are left
   out when Coulomb friction is fitted, and so are its rows within ``1 / f_c`` of them
   (the filter spreads them over that time): there a real joint sticks (or follows a
   smoothed model, :math:`f_c \tanh(\dot q / w)` in planarm's plant, a soft constraint
   in MuJoCo) instead of ``sign``.
   Standard deviations are the square roots of the diagonal of :math:`\hat\sigma^2 (W^T
   W)^{-1}` with :math:`W` the weighted base regressor and :math:`\hat\sigma^2` the
   weighted residual variance.
8. **Physical consistency.** The full parameter set that maps to the base parameters
   is chosen with the nominal arm's values for the unidentifiable ones (no armature on
   joint 1; its masses, each raised, from the last link to the first, if the split of
   the base parameters needs a heavier link to be physical: a mass that is not
   identifiable can take any value without changing the dynamics; ``adjusted`` says
   which), and checked: :math:`0 \le r_k \le a_k`, :math:`I_k \ge 0`, armature, viscous
   and Coulomb friction :math:`\ge 0`. With ``consistent=True`` these are enforced by a
   constrained least squares: the same weighted sum of squares over a parametrisation
   in which the physical set is a box, :math:`J_k = h_k^2 / m_k + I_k` with
   :math:`I_k \ge 0` and :math:`0 \le h_k \le a_k m_k` (the masses chosen above), armature
   and friction :math:`\ge 0`, solved by ``scipy.optimize.least_squares``
   (trust-region reflective, bounds, analytic Jacobian) from the unconstrained estimate.
   The parametrisation is exact (every physical parameter set is one point of the box),
   but no longer linear, which is why it is not ``lsq_linear``; the set itself is
   convex (:math:`J_k m_k \ge h_k^2`), so the optimum is unique.

Examples
--------
>>> import numpy as np, planarm
>>> arm = planarm.PlanarArm([1.0, 0.8], [2.0, 1.0])
>>> t = np.arange(0.0, 20.0, 0.002)
>>> q = np.column_stack([np.sin(0.7 * t) + 0.5 * np.sin(1.9 * t), 1.2 * np.sin(1.3 * t + 0.4)])
>>> qd = np.gradient(q, t, axis=0); qdd = np.gradient(qd, t, axis=0)
>>> tau = planarm.inverse_dynamics(arm, q, qd, qdd)
>>> ident = planarm.identify(arm, t, q, tau=tau, friction="none", armature=False, zoh=False)
>>> ident.names
('h1 + 1 m2', 'J1 + 1 m2', 'h2', 'J2')
>>> bool(np.allclose(ident.values, [1.0 + 1.0, 0.6667 + 1.0, 0.4, 0.2133], rtol=1e-3))
True
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
import os
import re
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from .errors import ConfigError
from .model import PlanarArm

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["identify", "Identification", "Validation", "base_parameters", "BaseParameters",
           "full_regressor", "read_log", "MIN_SAMPLES", "PREFERENCE"]

#: the fewest samples :func:`identify` accepts
MIN_SAMPLES = 200
#: order of the Butterworth low-pass (applied forwards and backwards: twice this order)
FILTER_ORDER = 4
#: the automatic cut-off is this many times the 99.99 % power bandwidth of q
AUTO_FACTOR = 10.0
#: the smallest singular value of the column-normalised regressor accepted, relative
MIN_SV = 1e-6
#: seconds times the cut-off dropped at each end of a log (the filter's start-up)
EDGE = 6.0
#: relative jitter of the sample period accepted
JITTER = 0.01
#: the columns of the full regressor, in the order they are preferred as base parameters
#: (the classical choice: J and h of each link, then the joints' terms, the masses last)
PREFERENCE = ("J", "h", "Ia", "b", "fc", "m")

Friction = Literal["viscous+coulomb", "viscous", "coulomb", "none"]

_Arr = NDArray[np.float64]


# -- the full regressor and its base parameters -------------------------------------------------
def _columns(n: int, friction: Friction, armature: bool) -> list[tuple[str, int]]:
    """The full parameter vector's entries as (kind, joint or link index), in column order."""
    cols = [(kind, k) for k in range(n) for kind in ("m", "h", "J")]
    if armature:
        cols += [("Ia", k) for k in range(n)]
    if friction in ("viscous+coulomb", "viscous"):
        cols += [("b", k) for k in range(n)]
    if friction in ("viscous+coulomb", "coulomb"):
        cols += [("fc", k) for k in range(n)]
    return cols


_SYMBOL = {"m": "m", "h": "h", "J": "J", "Ia": "Ia", "b": "b", "fc": "fc"}
_WORDS = {"m": "link {k}'s mass", "h": "link {k}'s first moment m r",
          "J": "link {k}'s inertia about joint {k}", "Ia": "joint {k}'s armature",
          "b": "joint {k}'s viscous friction", "fc": "joint {k}'s Coulomb friction"}


def _symbol(col: tuple[str, int]) -> str:
    kind, k = col
    return f"{_SYMBOL[kind]}{k + 1}"


def full_regressor(arm: PlanarArm, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *,
                   friction: Friction = "viscous+coulomb", armature: bool = True) -> _Arr:
    r"""The regressor of the inertial parameters, armature and friction, stacked.

    ``tau = Phi p`` with ``p = (m_1, h_1, J_1, ..., m_n, h_n, J_n, Ia_1..Ia_n, b_1..b_n,
    fc_1..fc_n)`` (armature and friction columns only as ``armature`` and ``friction``
    ask): the columns of :func:`planarm.regressor.regressor`, then ``diag(qdd)``,
    ``diag(qd)`` and ``diag(sign(qd))``.

    Parameters
    ----------
    arm : PlanarArm
        Its lengths and gravity are used.
    q, qd, qdd : array_like, shape (B, n)
        Joint angles [rad], velocities [rad/s], accelerations [rad/s^2].
    friction : {"viscous+coulomb", "viscous", "coulomb", "none"}
    armature : bool

    Returns
    -------
    ndarray, shape (B, n, p)

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> Phi = full_regressor(arm, np.zeros((1, 3)), np.ones((1, 3)), np.zeros((1, 3)))
    >>> Phi.shape
    (1, 3, 18)
    """
    from .regressor import regressor

    v.check_arm(arm)
    v.choice("friction", friction, ("viscous+coulomb", "viscous", "coulomb", "none"))
    Q, _ = v.states(arm, "q", q)
    QD = v.matching(arm, (Q, False), "qd", qd)
    QDD = v.matching(arm, (Q, False), "qdd", qdd)
    n = arm.n
    cols = _columns(n, friction, armature)
    out = np.zeros((Q.shape[0], n, len(cols)))
    out[:, :, :3 * n] = regressor(arm, Q, QD, QD, QDD)
    for c, (kind, k) in enumerate(cols[3 * n:], start=3 * n):
        out[:, k, c] = {"Ia": QDD, "b": QD, "fc": np.sign(QD)}[kind][:, k]
    return out


@dataclass(frozen=True)
class BaseParameters:
    """The base (identifiable) parameters of an arm's full regressor.

    Attributes
    ----------
    columns : tuple of (str, int)
        The full parameter vector's entries (kind, index), kinds ``m, h, J, Ia, b, fc``.
    base : tuple of int
        Indices (into ``columns``) of the kept columns, in the order of the base vector.
    dependent : tuple of int
        Indices of the removed columns.
    K : ndarray, shape (len(base), len(dependent))
        ``Phi[:, dependent] = Phi[:, base] @ K``: the base parameters are ``beta =
        p[base] + K @ p[dependent]``.
    names : tuple of str
        Each base parameter as its combination, e.g. ``J1 + 1 m2 + 1 m3 + 1 Ia1``.
    notes : tuple of str
        The removed combinations in words.
    rank : int

    Examples
    --------
    >>> import planarm
    >>> bp = base_parameters(planarm.PlanarArm([1.0, 0.5], [1.0, 1.0]), friction="none",
    ...                      armature=False)
    >>> bp.names, bp.rank
    (('h1 + 1 m2', 'J1 + 1 m2', 'h2', 'J2'), 4)
    >>> bp.beta([2.0, 1.0, 0.6, 1.0, 0.25, 0.1]).tolist()   # m1, h1, J1, m2, h2, J2
    [2.0, 1.6, 0.25, 0.1]
    """

    columns: tuple[tuple[str, int], ...]
    base: tuple[int, ...]
    dependent: tuple[int, ...]
    K: _Arr
    names: tuple[str, ...]
    notes: tuple[str, ...]
    rank: int

    def beta(self, p: ArrayLike) -> _Arr:
        """The base parameters of the full parameter vector ``p`` (len(columns),)."""
        p = np.asarray(p, dtype=np.float64)
        return cast("_Arr", p[list(self.base)] + self.K @ p[list(self.dependent)])


def _describe(cols: list[tuple[str, int]], base: list[int], dependent: list[int],
              K: _Arr) -> tuple[tuple[str, ...], tuple[str, ...]]:
    names = []
    for i, b in enumerate(base):
        terms = [_symbol(cols[b])]
        for j, d in enumerate(dependent):
            c = K[i, j]
            if abs(c) > 1e-9:
                terms.append(f"{'-' if c < 0 else '+'} {abs(c):.6g} {_symbol(cols[d])}"
                             if cols[d][0] != "Ia" or abs(abs(c) - 1) > 1e-9
                             else f"{'-' if c < 0 else '+'} {_symbol(cols[d])}")
        names.append(" ".join(terms))
    notes = []
    for j, d in enumerate(dependent):
        kind, k = cols[d]
        what = f"{_symbol(cols[d])} ({_WORDS[kind].format(k=k + 1)})"
        into = [names[i].split(" ")[0] for i in range(len(base)) if abs(K[i, j]) > 1e-9]
        if not into:
            notes.append(f"{what} does not appear in the dynamics: not identifiable")
        elif kind == "Ia":
            notes.append(f"{what} lumps with {' and '.join(into)}: only their sum is "
                         f"identifiable (its column equals {into[0]}'s)")
        else:
            notes.append(f"{what} appears only in combinations with "
                         f"{', '.join(into)}: not identifiable on its own")
    return tuple(names), tuple(notes)


@functools.lru_cache(maxsize=32)
def _base(lengths: tuple[float, ...], gravity: float, friction: Friction,
          armature: bool) -> BaseParameters:
    import scipy.linalg as sl

    arm = PlanarArm(np.array(lengths, dtype=np.float64), np.ones(len(lengths)), gravity=gravity)
    n = arm.n
    cols = _columns(n, friction, armature)
    rng = np.random.default_rng(12345)
    B = max(40, 4 * len(cols))
    q = rng.uniform(-np.pi, np.pi, (B, n))
    qd = rng.uniform(-2.0, 2.0, (B, n))
    qdd = rng.uniform(-5.0, 5.0, (B, n))
    Phi = full_regressor(arm, q, qd, qdd, friction=friction, armature=armature)
    Phi = Phi.reshape(-1, len(cols))
    # the rank: QR with column pivoting (rank-revealing)
    _, R, _ = sl.qr(Phi, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    tol = d[0] * max(Phi.shape) * 1e-11
    rank = int(np.sum(d > tol))
    # which columns: the preferred order, each kept when it adds to the rank
    order = sorted(range(len(cols)), key=lambda c: (PREFERENCE.index(cols[c][0]), cols[c][1]))
    base: list[int] = []
    for c in order:
        trial = Phi[:, base + [c]]
        _, Rt = np.linalg.qr(trial)
        if abs(Rt[-1, -1]) > tol:
            base.append(c)
    if len(base) != rank:  # pragma: no cover - the two rank tests disagree
        raise AssertionError(f"base parameters: {len(base)} columns kept, rank {rank}")
    base.sort()
    dependent = [c for c in range(len(cols)) if c not in base]
    K = cast("_Arr", np.linalg.lstsq(Phi[:, base], Phi[:, dependent], rcond=None)[0])
    K[np.abs(K) < 1e-10] = 0.0
    K.setflags(write=False)
    names, notes = _describe(cols, base, dependent, K)
    return BaseParameters(tuple(cols), tuple(base), tuple(dependent), K, names, notes, rank)


def base_parameters(arm: PlanarArm, *, friction: Friction = "viscous+coulomb",
                    armature: bool = True) -> BaseParameters:
    """The base parameters of ``arm``'s full regressor (:func:`full_regressor`).

    Found numerically (it holds for any number of links): the regressor at random
    states, its rank by QR with column pivoting, the kept columns chosen in the order
    of :data:`PREFERENCE`, the removed ones written as combinations of the kept ones by
    least squares (exact: their residual is round-off).

    Parameters
    ----------
    arm : PlanarArm
        Only its lengths and gravity matter.
    friction : {"viscous+coulomb", "viscous", "coulomb", "none"}
    armature : bool

    Returns
    -------
    BaseParameters

    Examples
    --------
    >>> import planarm
    >>> bp = base_parameters(planarm.PlanarArm([1.0, 0.5], [1.0, 1.0]), friction="none")
    >>> bp.names
    ('h1 + 1 m2', 'J1 + 1 m2 + Ia1', 'h2', 'J2', 'Ia2')
    >>> print(bp.notes[0])
    m1 (link 1's mass) does not appear in the dynamics: not identifiable
    """
    v.check_arm(arm)
    v.choice("friction", friction, ("viscous+coulomb", "viscous", "coulomb", "none"))
    return _base(tuple(float(a) for a in arm.lengths), float(arm.gravity), friction,
                 bool(armature))


# -- data checks ---------------------------------------------------------------------------------
def _samples(name: str, value: ArrayLike, N: int | None, n: int,
             t: _Arr | None = None) -> _Arr:
    a = v.numbers(name, value, f"numbers of shape (N, {n}) (one column per joint)",
                  strict=False)
    if a.ndim == 1 and n == 1:
        a = a.reshape(-1, 1)
    if a.ndim != 2 or a.shape[1] != n:
        raise ConfigError(f"{name}: expected shape (N, {n}) for this {n}-link arm (one column "
                          f"per joint), got {a.shape}")
    if N is not None and a.shape[0] != N:
        raise ConfigError(f"{name}: expected {N} rows (one per sample of t), got {a.shape[0]}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        i, j = bad[0]
        at = f" (t = {t[i]:.6g} s)" if t is not None else ""
        rows = np.unique(bad[:, 0]).size
        raise ConfigError(f"{name}: expected finite values, got {a[i, j]} in row {i}{at}, "
                          f"joint {j + 1} ({rows} such row{'s' if rows > 1 else ''}); drop "
                          f"or interpolate them before identifying")
    return np.ascontiguousarray(a, dtype=np.float64)


def _times(t: ArrayLike) -> tuple[_Arr, float]:
    a = v.numbers("t", t, "sample times [s], shape (N,)", strict=False)
    if a.ndim != 1:
        raise ConfigError(f"t: expected sample times [s] of shape (N,), got shape {a.shape}")
    if a.shape[0] < MIN_SAMPLES:
        raise ConfigError(f"t: expected at least {MIN_SAMPLES} samples for an "
                          f"identification, got {a.shape[0]}: record a longer log")
    bad = np.nonzero(~np.isfinite(a))[0]
    if bad.size:
        raise ConfigError(f"t: expected finite times, got {a[bad[0]]} in row {bad[0]}")
    d = np.diff(a)
    bad = np.nonzero(d <= 0)[0]
    if bad.size:
        i = int(bad[0])
        what = "a duplicate time" if d[i] == 0 else "time going backwards"
        raise ConfigError(f"t: expected strictly increasing times, got {what}: t[{i}] = "
                          f"{a[i]:.9g} s, t[{i + 1}] = {a[i + 1]:.9g} s (sort the log and drop "
                          f"duplicate rows)")
    dt = float(np.median(d))
    off = np.abs(d - dt) > JITTER * dt
    if off.any():
        i = int(np.argmax(off))
        raise ConfigError(f"t: expected uniform sampling (steps within {JITTER:.0%} of the "
                          f"median {dt:.6g} s), got a step of {d[i]:.6g} s between rows {i} "
                          f"and {i + 1} (t = {a[i]:.6g} s); resample the log to a fixed "
                          f"period")
    return np.ascontiguousarray(a), dt


# -- filtering -------------------------------------------------------------------------------------
def _auto_cutoff(q: _Arr, fs: float) -> tuple[float, str]:
    N = q.shape[0]
    x = (q - q.mean(axis=0)) * np.hanning(N)[:, None]
    P = np.abs(np.fft.rfft(x, axis=0)) ** 2
    f = np.fft.rfftfreq(N, 1.0 / fs)
    P[0] = 0.0
    tot = P.sum(axis=0)
    if not np.all(tot > 0):
        j = int(np.argmin(tot > 0))
        raise ConfigError(f"q: joint {j + 1} does not move (constant angle): the data do not "
                          f"excite the dynamics; use an excitation trajectory "
                          f"(planarm.excitation)")
    f99 = 0.0
    for j in range(q.shape[1]):
        c = np.cumsum(P[:, j]) / tot[j]
        f99 = max(f99, float(f[np.searchsorted(c, 0.9999)]))
    cap = 0.2 * fs / 2
    fc = min(AUTO_FACTOR * max(f99, f[1]), cap)
    how = (f"{AUTO_FACTOR:g} x {f99:.3g} Hz, the frequency below which 99.99 % of the power "
           f"of q lies"
           + (f" (capped at 0.2 x Nyquist = {cap:.3g} Hz)" if fc == cap else ""))
    return fc, how


def _filter(x: _Arr, fc: float, fs: float) -> _Arr:
    from scipy.signal import butter, filtfilt

    b, a = butter(FILTER_ORDER, fc / (fs / 2))
    return cast("_Arr", filtfilt(b, a, x, axis=0))


def _regression(arm: PlanarArm, bp: BaseParameters, t: _Arr, q: _Arr, qd: _Arr | None,
                tau: _Arr, fc: float, fs: float, friction: Friction, armature: bool,
                decimate: bool = True, qd_threshold: float = 0.0
                ) -> tuple[_Arr, NDArray[np.bool_], _Arr, _Arr, int]:
    """The filtered regression: times, a mask of the rows (sample, joint) to use, base
    regressor ``(B, n, p)`` and torques, decimated, and the decimation factor.

    ``q`` (or ``qd``) is filtered and differentiated; the regressor is evaluated on it at
    the full rate and each of its columns filtered with the same filter as ``tau``
    ("parallel filtering"): a linear filter applied to both sides of ``tau = Phi p``
    keeps it exact, the ``sign(qd)`` column included."""
    qf = _filter(q, fc, fs)
    qdf = np.gradient(qf, t, axis=0) if qd is None else _filter(qd, fc, fs)
    qddf = np.gradient(qdf, t, axis=0)
    Phi = full_regressor(arm, qf, qdf, qddf, friction=friction,
                         armature=armature)[:, :, list(bp.base)]
    B, n, p = Phi.shape
    Phi = _filter(Phi.reshape(B, n * p), fc, fs).reshape(B, n, p)
    tauf = _filter(tau, fc, fs)
    # rows of joint j within 1 / fc of a sample where |qd_j| < qd_threshold: the filter
    # spreads the joint's sticking (not sign(qd)) over its impulse response
    slow = (np.abs(qdf) < qd_threshold).astype(np.float64)
    w = int(np.ceil(fs / fc))
    near = np.stack([np.convolve(slow[:, j], np.ones(2 * w + 1), mode="same") > 0
                     for j in range(n)], axis=1)
    skip = int(np.ceil(EDGE / fc * fs))
    k = max(1, int(fs / (2.0 * fc))) if decimate else 1
    sl = slice(skip, t.shape[0] - skip, k)
    return t[sl], ~near[sl], Phi[sl], tauf[sl], k


# -- the result ------------------------------------------------------------------------------------
@dataclass(frozen=True, repr=False)
class Validation:
    """Measured against predicted torque on a stretch of data (:meth:`Identification.validate`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times [s] (the filter's start-up dropped at both ends).
    measured, predicted : ndarray, shape (N, n)
        Filtered measured torque and the identified model's torque [N m].
    used : ndarray of bool, shape (N, n)
        The samples the RMS is taken over: those :func:`identify` would use (joints
        moving faster than its ``qd_threshold``, when Coulomb friction is fitted).
    rms : ndarray, shape (n,)
        RMS of ``measured - predicted`` per joint over the ``used`` samples [N m].
    relative : ndarray, shape (n,)
        ``rms`` over the RMS of the measured torque.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm([1.0], [2.0])
    >>> t = np.arange(0.0, 10.0, 0.001)
    >>> q = np.sin(2.0 * t + 0.3 * np.sin(0.7 * t))[:, None]
    >>> qd = np.gradient(q, t, axis=0)
    >>> tau = planarm.inverse_dynamics(arm, q, qd, np.gradient(qd, t, axis=0))
    >>> res = planarm.identify(arm, t[:7000], q[:7000], tau=tau[:7000], friction="none",
    ...                        armature=False, zoh=False)
    >>> val = res.validate(t[7000:], q[7000:], tau[7000:])
    >>> bool(val.relative[0] < 1e-3)
    True
    """

    t: _Arr
    measured: _Arr
    predicted: _Arr
    used: NDArray[np.bool_]
    rms: _Arr
    relative: _Arr

    def __repr__(self) -> str:
        return (f"Validation({self.t.shape[0]} samples, rms "
                f"[{', '.join(f'{x:.3g}' for x in self.rms)}] N m, relative "
                f"[{', '.join(f'{x:.2%}' for x in self.relative)}])")

    def plot(self) -> Figure:
        """Measured and predicted torque per joint, and their difference: a Figure."""
        from matplotlib.figure import Figure

        n = self.measured.shape[1]
        fig = Figure(figsize=(8, 2.2 * n), layout="constrained")
        axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
        for j, ax in enumerate(axes):
            ax.plot(self.t, self.measured[:, j], lw=1.2, label="measured (filtered)")
            ax.plot(self.t, self.predicted[:, j], lw=1.0, ls="--", label="identified model")
            ax.plot(self.t, self.measured[:, j] - self.predicted[:, j], lw=0.8,
                    label="difference")
            ax.set_ylabel(f"tau{j + 1} [N m]")
            ax.set_title(f"joint {j + 1}: rms error {self.rms[j]:.3g} N m "
                         f"({self.relative[j]:.2%})", fontsize=9)
        axes[0].legend(fontsize=8, loc="upper right")
        axes[-1].set_xlabel("t [s]")
        return fig

    def to_dict(self) -> dict[str, Any]:
        return {"samples": int(self.t.shape[0]), "rms": self.rms.tolist(),
                "relative": self.relative.tolist()}


@dataclass(frozen=True, repr=False)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    names : tuple of str
        The base parameters, each as its combination of the full parameters (``J1 + 1
        m2 + 1 m3 + Ia1``: link 1's inertia about joint 1 plus ``a1^2`` times the masses
        beyond it plus joint 1's armature); ``m, h, J`` in kg, kg m, kg m^2, ``Ia`` in kg
        m^2, ``b`` in N m s/rad, ``fc`` in N m.
    values, std : ndarray, shape (p,)
        Estimates and their standard deviations.
    covariance : ndarray, shape (p, p)
        :math:`\\hat\\sigma^2 (W^T W)^{-1}` of the weighted base regressor ``W``.
    unidentifiable : tuple of str
        The removed combinations, in words.
    viscous, coulomb : ndarray, shape (n,)
        Friction per joint [N m s/rad], [N m]; NaN where not fitted.
    armature : ndarray, shape (n,)
        Armature per joint [kg m^2]; NaN where not identifiable (joint 1's lumps with
        link 1's inertia J1: the identified arm's link 1 carries it) or not fitted.
    residual_rms : ndarray, shape (n,)
        RMS of the filtered torque minus the fit, per joint [N m].
    cond : float
        Condition number of the weighted base regressor.
    cutoff : float
        The low-pass cut-off used [Hz]; ``cutoff_rule`` says how it was chosen.
    samples : int
        Rows used (after decimation by ``decimation`` and leaving out slow samples).
    violations : tuple of str
        Physical-consistency checks that failed (empty when the estimate is physical).
    adjusted : tuple of str
        The masses set above their nominal values so that the identified arm is
        physical (a mass that is not identifiable can take any value without changing
        the dynamics; see :func:`identify`).
    consistent : bool
        Whether consistency was enforced (``consistent=True``).
    friction, qd_threshold, zoh
        The options of :func:`identify` that produced it.
    nominal : PlanarArm
        The nominal arm given to :func:`identify`.
    arm : PlanarArm or None
        The identified arm: the nominal arm's masses (not identifiable), the first
        moments and inertias that give the identified base parameters; None when they
        are not physical (see ``violations``).

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm([1.0], [2.0])
    >>> t = np.arange(0.0, 10.0, 0.001)
    >>> q = np.sin(2.0 * t)[:, None]
    >>> tau = planarm.inverse_dynamics(arm, q, 2.0 * np.cos(2.0 * t)[:, None], -4.0 * q)
    >>> res = planarm.identify(arm, t, q, tau=tau, friction="none", armature=False, zoh=False)
    >>> res.names, res.violations, res.unidentifiable[0][:2]
    (('h1', 'J1'), (), 'm1')
    >>> bool(np.allclose(res.arm.com, arm.com, rtol=1e-4))
    True
    """

    names: tuple[str, ...]
    values: _Arr
    std: _Arr
    covariance: _Arr
    unidentifiable: tuple[str, ...]
    viscous: _Arr
    coulomb: _Arr
    armature: _Arr
    residual_rms: _Arr
    cond: float
    cutoff: float
    cutoff_rule: str
    samples: int
    decimation: int
    violations: tuple[str, ...]
    adjusted: tuple[str, ...]
    consistent: bool
    arm: PlanarArm | None
    friction: Friction
    qd_threshold: float
    zoh: bool
    nominal: PlanarArm
    _base: BaseParameters = field(repr=False, compare=False)
    _full: _Arr = field(repr=False, compare=False)

    def __repr__(self) -> str:
        ok = "physical" if not self.violations else f"{len(self.violations)} violation(s)"
        return (f"Identification({len(self.names)} base parameters, cond {self.cond:.3g}, "
                f"cutoff {self.cutoff:.3g} Hz, residual rms "
                f"[{', '.join(f'{x:.3g}' for x in self.residual_rms)}] N m, {ok})")

    @property
    def parameters(self) -> _Arr:
        """The full parameter vector (nominal values for the unidentifiable entries)."""
        return self._full.copy()

    def torque(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> _Arr:
        """The identified model's joint torques ``(B, n)`` [N m] at states ``(B, n)``
        (inertia, armature and friction)."""
        arm = self.nominal
        Phi = full_regressor(arm, q, qd, qdd, friction=self.friction,
                             armature="Ia" in {c[0] for c in self._base.columns})
        return Phi[:, :, list(self._base.base)] @ self.values

    def validate(self, t: ArrayLike, q: ArrayLike, tau: ArrayLike, *,
                 qd: ArrayLike | None = None) -> Validation:
        """Predicted against measured torque on other data (held-out samples).

        The data are filtered and differentiated as in :func:`identify` (same cut-off
        and regressor filtering), not decimated; the RMS is taken over the samples
        :func:`identify` would use.

        Parameters
        ----------
        t : array_like, shape (N,)
        q, tau : array_like, shape (N, n)
        qd : array_like, shape (N, n), optional

        Returns
        -------
        Validation
        """
        arm = self.nominal
        t, dt = _times(t)
        N = t.shape[0]
        q = _samples("q", q, N, arm.n, t)
        tau = _samples("tau", tau, N, arm.n, t)
        if self.zoh:
            tau = _centred(tau)
        qd = None if qd is None else _samples("qd", qd, N, arm.n, t)
        armature = "Ia" in {c[0] for c in self._base.columns}
        coulomb = self.friction in ("viscous+coulomb", "coulomb")
        tt, used, W, tauf, _ = _regression(arm, self._base, t, q, qd, tau, self.cutoff,
                                           1.0 / dt, self.friction, armature, decimate=False,
                                           qd_threshold=self.qd_threshold if coulomb else 0.0)
        if tt.shape[0] < 2:
            raise ConfigError(f"t: {N} samples are too few to validate with a {self.cutoff:.3g}"
                              f" Hz filter (its start-up of {EDGE / self.cutoff:.3g} s is "
                              f"dropped at both ends)")
        pred = W @ self.values
        if not used.any(axis=0).all():
            j = int(np.argmin(used.any(axis=0)))
            raise ConfigError(f"q: joint {j + 1} never moves faster than qd_threshold = "
                              f"{self.qd_threshold:g} rad/s in these data: nothing to "
                              f"validate on")
        err = np.where(used, tauf - pred, 0.0)
        count = used.sum(axis=0)
        rms = np.sqrt((err ** 2).sum(axis=0) / count)
        scale = np.sqrt((np.where(used, tauf, 0.0) ** 2).sum(axis=0) / count)
        return Validation(tt, tauf, pred, used, rms, rms / np.where(scale > 0, scale, 1.0))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (``planarm identify --json`` prints it)."""
        arm = None
        if self.arm is not None:
            assert self.arm.com is not None and self.arm.inertia is not None   # (filled in)
            arm = {"lengths": self.arm.lengths.tolist(), "masses": self.arm.masses.tolist(),
                   "com": self.arm.com.tolist(), "inertia": self.arm.inertia.tolist(),
                   "gravity": self.arm.gravity}
        return {"base_parameters": [{"name": nm, "value": float(x), "std": float(s)}
                                    for nm, x, s in zip(self.names, self.values, self.std)],
                "unidentifiable": list(self.unidentifiable),
                "viscous": self.viscous.tolist(), "coulomb": self.coulomb.tolist(),
                "armature": self.armature.tolist(), "residual_rms": self.residual_rms.tolist(),
                "cond": self.cond, "cutoff": self.cutoff, "cutoff_rule": self.cutoff_rule,
                "samples": self.samples, "decimation": self.decimation,
                "qd_threshold": self.qd_threshold, "friction": self.friction,
                "violations": list(self.violations), "adjusted": list(self.adjusted),
                "consistent": self.consistent,
                "arm": arm}


# -- consistency -----------------------------------------------------------------------------------
def _full_from_base(bp: BaseParameters, beta: _Arr, nominal: _Arr) -> _Arr:
    """The full parameter vector with ``nominal`` values for the dependent entries."""
    p = nominal.copy()
    dep = list(bp.dependent)
    p[list(bp.base)] = beta - bp.K @ nominal[dep]
    return p


def _choose_masses(bp: BaseParameters, beta: _Arr, nominal: _Arr,
                   lengths: _Arr) -> tuple[_Arr, list[str]]:
    """The nominal masses, each raised where the split of the base parameters needs it.

    The masses do not change the dynamics (they are not identifiable), but the split
    ``h_k, J_k`` of the base parameters does depend on the masses beyond link k, and link
    k is physical only if ``m_k >= h_k / a_k`` (``r_k <= a_k``) and ``m_k >= h_k^2 / J_k``
    (``I_k >= 0``). From the last link to the first, each mass is the nominal one or
    that bound, whichever is larger. Returns the full parameter vector and a sentence
    per raised mass."""
    p = nominal.copy()
    notes: list[str] = []
    links = sorted({k for kind, k in bp.columns if kind == "m"}, reverse=True)
    for k in links:
        cm, ch, cj = 3 * k, 3 * k + 1, 3 * k + 2
        if cm in bp.base:
            continue
        q = _full_from_base(bp, beta, p)
        h, J = q[ch], q[cj]
        if not (h > 0 and J > 0):
            continue     # no mass makes it physical: reported by _violations
        need = max(h / lengths[k], h * h / J) * (1 + 1e-9)
        if need > p[cm]:
            notes.append(f"link {k + 1}'s mass set to {need:.6g} kg instead of the nominal "
                         f"{p[cm]:g} kg, so that the identified link is physical (the mass "
                         f"is not identifiable: the dynamics do not change)")
            p[cm] = need
    return _full_from_base(bp, beta, p), notes


def _violations(bp: BaseParameters, p: _Arr, lengths: _Arr) -> list[str]:
    out: list[str] = []
    for c, (kind, k) in enumerate(bp.columns):
        if kind == "h":
            m, h, J, a = p[c - 1], p[c], p[c + 1], lengths[k]
            r = h / m
            if not -1e-12 * a <= r <= a * (1 + 1e-12):
                out.append(f"link {k + 1}: centre of mass r = h/m = {r:.6g} m outside [0, "
                           f"{a:g}] m (the link's length), with the nominal mass {m:g} kg")
            I_ = J - h * h / m
            if I_ < -1e-12 * max(abs(J), 1e-300):
                out.append(f"link {k + 1}: inertia about the centre of mass I = J - h^2/m = "
                           f"{I_:.6g} kg m^2 < 0, with the nominal mass {m:g} kg")
        elif kind in ("Ia", "b", "fc") and p[c] < 0 and c in bp.base:
            word = _WORDS[kind].format(k=k + 1)
            out.append(f"{word} {_symbol((kind, k))} = {p[c]:.6g} < 0")
    return out


def _constrained(Wb: _Arr, yb: _Arr, bp: BaseParameters, nominal: _Arr, lengths: _Arr,
                 x0: _Arr) -> _Arr:
    """Least squares over the physical set, by a parametrisation in which it is a box:
    ``J_k = h_k^2 / m_k + I_k`` (nominal ``m_k``) with ``I_k >= 0``, ``0 <= h_k <= a_k
    m_k``, armature and friction ``>= 0``; solved by ``scipy.optimize.least_squares``
    (trust-region reflective, analytic Jacobian) from the unconstrained estimate pushed
    into the box."""
    from scipy.optimize import least_squares

    base = list(bp.base)
    pos = {c: i for i, c in enumerate(base)}
    m = {k: nominal[c - 1] for c, (kind, k) in enumerate(bp.columns) if kind == "h"}
    offset = bp.K @ nominal[list(bp.dependent)]
    p0 = x0 - offset                                  # the base entries of the full vector
    h_of: dict[int, int] = {}                         # J's position -> h's position
    lo, hi = np.full(len(base), -np.inf), np.full(len(base), np.inf)
    z0 = p0.copy()
    for i, c in enumerate(base):
        kind, k = bp.columns[c]
        if kind == "h":
            lo[i], hi[i] = 0.0, lengths[k] * m[k]
        elif kind == "J":
            lo[i] = 0.0
            if (c - 1) in pos:
                h_of[i] = pos[c - 1]
        else:
            lo[i] = 0.0
    for i, ih in h_of.items():                        # z holds I_k where p holds J_k
        k = bp.columns[base[i]][1]
        z0[i] = p0[i] - p0[ih] ** 2 / m[k]
    span = np.where(np.isfinite(hi - lo), hi - lo, np.maximum(np.abs(z0), 1.0))
    z0 = np.clip(z0, lo + 1e-9 * span, np.where(np.isfinite(hi), hi - 1e-9 * span, np.inf))
    mk = {i: m[bp.columns[base[i]][1]] for i in h_of}

    def p_of(z: _Arr) -> _Arr:
        p = z.copy()
        for i, ih in h_of.items():
            p[i] = z[i] + z[ih] ** 2 / mk[i]
        return p

    def resid(z: _Arr) -> _Arr:
        return Wb @ (p_of(z) + offset) - yb

    def jac(z: _Arr) -> _Arr:
        D = np.eye(len(z))
        for i, ih in h_of.items():
            D[i, ih] = 2.0 * z[ih] / mk[i]
        return Wb @ D

    res = least_squares(resid, z0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac",
                        ftol=1e-15, xtol=1e-15, gtol=1e-15, max_nfev=2000)
    if res.status <= 0 or not np.all(np.isfinite(res.x)):
        raise ConfigError(f"consistent: the constrained least squares did not converge: "
                          f"{res.message}")
    return p_of(res.x) + offset


# -- identify --------------------------------------------------------------------------------------
def identify(arm: PlanarArm, t: ArrayLike, q: ArrayLike, qd: ArrayLike | None = None, *,
             tau: ArrayLike, friction: Friction = "viscous+coulomb",
             armature: bool = True, cutoff: float | None = None, consistent: bool = False,
             qd_threshold: float = 0.05, weighted: bool = True,
             zoh: bool = True) -> Identification:
    r"""Identify an arm's base inertial parameters, armature and friction from a log.

    The method is the module's (:mod:`planarm.identification`): checks, zero-phase
    Butterworth filtering of ``q`` (``qd``) and ``tau`` with the same cut-off, central
    differences, decimation to about independent samples, the base parameters by QR,
    weighted least squares, physical-consistency checks (and, with ``consistent``,
    enforcement by constrained least squares).

    Parameters
    ----------
    arm : PlanarArm
        The nominal arm: its lengths and gravity define the regressor (they are taken
        as known); its masses are kept for the unidentifiable entries of the identified
        arm.
    t : array_like, shape (N,)
        Sample times [s], strictly increasing, uniform within 1 %, N >= :data:`MIN_SAMPLES`.
    q : array_like, shape (N, n)
        Measured joint angles [rad] (encoder readings).
    qd : array_like, shape (N, n), optional
        Measured joint velocities [rad/s]; default: differentiated from ``q``.
    tau : array_like, shape (N, n)
        Joint torques [N m] (measured or commanded motor torque at the joint).
    friction : {"viscous+coulomb", "viscous", "coulomb", "none"}
        Friction terms fitted per joint: ``b qd`` and/or ``fc sign(qd)``.
    armature : bool
        Fit each joint's armature (rotor inertia, ``Ia qdd`` on that joint); joint 1's
        lumps with link 1's inertia J1.
    cutoff : float, optional
        Low-pass cut-off [Hz], > 0 and below the Nyquist frequency; default chosen from
        the signal (``cutoff_rule`` of the result says how).
    consistent : bool
        Enforce physical consistency (constrained least squares, see the module);
        default only check it.
    qd_threshold : float
        [rad/s], >= 0: with Coulomb friction, joint i's rows where ``|qd_i|`` is below it
        are left out. Default 0.05.
    weighted : bool
        Weight each joint's rows by its inverse residual standard deviation (default);
        False: ordinary least squares.
    zoh : bool
        True (default): ``tau[i]`` is the command a digital controller held from
        ``t[i]`` to ``t[i+1]`` (a zero-order hold, what a controller logs), whose effect
        is centred half a period later, so the torque at ``t[i]`` is taken as ``(tau[i-1]
        + tau[i]) / 2``. False: ``tau[i]`` is the torque at ``t[i]`` (a torque sensor
        sampled with the encoders).

    Returns
    -------
    Identification

    Raises
    ------
    ConfigError
        Bad data (too few samples, NaN rows, unsorted, duplicate or non-uniform times,
        rows or columns that do not match, a joint that does not move), a data set that
        does not excite every base parameter (rank-deficient regressor), a bad option,
        or, with ``consistent``, a constrained fit that did not converge.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm([1.0], [2.0])
    >>> t = np.arange(0.0, 10.0, 0.001)
    >>> q = np.column_stack([np.sin(2.0 * t)])
    >>> qd, qdd = 2.0 * np.cos(2.0 * t)[:, None], -4.0 * q
    >>> tau = planarm.inverse_dynamics(arm, q, qd, qdd) + 0.3 * qd
    >>> ident = planarm.identify(arm, t, q, tau=tau, friction="viscous", armature=False,
    ...                          zoh=False)
    >>> round(float(ident.viscous[0]), 3)
    0.3
    """
    v.check_arm(arm)
    v.choice("friction", friction, ("viscous+coulomb", "viscous", "coulomb", "none"))
    for name, flag in (("armature", armature), ("consistent", consistent),
                       ("weighted", weighted), ("zoh", zoh)):
        v.flag(name, flag)
    qd_threshold = v.finite_scalar("qd_threshold", qd_threshold, minimum=0.0)
    n = arm.n
    t, dt = _times(t)
    N = t.shape[0]
    q = _samples("q", q, N, n, t)
    tau = _samples("tau", tau, N, n, t)
    qd = None if qd is None else _samples("qd", qd, N, n, t)
    if zoh:
        tau = _centred(tau)
    fs = 1.0 / dt
    if cutoff is None:
        fc, rule = _auto_cutoff(q, fs)
    else:
        fc = v.finite_scalar("cutoff", cutoff, positive=True)
        if fc >= fs / 2:
            raise ConfigError(f"cutoff: expected a frequency below the Nyquist frequency "
                              f"{fs / 2:g} Hz of the {dt:g} s sampling, got {fc:g} Hz")
        rule = "given"
        moving = np.ptp(q, axis=0) > 0
        if not moving.all():
            j = int(np.argmin(moving))
            raise ConfigError(f"q: joint {j + 1} does not move (constant angle): the data do "
                              f"not excite the dynamics; use an excitation trajectory "
                              f"(planarm.excitation)")
    duration = t[-1] - t[0]
    if duration < 4 * EDGE / fc:
        raise ConfigError(f"t: a log of {duration:.4g} s is too short for a {fc:.3g} Hz "
                          f"filter: expected at least {4 * EDGE / fc:.3g} s (its start-up, "
                          f"{EDGE:g} / cutoff, is dropped at both ends)")
    bp = base_parameters(arm, friction=friction, armature=armature)
    coulomb = friction in ("viscous+coulomb", "coulomb")
    tt, keep, W, tauf, k = _regression(arm, bp, t, q, qd, tau, fc, fs, friction, armature,
                                       qd_threshold=qd_threshold if coulomb else 0.0)
    joint = np.broadcast_to(np.arange(n), keep.shape)[keep]
    Wr, yr = W[keep], tauf[keep]
    # the least squares square the rows and the residuals: beyond 1e150 they pass float64
    for what, a in (("q, qd", Wr), ("tau", yr)):
        if not np.all(np.abs(a) < 1e150):   # NaN too
            top = float(np.abs(a).max())
            got = (f"reach {top:.3g}" if np.isfinite(top) else "are not all finite (values "
                   "beyond float64 once filtered or squared)")
            raise ConfigError(f"{what}: the regression's rows (the rates' squares, the torques) "
                              f"{got}; expected values below 1e150 in magnitude, as the angles, "
                              f"rates and torques of a physical run")
    p = Wr.shape[1]
    if Wr.shape[0] < 3 * p:
        raise ConfigError(f"q: only {Wr.shape[0]} usable rows (after filtering at {fc:.3g} Hz, "
                          f"decimating by {k} and leaving out |qd| < {qd_threshold:g} rad/s) "
                          f"for {p} parameters: expected at least {3 * p}; record a longer or "
                          f"faster excitation")
    sv = np.linalg.svd(Wr / np.maximum(np.linalg.norm(Wr, axis=0), 1e-300), compute_uv=False)
    if sv[-1] < MIN_SV * sv[0]:
        col = _weakest(Wr, bp)
        raise ConfigError(f"q: the data do not excite the dynamics: the regressor is "
                          f"rank-deficient (condition number {sv[0] / sv[-1]:.3g} with its "
                          f"columns normalised, above {1 / MIN_SV:.0e}); {col} cannot be told "
                          f"from the others. Use an excitation trajectory (planarm.excitation) "
                          f"that moves every joint back and forth")
    x = cast("_Arr", np.linalg.lstsq(Wr, yr, rcond=None)[0])
    w = np.ones(n)
    if weighted:
        r = yr - Wr @ x
        s = np.array([np.sqrt(np.mean(r[joint == j] ** 2)) if np.any(joint == j) else 1.0
                      for j in range(n)])
        if s.max() > 0.0:   # an exact fit (every residual zero) keeps equal weights
            w = 1.0 / np.maximum(s, 1e-12 * s.max())
            if not np.all(np.isfinite(w)):   # residuals near the smallest float64
                w = 1.0 / np.maximum(s / s.max(), 1e-12)
            w = w / w.max()
    Ww, yw = Wr * w[joint][:, None], yr * w[joint]
    x = cast("_Arr", np.linalg.lstsq(Ww, yw, rcond=None)[0])
    lengths = arm.lengths
    nominal = _nominal(arm, bp)
    full, adjusted = _choose_masses(bp, x, nominal, lengths)
    if consistent and _violations(bp, full, lengths):
        # over the physical set of the (raised) masses
        x = _constrained(Ww, yw, bp, full, lengths, x)
        full = _full_from_base(bp, x, full)
    resid = yw - Ww @ x
    dof = max(Ww.shape[0] - p, 1)
    s2 = float(resid @ resid) / dof
    cov = s2 * np.linalg.inv(Ww.T @ Ww)
    std = np.sqrt(np.diag(cov))
    cond = float(np.linalg.cond(Ww))
    r_raw = yr - Wr @ x
    rrms = np.array([np.sqrt(np.mean(r_raw[joint == j] ** 2)) if np.any(joint == j)
                     else np.nan for j in range(n)])
    viol = tuple(_violations(bp, full, lengths))
    ident_arm = None
    if not viol:
        from .regressor import arm_from_parameters

        try:
            ident_arm = arm_from_parameters(lengths, full[:3 * n], gravity=arm.gravity)
            ident_arm = ident_arm.replace(name=f"{arm.name} (identified)")
        except ConfigError as exc:   # pragma: no cover - the checks above are the same
            viol = (str(exc),)
    per_joint = {kind: np.full(n, np.nan) for kind in ("Ia", "b", "fc")}
    for i, c in enumerate(bp.base):
        kind, kk = bp.columns[c]
        if kind in per_joint:
            per_joint[kind][kk] = x[i]
    for arr in (x, std, cov, rrms, full, *per_joint.values()):
        arr.setflags(write=False)
    res = Identification(
        names=bp.names, values=x, std=std, covariance=cov, unidentifiable=bp.notes,
        viscous=per_joint["b"], coulomb=per_joint["fc"], armature=per_joint["Ia"],
        residual_rms=rrms, cond=cond, cutoff=fc, cutoff_rule=rule, samples=int(Wr.shape[0]),
        decimation=k, violations=viol, adjusted=tuple(adjusted),
        consistent=bool(consistent), arm=ident_arm,
        friction=friction, qd_threshold=qd_threshold, zoh=bool(zoh), nominal=arm, _base=bp,
        _full=full)
    return res


def _centred(tau: _Arr) -> _Arr:
    """Zero-order-hold commands as the torque at the sample times: the mean of the
    command before and after each sample (the first sample kept)."""
    out = tau.copy()
    out[1:] = 0.5 * (tau[1:] + tau[:-1])
    return out


def _nominal(arm: PlanarArm, bp: BaseParameters) -> _Arr:
    """The nominal arm's full parameter vector (armature and friction zero)."""
    from .regressor import parameters

    p = np.zeros(len(bp.columns))
    p[:3 * arm.n] = parameters(arm)
    return p


def _weakest(Wr: _Arr, bp: BaseParameters) -> str:
    """The base parameter least excited (the smallest column norm, relative)."""
    norms = np.linalg.norm(Wr, axis=0)
    i = int(np.argmin(norms / max(norms.max(), 1e-300)))
    if norms[i] > 1e-8 * norms.max():
        _, s, vt = np.linalg.svd(Wr / np.maximum(norms, 1e-300), full_matrices=False)
        i = int(np.argmax(np.abs(vt[-1])))
    return f"{bp.names[i]}"


# -- logs ------------------------------------------------------------------------------------------
def read_log(path: str | os.PathLike[str],
             arm: PlanarArm) -> tuple[_Arr, _Arr, _Arr | None, _Arr]:
    r"""Read a lab log: a CSV file with a header row and one row per sample.

    Columns, by name in the header (any order; other columns are ignored): ``t`` [s],
    ``q1..qn`` [rad], ``tau1..taun`` [N m], and optionally ``qd1..qdn`` [rad/s] (all or
    none). Lines starting with ``#`` are comments.

    Parameters
    ----------
    path : str or os.PathLike
    arm : PlanarArm
        Gives ``n``.

    Returns
    -------
    t : ndarray, shape (N,)
    q : ndarray, shape (N, n)
    qd : ndarray, shape (N, n) or None
    tau : ndarray, shape (N, n)

    Raises
    ------
    ConfigError
        Naming the file, and the line and column: a missing file, a header without the
        columns, a row of the wrong length, a cell that is not a finite number.

    Examples
    --------
    >>> import os, tempfile, planarm
    >>> path = os.path.join(tempfile.mkdtemp(), "log.csv")
    >>> _ = open(path, "w").write("t,q1,tau1\n0.0,0.1,1.5\n0.001,0.2,1.4\n")
    >>> t, q, qd, tau = read_log(path, planarm.PlanarArm([1.0], [1.0]))
    >>> t.tolist(), q.tolist(), qd, tau.tolist()
    ([0.0, 0.001], [[0.1], [0.2]], None, [[1.5], [1.4]])
    """

    from ._files import path_arg, read_text

    v.check_arm(arm)
    path = path_arg("read_log: path", path)
    text, _ = read_text(path, kind="CSV", what="log file")
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    n = arm.n
    if not lines:
        raise ConfigError(f"{path}: expected a header row (t, q1..q{n}, tau1..tau{n}), got an "
                          f"empty file")
    head_line, head = lines[0]
    names = [c.strip() for c in head.split(",")]
    seen = set()
    for col in names:
        if col in seen:
            raise ConfigError(f"{path}: line {head_line}: the column {col!r} appears twice in "
                              f"the header")
        seen.add(col)
    q_cols = [f"q{i + 1}" for i in range(n)]
    tau_cols = [f"tau{i + 1}" for i in range(n)]
    qd_cols = [f"qd{i + 1}" for i in range(n)]
    missing = [c for c in ["t", *q_cols, *tau_cols] if c not in seen]
    if missing:
        raise ConfigError(f"{path}: line {head_line}: expected the columns t, q1..q{n}, "
                          f"tau1..tau{n} (and optionally qd1..qd{n}) for this {n}-link arm, "
                          f"missing {', '.join(missing)} (header: {head.strip()[:200]})")
    joint_cols = [(c, re.fullmatch(r"(?:q|qd|tau)([1-9][0-9]*)", c)) for c in names]
    extra = [c for c, m in joint_cols if m is not None and int(m.group(1)) > n]
    if extra:   # a log of more joints than the arm has: its columns were dropped silently
        raise ConfigError(f"{path}: line {head_line}: the log has columns of more joints than "
                          f"this {n}-link arm ({', '.join(extra[:6])}); expected the arm the "
                          f"log was recorded on, with q1..q{n}, tau1..tau{n}")
    have_qd = [c for c in qd_cols if c in seen]
    if have_qd and len(have_qd) != n:
        raise ConfigError(f"{path}: line {head_line}: expected all of qd1..qd{n} or none, got "
                          f"{', '.join(have_qd)}")
    wanted = ["t", *q_cols, *tau_cols, *(qd_cols if have_qd else [])]
    index = [names.index(c) for c in wanted]
    rows = lines[1:]
    if not rows:
        raise ConfigError(f"{path}: expected data rows after the header, got none")
    data = np.empty((len(rows), len(wanted)))
    for r, (line, ln) in enumerate(rows):
        cells = ln.split(",")
        if len(cells) != len(names):
            raise ConfigError(f"{path}: line {line}: expected {len(names)} values (one per "
                              f"column of the header), got {len(cells)}")
        for c, i in enumerate(index):
            cell = cells[i].strip()
            try:
                x = float(cell)
            except ValueError:
                raise ConfigError(f"{path}: line {line}, column {wanted[c]}: expected a "
                                  f"number, got {cell[:40]!r}") from None
            if not np.isfinite(x):
                raise ConfigError(f"{path}: line {line}, column {wanted[c]}: expected a finite "
                                  f"number, got {cell[:40]!r}")
            data[r, c] = x
    t = data[:, 0]
    q = data[:, 1:1 + n]
    tau = data[:, 1 + n:1 + 2 * n]
    qd = data[:, 1 + 2 * n:] if have_qd else None
    return t.copy(), q.copy(), None if qd is None else qd.copy(), tau.copy()
