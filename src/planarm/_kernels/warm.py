"""First-run compilation of the simulation kernels on two cores. Private.

numba compiles in the calling thread. On a cold cache (a fresh install) the
continuous-time simulator :func:`.sim.run_rk45` costs over 20 s of compilation,
two thirds of it in :func:`.sim.control` (every control law; the task-space laws
alone about 7 s). :func:`compile_simulator` starts a child process that compiles
``task_control`` and then ``control`` into numba's on-disk cache while this
process compiles the reference, the plant, the recording, the adaptive law (which the child's
``control`` then loads from the cache, if it is there in time) and whatever else
the caller needs next (``also``); when both are done, compiling ``run_rk45``
finds ``control`` in the cache. With a warm cache, one core or
``NUMBA_DISABLE_JIT`` it does nothing.

The wrappers below call each kernel with the argument types the integrators
use (slices of the :func:`.sim.alloc` buffers, a read-only ``PlanarArm.params``),
so the cached signatures are the ones later looked up
(``tests/test_kernels_warm.py``).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numba as nb
import numpy as np

from . import sim

_wrap = nb.njit(nogil=True, boundscheck=False, _nrt=False)


@_wrap
def _control_as_integrated(x, code, K, opt, Pm, gm, tlim, vec, zb, wc, cs):
    n = Pm.shape[1]
    csq = cs[0:2]
    sim.angles_cs(x, n, csq)
    sim.control(code, K, opt, Pm, gm, x[:n], x[n:2 * n], csq, vec[0], vec[1], vec[2],
                x[2 * n:], tlim, vec[3], zb, wc, vec[5])


@_wrap
def _task_control_as_integrated(x, code, K, opt, Pm, gm, vec, wc):
    n = Pm.shape[1]
    sim.task_control(code, K, opt, Pm, gm, x[:n], x[n:2 * n], vec[0], vec[1], vec[2], vec[3],
                     wc, vec[5])


@_wrap
def _adaptive_as_integrated(x, K, Pm, gm, vec, zb, wc):
    n = Pm.shape[1]
    sim.adaptive(K, Pm, gm, x[:n], x[n:2 * n], vec[0], vec[1], vec[2], x[2 * n:], vec[3], zb,
                 wc)


@_wrap
def _rest_as_integrated(x, Pp, gp, U, uopt, dsin, rcode, rp, rt, vec, ws, out_t, out_x,
                        out_tau, out_ref):
    n = Pp.shape[1]
    sim.reference(rcode, rp, rt, Pp, 0.0, vec[0], vec[1], vec[2])
    sim.plant_accel(Pp, gp, U, uopt, dsin, 0.0, x[:n], x[n:2 * n], vec[3], vec[6], ws, vec[7])
    sim._record(np.int64(0), 0.0, x, n, vec, out_t, out_x, out_tau, out_ref, Pp, uopt, ws)
    return sim._finite(x, 2 * n)


def _arguments():
    """Arguments shaped as :func:`planarm.simulate` packs them for the report's arm."""
    from ..controllers import ComputedTorque
    from ..model import PlanarArm
    from ..reference import Setpoint

    arm = PlanarArm.seed()
    n = arm.n
    ctrl = ComputedTorque(kp=np.ones(n), kv=np.ones(n))
    K, opt = ctrl.pack(n)
    ref = Setpoint(np.zeros(n))
    rp, rt = ref.pack(arm)
    work = sim.alloc(n)
    m = 2 * n
    x = work[6][:m]   # xs, the stage buffer
    x[:] = 0.0
    return dict(arm=arm, ctrl=ctrl, K=K, opt=opt, rp=rp, rt=rt, work=work, x=x,
                U=np.zeros((8, n)), uopt=np.zeros(12), dsin=np.zeros((1, 3, n)),
                tlim=np.full(n, np.inf), out_t=np.empty(1), out_x=np.empty((1, m)),
                out_tau=np.empty((1, n)), out_ref=np.empty((1, 2 * n + 2)))


def compile_control() -> None:
    """Compile (or load) :func:`.sim.control` for the integrators' argument types, its
    task-space laws first (the child's share, while the parent compiles the rest)."""
    a = _arguments()
    ws, wc, vec, zb = a["work"][:4]
    _task_control_as_integrated(a["x"], sim.CARTESIAN, a["K"], a["opt"], a["arm"].params,
                                a["arm"].gravity, vec, wc)
    _control_as_integrated(a["x"], a["ctrl"].code, a["K"], a["opt"], a["arm"].params,
                           a["arm"].gravity, a["tlim"], vec, zb, wc, a["work"][8])


def compile_rest() -> None:
    """Compile (or load) the reference, plant and recording kernels of the integrators
    and the adaptive law (which ``control`` then finds in the cache)."""
    a = _arguments()
    ws, wc, vec, zb = a["work"][:4]
    _rest_as_integrated(a["x"], a["arm"].params, a["arm"].gravity, a["U"], a["uopt"],
                        a["dsin"], 0, a["rp"], a["rt"], vec, ws, a["out_t"], a["out_x"],
                        a["out_tau"], a["out_ref"])
    _adaptive_as_integrated(a["x"], a["K"], a["arm"].params, a["arm"].gravity, vec, zb, wc)


def _cold() -> bool:
    """True when ``control`` has no usable entry in numba's on-disk cache."""
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return False
    try:
        return not sim.control._cache._cache_file._load_index()
    except Exception:   # numba internals moved: behave as on a warm cache
        return False


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def compile_simulator(also=()) -> bool:
    """Compile the simulation kernels, ``control`` in a child process when the cache is
    cold and a second core is free, then run each callable of ``also`` here while it
    works. Returns True when a child was used. Errors in the child are not fatal:
    whatever it did not cache is compiled here as usual."""
    child = None
    if _cold() and _cores() >= 2:
        try:
            child = subprocess.Popen([sys.executable, "-m", "planarm._kernels.warm"],
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        except OSError:
            child = None
    try:
        compile_rest()
        for fn in also:
            fn()
    finally:
        if child is not None:
            child.wait()
    return child is not None


if __name__ == "__main__":
    compile_control()
