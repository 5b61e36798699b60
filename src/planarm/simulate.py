r"""Closed-loop simulation of a planar arm under a controller and a reference.

The path of a simulation: :func:`simulate` validates its inputs once and builds,
with :func:`plan`, one named :class:`Plan` whose ``sim`` (a
:class:`planarm._kernels.sim.Sim`) holds everything the compiled loop reads: the
plant's and the controller model's dynamics, the law and its gains, the
reference, limits, variation and environment. It calls one compiled loop in
:mod:`planarm._kernels.sim`, compiled on first use (the law and the reference are
passed to it as compiled functions, so the loop is the same for every law):

* ``method="rk45"``: adaptive Dormand-Prince 5(4) (what MATLAB's ``ode45`` is);
  the controller is evaluated at every stage (continuous time, as in
  Simulink); steps are shortened to land exactly on each output time;
* ``method="rk4"``: a digital controller evaluated once per ``control_dt``
  with zero-order hold, the plant integrated by fixed-step classical RK4
  (``substeps`` per tick).

No Python runs per step. A user-written controller (a
:class:`planarm.controllers.Controller` subclass with ``compute``) runs on a
Python path instead: SciPy's ``solve_ivp`` (RK45) or a Python RK4 loop.
"""

from __future__ import annotations

import contextlib
from contextlib import AbstractContextManager
from typing import Any, Callable, Iterator, Literal, NamedTuple, Sequence, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _validate as v
from ._kernels import fn as kfn
from ._kernels import sim as ks
from .controllers.base import Controller, law_error
from .errors import ConfigError, SimulationError
from .kinematics import fk
from .model import PlanarArm
from .reference import Circle, Reference, task_reference
from .result import Result
from .environment import Environment, check_rk4_step
from .limits import JointStops, check_stop_step
from . import limits as _limits_mod
from .uncertainty import Variation

_NOMINAL = Variation()

__all__ = ["simulate", "simulate_batch", "BatchResult", "Plan", "plan"]

Method = Literal["rk45", "rk4"]
Engine = Literal["planarm", "mujoco"]

#: the largest output one run may record by default [bytes] (``max_output_bytes``)
MAX_OUTPUT_BYTES = 1 << 30
#: the smallest rk45 ``atol``: below it the error norm's squares (error / atol)^2 overflow
#: float64 (any rtol > 0 goes: the error scale is atol + rtol |x|)
MIN_ATOL = 1e-150
#: the most integration steps a run may be asked for (``max_steps``; an rk4 run's
#: control periods times ``substeps``): 2**53, where float64 stops counting exactly
MAX_STEPS = 1 << 53


def _output_size(t_final: float, dt_out: float, n: int) -> tuple[float, float]:
    """Samples and bytes a run records on its output grid: per sample the time, the
    state (``q, qd`` and the integral state), the torque and the reference, float64."""
    samples = t_final / dt_out + 1.0
    return samples, samples * 8.0 * (1 + 4 * n + ks.ref_cols(n))


def _size(b: float) -> str:
    return f"{b / 2 ** 30:.3g} GiB" if b >= 2 ** 30 else f"{b / 2 ** 20:.3g} MiB"


def _check_output(t_final: float, dt_out: float, n: int, limit: float, *,
                  step: str = "dt_out", what: str = "",
                  advice: str = "lengthen dt_out, shorten t_final, or raise max_output_bytes"
                  ) -> None:
    """Refuse a run whose output would exceed ``limit`` bytes, before allocating it:
    ``step`` names the output's step (``dt_out``), ``what`` follows the samples (" per
    trial"), ``advice`` ends the message."""
    limit = v.integer("max_output_bytes", limit, minimum=1, whole_floats=True)
    samples, size = _output_size(t_final, dt_out, n)
    if not size <= limit:
        raise ConfigError(f"t_final: {t_final:g} s at {step} = {dt_out:g} s would record "
                          f"{samples:.4g} output samples ({_size(size)}){what}, more than "
                          f"the limit of {_size(limit)} ({limit} bytes); {advice}")


def _grid(t_final: float, dt_out: float) -> NDArray[np.float64]:
    steps = t_final / dt_out
    n_steps = int(round(steps))
    if n_steps < 1 or abs(steps - n_steps) > 1e-9 * max(1.0, steps):
        raise ConfigError(f"dt_out: expected t_final ({t_final:g} s) to be a whole number of "
                          f"output steps, got t_final / dt_out = {steps:.6g}")
    try:
        t = cast("NDArray[np.float64]", np.arange(n_steps + 1) * dt_out)
    except MemoryError:
        raise ConfigError(f"t_final: {t_final:g} s at dt_out = {dt_out:g} s needs "
                          f"{n_steps + 1:,} output samples, more than this machine can "
                          f"allocate; lengthen dt_out or shorten t_final") from None
    t[-1] = t_final
    return t


def _max_steps(max_steps: object) -> int:
    """``max_steps`` as an int from 1 to :data:`MAX_STEPS` (a whole float too)."""
    if isinstance(max_steps, (int, np.integer, float)) and not isinstance(max_steps, bool) \
            and 1 <= max_steps <= MAX_STEPS and float(max_steps).is_integer():
        return int(max_steps)
    raise ConfigError(f"max_steps: expected an integer from 1 to 2**53, got {max_steps!r}")


def _check_rk4_steps(t_final: float, meth: dict[str, Any], max_steps: int,
                     each: str = "") -> None:
    """A ConfigError when an rk4 run (``meth``: its plan's method) takes more RK4 steps
    than ``max_steps``, before it starts."""
    steps = round(t_final / meth["control_dt"]) * meth["substeps"]
    if steps > max_steps:
        raise ConfigError(f"max_steps: {t_final:g} s at control_dt = {meth['control_dt']:g} s "
                          f"and substeps = {meth['substeps']} is {steps:.4g} RK4 steps{each}, "
                          f"more than max_steps = {max_steps:g}; raise max_steps, or lengthen "
                          f"control_dt")


def _limits(torque_limit: ArrayLike | None, n: int) -> NDArray[np.float64]:
    if torque_limit is None:
        return np.full(n, np.inf)
    a = v.numbers("torque_limit", torque_limit, "a number or one per joint [N m]")
    if a.ndim > 1:   # (2, 3) was flattened and reported as "got 6"
        raise ConfigError(f"torque_limit: expected one value or {n} (one per joint), "
                          f"got shape {a.shape}")
    a = a.reshape(-1)
    if a.shape[0] == 1:
        a = np.full(n, a[0])
    if a.shape[0] != n:
        raise ConfigError(f"torque_limit: expected one value or {n} (one per joint), "
                          f"got {a.shape[0]}")
    for i, x in enumerate(a):
        if not x > 0:
            raise ConfigError(f"torque_limit: expected values > 0 N m, got {x} at joint {i + 1}")
    return a


def simulate(arm: PlanarArm, controller: Controller, reference: Reference, t_final: float, *,
             q0: ArrayLike | None = None, qd0: ArrayLike | None = None,
             method: Method = "rk45", dt_out: float = 0.01,
             control_dt: float | None = None, substeps: int = 1,
             torque_limit: ArrayLike | None = None,
             rtol: float | None = None, atol: float | None = None,
             max_steps: int | float = 50_000_000,
             variation: Variation | None = None, environment: Environment | None = None,
             experiment: str | None = None, max_output_bytes: int = MAX_OUTPUT_BYTES,
             engine: Engine = "planarm", joint_stops: bool | JointStops = True) -> Result:
    """Simulate ``arm`` under ``controller`` following ``reference`` for ``t_final`` seconds.

    Parameters
    ----------
    arm : PlanarArm
        The plant (the true arm).
    controller : Controller
        A law from :mod:`planarm.controllers` (its ``model=`` may differ from
        the plant) or a user's subclass.
    reference : Reference
        From :mod:`planarm.reference`; solved for the controller's model.
    t_final : float
        Duration [s], a whole number of ``dt_out``.
    q0, qd0 : array_like (n,), optional
        Initial state [rad, rad/s]. ``q0=None`` starts on the reference at t = 0
        (for a circle, by IK); ``qd0=None`` is at rest, as in the report.
    method : {"rk45", "rk4"}
    dt_out : float
        Output grid step [s] (default 0.01, the report's).
    control_dt : float, optional
        Control period [s] for ``rk4`` (default 1 ms); ``dt_out`` must be a
        whole number of control periods.
    substeps : int
        RK4 plant steps per control period.
    torque_limit : float or array_like (n,), optional
        Actuator saturation [N m], symmetric. Default the arm's ``tau_max`` (none
        where it has none).
    rtol, atol : float, optional
        ``rk45`` tolerances on ``[q, qd]`` (default 1e-9 and 1e-11, which keep the
        metrics to well below their 4th significant digit). ``rk4`` takes fixed steps
        and refuses them (as ``rk45`` refuses ``control_dt`` and ``substeps``).
    max_steps : int
        Guard on the number of integrator steps (at most 2**53): ``rk45`` stops with
        a SimulationError when it takes more; an ``rk4`` run, whose steps are known
        in advance (``t_final / control_dt`` times ``substeps``), is refused with a
        ConfigError before it starts.
    variation : Variation, optional
        How the true plant differs from ``arm`` (which stays the controller's
        default model): parameter errors, payload, friction, disturbances,
        measurement noise, actuators (gear, rotor inertia, current limit, motor
        friction) and a digital controller's encoder, delay and velocity filter
        (noise, encoder, delay and filter need ``method="rk4"``). See
        :mod:`planarm.uncertainty` and ``docs/actuators.md``.
    environment : Wall or Obstacle, optional
        Something the end effector can touch (:mod:`planarm.environment`); its
        force acts on the plant as ``J^T F`` and is recorded in ``Result.force``.
        The arm must not start inside it.
    experiment : str, optional
        A label stored in the result.
    max_output_bytes : int
        The largest output the run may record (``t_final / dt_out + 1`` samples of
        the time, state, torque and reference, float64) [bytes]; default 1 GiB. A
        longer run is refused before anything is allocated.
    engine : {"planarm", "mujoco"}
        The physics engine of the plant. ``"mujoco"`` (``pip install
        planarm[mujoco]``) runs the same controller, reference and metrics on
        MuJoCo's model of the plant (:func:`planarm.io.to_mjcf`, the variation's
        viscous friction as joint damping, its Coulomb friction as frictionloss),
        stepped by MuJoCo's RK4 at ``control_dt / substeps`` under digital control:
        it needs ``method="rk4"`` and no environment; the variation's actuators,
        sensors, delay and torque disturbances are modelled as in planarm's loop, and
        joint limits are MuJoCo's own (see docs/simulation.md, "Validating on MuJoCo").
    joint_stops : bool or planarm.limits.JointStops
        For an arm with position limits (``q_min``, ``q_max``): model them as stiff
        unilateral spring-dampers (:mod:`planarm.limits`; True, the default, is
        ``JointStops()``: 1e4 N m/rad, 50 N m s/rad), or not (False). Ignored for an
        arm without position limits. The arm must start within its limits. An rk4
        run whose step is too long for the stop warns before it runs
        (``ContactStiffnessWarning``, with the stable ``substeps``).
        ``Result.limit_events`` says when each joint was beyond a limit.

    Returns
    -------
    Result

    Raises
    ------
    SimulationError
        When the state stops being finite, the step size collapses, or the mass
        matrix becomes singular; ``exc.t`` is the time and ``exc.partial`` the
        Result up to it. Never returns NaN silently.
    ConfigError
        For an invalid argument; with ``engine="mujoco"``, also for MuJoCo not
        installed and for an option it does not model.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> ctrl = planarm.controllers.GravityCompensation()
    >>> q0 = np.deg2rad([14.0, 5.0, -9.0])
    >>> res = simulate(arm, ctrl, planarm.reference.Hold(q0), 5.0)
    >>> bool(np.max(np.abs(res.q - q0)) < 1e-9)
    True
    """
    v.check_arm(arm)
    max_steps = _max_steps(max_steps)
    _check_kinds(controller, reference, method)   # before a first use starts compiling
    tols = _tolerances(method, rtol, atol)   # rk4 refuses them, MuJoCo's too
    if v.choice("engine", engine, ("planarm", "mujoco")) == "mujoco":
        from ._mujoco import simulate_mujoco

        return simulate_mujoco(arm, controller, reference, t_final, q0=q0, qd0=qd0,
                               method=method, dt_out=dt_out, control_dt=control_dt,
                               substeps=substeps, torque_limit=torque_limit,
                               variation=variation, environment=environment,
                               experiment=experiment, max_output_bytes=max_output_bytes)
    with _first_use(loop_name(method), controller.compiled, arm.n,
                    (controller.kernel(),) if controller.compiled else (),
                    (reference.kernel,)):
        p = plan(arm, controller, reference, t_final, q0=q0, qd0=qd0, method=method,
                 dt_out=dt_out, control_dt=control_dt, substeps=substeps,
                 torque_limit=torque_limit, rtol=rtol, atol=atol, variation=variation,
                 environment=environment, max_output_bytes=max_output_bytes,
                 joint_stops=joint_stops)
        if method == "rk4":   # a fixed number of steps: known now, not after hours
            _check_rk4_steps(t_final, p.method, max_steps)
        loop, args = _loop_args(p, rtol=tols[0], atol=tols[1], max_steps=max_steps)
        if controller.compiled:
            _run(loop, args, p, call=False)      # compile (or load) what the run needs
    meth = p.method
    n = arm.n
    out_t, out_x, out_tau, out_ref, info = _outputs(loop, args)
    if controller.compiled:
        status = _call(loop, args)
    else:
        U, uopt = p.sim.U, p.sim.uopt
        if uopt[0] != 0.0 or np.any(U[6:] != 0) or environment is not None or (
                variation is not None and variation.actuator_options):
            raise ConfigError("variation/environment: friction, disturbances, noise, "
                              "actuators, sensors and contact need a compiled controller (a "
                              "built-in law or a Controller with a compiled law); a Python "
                              "compute() sees only the plant's parameter changes")
        if p.sim.has_stops:
            raise ConfigError("joint_stops: joint stops need a compiled controller (a "
                              "built-in law or a Controller with a compiled law); with a "
                              "Python compute(), pass joint_stops=False (the arm's position "
                              "limits are then not modelled)")
        from ._python_loop import run_python

        status = run_python(p.plant, controller, p.model, reference, p.sim.rp, p.sim.rt,
                            p.sim.tlim, p.sim.x0, p.t_grid, method, *tols,
                            meth.get("control_dt"), meth.get("substeps", 1),
                            out_t, out_x, out_tau, out_ref, info, max_steps=int(max_steps))
    meth["steps"] = int(info[3])
    if variation is not None:
        meth["variation"] = variation.to_dict()
    if environment is not None:
        meth["environment"] = environment.describe()
    n_done = int(info[0])
    result = _build(p.plant, controller, reference, p.model, out_t[:n_done], out_x[:n_done],
                    out_tau[:n_done], out_ref[:n_done], meth, experiment,
                    poses=controller.compiled)
    if status != ks.OK:
        raise _failure(status, info, result, n, controller)
    _warn_if_damped(controller, p.model, result)
    check_rk4_step(environment, p.plant, result)    # a contact too stiff for the rk4 step
    return result


def _warn_if_damped(controller: Controller, model: PlanarArm, result: Result) -> None:
    """Operational-space control near a singularity: warn when the Jacobian's smallest
    singular value fell below ``warn_sigma`` or its task inertia was damped (the
    manipulability below ``dls_threshold``), saying when and how close it came."""
    from .controllers.task import OperationalSpace
    from .kinematics import manipulability, sigma_min

    if not isinstance(controller, OperationalSpace) or not len(result.t):
        return
    # a trajectory (T, n) in, one value per sample out
    s = np.asarray(sigma_min(model, result.q, task=controller.task), dtype=float)
    w = np.asarray(manipulability(model, result.q, task=controller.task), dtype=float)
    ks_, kw = int(np.argmin(s)), int(np.argmin(w))
    damped = controller.dls_lambda > 0.0 and w[kw] < controller.dls_threshold
    if s[ks_] < controller.warn_sigma or damped:
        import warnings

        from .errors import SingularityWarning

        msg = (f"osc: the Jacobian's smallest singular value fell to {s[ks_]:.3g} at "
               f"t = {result.t[ks_]:.3g} s (warn_sigma = {controller.warn_sigma:g})")
        if damped:
            msg += (f"; the manipulability fell to {w[kw]:.3g} at t = {result.t[kw]:.3g} s, "
                    f"below dls_threshold = {controller.dls_threshold:g}, where the task "
                    f"inertia was damped and tracking is approximate")
        warnings.warn(SingularityWarning(msg), stacklevel=3)


def _check_kinds(controller: object, reference: object, method: str) -> None:
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller: expected a planarm.controllers.Controller, got "
                          f"{type(controller).__name__}")
    if not isinstance(reference, Reference):
        raise ConfigError(f"reference: expected a planarm.reference.Reference, got "
                          f"{type(reference).__name__}")
    v.choice("method", method, ("rk45", "rk4"))


class Plan(NamedTuple):
    """A validated simulation: what :func:`simulate` and :func:`simulate_batch` run.

    Examples
    --------
    >>> import planarm
    >>> from planarm.simulate import plan
    >>> arm = planarm.PlanarArm.seed()
    >>> circle = planarm.experiments.get("circle")
    >>> p = plan(arm, planarm.controllers.make("ctc", arm), circle.reference, 1.0,
    ...          q0=circle.q0, method="rk4", dt_out=0.01)
    >>> p.t_grid.shape, p.method["method"], p.plant is arm
    ((101,), 'rk4', True)
    """

    plant: PlanarArm          # the true arm (the nominal arm with its variation)
    model: PlanarArm          # the controller's model of it
    controller: Controller
    reference: Reference
    sim: ks.Sim               # everything the compiled loop reads
    t_grid: NDArray[np.float64]   # output times (N,)
    method: dict[str, Any]        # integrator settings (for the Result)


def _tolerances(method: str, rtol: float | None, atol: float | None) -> tuple[float, float]:
    """rk45's tolerances (default 1e-9, 1e-11), checked; rk4 refuses them."""
    if method != "rk45":
        given = [f"{k}={val!r}" for k, val in (("rtol", rtol), ("atol", atol)) if val is not None]
        if given:
            raise ConfigError(f"{given[0].partition('=')[0]}: only used with method='rk45' "
                              f"(adaptive steps); method={method!r} takes fixed steps of "
                              f"control_dt / substeps, got {', '.join(given)}")
        return 1e-9, 1e-11
    r = v.finite_scalar("rtol", 1e-9 if rtol is None else rtol, positive=True)
    a = v.finite_scalar("atol", 1e-11 if atol is None else atol, positive=True)
    if a < MIN_ATOL:   # the error norm's squares (error / atol)^2 overflow float64
        raise ConfigError(f"atol: expected a value >= {MIN_ATOL:g} (below it the error "
                          f"norm overflows float64), got {a:g}")
    return r, a


def _timing(n: int, t_final: float, dt_out: float, method: str, control_dt: float | None,
            substeps: int, rtol: float | None, atol: float | None, max_output_bytes: int
            ) -> tuple[float, float, NDArray[np.float64], float | None, int, dict[str, Any]]:
    """The checks of a run's times and steps, which depend on the arm only through its
    number of links (so :func:`simulate_batch` makes them once for all its scenarios):
    ``t_final``, ``dt_out``, the output's size, the integrator's tolerances or its
    control period and substeps. Returns t_final, dt_out, the output grid, control_dt,
    substeps and the method's description."""
    t_final = v.finite_scalar("t_final", t_final, positive=True)
    dt_out = v.finite_scalar("dt_out", dt_out, positive=True)
    _check_output(t_final, dt_out, n, max_output_bytes)
    t_grid = _grid(t_final, dt_out)
    meth: dict[str, Any] = {"method": method}
    rtol, atol = _tolerances(method, rtol, atol)
    if method == "rk45":
        meth |= {"rtol": rtol, "atol": atol}
    else:
        control_dt = 1e-3 if control_dt is None else v.finite_scalar(
            "control_dt", control_dt, positive=True)
        ratio = dt_out / control_dt
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ConfigError(f"control_dt: expected dt_out ({dt_out:g} s) to be a whole "
                              f"number of control periods, got dt_out / control_dt = {ratio:.6g}")
        if not isinstance(substeps, (int, float, np.integer, np.floating)) or \
                isinstance(substeps, bool) or substeps != substeps or \
                substeps in (np.inf, -np.inf) or int(substeps) != substeps or substeps < 1:
            raise ConfigError(f"substeps: expected an integer >= 1, got {substeps!r}")
        if substeps > MAX_STEPS:
            raise ConfigError(f"substeps: expected an integer from 1 to 2**53, got "
                              f"{substeps:.3g}")
        substeps = int(substeps)
        # the loop counts round(t_final / control_dt) periods and records every
        # round(dt_out / control_dt)-th: both must land on the output grid's last sample
        periods = t_final / control_dt
        if round(periods) * substeps > MAX_STEPS:
            raise ConfigError(f"control_dt: {t_final:g} s at control_dt = {control_dt:g} s "
                              f"(substeps = {substeps}) is {periods * substeps:.3g} RK4 "
                              f"steps, more than a run can take (2**53); lengthen "
                              f"control_dt or shorten t_final")
        if round(periods) != (t_grid.shape[0] - 1) * round(ratio):
            raise ConfigError(f"control_dt: expected t_final ({t_final:g} s) to be a whole "
                              f"number of control periods on the output grid, got t_final "
                              f"/ control_dt = {periods:.12g} for {t_grid.shape[0] - 1} "
                              f"output steps of {round(ratio)} periods")
        meth |= {"control_dt": control_dt, "substeps": substeps}
    if control_dt is not None and method == "rk45":
        raise ConfigError("control_dt: only used with method='rk4' (digital control); "
                          "rk45 evaluates the controller continuously")
    if method == "rk45" and not (isinstance(substeps, (int, np.integer)) and substeps == 1):
        raise ConfigError(f"substeps: only used with method='rk4' (RK4 steps per control "
                          f"period); rk45 chooses its own steps, got substeps={substeps!r}")
    return t_final, dt_out, t_grid, control_dt, substeps, meth


def plan(arm: PlanarArm, controller: Controller, reference: Reference, t_final: float, *,
         q0: ArrayLike | None = None, qd0: ArrayLike | None = None, method: str = "rk45",
         dt_out: float = 0.01, control_dt: float | None = None, substeps: int = 1,
         torque_limit: ArrayLike | None = None, rtol: float | None = None,
         atol: float | None = None,
         variation: Variation | None = None, environment: Environment | None = None,
         max_output_bytes: int = MAX_OUTPUT_BYTES,
         joint_stops: bool | JointStops = True) -> Plan:
    """Validate everything once and build the :class:`Plan` (arguments as
    :func:`simulate`'s).

    Examples
    --------
    Bad input is refused here, before anything runs or compiles:

    >>> import planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> plan(arm, planarm.controllers.make("pd", arm), planarm.reference.Setpoint([0, 0, 0]),
    ...      -1.0)
    Traceback (most recent call last):
    ...
    planarm.errors.ConfigError: t_final: expected a value > 0, got -1.0
    """
    _check_kinds(controller, reference, method)
    n = arm.n
    t_final, dt_out, t_grid, control_dt, substeps, meth = _timing(
        n, t_final, dt_out, method, control_dt, substeps, rtol, atol, max_output_bytes)
    model = controller.model_for(arm)
    rp, rt = reference.pack(model)
    rp = np.ascontiguousarray(rp, dtype=np.float64)
    rt = np.ascontiguousarray(rt, dtype=np.float64)
    tlim = _limits(torque_limit, n) if torque_limit is not None else np.array(arm.tau_max)
    if q0 is None:
        q0 = reference.initial_state(model)
    q0s = v.states(arm, "q0", q0)
    if not q0s[1]:
        raise ConfigError(f"q0: expected shape ({n},), got {q0s[0].shape}")
    if qd0 is None:
        qd0 = np.zeros(n)
    else:
        qd0_, single = v.states(arm, "qd0", qd0)
        if not single:
            raise ConfigError(f"qd0: expected shape ({n},), got {qd0_.shape}")
        qd0 = qd0_[0]
    x0 = np.concatenate([q0s[0][0], qd0, np.zeros(n), controller.extra_state(model)])
    if variation is None:
        variation = _NOMINAL   # frozen: one instance (building one costs ~0.15 ms)
    elif not isinstance(variation, Variation):
        raise ConfigError(f"variation: expected a planarm.uncertainty.Variation, got "
                          f"{type(variation).__name__}")
    if method == "rk45" and variation.needs_noise_draws:
        raise ConfigError("variation: measurement noise (noise_q, noise_qd) needs "
                          "method='rk4' (a digital controller sampling noisy measurements)")
    if method == "rk45" and variation.digital_options:
        raise ConfigError(f"variation: {', '.join(variation.digital_options)} model a "
                          f"digital controller's sensors and timing and need method='rk4' "
                          f"(rk45 evaluates the controller continuously)")
    if control_dt is not None:
        variation.check_delay(round(t_final / control_dt))
    plant = variation.plant(arm)
    U, uopt, dsin = variation.pack(n)
    act, aopt = variation.pack_actuators(n, control_dt)
    tlim = np.minimum(tlim, variation.current_torque_limit(n))   # N K_t I_max
    stops = _limits_mod.resolve(joint_stops, plant)
    if stops is not None:
        _limits_mod.check_start(plant, x0[:n])
        meth["joint_stops"] = stops.describe()
        if method == "rk4":   # a stop too stiff for the rk4 step
            assert control_dt is not None   # set above for rk4
            check_stop_step(stops, plant, control_dt, substeps, x0[:n])
    if environment is not None:
        if not isinstance(environment, Environment):
            raise ConfigError(f"environment: expected a planarm.environment.Wall or Obstacle, "
                              f"got {type(environment).__name__}")
        x_start = fk(plant, x0[:n])
        depth = environment.penetration(x_start[0], x_start[1])
        if depth > 0.0:
            raise ConfigError(f"environment: the arm starts inside the "
                              f"{type(environment).__name__.lower()}: its end effector at "
                              f"({x_start[0]:.4g}, {x_start[1]:.4g}) m is "
                              f"{depth:.4g} m deep; start it outside")
        uopt[4:12] = environment.pack()
    meth["dt_out"] = dt_out
    if controller.compiled:
        law, G = controller.kernel(), np.ascontiguousarray(
            controller.pack_for(model, reference, t_final, control_dt))
    else:   # a Python compute(): the Sim only carries the packed arrays
        law, G = None, np.zeros((1, 3))
    sim = ks.Sim(kfn.dynamics(plant.params, plant.gravity),
                 # a Python compute() has no compiled law (None: the Sim only carries the
                 # packed arrays)
                 kfn.dynamics(model.params, model.gravity),
                 law, G, reference.kernel, rp, rt,  # type: ignore[arg-type]
                 isinstance(reference, Circle), np.ascontiguousarray(tlim, dtype=np.float64),
                 ks.NO_CONTACT if environment is None else ks.CONTACT,
                 ks.EXTRAS if uopt[0] != 0.0 else ks.NO_EXTRAS,
                 np.ascontiguousarray(U, dtype=np.float64),
                 np.ascontiguousarray(uopt, dtype=np.float64),
                 np.ascontiguousarray(dsin, dtype=np.float64),
                 np.ascontiguousarray(x0, dtype=np.float64),
                 ks.ARMATURE if aopt[ks.AOPT_ARMATURE] != 0.0 else ks.NO_ARMATURE,
                 np.ascontiguousarray(act, dtype=np.float64),
                 np.ascontiguousarray(aopt, dtype=np.float64),
                 ks.NO_STOPS if stops is None else ks.STOPS,
                 np.ascontiguousarray(np.zeros((4, n)) if stops is None else stops.pack(plant)),
                 stops is not None)
    return Plan(plant, model, controller, reference, sim, t_grid, meth)


def _loop_args(p: Plan, *, rtol: float = 1e-9, atol: float = 1e-11,
               max_steps: int | float = 50_000_000) -> tuple[Any, tuple[Any, ...]]:
    """The compiled loop of a plan's method and its arguments (outputs allocated).

    Digital control (rk4) runs as a batch of one scenario (:func:`.sim.rk4_batch`, as
    :func:`simulate_batch` runs it): one compiled rk4 loop serves both, so a process
    that simulates and sweeps compiles it once."""
    meth = p.method
    t_final, dt_out = float(p.t_grid[-1]), float(meth["dt_out"])
    n = p.plant.n
    N = p.t_grid.shape[0]
    m = p.sim.x0.shape[0]
    if meth["method"] == "rk45":
        outs = (np.empty(N), np.empty((N, m)), np.empty((N, n)),
                np.empty((N, ks.ref_cols(n))))
        return ks.run_rk45, (p.sim, t_final, dt_out, float(rtol), float(atol), np.inf,
                             int(max_steps), *outs, np.zeros(4), *ks.alloc(n), ks.rhs(),
                             ks.RECORD)
    control_dt = float(meth["control_dt"])
    one = (np.empty((1, N)), np.empty((1, N, m)), np.empty((1, N, n)),
           np.empty((1, N, ks.ref_cols(n))), np.zeros((1, ks.acc_size(n))), np.zeros((1, 4)),
           np.zeros(1, dtype=np.int64))
    sb = _stack([p], m)
    return ks.rk4_batch, (sb, 0, 1, t_final, dt_out, control_dt,
                          int(meth["substeps"]), True, *one,
                          *ks.alloc(n, int(p.sim.aopt[ks.AOPT_DELAY]),
                                    round(t_final / control_dt)), *ks.rk4_steps(sb),
                          ks.rk4_run())


def _outputs(loop: Any, args: tuple[Any, ...]) -> tuple[NDArray[np.float64], ...]:
    """The output arrays (t, x, tau, ref, info) among ``args`` of ``loop``."""
    if loop is ks.run_rk45:
        return (*args[7:11], args[11])
    return (*(a[0] for a in args[8:12]), args[13][0])


def _call(loop: Any, args: tuple[Any, ...]) -> int:
    """Run ``loop`` on ``args`` (:func:`_loop_args`); its status code."""
    if loop is ks.run_rk45:
        return int(loop(*args))
    loop(*args)
    return int(args[14][0])


#: what the announcement calls each loop
LOOP_NAMES = {"run_rk45": "rk45", "rk4_batch": "digital-control (rk4)"}


def loop_name(method: str) -> str | None:
    """The compiled loop that ``method`` runs (None for an unknown method)."""
    return {"rk45": "run_rk45", "rk4": "rk4_batch"}.get(method)


def _compiled(loop: Any) -> bool:
    """Whether the compiled ``loop`` has a compiled (or loaded) version in this process
    (True for a plain function, under ``NUMBA_DISABLE_JIT``). Reads the dispatcher's
    ``overloads`` map: its ``signatures`` property builds and hashes every signature's
    types, a tenth of a millisecond per call."""
    overloads = getattr(loop, "overloads", None)
    return True if overloads is None else bool(overloads)


def _first_use(name: str | None, compiled: bool, links: int, laws: Sequence[kfn.Fn] = (),
               references: Sequence[kfn.Fn] = ()) -> AbstractContextManager[object]:
    """Around a run of loop ``name``: on its first use in this process, start the
    child that compiles it (on a cold cache, :mod:`planarm._kernels.warm`) before
    anything else is compiled, and announce everything compiled here in one line.
    With the loop in the cache, the child compiles instead the run's ``references``
    that are not (forked from this process where that is safe, it starts at once),
    while this process compiles its ``laws`` first (the reference is needed at once
    to plan the run, a law only when it runs: a law compiled in a child would have
    to be loaded here again, a few tenths of a second for the larger ones)."""

    from ._kernels import warm

    if name is None:
        return contextlib.nullcontext()
    loop = getattr(ks, name)
    if _compiled(loop) or not compiled:
        return contextlib.nullcontext()
    if not warm.cold(name):     # in numba's cache: loaded, not announced
        warm.start([], fns=references)
        return _laws_first(laws)
    warm.start([name], links)
    return kfn.compiling(f"the {LOOP_NAMES[name]} loop")


@contextlib.contextmanager
def _laws_first(laws: Sequence[kfn.Fn]) -> Iterator[None]:
    """A compiling scope that compiles ``laws`` first (see :func:`_first_use`); a law
    that fails to compile is left to the run, which reports it (:func:`_compile`)."""
    with kfn.compiling(""):
        for f in laws:
            try:
                f.compile()
            except Exception:   # numba's errors: _run compiles it again and says why
                pass
        yield


def _run(loop: Any, args: tuple[Any, ...], p: Plan, *, call: bool = True) -> Any:
    """Call the compiled ``loop``, compiling on first use what it needs (announced on
    stderr when it takes more than a second of CPU time). On a cold cache with a
    second core free, a child process compiles the loop (:mod:`planarm._kernels.warm`)
    while this one compiles the law, the reference and the dynamics (for the rk4 loop
    the child compiles the run of a scenario, :func:`.sim.rk4_run`, and this process
    the plant's step and the loop around the run); with the loop in the cache, a
    child started by :func:`_first_use` may be compiling the reference. A user's law
    that numba cannot compile for the law signature is a ConfigError naming it."""
    from ._kernels import warm

    fns = _functions(p, args)
    # the rk4 loop's run of a scenario: on a cold cache a child compiles it while this
    # process compiles the rest and the loop around it (warm.start), so it comes last
    late = [f for f in fns if f.dispatcher is ks._rk4_run]
    fns = [f for f in fns if f not in late]
    if _compiled(loop) and all(f.ready for f in fns + late):
        return loop(*args) if call else None
    name = getattr(loop, "py_func", loop).__name__   # a plain function without the JIT
    if not _compiled(loop):
        warm.start([name], p.sim.plant.P.shape[1])
    with kfn.compiling(f"the {LOOP_NAMES[name]} loop" if not _compiled(loop)
                       and warm.cold(name) else fns[0].label):
        _compile(fns, p.sim.law, p.controller)
        if not _compiled(loop):
            if not late or warm.compiles_loop(name):   # a child compiles the loop:
                warm.wait(name)                        # loaded here
            loop.compile(tuple(_typeof(a) for a in args))
        warm.wait(name)         # rk4: the child compiles its run, the loop is compiled here
        _compile(late, p.sim.law, p.controller)
    return loop(*args) if call else None


def _functions(p: Plan, args: tuple[Any, ...]) -> list[kfn.Fn]:
    """The first-class functions a run of plan ``p`` calls, the loop's arguments
    ``args`` among them. The dynamics last: a child compiling the rk45 loop compiles
    them first (for the run's number of links), so that here they are mostly loaded
    from the cache."""
    return [p.sim.law, p.sim.reference, *[a for a in args if isinstance(a, kfn.Fn)],
            p.sim.contact, p.sim.extras, p.sim.armature, p.sim.stops, *p.sim.plant[2:],
            *p.sim.model[2:]]


def _typeof(a: object) -> Any:
    from numba import typeof

    return typeof(a)


def _compile(fns: Sequence[kfn.Fn], law: kfn.Fn | None, controller: Controller) -> None:
    """Compile (or load) each first-class function of ``fns``; the law's failure is a
    ConfigError naming the controller (:func:`planarm.controllers.base.law_error`)."""
    for f in fns:
        try:
            f.compile()
        except Exception as exc:   # numba's TypingError and friends
            if f is not law:
                raise
            raise ConfigError(law_error(controller, exc)) from None


def _build(arm: PlanarArm, controller: Controller, reference: Reference, model: PlanarArm,
           t: NDArray[np.float64], xs: NDArray[np.float64], tau: NDArray[np.float64],
           ref: NDArray[np.float64], meth: dict[str, Any], experiment: str | None, *,
           poses: bool = False) -> Result:
    """The Result of a run's outputs; ``poses``: the loop recorded the end-effector
    poses of the plant and of the joint reference (columns 2n+2 on of ``ref``)."""
    n = arm.n
    q = xs[:, :n].copy()
    q_ref = ref[:, :n].copy()
    if not len(t):
        x = x_ref = np.empty((0, 3))
    elif poses:
        x = ref[:, 2 * n + 2:2 * n + 5].copy()
        x_ref = (task_reference(reference, model, t) if hasattr(reference, "task")
                 else ref[:, 2 * n + 5:2 * n + 8].copy())
    else:
        x = fk(arm, q)
        x_ref = task_reference(reference, model, t)
    return Result(t=t.copy(), q=q, qd=xs[:, n:2 * n].copy(), tau=tau.copy(), q_ref=q_ref,
                  qd_ref=ref[:, n:2 * n].copy(), x=x, x_ref=x_ref, arm=arm,
                  force=ref[:, 2 * n:2 * n + 2].copy(),
                  theta=xs[:, 3 * n:].copy() if xs.shape[1] > 3 * n else None,
                  controller=controller.describe(), reference=reference.describe(),
                  method=meth, z=xs[:, 2 * n:3 * n].copy(), experiment=experiment,
                  setpoint=reference.is_setpoint)


def _failure(status: int, info: NDArray[np.float64], partial: Result, n: int,
             controller: Controller | None = None, *,
             nonfinite: str = "the state stopped being finite") -> SimulationError:
    t = float(info[1])
    idx = int(info[2])
    if idx < 0 and partial.t.shape[0]:
        idx = n + int(np.argmax(np.abs(partial.qd[-1])))  # the fastest joint
    which = ""
    if 0 <= idx < 3 * n:
        kind = ("angle", "velocity", "integral")[idx // n]
        which = f", joint {idx % n + 1} ({kind})"
    if status == ks.NONFINITE:
        msg = f"{nonfinite} at t = {t:.6g} s{which}"
    elif status == ks.STEP_COLLAPSE:
        msg = (f"the step size collapsed at t = {t:.6g} s{which}: the system is diverging or "
               f"too stiff")
    elif status == ks.BAD_TORQUE:
        name = controller.name if controller is not None else "?"
        msg = (f"the torque of the law {name!r} stopped being finite at t = {t:.6g} s"
               f"{f', joint {idx + 1}' if idx >= 0 else ''}")
    elif status == ks.MAX_STEPS:
        msg = f"more than the allowed number of steps by t = {t:.6g} s{which}"
    else:
        msg = (f"the mass matrix became singular or the reference is undefined "
               f"(unreachable or singular pose) at t = {t:.6g} s")
    return SimulationError(f"simulation failed: {msg}; the partial result up to "
                           f"t = {partial.t[-1] if partial.t.shape[0] else 0.0:.6g} s is "
                           f"attached as .partial", t=t, partial=partial)


# -- many scenarios at once ----------------------------------------------------------------
class BatchResult:
    """Per-scenario metrics of :func:`simulate_batch` (and trajectories when asked).

    Attributes
    ----------
    metrics : dict of ndarray
        ``rms_joint, max_joint, final_joint, peak_torque`` (B, n); ``rms_task,
        max_task, final_task, effort, chattering`` (B,). Same definitions as
        :mod:`planarm.metrics`, accumulated inside the compiled loop.
    status : ndarray (B,) int
        0 where the scenario finished; otherwise it diverged (its metrics are NaN)
        at ``fail_time``.
    fail_time : ndarray (B,)
    t, q, qd, tau, q_ref : ndarray or None
        With ``trajectories=True``: (N,) and (B, N, n).

    Examples
    --------
    Each scenario's metrics are those :func:`simulate` gives it alone:

    >>> import numpy as np, planarm
    >>> from planarm.uncertainty import Variation
    >>> arm = planarm.PlanarArm.seed()
    >>> circle = planarm.experiments.get("circle")
    >>> ctc = planarm.controllers.make("ctc", arm)
    >>> vs = [Variation(payload=m) for m in (0.0, 0.5, 1.0)]
    >>> br = planarm.simulate_batch(arm, [ctc] * 3, circle.reference, 2.0, variations=vs,
    ...                             q0=circle.q0)
    >>> len(br), br.metrics["rms_task"].shape, br.status.tolist()
    (3, (3,), [0, 0, 0])
    >>> one = simulate(arm, ctc, circle.reference, 2.0, variation=vs[2], q0=circle.q0,
    ...                method="rk4")
    >>> bool(np.isclose(br.metrics["rms_task"][2], one.metrics().rms_task, rtol=1e-12))
    True
    """

    def __init__(self, metrics: dict[str, NDArray[np.float64]], status: NDArray[np.int64],
                 fail_time: NDArray[np.float64], t: NDArray[np.float64] | None = None,
                 q: NDArray[np.float64] | None = None, qd: NDArray[np.float64] | None = None,
                 tau: NDArray[np.float64] | None = None,
                 q_ref: NDArray[np.float64] | None = None) -> None:
        self.metrics = metrics
        self.status = status
        self.fail_time = fail_time
        self.t, self.q, self.qd, self.tau, self.q_ref = t, q, qd, tau, q_ref

    def __len__(self) -> int:
        return int(self.status.shape[0])

    def records(self) -> list[dict[str, Any]]:
        """One flat dict per scenario: scalar metrics, joint metrics as ``rms_joint_1``..."""
        out = []
        for b in range(len(self)):
            d: dict[str, Any] = {"status": int(self.status[b])}
            for key, arr in self.metrics.items():
                if arr.ndim == 2:
                    for j in range(arr.shape[1]):
                        d[f"{key}_{j + 1}"] = float(arr[b, j])
                else:
                    d[key] = float(arr[b])
            out.append(d)
        return out

    def __repr__(self) -> str:
        from ._display import batch_repr

        return batch_repr(self)

    def _repr_html_(self) -> str:
        from ._display import batch_html

        return batch_html(self)


def simulate_batch(arm: PlanarArm, controllers: Controller | Sequence[Controller],
                   reference: Reference | Sequence[Reference], t_final: float, *,
                   variations: Sequence[Variation | None] | None = None,
                   q0: ArrayLike | None = None, qd0: ArrayLike | None = None,
                   method: Method = "rk4",
                   control_dt: float = 1e-3, substeps: int = 1, dt_out: float = 0.01,
                   torque_limit: ArrayLike | None = None, trajectories: bool = False,
                   parallel: bool = True,
                   environment: Environment | Sequence[Environment | None] | None = None,
                   max_output_bytes: int = MAX_OUTPUT_BYTES,
                   joint_stops: bool | JointStops = True,
                   max_steps: int = 50_000_000) -> BatchResult:
    """Simulate B scenarios in one compiled call, in parallel over the cores.

    Each scenario has its own controller (law and gains), plant
    (``variations[b].plant(arm)``), disturbances and seed; the controllers'
    model is ``arm`` unless a controller was given its own ``model=``. Metrics are
    accumulated in the loop, so memory stays bounded; time series only with
    ``trajectories=True``.

    Parameters
    ----------
    arm : PlanarArm
        The nominal arm.
    controllers : Controller or sequence of B Controller
        Built-in (compiled) controllers.
    reference : Reference or sequence of B Reference
    t_final : float
    environment : Wall or Obstacle, or sequence of B of them (or None), optional
        What the end effector can touch, as in :func:`simulate`.
    variations : sequence of B Variation, optional
        Default: the nominal plant for every scenario.
    q0, qd0 : array_like (n,) or (B, n), optional
        Default: start on the reference, at rest.
    method : {"rk4"}
        Digital control at ``control_dt`` (the batched loop is fixed-step).
    max_output_bytes : int
        As in :func:`simulate`, per scenario (default 1 GiB); with
        ``trajectories=True`` the B scenarios' trajectories must also fit in this
        machine's memory together (checked before anything runs).
    max_steps : int
        The most RK4 steps a scenario may take (``t_final / control_dt`` times
        ``substeps``; at most 2**53), checked before anything runs, as
        :func:`simulate` checks an rk4 run.
    torque_limit, joint_stops
        As in :func:`simulate`: the arm's ``tau_max`` is the default torque limit,
        and its position limits are joint stops in every scenario (each scenario's
        plant keeps the nominal arm's limits). Scenarios with and without stops run
        in separate compiled calls.

    Returns
    -------
    BatchResult

    Warns
    -----
    ContactStiffnessWarning
        As :func:`simulate` does, when a scenario's contact with its environment was too
        stiff for the RK4 step (:func:`planarm.environment.check_rk4_step`), once for the
        batch, naming the first such scenario and the ``substeps`` that would be stable.
        With ``trajectories=True`` every scenario with an environment is checked on its
        recorded angles and forces; without, the batch records no forces, so the first
        scenario of each distinct environment (at most 8, the stiffest first) is run
        once more alone, recorded, and checked: a probe costing one scenario each.

    Examples
    --------
    >>> import planarm
    >>> from planarm.uncertainty import Variation
    >>> arm = planarm.PlanarArm.seed()
    >>> ctc = planarm.controllers.make("ctc", arm)
    >>> circle = planarm.experiments.get("circle").reference
    >>> br = planarm.simulate_batch(arm, ctc, circle, 1.0,
    ...                             variations=[Variation(payload=p) for p in (0.0, 1.0)])
    >>> br.metrics["rms_task"].shape, bool(br.metrics["rms_task"][1] > br.metrics["rms_task"][0])
    ((2,), True)
    """
    v.check_arm(arm)
    if method != "rk4":
        raise ConfigError(f"method: simulate_batch runs fixed-step digital control, expected "
                          f"'rk4', got {method!r}")
    B = None
    for name, val in (("controllers", controllers), ("reference", reference),
                      ("variations", variations), ("environment", environment)):
        if isinstance(val, (list, tuple)):
            if B is not None and len(val) != B:
                raise ConfigError(f"{name}: expected {B} entries to match the other "
                                  f"arguments, got {len(val)}")
            B = len(val)
    if B is None:
        raise ConfigError("simulate_batch: give a list of controllers, references or "
                          "variations (one per scenario)")
    if B == 0:
        raise ConfigError("simulate_batch: expected at least one scenario, got 0")

    def each(val: Any) -> list[Any]:
        return list(val) if isinstance(val, (list, tuple)) else [val] * B

    ctrls, refs = each(controllers), each(reference)
    vars_ = each(variations) if variations is not None else [None] * B
    envs = each(environment)
    q0s = _rows(arm, "q0", q0, B)
    qd0s = _rows(arm, "qd0", qd0, B)
    n = arm.n
    v.flag("trajectories", trajectories)
    v.flag("parallel", parallel)   # parallel='no' ran in parallel
    # what every scenario shares is checked once, so that its errors name no scenario
    t_final, dt_out = _timing(n, t_final, dt_out, "rk4", control_dt, substeps, None, None,
                              max_output_bytes)[:2]
    if torque_limit is not None:
        _limits(torque_limit, n)
    _limits_mod.resolve(joint_stops, arm)
    if trajectories:   # B scenarios' outputs at once: they must fit together, before any plan
        samples, size = _output_size(t_final, dt_out, n)
        v.fits_memory("trajectories", f"{B:,} scenarios of {samples:.4g} output samples",
                      B * size, "trajectories (trajectories=False keeps every scenario's "
                      "metrics and records none)")
    # one compiling scope (and one stderr line) for all a first batch compiles: the
    # reference (by plan), the loop, the laws and the dynamics
    from ._kernels import warm

    classes = list(dict.fromkeys(type(c) for c in ctrls if isinstance(c, Controller)
                                 and c.compiled))
    with _first_use("rk4_batch", True, n, [cls.kernel() for cls in classes],
                    list(dict.fromkeys(r.kernel for r in refs if isinstance(r, Reference)))):
        for cls in classes:
            if warm.cold(cls.kernel().dispatcher):     # named before anything compiles
                kfn.will_compile(cls.kernel().label)
        plans = []
        for b in range(B):
            c = ctrls[b]
            if isinstance(c, Controller) and not c.compiled:
                raise ConfigError(f"controllers[{b}]: simulate_batch needs compiled controllers; "
                                  f"run a Python controller with simulate()")
            try:
                plans.append(plan(arm, c, refs[b], t_final, q0=None if q0s is None else q0s[b],
                                  qd0=None if qd0s is None else qd0s[b], method="rk4",
                                  dt_out=dt_out, control_dt=control_dt, substeps=substeps,
                                  torque_limit=torque_limit, variation=vars_[b],
                                  environment=envs[b], max_output_bytes=max_output_bytes,
                                  joint_stops=joint_stops))
            except ConfigError as exc:
                raise ConfigError(f"scenario {b}: {exc}") from None
        _check_rk4_steps(t_final, plans[0].method, _max_steps(max_steps), " a scenario")
        t_grid = plans[0].t_grid
        N = t_grid.shape[0]
        meth = plans[0].method
        m = max(p.sim.x0.shape[0] for p in plans)   # adaptive laws carry 3n more states
        R = B if trajectories else 1
        out_t = np.zeros((R, N))
        out_x = np.zeros((R, N if trajectories else 1, m))
        out_tau = np.zeros((R, N if trajectories else 1, n))
        out_ref = np.zeros((R, N if trajectories else 1, ks.ref_cols(n)))
        acc = np.zeros((B, ks.acc_size(n)))
        info = np.zeros((B, 4))
        status = np.zeros(B, dtype=np.int64)
        opts = (float(t_grid[-1]), float(meth["dt_out"]), float(meth["control_dt"]),
                int(meth["substeps"]), bool(trajectories))
        # one compiled call per (law, reference, environment, extras): the first-class
        # functions of the call
        groups: dict[tuple[int, ...], list[int]] = {}
        for b, p in enumerate(plans):
            groups.setdefault((id(p.sim.law), id(p.sim.reference), id(p.sim.contact),
                               id(p.sim.extras), id(p.sim.armature), id(p.sim.stops)),
                              []).append(b)
        stacks = [(idx, _stack([plans[b] for b in idx], m)) for idx in groups.values()]
        if len(stacks) > 1 and not _compiled(ks.rk4_batch):
            # on a first use, every call's functions (laws, plant steps, ...) before the
            # first call waits for the loop, which a child may be compiling meanwhile
            for idx, sb in stacks:
                p = plans[idx[0]]
                _compile(_functions(p, ks.rk4_steps(sb)), p.sim.law, p.controller)
        for idx, sb in stacks:
            rows = np.array(idx)
            orows = rows if trajectories else np.zeros(1, dtype=np.int64)
            g_t, g_x, g_tau, g_ref = (out_t[orows], out_x[orows], out_tau[orows], out_ref[orows])
            g_acc, g_info = acc[rows], info[rows]
            g_status = np.zeros(len(idx), dtype=np.int64)
            _run_batch(sb, opts, (g_t, g_x, g_tau, g_ref, g_acc, g_info, g_status),
                       plans[idx[0]], parallel)
            acc[rows], info[rows], status[rows] = g_acc, g_info, g_status
            if trajectories:
                out_t[rows], out_x[rows], out_tau[rows], out_ref[rows] = g_t, g_x, g_tau, g_ref
    # a contact too stiff for the rk4 step, as simulate warns (ContactStiffnessWarning)
    _check_batch_rk4_step(arm, plans, envs, meth, opts, m, info, out_t if trajectories else None,
                          out_x, out_ref)
    metrics = _finish_metrics(acc, n, N, float(t_grid[-1]))
    bad = status != ks.OK
    for arr in metrics.values():
        arr[bad] = np.nan
    res = BatchResult(metrics, status, np.where(bad, info[:, 1], np.nan))
    if trajectories:
        res.t = t_grid
        res.q = out_x[:, :, :n]
        res.qd = out_x[:, :, n:2 * n]
        res.tau = out_tau
        res.q_ref = out_ref[:, :, :n]
    return res


#: simulate_batch without trajectories: at most this many probe runs (one scenario each)
#: to check the contacts' stability
BATCH_PROBES = 8


def _check_batch_rk4_step(arm: PlanarArm, plans: list[Plan], envs: list[Environment | None],
                          meth: dict[str, Any], opts: tuple[float, float, float, int, bool],
                          m: int, info: NDArray[np.float64], out_t: NDArray[np.float64] | None,
                          out_x: NDArray[np.float64], out_ref: NDArray[np.float64]) -> None:
    """:func:`.environment.check_rk4_step` for a batch: one ContactStiffnessWarning naming
    the first scenario whose contact was too stiff for the rk4 step.

    With trajectories (``out_t`` given), every scenario with an environment is checked
    on its own recorded angles and contact forces. Without, the batch recorded neither:
    the first scenario of each distinct environment (at most :data:`BATCH_PROBES`, the
    stiffest first) is run again alone with its outputs recorded, a probe costing one
    scenario, and checked; the other scenarios sharing that environment are judged by
    it (their plants and gains differ, their contact forces a little)."""
    import warnings

    from .environment import ContactStiffnessWarning

    touched = [b for b, e in enumerate(envs) if e is not None]
    if not touched:
        return
    n = arm.n
    if out_t is None:
        first: dict[str, int] = {}
        for b in touched:
            first.setdefault(repr(envs[b]), b)
        on = {b: e for b, e in enumerate(envs) if e is not None}
        touched = sorted(first.values(), key=lambda b: (-on[b].stiffness, -on[b].damping,
                                                        -on[b].friction, b))[:BATCH_PROBES]
    found = []
    for b in touched:
        p = plans[b]
        if out_t is None:        # the probe: scenario b alone, recorded
            mb = p.sim.x0.shape[0]
            N = p.t_grid.shape[0]
            outs = (np.zeros((1, N)), np.zeros((1, N, mb)), np.zeros((1, N, n)),
                    np.zeros((1, N, ks.ref_cols(n))), np.zeros((1, ks.acc_size(n))),
                    np.zeros((1, 4)), np.zeros(1, dtype=np.int64))
            _run_batch(_stack([p], mb), (*opts[:4], True), outs, p, False)
            done, xs, ref = int(outs[5][0, 0]), outs[1][0], outs[3][0]
        else:
            done, xs, ref = int(info[b, 0]), out_x[b], out_ref[b]
        run = _Probe(p.t_grid[:done], xs[:done, :n], ref[:done, 2 * n:2 * n + 2], meth)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ContactStiffnessWarning)
            # a _Probe holds the four fields of a Result that check_rk4_step reads
            check_rk4_step(envs[b], p.plant, run)  # type: ignore[arg-type]
        found += [(b, w.message) for w in caught
                  if issubclass(w.category, ContactStiffnessWarning)]
    if found:
        b, msg = found[0]
        more = f" (and {len(found) - 1} more scenarios)" if len(found) > 1 else ""
        how = "" if out_t is not None else ", checked on a probe run of it alone"
        warnings.warn(ContactStiffnessWarning(f"scenario {b}{more}{how}: {msg}"), stacklevel=3)


class _Probe(NamedTuple):
    """What :func:`.environment.check_rk4_step` reads of a Result."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    force: NDArray[np.float64]
    method: dict[str, Any]


def _run_batch(sb: ks.SimBatch, opts: tuple[float, float, float, int, bool],
               outs: tuple[NDArray[Any], ...], first: Plan, parallel: bool) -> None:
    """Run the scenarios of ``sb``: in ``numba.get_num_threads()`` threads over
    contiguous ranges (the compiled loop releases the GIL), or in this thread."""
    import numba

    B = sb.x0.shape[0]
    threads = min(B, numba.get_num_threads()) if parallel else 1
    bounds = np.linspace(0, B, threads + 1).round().astype(int)
    n = sb.Pp.shape[2]
    delay = int(sb.aopt[:, ks.AOPT_DELAY].max())   # the longest delay line of the batch
    steps = (*ks.rk4_steps(sb), ks.rk4_run())
    args = [(sb, int(lo), int(hi), *opts, *outs, *ks.alloc(n, delay, round(opts[0] / opts[2])),
             *steps) for lo, hi in zip(bounds[:-1], bounds[1:])]
    _run(ks.rk4_batch, args[0], first, call=False)
    if threads == 1:
        ks.rk4_batch(*args[0])
        return
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(lambda a: ks.rk4_batch(*a), args))


def _stack(plans: list[Plan], m: int) -> ks.SimBatch:
    """The :class:`SimBatch` of plans that share their law, reference, environment,
    extras and armature functions; states padded to ``m``, tables to the largest."""

    one = len(plans) == 1    # simulate's batch of one: views where they type alike

    def alone(a: ArrayLike) -> NDArray[np.float64]:
        a = np.asarray(a, dtype=np.float64)
        if not (a.flags.c_contiguous and a.flags.writeable):   # as np.stack's copy types
            a = np.array(a, order="C")
        return a[None]

    def stack(get: Callable[[Plan], ArrayLike]) -> NDArray[np.float64]:
        if one:
            return alone(get(plans[0]))
        return np.ascontiguousarray(np.stack([np.asarray(get(p), dtype=np.float64)
                                              for p in plans]))

    def padded(arrs: list[NDArray[np.float64]]) -> NDArray[np.float64]:
        if one:
            return alone(arrs[0])
        shape = tuple(max(a.shape[d] for a in arrs) for d in range(arrs[0].ndim))
        out = np.zeros((len(arrs),) + shape)
        for b, a in enumerate(arrs):
            out[(b,) + tuple(slice(0, s) for s in a.shape)] = a
        return out

    s0 = plans[0].sim
    x0 = np.zeros((len(plans), m))
    for b, p in enumerate(plans):
        x0[b, :p.sim.x0.shape[0]] = p.sim.x0
    return ks.SimBatch(s0.plant, s0.model, stack(lambda p: p.sim.plant.P),
                       np.array([p.sim.plant.g for p in plans]),
                       stack(lambda p: p.sim.model.P), np.array([p.sim.model.g for p in plans]),
                       s0.law, padded([p.sim.G for p in plans]), s0.reference,
                       padded([p.sim.rp for p in plans]), padded([p.sim.rt for p in plans]),
                       s0.circle, stack(lambda p: p.sim.tlim), s0.contact, s0.extras,
                       stack(lambda p: p.sim.U),
                       stack(lambda p: p.sim.uopt), padded([p.sim.dsin for p in plans]), x0,
                       s0.armature, stack(lambda p: p.sim.act), stack(lambda p: p.sim.aopt),
                       s0.stops, stack(lambda p: p.sim.js), s0.has_stops)


def _rows(arm: PlanarArm, name: str, value: ArrayLike | None,
          B: int) -> NDArray[np.float64] | None:
    if value is None:
        return None
    a = v.numbers(name, value, f"numbers of shape ({arm.n},) or ({B}, {arm.n})", strict=False)
    if a.ndim == 1:
        a = np.broadcast_to(a, (B, a.shape[0]))
    if a.shape != (B, arm.n):
        raise ConfigError(f"{name}: expected shape ({arm.n},) or ({B}, {arm.n}), got {a.shape}")
    return a


def _finish_metrics(acc: NDArray[np.float64], n: int, N: int,
                    T: float) -> dict[str, NDArray[np.float64]]:
    b = 5 * n
    cnt = acc[:, b + 6]
    return {
        "rms_joint": np.sqrt(acc[:, :n] / cnt[:, None]),
        "rms_task": np.sqrt(acc[:, b] / cnt),
        "max_joint": acc[:, n:2 * n].copy(),
        "max_task": acc[:, b + 1].copy(),
        "final_joint": acc[:, 2 * n:3 * n].copy(),
        "final_task": acc[:, b + 2].copy(),
        "effort": acc[:, b + 3].copy(),
        "peak_torque": acc[:, 3 * n:4 * n].copy(),
        "chattering": acc[:, b + 4] / T if T > 0 else np.zeros(acc.shape[0]),
    }
