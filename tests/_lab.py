"""A virtual lab for the identification tests: the arm simulated by MuJoCo, not by planarm.

The plant is ``planarm.io.to_mjcf(arm, armature=..., damping=..., frictionloss=...)``:
per joint an armature (rotor inertia), viscous damping and Coulomb friction (MuJoCo's
``frictionloss``, a constraint), integrated by MuJoCo's RK4 at 1 kHz. A controller in Python
runs at the same
rate (zero-order hold on the torque, applied as ``qfrc_applied``); the log holds the
time, the encoder's quantised angles (2^16 counts per revolution) and the commanded
torque with Gaussian noise (a torque sensor's or a current loop's), as a real arm's
logger would write them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

import planarm
from planarm.io import to_mjcf

#: the lab arm's joint dynamics, per joint: armature [kg m^2], viscous damping
#: [N m s/rad], Coulomb friction [N m]
ARMATURE = (0.10, 0.08, 0.05)
DAMPING = (0.5, 0.4, 0.3)
FRICTIONLOSS = (0.8, 0.6, 0.4)
#: encoder resolution and torque noise
COUNTS_PER_REV = 2 ** 16
TORQUE_NOISE = 0.02      # N m, standard deviation (a torque sensor sampled at 1 kHz)
DT = 0.001               # s, MuJoCo's step and the control period


@dataclass
class Log:
    """What the lab records: ``t`` (N,), ``q`` (N, n) encoder angles, ``tau`` (N, n)
    measured torque; and, for the tests' own checks, the true angles and velocities."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    q_true: np.ndarray
    qd_true: np.ndarray


class Lab:
    """The arm ``arm`` in MuJoCo with the given joint dynamics."""

    def __init__(self, arm, armature=ARMATURE, damping=DAMPING, frictionloss=FRICTIONLOSS):
        import mujoco

        self.mujoco = mujoco
        self.arm = arm
        self.armature = np.array(armature, dtype=float)
        self.damping = np.array(damping, dtype=float)
        self.frictionloss = np.array(frictionloss, dtype=float)
        xml = to_mjcf(arm, armature=self.armature, damping=self.damping,
                      frictionloss=self.frictionloss, timestep=DT, integrator="RK4")
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)

    def true_parameters(self, bp) -> np.ndarray:
        """The full parameter vector of ``bp`` (a BaseParameters) for this lab arm."""
        from planarm.regressor import parameters

        values = {"Ia": self.armature, "b": self.damping, "fc": self.frictionloss}
        theta = parameters(self.arm)
        p = np.empty(len(bp.columns))
        for c, (kind, k) in enumerate(bp.columns):
            p[c] = theta[c] if c < 3 * self.arm.n else values[kind][k]
        return p

    def run(self, law, q0, T: float, *, seed: int = 0, noise: float = TORQUE_NOISE,
            counts: int = COUNTS_PER_REV) -> Log:
        """Run ``law(t, q, qd) -> tau`` for ``T`` seconds from rest at ``q0``."""
        mj, m, d = self.mujoco, self.model, self.data
        mj.mj_resetData(m, d)
        d.qpos[:] = q0
        d.qvel[:] = 0.0
        mj.mj_forward(m, d)
        steps = int(round(T / DT))
        n = self.arm.n
        t = np.arange(steps) * DT
        q_true, qd_true, tau = (np.empty((steps, n)) for _ in range(3))
        for i in range(steps):
            q_true[i] = d.qpos
            qd_true[i] = d.qvel
            u = law(t[i], d.qpos.copy(), d.qvel.copy())
            tau[i] = u
            d.qfrc_applied[:] = u
            mj.mj_step(m, d)
        rng = np.random.default_rng(seed)
        step = 2.0 * np.pi / counts
        q_meas = np.round(q_true / step) * step
        tau_meas = tau + noise * rng.standard_normal(tau.shape)
        return Log(t, q_meas, tau_meas, q_true, qd_true)


def pd_gravity(arm, reference, kp, kd):
    """A joint PD with the nominal arm's gravity as feed-forward, tracking ``reference``
    (sampled exactly: an Excitation's series)."""
    kp, kd = np.asarray(kp, float), np.asarray(kd, float)

    def law(t, q, qd):
        qr, qdr, _ = reference.exact([t])
        return (planarm.gravity_vector(arm, q) + kp * (qr[0] - q) + kd * (qdr[0] - qd))

    return law


def computed_torque(model_arm, reference, T, *, armature, viscous, coulomb, kp, kd):
    """planarm's computed-torque law on ``model_arm`` plus the joints' armature and
    friction as the model knows them:

    ``tau = M(q) a + C(q, qd) qd + G(q) + Ia a + b qd_r + fc sign(qd_r)``, ``a = qdd_r +
    kd (qd_r - qd) + kp (q_r - q)`` (friction as a feed-forward on the reference
    velocity: on the measured one, its sign chatters about a reversal).

    The first three terms are ``ComputedTorque``'s law, evaluated as that law evaluates
    it (``inverse_dynamics(model, q, qd, a)``, recursive Newton-Euler);
    ``tests/test_identify.py`` checks the two agree. The reference is sampled once, at
    the lab's ticks, for ``T`` seconds."""
    kp, kd = np.asarray(kp, float), np.asarray(kd, float)
    ia, b, fc = (np.nan_to_num(np.asarray(x, float)) for x in (armature, viscous, coulomb))
    ticks = np.arange(int(round(T / DT))) * DT
    qr, qdr, qddr = reference.evaluate(model_arm, ticks)

    def law(t, q, qd):
        i = int(round(t / DT))
        a = qddr[i] + kd * (qdr[i] - qd) + kp * (qr[i] - q)
        return (planarm.inverse_dynamics(model_arm, q, qd, a) + ia * a + b * qdr[i]
                + fc * np.sign(qdr[i]))

    return law


# -- the data the tests share (made once per test session) ---------------------------------------
#: the lab excitation's limits (the seed arm: lengths 1.0, 1.0, 0.8 m)
LIMITS = dict(qd_max=3.0, qdd_max=15.0, tau_max=[80.0, 40.0, 15.0])
#: the PD gains tracking the excitation [N m/rad], [N m s/rad]
KP, KD = (400.0, 300.0, 100.0), (40.0, 30.0, 10.0)


@functools.cache
def seed_excitation():
    """The designed excitation of the seed arm: 5 harmonics of 10 s, two periods (20 s)."""
    return planarm.excitation(planarm.PlanarArm.seed(), period=10.0, harmonics=5, cycles=2,
                              **LIMITS)


@functools.cache
def seed_log() -> Log:
    """20 s of the seed arm in the MuJoCo lab, tracking :func:`seed_excitation`."""
    arm = planarm.PlanarArm.seed()
    ex = seed_excitation()
    return Lab(arm).run(pd_gravity(arm, ex, KP, KD), ex.start, ex.duration, seed=1)
