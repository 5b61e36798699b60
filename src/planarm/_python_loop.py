"""The slow path of :func:`planarm.simulate`: users' Python controllers.

Same semantics as the compiled loops (continuous control with ``rk45``, zero-order
hold with ``rk4``), integrated by SciPy's ``solve_ivp`` (RK45) or a Python RK4 loop.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ._kernels import planar as kp
from ._kernels import sim as ks
from .errors import ConfigError


def run_python(arm, controller, model, reference, rp, rt, tlim, x0, t_grid, method, rtol, atol,
               control_dt, substeps, out_t, out_x, out_tau, out_ref, info) -> int:
    n = arm.n
    P, g = arm.params, arm.gravity
    w = np.empty(kp.work_shape(n))
    qdd = np.empty(n)
    model_P = np.array(model.params)
    rbuf = np.empty((1, 3, n))
    rp = np.ascontiguousarray(rp, dtype=np.float64)
    rt = np.ascontiguousarray(rt, dtype=np.float64)

    def ref_at(t):
        if reference.kernel(rp, rt, model_P, float(t), 1.0, rbuf) >= 0:
            raise _Stop(ks.SINGULAR, t)
        return rbuf[0, 0].copy(), rbuf[0, 1].copy(), rbuf[0, 2].copy()

    def law(t, q, qd):
        r = ref_at(t)
        tau = np.asarray(controller.compute(t, q.copy(), qd.copy(), *r), dtype=np.float64)
        if tau.shape != (n,):
            raise ConfigError(f"{controller.name}: compute() must return {n} torques, "
                              f"got shape {tau.shape}")
        return np.clip(tau, -tlim, tlim), r

    def accel(q, qd, tau, t):
        x = np.concatenate([q, qd])
        bad = np.nonzero(~np.isfinite(x))[0]
        if bad.size:
            raise _Stop(ks.NONFINITE, t, int(bad[0]))
        if not kp.forward_dynamics(P, g, np.ascontiguousarray(q), np.ascontiguousarray(qd),
                                   np.ascontiguousarray(tau), qdd, w):
            raise _Stop(ks.SINGULAR, t)
        return qdd.copy()

    def record(i, t, x, tau, r):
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
            def f(t, x):
                tau, _ = law(t, x[:n], x[n:])
                return np.concatenate([x[n:], accel(x[:n], x[n:], tau, t)])

            # one solve_ivp per output interval, so that the outputs are integrator
            # points (as in the compiled loop) and a failure keeps what came before it
            x = x0[:2 * n].copy()
            tau, r = law(t_grid[0], x[:n], x[n:])
            record(0, t_grid[0], x, tau, r)
            nfev = 0
            for i in range(1, t_grid.shape[0]):
                sol = solve_ivp(f, (t_grid[i - 1], t_grid[i]), x, method="RK45", rtol=rtol,
                                atol=atol)
                nfev += sol.nfev
                if not sol.success:
                    info[1] = sol.t[-1]
                    info[2] = -1
                    return ks.STEP_COLLAPSE
                x = sol.y[:, -1]
                tau, r = law(t_grid[i], x[:n], x[n:])
                record(i, t_grid[i], x, tau, r)
            info[3] = nfev
            return ks.OK
        x = x0[:2 * n].copy()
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
                def f(xx):
                    return np.concatenate([xx[n:], accel(xx[:n], xx[n:], tau, t)])
                k1 = f(x)
                k2 = f(x + 0.5 * h * k1)
                k3 = f(x + 0.5 * h * k2)
                k4 = f(x + h * k3)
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


class _Stop(Exception):
    def __init__(self, status, t, index=-1):
        super().__init__(status)
        self.status = status
        self.t = t
        self.index = index
