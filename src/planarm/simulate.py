r"""Closed-loop simulation of a planar arm under a controller and a reference.

The path of a simulation: :func:`simulate` validates its inputs once, packs the
plant, the controller's model, gains and reference into float64 arrays, and
calls one compiled loop in :mod:`planarm._kernels.sim`:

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

from typing import Literal

import numpy as np

from . import _validate as v
from ._kernels import sim as ks
from .controllers.base import Controller
from .errors import ConfigError, SimulationError
from .kinematics import fk
from .model import PlanarArm
from .reference import Reference, task_reference
from .result import Result

__all__ = ["simulate"]

Method = Literal["rk45", "rk4"]


def _grid(t_final: float, dt_out: float) -> np.ndarray:
    steps = t_final / dt_out
    n_steps = int(round(steps))
    if n_steps < 1 or abs(steps - n_steps) > 1e-9 * max(1.0, steps):
        raise ConfigError(f"dt_out: expected t_final ({t_final:g} s) to be a whole number of "
                          f"output steps, got t_final / dt_out = {steps:.6g}")
    t = np.arange(n_steps + 1) * dt_out
    t[-1] = t_final
    return t


def _limits(torque_limit, n: int) -> np.ndarray:
    if torque_limit is None:
        return np.full(n, np.inf)
    a = np.array(torque_limit, dtype=np.float64).reshape(-1)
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
             q0=None, qd0=None, method: Method = "rk45", dt_out: float = 0.01,
             control_dt: float | None = None, substeps: int = 1, torque_limit=None,
             rtol: float = 1e-9, atol: float = 1e-11, max_steps: int = 50_000_000,
             experiment: str | None = None) -> Result:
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
        Actuator saturation [N m], symmetric.
    rtol, atol : float
        ``rk45`` tolerances on ``[q, qd]``. The defaults keep the metrics to
        well below their 4th significant digit.
    max_steps : int
        Guard on the number of integrator steps.

    Returns
    -------
    Result

    Raises
    ------
    SimulationError
        When the state stops being finite, the step size collapses, or the mass
        matrix becomes singular; ``exc.t`` is the time and ``exc.partial`` the
        Result up to it. Never returns NaN silently.

    Examples
    --------
    >>> import numpy as np, planarm
    >>> arm = planarm.PlanarArm.seed()
    >>> ctrl = planarm.controllers.GravityCompensation()
    >>> q0 = np.deg2rad([14.0, 5.0, -9.0])
    >>> res = planarm.simulate(arm, ctrl, planarm.reference.Hold(q0), 5.0)
    >>> bool(np.max(np.abs(res.q - q0)) < 1e-9)
    True
    """
    v.check_arm(arm)
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller: expected a planarm.controllers.Controller, got "
                          f"{type(controller).__name__}")
    if not isinstance(reference, Reference):
        raise ConfigError(f"reference: expected a planarm.reference.Reference, got "
                          f"{type(reference).__name__}")
    v.choice("method", method, ("rk45", "rk4"))
    t_final = v.finite_scalar("t_final", t_final, positive=True)
    dt_out = v.finite_scalar("dt_out", dt_out, positive=True)
    t_grid = _grid(t_final, dt_out)
    n = arm.n
    model = controller.model_for(arm)
    rp, rt = reference.pack(model)
    tlim = _limits(torque_limit, n)
    if q0 is None:
        q0 = reference.initial_state(model)
    q0 = v.states(arm, "q0", q0)
    if not q0[1]:
        raise ConfigError(f"q0: expected shape ({n},), got {q0[0].shape}")
    qd0 = np.zeros(n) if qd0 is None else v.states(arm, "qd0", qd0)[0][0]
    x0 = np.concatenate([q0[0][0], qd0, np.zeros(n)])
    meth = {"method": method}
    if method == "rk45":
        rtol = v.finite_scalar("rtol", rtol, positive=True)
        atol = v.finite_scalar("atol", atol, positive=True)
        meth |= {"rtol": rtol, "atol": atol}
    else:
        control_dt = 1e-3 if control_dt is None else v.finite_scalar(
            "control_dt", control_dt, positive=True)
        ratio = dt_out / control_dt
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ConfigError(f"control_dt: expected dt_out ({dt_out:g} s) to be a whole "
                              f"number of control periods, got dt_out / control_dt = {ratio:.6g}")
        if int(substeps) != substeps or substeps < 1:
            raise ConfigError(f"substeps: expected an integer >= 1, got {substeps!r}")
        substeps = int(substeps)
        meth |= {"control_dt": control_dt, "substeps": substeps}
    if control_dt is not None and method == "rk45":
        raise ConfigError("control_dt: only used with method='rk4' (digital control); "
                          "rk45 evaluates the controller continuously")

    N = t_grid.shape[0]
    out_t = np.empty(N)
    out_x = np.empty((N, 3 * n))
    out_tau = np.empty((N, n))
    out_ref = np.empty((N, 2 * n))
    info = np.zeros(4)
    if controller.compiled:
        K, opt = controller.pack(n)
        args = (arm.params, arm.gravity, controller.code, K, opt, model.params, model.gravity,
                reference.code, rp, rt, tlim, x0, t_final, dt_out)
        if method == "rk45":
            status = ks.run_rk45(*args, rtol, atol, np.inf, int(max_steps),
                                 out_t, out_x, out_tau, out_ref, info)
        else:
            status = ks.run_rk4(*args, control_dt, substeps, out_t, out_x, out_tau, out_ref,
                                info)
    else:
        from ._python_loop import run_python

        status = run_python(arm, controller, model, reference, rp, rt, tlim, x0, t_grid,
                            method, rtol, atol, control_dt, substeps, out_t, out_x, out_tau,
                            out_ref, info)
    meth["steps"] = int(info[3])

    n_done = int(info[0])
    result = _build(arm, controller, reference, model, out_t[:n_done], out_x[:n_done],
                    out_tau[:n_done], out_ref[:n_done], meth, experiment)
    if status != ks.OK:
        raise _failure(status, info, result, n)
    return result


def _build(arm, controller, reference, model, t, xs, tau, ref, meth, experiment) -> Result:
    n = arm.n
    q = xs[:, :n].copy()
    q_ref = ref[:, :n].copy()
    x = fk(arm, q) if len(t) else np.empty((0, 3))
    x_ref = task_reference(reference, model, t) if len(t) else np.empty((0, 3))
    return Result(t=t.copy(), q=q, qd=xs[:, n:2 * n].copy(), tau=tau.copy(), q_ref=q_ref,
                  qd_ref=ref[:, n:].copy(), x=x, x_ref=x_ref, arm=arm,
                  controller=controller.describe(), reference=reference.describe(),
                  method=meth, z=xs[:, 2 * n:].copy(), experiment=experiment)


def _failure(status, info, partial: Result, n) -> SimulationError:
    t = float(info[1])
    idx = int(info[2])
    if idx < 0 and partial.t.shape[0]:
        idx = n + int(np.argmax(np.abs(partial.qd[-1])))  # the fastest joint
    which = ""
    if 0 <= idx < 3 * n:
        kind = ("angle", "velocity", "integral")[idx // n]
        which = f", joint {idx % n + 1} ({kind})"
    if status == ks.NONFINITE:
        msg = f"the state stopped being finite at t = {t:.6g} s{which}"
    elif status == ks.STEP_COLLAPSE:
        msg = f"the step size collapsed at t = {t:.6g} s{which}: the system is diverging or too stiff"
    elif status == ks.MAX_STEPS:
        msg = f"more than the allowed number of steps by t = {t:.6g} s{which}"
    else:
        msg = (f"the mass matrix became singular or the reference is undefined "
               f"(unreachable or singular pose) at t = {t:.6g} s")
    return SimulationError(f"simulation failed: {msg}; the partial result up to "
                           f"t = {partial.t[-1] if partial.t.shape[0] else 0.0:.6g} s is "
                           f"attached as .partial", t=t, partial=partial)
