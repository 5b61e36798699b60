"""The slow path of :func:`planarm.simulate`: users' Python controllers.

Same semantics as the compiled loops (continuous control with ``rk45``, zero-order
hold with ``rk4``), integrated by SciPy's RK45 (stepped here, one solver per output
interval, as ``solve_ivp`` would) or a Python RK4 loop.

Every loop ends: a state or torque that stops being finite, a step size that collapses
(below ``1e-13 max(1, |t|)``, the compiled loop's test) and more than ``max_steps``
attempts (an attempt is six evaluations of the dynamics, rejected steps included) each
return a status code that :func:`planarm.simulate` turns into a SimulationError naming
the time and the joint.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import RK45

from ._kernels import planar as kp
from ._kernels import sim as ks
from .controllers.base import checked_torques, require_compute

if TYPE_CHECKING:
    from .controllers import Controller
    from .model import PlanarArm
    from .reference import Reference

#: float64 arrays (states, outputs, the packed reference)
_A = NDArray[np.float64]
_Ref = tuple[_A, _A, _A]

#: evaluations of the dynamics per RK45 attempt (six stages, the last one reused)
_EVALS_PER_ATTEMPT = 6


def run_python(arm: PlanarArm, controller: Controller, model: PlanarArm, reference: Reference,
               rp: _A, rt: _A, tlim: _A, x0: _A, t_grid: _A, method: str, rtol: float,
               atol: float, control_dt: float | None, substeps: int, out_t: _A, out_x: _A,
               out_tau: _A, out_ref: _A, info: _A, *,
               max_steps: int | None = None) -> int:
    require_compute(controller)
    n = arm.n
    P, g = arm.params, arm.gravity
    w = np.empty(kp.work_shape(n))
    qdd = np.empty(n)
    model_P = np.array(model.params)
    rbuf = np.empty((1, 3, n))
    rp = np.ascontiguousarray(rp, dtype=np.float64)
    rt = np.ascontiguousarray(rt, dtype=np.float64)

    def ref_at(t: float) -> _Ref:
        if reference.kernel(rp, rt, model_P, float(t), 1.0, rbuf) >= 0:
            raise _Stop(ks.SINGULAR, t)
        return rbuf[0, 0].copy(), rbuf[0, 1].copy(), rbuf[0, 2].copy()

    def law(t: float, q: _A, qd: _A, stage: bool = False) -> tuple[_A, _Ref]:
        # a non-finite torque ends the run, except at an RK45 stage: a trial point, where
        # the non-finite derivative makes the solver reject the step and shrink it (as
        # in the compiled loop); a step that shrinks to nothing is a STEP_COLLAPSE
        r = ref_at(t)
        tau = checked_torques(controller, controller.compute(t, q.copy(), qd.copy(), *r), n, t)
        finite = np.isfinite(tau)
        if not stage and not finite.all():
            raise _Stop(ks.BAD_TORQUE, t, int(np.argmin(finite)))
        return np.clip(tau, -tlim, tlim), r

    def accel(q: _A, qd: _A, tau: _A, t: float) -> _A:
        x = np.concatenate([q, qd])
        bad = np.nonzero(~np.isfinite(x))[0]
        if bad.size:
            raise _Stop(ks.NONFINITE, t, int(bad[0]))
        if not kp.forward_dynamics(P, g, np.ascontiguousarray(q), np.ascontiguousarray(qd),
                                   np.ascontiguousarray(tau), qdd, w):
            raise _Stop(ks.SINGULAR, t)
        return qdd.copy()

    def check_start(t: float, x: _A, tau: _A) -> None:
        # the derivative where a solver starts must be finite: with an overflowing one
        # (C(q, qd) qd at qd = 1e300) its first step would be NaN, and so its times
        d = np.concatenate([x[n:], accel(x[:n], x[n:], tau, t)])
        bad = np.nonzero(~np.isfinite(d))[0]
        if bad.size:
            raise _Stop(ks.NONFINITE, t, int(bad[0]))

    def record(i: int, t: float, x: _A, tau: _A, r: _Ref) -> None:
        out_t[i] = t
        out_x[i, :2 * n] = x[:2 * n]
        out_x[i, 2 * n:] = 0.0
        out_tau[i] = tau
        out_ref[i, :n] = r[0]
        out_ref[i, n:2 * n] = r[1]
        out_ref[i, 2 * n:] = 0.0     # no environment on this path
        info[0] = i + 1

    try:
        if method == "rk45":
            n_int = t_grid.shape[0] - 1
            # two evaluations per solver start (the initial step's), six per attempt
            budget = (None if max_steps is None
                      else _EVALS_PER_ATTEMPT * int(max_steps) + 2 * n_int)
            evals = [0]

            def f(t: float, x: _A) -> _A:
                evals[0] += 1
                if budget is not None and evals[0] > budget:
                    raise _Stop(ks.MAX_STEPS, t, _fastest(x, n))
                tau, _ = law(t, x[:n], x[n:], stage=True)
                return np.concatenate([x[n:], accel(x[:n], x[n:], tau, t)])

            # one solver per output interval, so that the outputs are integrator points
            # (as in the compiled loop) and a failure keeps what came before it
            x = x0[:2 * n].copy()
            tau, r = law(t_grid[0], x[:n], x[n:])
            record(0, t_grid[0], x, tau, r)
            steps = 0
            for i in range(1, t_grid.shape[0]):
                check_start(t_grid[i - 1], x, tau)
                solver = RK45(f, t_grid[i - 1], x, t_grid[i], rtol=rtol, atol=atol)
                while solver.status == "running":
                    solver.step()
                    steps += 1
                    if solver.status == "failed" or (
                            solver.status == "running"
                            and not solver.step_size >= 1e-13 * max(1.0, abs(solver.t))):
                        info[1] = solver.t
                        info[2] = _fastest(solver.y, n)
                        return ks.STEP_COLLAPSE
                x = solver.y.copy()
                tau, r = law(t_grid[i], x[:n], x[n:])
                record(i, t_grid[i], x, tau, r)
            info[3] = steps
            return ks.OK
        x = x0[:2 * n].copy()
        assert control_dt is not None   # an rk4 plan always has one
        per_out = int(round((t_grid[1] - t_grid[0]) / control_dt))
        ticks = int(round(t_grid[-1] / control_dt))
        h = control_dt / substeps
        for tick in range(ticks + 1):
            t = tick * control_dt
            tau, r = law(t, x[:n], x[n:])
            if tick % per_out == 0:
                record(tick // per_out, t, x, tau, r)
            if tick == ticks:
                break
            for _ in range(substeps):
                def deriv(xx: _A) -> _A:
                    return np.concatenate([xx[n:], accel(xx[:n], xx[n:], tau, t)])
                k1 = deriv(x)
                k2 = deriv(x + 0.5 * h * k1)
                k3 = deriv(x + 0.5 * h * k2)
                k4 = deriv(x + h * k3)
                x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
                if not np.all(np.isfinite(x)):
                    info[1] = t
                    info[2] = int(np.argmax(~np.isfinite(x)))
                    return ks.NONFINITE
        info[3] = ticks * substeps
        return ks.OK
    except _Stop as stop:
        info[1] = stop.t
        info[2] = stop.index
        return stop.status


def _fastest(x: _A, n: int) -> int:
    """The state index (n + joint) of the fastest joint of ``x``, where a diverging run
    is heading (NaN counts as fastest)."""
    qd = np.abs(np.asarray(x[n:2 * n], dtype=np.float64))
    return n + int(np.argmax(np.where(np.isnan(qd), np.inf, qd)))


class _Stop(Exception):
    def __init__(self, status: int, t: float, index: int = -1) -> None:
        super().__init__(status)
        self.status = status
        self.t = t
        self.index = index
