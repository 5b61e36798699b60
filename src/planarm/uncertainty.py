r"""How the true plant differs from the controller's model, and what disturbs it.

A :class:`Variation` describes one scenario of a robustness study:

* the plant's parameters: per-link scale factors of mass, centre-of-mass
  distance, inertia and length, and a payload point mass at the end effector;
* friction, smoothed so the dynamics stay differentiable:
  :math:`\tau_f = -b\,\dot q - f_c \tanh(\dot q / w)`;
* additive torque disturbances: a constant, a sinusoid
  :math:`d_a \sin(2\pi f t + \varphi_i)` with a random phase per joint, and
  band-limited noise of standard deviation :math:`\sigma_d`, synthesised as a
  sum of sinusoids with random frequencies in ``[0, bandwidth]`` Hz;
* measurement noise on ``q`` and ``qd`` seen by a digital controller
  (Gaussian, drawn once per control tick; ``method="rk4"`` only);
* actuators and sensors (see ``docs/actuators.md``): a gear of ratio ``N``
  (motor speed over joint speed) and a rotor of inertia ``J_m`` on each joint,
  whose reflected inertia ``N^2 J_m`` adds to the joint's diagonal of the mass
  matrix ("armature"); a motor torque constant ``K_t`` and current limit
  ``I_max`` (the command becomes the current ``tau / (N K_t)``, saturated at
  ``I_max``: a joint torque limit ``N K_t I_max``); motor-side viscous and
  Coulomb friction, felt at the joint as ``N^2 b_m`` and ``N f_m``;
* the digital controller's sensors and timing (``method="rk4"`` only): an
  encoder of ``counts`` per *motor* revolution (the measured joint angle on a
  grid of ``2 pi / (N counts)``, to the nearest count), a computation delay of
  ``d`` control ticks (the torque computed at tick ``k`` is applied from tick
  ``k + d`` on; zero before the first one arrives) and a first-order low-pass
  filter of cut-off ``f_c`` on the measured joint velocity,
  ``y_k = y_{k-1} + alpha (qd_k - y_{k-1})``, ``alpha = 1 - exp(-2 pi f_c dt)``,
  ``y_0 = qd_0``.

Every random draw comes from ``seed``, so a scenario is reproducible on its own,
whatever batch or worker runs it.

Examples
--------
>>> import planarm
>>> v = Variation(mass_scale=[1.0, 1.0, 1.2], payload=0.5)
>>> plant = v.plant(planarm.PlanarArm.seed())
>>> round(float(plant.masses[2]), 3)
1.7
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate
from .errors import ConfigError
from .model import PlanarArm

__all__ = ["Variation", "N_SINES"]

#: sinusoids per joint in the band-limited noise synthesis
N_SINES = 16

_PER_LINK = ("mass_scale", "com_scale", "inertia_scale", "length_scale", "viscous", "coulomb",
             "dist_constant", "dist_amplitude", "dist_noise", "noise_q", "noise_qd")

#: actuator fields: per joint, (lower bound, strict, unit); None fields mean "ideal"
_ACTUATOR = {
    "gear_ratio": (0.0, True, ""),
    "rotor_inertia": (0.0, False, "kg m^2"),
    "torque_constant": (0.0, True, "N m/A"),
    "current_limit": (0.0, True, "A"),
    "motor_viscous": (0.0, False, "N m s/rad"),
    "motor_coulomb": (0.0, False, "N m"),
    "encoder_counts": (1, False, "counts/rev"),
    "velocity_cutoff": (0.0, True, "Hz"),
}
#: the fields of the plant's actuators and the digital controller's sensors and timing
ACTUATOR_FIELDS = (*_ACTUATOR, "delay")
#: those a digital controller needs (``method="rk4"``)
DIGITAL_FIELDS = ("encoder_counts", "delay", "velocity_cutoff")
#: fields that take None (ideal) and, per joint, inf where a joint has none
_OPTIONAL = ("current_limit", "encoder_counts", "velocity_cutoff")
#: the fields of a gear whose reflections (:meth:`Variation._check_reflected`) are
#: products of several: each finite, their product may overflow
REFLECTED_FIELDS = frozenset({"gear_ratio", "rotor_inertia", "motor_viscous", "motor_coulomb",
                              "current_limit", "torque_constant"})
def reflected_products(fields: Mapping[str, NDArray[np.float64]]) -> list[
        tuple[str, str, NDArray[np.float64] | None]]:
    """The gear's reflections the simulation computes, ``(field, what, value)``:
    ``N^2``, ``N^2 J_m``, ``N^2 b_m``, ``N f_m`` and, with a ``current_limit``,
    ``N K_t I_max`` (a joint's infinite limit counts as 1), from ``fields``' arrays
    (absent: the defaults; any shapes that broadcast, e.g. one row per sample of a
    sweep); ``value`` None where the sizes do not broadcast (:meth:`Variation.pack`
    says so). Overflows give inf, silently."""
    one, zero = np.ones(1), np.zeros(1)
    N = fields.get("gear_ratio", one)
    products: list[tuple[str, str, tuple[NDArray[np.float64], ...]]] = [
        ("gear_ratio", "N^2 (reflected inertia and friction)", (N, N)),
        ("rotor_inertia", "the armature N^2 J_m", (N, N, fields.get("rotor_inertia", zero))),
        ("motor_viscous", "the reflected friction N^2 b_m",
         (N, N, fields.get("motor_viscous", zero))),
        ("motor_coulomb", "the reflected friction N f_m", (N, fields.get("motor_coulomb", zero)))]
    if "current_limit" in fields:
        limit = fields["current_limit"]   # inf (no limit on a joint) stays allowed
        products.append(("current_limit", "the joint torque limit N K_t I_max",
                         (N, fields.get("torque_constant", one),
                          np.where(np.isinf(limit), 1.0, limit))))
    out: list[tuple[str, str, NDArray[np.float64] | None]] = []
    with np.errstate(over="ignore", invalid="ignore"):
        for name, what, factors in products:
            try:
                out.append((name, what, functools.reduce(np.multiply, factors)))
            except ValueError:   # sizes that do not broadcast
                out.append((name, what, None))
    return out


#: the longest delay [control ticks]: the largest whole number a float64 holds exactly
#: (the compiled loop's options are float64); a run must also be at least this long
#: (:func:`planarm.simulate` refuses a delay longer than the run, before allocating)
MAX_DELAY = 2**53


def _per_link(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.shape[0] == 1:
        a = np.full(n, a[0])
    if a.shape[0] != n:
        raise ConfigError(f"variation: {name}: expected one value or {n} (one per link), "
                          f"got {a.shape[0]}")
    return a


@dataclass(frozen=True)
class Variation:
    """One scenario's plant, friction, disturbances and noise (all default to none).

    Parameters
    ----------
    mass_scale, com_scale, inertia_scale, length_scale : float or array_like (n,)
        Factors on the nominal arm's parameters (> 0). A link's inertia about
        its centre of mass follows its mass and length (``I ~ m L^2``), times
        ``inertia_scale``; its centre of mass keeps its relative place on the
        link, times ``com_scale`` (clipped to the link).
    payload : float
        Point mass at the end effector [kg], >= 0.
    viscous : float or (n,)
        Viscous friction ``b`` [N m s/rad], >= 0.
    coulomb : float or (n,)
        Coulomb friction ``f_c`` [N m], >= 0.
    coulomb_width : float
        Smoothing velocity ``w`` [rad/s], > 0.
    dist_constant, dist_amplitude : float or (n,)
        Constant and sinusoidal torque disturbance [N m].
    dist_frequency : float
        Sinusoid frequency [Hz], >= 0.
    dist_noise : float or (n,)
        Standard deviation of band-limited torque noise [N m], >= 0.
    dist_bandwidth : float
        Its bandwidth [Hz], > 0.
    noise_q, noise_qd : float or (n,)
        Measurement noise standard deviations [rad, rad/s], >= 0.
    gear_ratio : float or (n,)
        Gear ratio ``N`` [-], motor speed over joint speed, > 0 (default 1).
    rotor_inertia : float or (n,)
        Rotor inertia ``J_m`` [kg m^2] on the motor side, >= 0; the joint feels
        ``N^2 J_m`` added to its diagonal of ``M(q)`` (the plant only: the
        controller's model does not know it).
    torque_constant : float or (n,)
        Motor torque constant ``K_t`` [N m/A], > 0 (default 1; used only with
        ``current_limit``).
    current_limit : None, float or (n,)
        Motor current limit ``I_max`` [A], > 0 (inf: none on that joint); the
        command is saturated at the joint torque ``N K_t I_max`` (combined with
        ``torque_limit`` of :func:`planarm.simulate`, the smaller wins).
    motor_viscous, motor_coulomb : float or (n,)
        Motor-side viscous ``b_m`` [N m s/rad] and Coulomb ``f_m`` [N m] friction,
        >= 0; at the joint ``N^2 b_m qd + N f_m tanh(qd / w)`` (added to
        ``viscous`` and ``coulomb``, smoothed with the same ``coulomb_width``).
    encoder_counts : None, int or (n,) of int
        Encoder counts per motor revolution (after quadrature decoding), whole
        numbers >= 1 (inf: an exact angle on that joint): the controller measures
        ``q`` rounded to the nearest multiple of ``2 pi / (N counts)`` (after any
        ``noise_q``). ``method="rk4"`` only.
    delay : int
        Computation delay in control ticks, >= 0: the torque computed at tick
        ``k`` is applied at tick ``k + delay`` (zero torque before).
        ``method="rk4"`` only.
    velocity_cutoff : None, float or (n,)
        Cut-off [Hz] of a first-order low-pass filter on the measured ``qd``
        (after any ``noise_qd``), > 0 (inf: none on that joint), discretised
        exactly at the control period. ``method="rk4"`` only.
    seed : int
        Seed of every random draw (phases, noise), >= 0.

    Examples
    --------
    The plant it describes (``simulate(..., variation=v)`` runs it; the controller keeps
    the nominal model):

    >>> import planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> v = Variation(mass_scale=1.2, payload=1.0, viscous=0.5, seed=3)
    >>> plant = v.plant(arm)
    >>> plant.masses.round(12).tolist()       # 20 % heavier; the payload joins the last link
    [2.4, 1.8, 2.2]
    >>> Variation(delay=2, encoder_counts=4096).digital_options   # rk4 only
    ['encoder_counts', 'delay']
    """

    mass_scale: ArrayLike = 1.0
    com_scale: ArrayLike = 1.0
    inertia_scale: ArrayLike = 1.0
    length_scale: ArrayLike = 1.0
    payload: float = 0.0
    viscous: ArrayLike = 0.0
    coulomb: ArrayLike = 0.0
    coulomb_width: float = 0.01
    dist_constant: ArrayLike = 0.0
    dist_amplitude: ArrayLike = 0.0
    dist_frequency: float = 1.0
    dist_noise: ArrayLike = 0.0
    dist_bandwidth: float = 5.0
    noise_q: ArrayLike = 0.0
    noise_qd: ArrayLike = 0.0
    gear_ratio: ArrayLike = 1.0
    rotor_inertia: ArrayLike = 0.0
    torque_constant: ArrayLike = 1.0
    current_limit: ArrayLike | None = None
    motor_viscous: ArrayLike = 0.0
    motor_coulomb: ArrayLike = 0.0
    encoder_counts: ArrayLike | None = None
    delay: int = 0
    velocity_cutoff: ArrayLike | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name in _PER_LINK:
            a = _validate.numbers(f"variation: {name}", getattr(self, name),
                                  "a number or one number per link")
            if a.ndim > 1 or not np.all(np.isfinite(a)):
                raise ConfigError(f"variation: {name}: expected finite numbers, got "
                                  f"{getattr(self, name)!r}")
            if name.endswith("scale"):
                if np.any(a <= 0):
                    raise ConfigError(f"variation: {name}: expected factors > 0, got "
                                      f"{a.tolist()}")
            elif name not in ("dist_constant", "dist_amplitude") and np.any(a < 0):
                raise ConfigError(f"variation: {name}: expected values >= 0, got {a.tolist()}")
        for name, positive in (("payload", False), ("coulomb_width", True),
                               ("dist_frequency", False), ("dist_bandwidth", True)):
            v = _validate.finite_scalar(f"variation: {name}", getattr(self, name))
            if v < 0 or (positive and v == 0):
                raise ConfigError(f"variation: {name}: expected a finite value "
                                  f"{'> 0' if positive else '>= 0'}, got {v}")
        for name, (lo, strict, unit) in _ACTUATOR.items():
            value = getattr(self, name)
            if value is None and name in _OPTIONAL:
                continue
            a = _validate.numbers(f"variation: {name}", value, "a number or one number per "
                                  "joint" + (" (or None)" if name in _OPTIONAL else ""))
            if a.ndim > 1 or np.any(np.isnan(a)) or (
                    name not in _OPTIONAL and not np.all(np.isfinite(a))):
                raise ConfigError(f"variation: {name}: expected finite numbers, got {value!r}")
            if np.any(a < lo) or (strict and np.any(a == lo)):
                raise ConfigError(f"variation: {name}: expected values "
                                  f"{'>' if strict else '>='} {lo:g}"
                                  f"{' ' + unit if unit else ''}, got {a.tolist()}")
            if name == "encoder_counts" and not np.all(a == np.floor(a)):
                raise ConfigError(f"variation: encoder_counts: expected whole numbers of "
                                  f"counts per motor revolution, got {a.tolist()}")
        delay = _validate.integer("variation: delay", self.delay, minimum=0,
                                  what="a whole number of control ticks", whole_floats=True)
        if delay > MAX_DELAY:
            raise ConfigError(f"variation: delay: expected a whole number of control ticks "
                              f"from 0 to 2**53, got {_validate.shown(self.delay)}")
        _validate.integer("variation: seed", self.seed, minimum=0, whole_floats=True)
        self._check_reflected()

    def check_delay(self, ticks: int) -> None:
        """Refuse a delay longer than a run of ``ticks`` control periods (no computed
        torque would ever be applied): simulate's and a sweep's check, before they
        allocate for it."""
        if int(self.delay) > ticks:
            raise ConfigError(f"variation: delay: expected at most the run's {ticks} control "
                              f"periods, got {int(self.delay)} (no computed torque would "
                              f"ever be applied)")

    def _check_reflected(self) -> None:
        """The gear's reflections that the simulation computes (``N^2``, ``N^2 J_m``,
        ``N^2 b_m``, ``N f_m``, ``N K_t I_max``) finite: each factor can be finite and
        their product overflow float64. Sizes that do not broadcast are left to the
        per-link checks against the arm (:meth:`pack`)."""
        if (isinstance(self.gear_ratio, (int, float)) and self.gear_ratio == 1
                and self.current_limit is None):   # N = 1: each product is a checked field
            return

        def arr(x: ArrayLike) -> NDArray[np.float64]:
            return np.asarray(x, dtype=np.float64).reshape(-1)

        fields = {f: arr(getattr(self, f)) for f in REFLECTED_FIELDS
                  if getattr(self, f) is not None}
        for name, what, value in reflected_products(fields):
            if value is not None and not np.all(np.isfinite(value)):
                gear = ("" if name == "gear_ratio" else
                        f" with gear_ratio {_validate.shown(self.gear_ratio)}")
                if name == "current_limit":
                    gear += f" and torque_constant {_validate.shown(self.torque_constant)}"
                raise ConfigError(
                    f"variation: {name}: expected values for which {what} is finite, "
                    f"got {_validate.shown(getattr(self, name))}{gear} (it overflows "
                    f"float64)")

    # -- the plant ---------------------------------------------------------------
    def plant(self, arm: PlanarArm) -> PlanarArm:
        """The true arm: scaled parameters, plus the payload lumped into the last link
        (``arm`` itself when nothing is changed)."""
        n = arm.n
        scales = {f: _per_link(f, getattr(self, f), n)   # sizes checked even when all 1
                  for f in ("mass_scale", "com_scale", "inertia_scale", "length_scale")}
        if float(self.payload) == 0.0 and all(np.all(a == 1.0) for a in scales.values()):
            return arm
        with np.errstate(over="ignore", invalid="ignore"):   # refused below, by name
            L = arm.lengths * _per_link("length_scale", self.length_scale, n)
            m = arm.masses * _per_link("mass_scale", self.mass_scale, n)
            c = arm.com / arm.lengths * L * _per_link("com_scale", self.com_scale, n)
            inertia = arm.inertia * _per_link("inertia_scale", self.inertia_scale, n)
            inertia = inertia * (m / arm.masses) * (L / arm.lengths) ** 2
            c = np.minimum(c, L)
            mp = float(self.payload)
            if mp > 0:
                k = n - 1
                mk = m[k] + mp
                ck = (m[k] * c[k] + mp * L[k]) / mk
                inertia[k] = inertia[k] + m[k] * (c[k] - ck) ** 2 + mp * (L[k] - ck) ** 2
                m[k], c[k] = mk, ck
        try:
            return arm.replace(lengths=L, masses=m, com=c, inertia=inertia,  # keeps the limits
                               name=f"{arm.name} (varied)")
        except ConfigError as exc:   # "link 1: inertia must be finite": say which variation
            changed = [f for f in ("payload", *scales) if not np.all(
                np.asarray(getattr(self, f)) == (0.0 if f == "payload" else 1.0))]
            raise ConfigError(f"variation ({', '.join(changed)}): the varied arm is not one "
                              f"float64 can hold: {exc}") from None

    @property
    def needs_noise_draws(self) -> bool:
        return bool(np.any(np.asarray(self.noise_q) > 0) or np.any(np.asarray(self.noise_qd) > 0))

    @property
    def digital_options(self) -> list[str]:
        """The digital-controller options set (encoder, delay, velocity filter)."""
        return [f for f in DIGITAL_FIELDS if (self.delay != 0 if f == "delay"
                                              else getattr(self, f) is not None)]

    @property
    def actuator_options(self) -> list[str]:
        """The actuator and sensor options that differ from the ideal ones."""
        ideal = Variation()
        return [f for f in ACTUATOR_FIELDS
                if not _same(getattr(self, f), getattr(ideal, f))]

    def current_torque_limit(self, n: int) -> NDArray[np.float64]:
        """The joint torque limits ``N K_t I_max`` (n,) [N m] of the current limit
        (inf where none)."""
        if self.current_limit is None:
            return np.full(n, np.inf)
        return (_per_link("gear_ratio", self.gear_ratio, n)
                * _per_link("torque_constant", self.torque_constant, n)
                * _per_link("current_limit", self.current_limit, n))

    def pack_actuators(self, n: int, control_dt: float | None
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``act`` (ACT_ROWS, n) and ``aopt`` (AOPT_SIZE,) of
        :mod:`planarm._kernels.sim`: the armature ``N^2 J_m`` [kg m^2], the encoder's
        step at the joint ``2 pi / (N counts)`` [rad] (0: none), the velocity
        filter's ``alpha = 1 - exp(-2 pi f_c control_dt)`` (0: none); flags for
        armature, quantisation and filter, and the delay in ticks."""
        from ._kernels import sim as ks

        act = np.zeros((ks.ACT_ROWS, n))
        aopt = np.zeros(ks.AOPT_SIZE)
        N = _per_link("gear_ratio", self.gear_ratio, n)
        act[ks.ACT_ARMATURE] = N * N * _per_link("rotor_inertia", self.rotor_inertia, n)
        if self.encoder_counts is not None:
            act[ks.ACT_QSTEP] = 2.0 * np.pi / (N * _per_link("encoder_counts",
                                                             self.encoder_counts, n))
        if self.velocity_cutoff is not None and control_dt is not None:
            fc = _per_link("velocity_cutoff", self.velocity_cutoff, n)
            act[ks.ACT_ALPHA] = np.where(np.isinf(fc), 0.0,
                                         -np.expm1(-2.0 * np.pi * fc * control_dt))
        aopt[ks.AOPT_ARMATURE] = float(np.any(act[ks.ACT_ARMATURE] != 0.0))
        aopt[ks.AOPT_QUANTISED] = float(np.any(act[ks.ACT_QSTEP] != 0.0))
        aopt[ks.AOPT_FILTERED] = float(np.any(act[ks.ACT_ALPHA] != 0.0))
        aopt[ks.AOPT_DELAY] = float(int(self.delay))
        return act, aopt

    def pack(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``U`` (8, n): viscous, coulomb (each with the motor-side friction
        reflected through the gear), width, constant, amplitude, phase, noise_q,
        noise_qd; ``uopt`` (12,): active flag, frequency [Hz], noise flag, seed, then
        the environment (zeros: none);
        ``dsin`` (N_SINES, 3, n): band-limited noise amplitude, frequency [Hz], phase."""
        rng = np.random.default_rng(np.random.SeedSequence(int(self.seed)))
        U = np.zeros((8, n))
        U[0] = _per_link("viscous", self.viscous, n)
        U[1] = _per_link("coulomb", self.coulomb, n)
        # motor-side friction reflected through the gear: N^2 b_m and N f_m at the joint
        N = _per_link("gear_ratio", self.gear_ratio, n)
        bm = _per_link("motor_viscous", self.motor_viscous, n)
        fm = _per_link("motor_coulomb", self.motor_coulomb, n)
        if np.any(bm != 0.0):
            U[0] = U[0] + N * N * bm
        if np.any(fm != 0.0):
            U[1] = U[1] + N * fm
        U[2] = float(self.coulomb_width)
        U[3] = _per_link("dist_constant", self.dist_constant, n)
        U[4] = _per_link("dist_amplitude", self.dist_amplitude, n)
        U[5] = rng.uniform(0.0, 2.0 * np.pi, n)
        U[6] = _per_link("noise_q", self.noise_q, n)
        U[7] = _per_link("noise_qd", self.noise_qd, n)
        sigma = _per_link("dist_noise", self.dist_noise, n)
        dsin = np.zeros((N_SINES, 3, n))
        dsin[:, 0] = sigma * np.sqrt(2.0 / N_SINES)
        dsin[:, 1] = rng.uniform(0.0, float(self.dist_bandwidth), (N_SINES, n))
        dsin[:, 2] = rng.uniform(0.0, 2.0 * np.pi, (N_SINES, n))
        active = bool(np.any(U[:2] != 0) or np.any(U[3:5] != 0) or np.any(sigma != 0))
        uopt = np.zeros(12)   # [4:12]: the environment, filled by simulate()
        uopt[:4] = (1.0 if active else 0.0, float(self.dist_frequency),
                    1.0 if np.any(sigma != 0) else 0.0, float(rng.integers(0, 2**31 - 1)))
        return U, uopt, dsin

    def to_dict(self) -> dict[str, Any]:
        """The fields as plain Python (lists for arrays)."""
        d = asdict(self)
        return {k: (np.asarray(v).tolist() if isinstance(v, (list, tuple, np.ndarray)) else v)
                for k, v in d.items()}


def _same(a: ArrayLike | None, b: ArrayLike | None) -> bool:
    """Whether two field values are equal (a scalar equals a per-joint array of it)."""
    if a is None or b is None:
        return a is None and b is None
    return bool(np.all(np.asarray(a, dtype=np.float64) == np.asarray(b, dtype=np.float64)))
