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
  (Gaussian, drawn once per control tick; ``method="rk4"`` only).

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

from dataclasses import asdict, dataclass

import numpy as np

from . import _validate
from .errors import ConfigError
from .model import PlanarArm

__all__ = ["Variation", "N_SINES"]

#: sinusoids per joint in the band-limited noise synthesis
N_SINES = 16

_PER_LINK = ("mass_scale", "com_scale", "inertia_scale", "length_scale", "viscous", "coulomb",
             "dist_constant", "dist_amplitude", "dist_noise", "noise_q", "noise_qd")


def _per_link(name, value, n):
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
    seed : int
        Seed of every random draw (phases, noise), >= 0.
    """

    mass_scale: object = 1.0
    com_scale: object = 1.0
    inertia_scale: object = 1.0
    length_scale: object = 1.0
    payload: float = 0.0
    viscous: object = 0.0
    coulomb: object = 0.0
    coulomb_width: float = 0.01
    dist_constant: object = 0.0
    dist_amplitude: object = 0.0
    dist_frequency: float = 1.0
    dist_noise: object = 0.0
    dist_bandwidth: float = 5.0
    noise_q: object = 0.0
    noise_qd: object = 0.0
    seed: int = 0

    def __post_init__(self):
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
        _validate.integer("variation: seed", self.seed, minimum=0, whole_floats=True)

    # -- the plant ---------------------------------------------------------------
    def plant(self, arm: PlanarArm) -> PlanarArm:
        """The true arm: scaled parameters, plus the payload lumped into the last link
        (``arm`` itself when nothing is changed)."""
        n = arm.n
        scales = {f: _per_link(f, getattr(self, f), n)   # sizes checked even when all 1
                  for f in ("mass_scale", "com_scale", "inertia_scale", "length_scale")}
        if float(self.payload) == 0.0 and all(np.all(a == 1.0) for a in scales.values()):
            return arm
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
        return arm.replace(lengths=L, masses=m, com=c, inertia=inertia,   # keeps the limits
                           name=f"{arm.name} (varied)")

    @property
    def needs_noise_draws(self) -> bool:
        return bool(np.any(np.asarray(self.noise_q) > 0) or np.any(np.asarray(self.noise_qd) > 0))

    def pack(self, n: int):
        """``U`` (8, n): viscous, coulomb, width, constant, amplitude, phase, noise_q,
        noise_qd; ``uopt`` (12,): active flag, frequency [Hz], noise flag, seed, then
        the environment (zeros: none);
        ``dsin`` (N_SINES, 3, n): band-limited noise amplitude, frequency [Hz], phase."""
        rng = np.random.default_rng(np.random.SeedSequence(int(self.seed)))
        U = np.zeros((8, n))
        U[0] = _per_link("viscous", self.viscous, n)
        U[1] = _per_link("coulomb", self.coulomb, n)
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

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: (np.asarray(v).tolist() if isinstance(v, (list, tuple, np.ndarray)) else v)
                for k, v in d.items()}
