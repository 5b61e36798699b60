r"""planarm's controllers on MuJoCo: ``planarm.simulate(..., engine="mujoco")``. Private.

The same closed loop as the compiled digital-control loop
(:func:`planarm._kernels.sim.rk4_batch`'s ``_rk4_run``), with MuJoCo as the plant:

* the plant is the MJCF of :func:`planarm.io.to_mjcf` of the true arm (the nominal
  arm with the variation's parameter changes), its viscous friction written as the
  joints' ``damping``, its Coulomb friction as ``frictionloss`` and its reflected
  rotor inertia (the actuators' ``N^2 J_m``, or an ``armature`` attribute) as
  ``armature``; the arm's joint ranges and torque limits when it has them; gravity
  along -y in the arm's plane, as in planarm;
* the motor's current limit is the torque limit ``N K_t I_max`` that
  :func:`planarm.simulate` folds into the law's limits (``Sim.tlim``), and the motor-side
  friction is reflected to the joint's damping ``N^2 b_m`` and frictionloss ``N f_m``
  (:meth:`~planarm.uncertainty.Variation.pack`);
* the torque disturbances (constant, sinusoid, band-limited noise, with the packed phases
  and frequencies) are evaluated by the compiled loop's own
  :func:`planarm._kernels.sim.applied_torque` at each of MuJoCo's RK4 stages (t, t + h/2,
  t + h/2, t + h, the stage times of planarm's RK4), written to ``qfrc_applied`` by a
  control callback (``mjcb_control``, which MuJoCo calls at every stage with the
  stage's ``data.time``; installed for the run only, and only with a disturbance);
* the measurement noise is drawn as the compiled loop draws it (NumPy's legacy
  MT19937, seeded alike), so a noisy run sees the same measurements; the encoder's
  quantisation and the velocity filter then act on it through the compiled loop's own
  :func:`planarm._kernels.sim._sensors` with the packed ``act``
  (:meth:`~planarm.uncertainty.Variation.pack_actuators`);
* every ``control_dt`` the reference is evaluated by its compiled kernel, block by
  block at the ticks ``t = k control_dt`` (as the compiled loop does), and the law
  by the same compiled code the compiled loop runs (:func:`planarm._kernels.sim.control`:
  the law, its torque limits and its check for a non-finite torque), or a user's
  Python ``compute()``; the law's own state (the PID integral, the adaptive law's
  estimates) is advanced once per tick by forward Euler, as in the compiled loop;
* the torque computed at a tick is applied ``delay`` ticks later (zero before the first
  one arrives: the compiled loop's delay line), held (zero-order hold) in ``data.ctrl``
  of one motor per joint while MuJoCo takes ``substeps`` steps of its RK4 integrator
  (``timestep = control_dt / substeps``), from ``data.time`` set to the tick's time.

On the ideal arm both engines integrate the same equations by the same classical RK4
at the same step, so they differ by rounding only (amplified where the closed loop is
sensitive to it: a chattering sliding-mode law; and with an encoder, below whose count
the controller cannot see, and so does not correct, a difference, which grows at the
arm's open-loop rate until it flips a count); tests/test_engine_mujoco.py states the
tolerances. MuJoCo's Coulomb ``frictionloss`` is a constraint, not planarm's smoothed
law: there the engines differ by the friction model.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ._kernels import sim as ks
from .controllers.base import checked_torques, require_compute
from .errors import ConfigError
from .io import to_mjcf
from .uncertainty import Variation

if TYPE_CHECKING:
    from .controllers import Controller
    from .environment import Environment
    from .model import PlanarArm
    from .reference import Reference
    from .result import Result

__all__ = ["require_mujoco", "plant_mjcf", "simulate_mujoco"]

#: Variation fields the MuJoCo engine models (a field not listed, which a later
#: Variation may add, is refused until it is modelled here): the parameter changes (the
#: plant), friction (joint damping and frictionloss), the rotor inertia (armature), the
#: torque disturbances, the measurement noise and the seed, the actuators (gear, rotor,
#: current limit, motor friction) and the digital controller's sensors and timing
SUPPORTED = ("mass_scale", "com_scale", "inertia_scale", "length_scale", "payload", "viscous",
             "coulomb", "coulomb_width", "armature", "noise_q", "noise_qd", "seed",
             "dist_constant", "dist_amplitude", "dist_frequency", "dist_noise",
             "dist_bandwidth",
             "gear_ratio", "rotor_inertia", "torque_constant", "current_limit",
             "motor_viscous", "motor_coulomb",
             "encoder_counts", "delay", "velocity_cutoff")


def require_mujoco() -> Any:
    """The ``mujoco`` module, or a ConfigError saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise ConfigError("engine: 'mujoco' needs MuJoCo, which is not installed; install it "
                          "with pip install planarm[mujoco] (or pip install mujoco)") from None
    return mujoco


def _check_variation(variation: object) -> None:
    """A ConfigError naming the fields of ``variation`` that the MuJoCo plant does not
    model (fields outside :data:`SUPPORTED` that differ from their defaults)."""
    if variation is None:
        return
    if not isinstance(variation, Variation):
        raise ConfigError(f"variation: expected a planarm.uncertainty.Variation, got "
                          f"{type(variation).__name__}")
    unsupported = []
    for f in dataclasses.fields(variation):
        if f.name in SUPPORTED:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:   # a field without a default is always set
            unsupported.append(f.name)
            continue
        if not _same(getattr(variation, f.name), default):
            unsupported.append(f.name)
    if unsupported:
        raise ConfigError(f"variation: {', '.join(unsupported)}: not modelled by "
                          f"engine='mujoco' (it models the parameter changes, friction, "
                          f"torque disturbances, measurement noise, the actuators and the "
                          f"digital controller's sensors and delay); "
                          f"run them with engine='planarm'")


def _same(value: Any, default: Any) -> bool:
    """Whether a Variation field keeps its default: numbers compared elementwise (one
    per joint or one for all), None (an option's "none") only equal to None, anything
    else by ``==``."""
    if value is None or default is None:
        return value is None and default is None
    try:
        return bool(np.all(np.asarray(value, dtype=np.float64)
                           == np.asarray(default, dtype=np.float64)))
    except (TypeError, ValueError):
        return bool(value == default)


def check_options(method: str, environment: Environment | None, variation: object) -> None:
    """The options of :func:`planarm.simulate` that ``engine='mujoco'`` refuses."""
    if method != "rk4":
        raise ConfigError(f"method: engine='mujoco' runs digital control on MuJoCo's "
                          f"fixed-step RK4 integrator; expected 'rk4', got {method!r}")
    if environment is not None:
        raise ConfigError(f"environment: engine='mujoco' models no environment (contact), "
                          f"got a {type(environment).__name__}; expected None")
    _check_variation(variation)


def plant_mjcf(plant: PlanarArm, variation: Variation | None, n: int, timestep: float) -> str:
    """The MJCF of the true arm ``plant``: the variation's viscous friction as
    ``damping``, its Coulomb friction as ``frictionloss`` (both with any motor-side
    friction its ``pack`` reflects to the joint) and its armature as ``armature``;
    MuJoCo's RK4 at ``timestep``."""
    var = Variation() if variation is None else variation
    U = var.pack(n)[0]
    return to_mjcf(plant, armature=_armature(var, n), damping=U[0] if np.any(U[0]) else None,
                   frictionloss=U[1] if np.any(U[1]) else None, timestep=timestep,
                   integrator="RK4")


def _armature(var: Variation, n: int) -> NDArray[np.float64] | None:
    """The variation's armature per joint [kg m^2], or None: its ``armature`` attribute,
    or the reflected rotor inertia ``N^2 J_m`` of its actuators (``pack_actuators``)."""
    armature = getattr(var, "armature", None)
    if armature is not None or not hasattr(var, "pack_actuators"):
        return armature
    from ._kernels import sim as ks_

    a = var.pack_actuators(n, None)[0][ks_.ACT_ARMATURE]
    return a if np.any(a) else None


def simulate_mujoco(arm: PlanarArm, controller: Controller, reference: Reference,
                    t_final: float, *, q0: Any, qd0: Any, method: str, dt_out: Any,
                    control_dt: Any, substeps: Any, torque_limit: Any,
                    variation: Variation | None, environment: Environment | None,
                    experiment: str | None, max_output_bytes: Any) -> Result:
    """:func:`planarm.simulate` with ``engine='mujoco'`` (arguments as its)."""
    from ._kernels import fn as kfn
    from .simulate import _build, _compile, _failure, _warn_if_damped, plan

    mujoco = require_mujoco()
    check_options(method, environment, variation)
    if not controller.compiled:
        require_compute(controller)
    p = plan(arm, controller, reference, t_final, q0=q0, qd0=qd0, method="rk4",
                dt_out=dt_out, control_dt=control_dt, substeps=substeps,
                torque_limit=torque_limit, variation=variation,
                max_output_bytes=max_output_bytes)
    meth = p.method
    n = arm.n
    x0 = p.sim.x0[:2 * n]
    if np.abs(x0).max() > mujoco.mjMAXVAL:   # MuJoCo would reset it to the home pose
        k = int(np.argmax(np.abs(x0)))
        name = "q0" if k < n else "qd0"
        raise ConfigError(f"{name}: engine='mujoco' takes joint {'angles' if k < n else 'rates'}"
                          f" up to {mujoco.mjMAXVAL:g} in magnitude (MuJoCo resets a state "
                          f"beyond it), got {x0[k]:g} at joint {k % n + 1}")
    xml = plant_mjcf(p.plant, variation, n, meth["control_dt"] / meth["substeps"])
    model = mujoco.MjModel.from_xml_string(xml)
    N = p.t_grid.shape[0]
    m = p.sim.x0.shape[0]
    out_t, out_x = np.zeros(N), np.zeros((N, m))
    out_tau, out_ref = np.zeros((N, n)), np.zeros((N, ks.ref_cols(n)))
    info = np.zeros(4)
    # compile (or load) what the loop calls: the law, the reference, the model's dynamics
    fns = [s_ for s_ in (p.sim.law, p.sim.reference, *p.sim.model[2:]) if s_ is not None]
    with kfn.compiling(fns[0].label):
        _compile(fns, p.sim.law, controller)
    # MuJoCo prints its warnings (a diverging state's acceleration); the loop reads them
    # from data.warning and the SimulationError says what happened
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda text: None)
    # the torque disturbances at MuJoCo's RK4 stages (a process-wide callback: restored
    # after the run)
    disturbance = _disturbance(p.sim, n)
    previous_control = mujoco.get_mjcb_control()
    if disturbance is not None:
        mujoco.set_mjcb_control(disturbance)
    try:
        status = _run(mujoco, model, p, out_t, out_x, out_tau, out_ref, info)
    finally:
        mujoco.set_mju_user_warning(previous)
        if disturbance is not None:
            mujoco.set_mjcb_control(previous_control)
    meth |= {"engine": "mujoco", "mujoco": mujoco.__version__, "steps": int(info[3])}
    if variation is not None:
        meth["variation"] = variation.to_dict()
    n_done = int(info[0])
    if n_done:   # the reference's pose: the controller model's forward kinematics
        from .kinematics import fk

        out_ref[:n_done, 2 * n + 5:2 * n + 8] = fk(p.model, out_ref[:n_done, :n])
    result = _build(p.plant, controller, reference, p.model, out_t[:n_done],
                       out_x[:n_done], out_tau[:n_done], out_ref[:n_done], meth, experiment,
                       poses=True)
    if status == _RESET:   # finite, but beyond what MuJoCo keeps (mjMAXVAL)
        raise _failure(ks.NONFINITE, info, result, n, controller, nonfinite=(
            f"the state or its acceleration left the range MuJoCo keeps (|value| <= "
            f"{mujoco.mjMAXVAL:g}; it would reset the arm to its home pose)"))
    if status != ks.OK:
        raise _failure(status, info, result, n, controller)
    _warn_if_damped(controller, p.model, result)
    return result


#: what :func:`_run` returns for a finite state MuJoCo would reset (a divergence)
_RESET = -1


def _disturbance(s: Any, n: int) -> Any:
    """A MuJoCo control callback writing the plant's torque disturbances at
    ``data.time`` into ``data.qfrc_applied``, or None without one.

    The disturbance is what the compiled loop adds to the torque,
    :func:`planarm._kernels.sim.applied_torque` with the packed ``U, uopt, dsin`` (the
    same phases and frequencies), evaluated at a zero torque and velocity with the
    friction rows zeroed: ``0 + d - 0 - 0 = d`` exactly (the friction is MuJoCo's
    damping and frictionloss)."""
    U = s.U
    if not (np.any(U[3:5] != 0.0) or s.uopt[2] != 0.0):
        return None
    Ud = np.ascontiguousarray(U, dtype=np.float64).copy()
    Ud[0:2] = 0.0
    uopt, dsin = s.uopt, s.dsin
    zero, d = np.zeros(n), np.zeros(n)
    applied = _entry(ks.applied_torque, (Ud, uopt, dsin, 0.0, zero, zero, d))

    def callback(model: Any, data: Any) -> None:
        applied(Ud, uopt, dsin, data.time, zero, zero, d)
        data.qfrc_applied[:] = d

    return callback


class _Law(NamedTuple):
    """What :func:`planarm._kernels.sim.control` reads of a :class:`~planarm._kernels.sim.Sim`:
    passed instead of the whole Sim, numba unboxes 5 first-class functions per call
    instead of 12."""

    law: object
    G: np.ndarray
    model: object
    tlim: np.ndarray


def _entry(dispatcher: Any, args: tuple[Any, ...]) -> Any:
    """The compiled entry point of ``dispatcher`` for the types of ``args`` (compiled or
    loaded now, by calling it once with ``args``): calling it skips numba's typing of
    the arguments at every call, which for a :class:`planarm._kernels.sim.Sim` (a dozen
    first-class functions) costs a millisecond, far more than the law."""
    from numba import typeof

    dispatcher(*args)
    return dispatcher.overloads[tuple(typeof(a) for a in args)].entry_point


def _run(mujoco: Any, model: Any, p: Any, out_t: NDArray[np.float64], out_x: NDArray[np.float64],
         out_tau: NDArray[np.float64], out_ref: NDArray[np.float64],
         info: NDArray[np.float64]) -> int:
    """The digital-control loop on MuJoCo (see the module doc); fills the outputs as
    the compiled loop (``planarm._kernels.sim._rk4_run``) does and returns its status code."""
    s = p.sim
    controller = p.controller
    n = p.plant.n
    meth = p.method
    control_dt, substeps = float(meth["control_dt"]), int(meth["substeps"])
    t_final, dt_out = float(p.t_grid[-1]), float(meth["dt_out"])
    ticks = int(round(t_final / control_dt))
    per_out = int(round(dt_out / control_dt))
    data = mujoco.MjData(model)
    x0 = s.x0
    data.qpos[:] = x0[:n]
    data.qvel[:] = x0[n:2 * n]
    z = x0[2 * n:].copy()
    nz = z.shape[0]
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")
    lo = np.where(model.actuator_ctrllimited.astype(bool), model.actuator_ctrlrange[:, 0],
                  -np.inf)
    hi = np.where(model.actuator_ctrllimited.astype(bool), model.actuator_ctrlrange[:, 1],
                  np.inf)
    # MuJoCo resets a state whose position, velocity or acceleration is not finite or
    # beyond its limit (mjMAXVAL): the warning's count grows, and lastinfo is the DOF
    W = mujoco.mjtWarning
    resets = ((W.mjWARN_BADQPOS, 0), (W.mjWARN_BADQVEL, n), (W.mjWARN_BADQACC, n))
    warned = [int(data.warning[w].number) for w, _ in resets]
    rb = np.empty((ks.REF_BLOCK, 3, n))
    cs = np.empty((2, n))
    tau = np.empty(n)
    zd = np.zeros(4 * n)
    wc = np.zeros(ks.control_work_shape(n))
    model_P = np.ascontiguousarray(s.model.P)
    undefined_at = ticks + 1
    control = None
    law = _Law(s.law, s.G, s.model, s.tlim)
    U = s.U
    noisy = bool(np.any(U[6:8] > 0.0))
    # numba's np.random is NumPy's legacy MT19937 (same seed, same normals)
    rng = np.random.RandomState(int(s.uopt[3])) if noisy else None
    # the encoder and the velocity filter (its state qf), as the compiled loop's
    act = np.ascontiguousarray(s.act, dtype=np.float64)
    sensed = s.aopt[ks.AOPT_QUANTISED] != 0.0 or s.aopt[ks.AOPT_FILTERED] != 0.0
    qf = np.zeros(n)
    sensors = None
    # the delay line: the torque computed at tick k is applied from tick k + delay on
    delay = int(s.aopt[ks.AOPT_DELAY])
    line = np.zeros((delay, n))
    for tick in range(ticks + 1):
        t = tick * control_dt
        q = data.qpos.copy()
        qd = data.qvel.copy()
        qm, qdm = q.copy(), qd.copy()
        if noisy:   # the measurement: the compiled loop's draws, in its order
            assert rng is not None
            draws = rng.standard_normal(2 * n)   # joint by joint: q's, then qd's
            qm = q + U[6] * draws[0::2]
            qdm = qd + U[7] * draws[1::2]
        if sensed:   # in place on qm, qdm
            sargs = (act, tick == 0, qm, qdm, qf)
            if sensors is None:   # the first call compiles (or loads) and runs it
                sensors = _entry(ks._sensors, sargs)
            else:
                sensors(*sargs)
        j = tick % ks.REF_BLOCK
        if j == 0:   # the reference at the next block of ticks, as the compiled loop
            k = min(ks.REF_BLOCK, ticks + 1 - tick)
            bad = s.reference(s.rp, s.rt, model_P, float(tick), control_dt, rb[:k])
            undefined_at = tick + bad if bad >= 0 else ticks + 1
        if tick == undefined_at:
            info[1] = t
            return ks.SINGULAR
        qr, qdr, qddr = rb[j, 0].copy(), rb[j, 1].copy(), rb[j, 2].copy()
        if controller.compiled:
            ks.angles_cs(qm, n, cs)
            args = (law, t, qm, qdm, cs, qr, qdr, qddr, z, tau, zd, wc)
            if control is None:
                control = _entry(ks.control, args)
            bad = control(*args)
        else:
            tau[:] = checked_torques(controller, controller.compute(t, qm.copy(), qdm.copy(),
                                                                    qr, qdr, qddr), n, t)
            finite = np.isfinite(tau)
            bad = -1 if finite.all() else int(np.argmin(finite))
            np.clip(tau, -s.tlim, s.tlim, out=tau)
        if bad >= 0:
            info[1] = t
            info[2] = float(bad)
            return ks.BAD_TORQUE
        if delay > 0:   # apply the torque of tick - delay; keep this tick's
            slot = tick % delay
            late = line[slot].copy()
            line[slot] = tau
            tau[:] = late
        applied = np.clip(tau, lo, hi)   # what MuJoCo applies (its ctrlrange)
        if tick % per_out == 0:
            i = tick // per_out
            mujoco.mj_kinematics(model, data)   # the site at this state
            out_t[i] = t
            out_x[i, :n] = q
            out_x[i, n:2 * n] = qd
            out_x[i, 2 * n:] = z
            out_tau[i] = applied
            out_ref[i, :n] = qr
            out_ref[i, n:2 * n] = qdr
            out_ref[i, 2 * n:2 * n + 2] = 0.0   # no environment
            out_ref[i, 2 * n + 2:2 * n + 4] = data.site_xpos[site, :2]
            out_ref[i, 2 * n + 4] = q.sum()     # the end effector's angle, unwrapped
            info[0] = float(i + 1)
        if tick == ticks:
            break
        z += control_dt * zd[:nz]
        data.ctrl[:] = applied
        data.time = t   # the stage times of the disturbance are planarm's
        for _ in range(substeps):
            mujoco.mj_step(model, data)
            t += control_dt / substeps
            x = np.concatenate([data.qpos, data.qvel])
            finite = np.isfinite(x)
            grown = [k for k, (w, _) in enumerate(resets) if data.warning[w].number != warned[k]]
            if not finite.all() or grown:
                # a state MuJoCo would reset (or has reset): a divergence
                info[1] = t
                if not finite.all():
                    info[2] = float(np.argmin(finite))
                    return ks.NONFINITE
                w, row = resets[grown[0]]
                info[2] = float(row + data.warning[w].lastinfo)   # its DOF
                return _RESET
    info[3] = float(ticks * substeps)
    return ks.OK
