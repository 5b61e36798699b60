"""First-run compilation of the simulation kernels on two cores. Private.

numba compiles in the calling thread. On a cold cache (a fresh install) the
continuous-time simulator :func:`.sim.run_rk45` costs over 20 s of compilation,
two thirds of it in :func:`.sim.control` (every control law; the task-space laws
alone about 7 s). :func:`compile_simulator` starts a child process that compiles
``task_control`` and then ``control`` into numba's on-disk cache while this
process compiles the reference, the plant, the recording and the adaptive law
(which the child's ``control`` then loads from the cache, if it is there in time)
and whatever else the caller needs next (``also``); when both are done, compiling
``run_rk45`` finds ``control`` in the cache. Both save to the cache under a lock
(:func:`locked_cache_saves`). With a warm cache, one core or ``NUMBA_DISABLE_JIT``
no child is started.

Each kernel is called from Python (not from a jitted wrapper: numba links and
optimises every callee's code again into each caller, so a wrapper would add
seconds) with the argument types the integrators use (slices of the
:func:`.sim.alloc` buffers, a read-only ``PlanarArm.params``, int64 indices), so
the cached signatures are the ones later looked up (``tests/test_kernels_warm.py``).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys

import numpy as np

from . import sim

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
    x, n, Pm, gm = a["x"], a["arm"].n, a["arm"].params, a["arm"].gravity
    cs = a["work"][8][0:2]
    sim.angles_cs(x, n, cs)
    sim.task_control(sim.CARTESIAN, a["K"], a["opt"], Pm, gm, x[:n], x[n:2 * n], vec[0],
                     vec[1], vec[2], vec[3], wc, vec[5])
    sim.control(a["ctrl"].code, a["K"], a["opt"], Pm, gm, x[:n], x[n:2 * n], cs, vec[0],
                vec[1], vec[2], x[2 * n:], a["tlim"], vec[3], zb, wc, vec[5])


def compile_rest() -> None:
    """Compile (or load) the reference, plant and recording kernels of the integrators
    and the adaptive law (which ``control`` then finds in the cache)."""
    a = _arguments()
    ws, wc, vec, zb = a["work"][:4]
    x, n, P, g, uopt = a["x"], a["arm"].n, a["arm"].params, a["arm"].gravity, a["uopt"]
    sim.reference(0, a["rp"], a["rt"], P, 0.0, vec[0], vec[1], vec[2])
    sim.plant_accel(P, g, a["U"], uopt, a["dsin"], 0.0, x[:n], x[n:2 * n], vec[3], vec[6],
                    ws, vec[7])
    sim._record(0, 0.0, x, n, vec, a["out_t"], a["out_x"], a["out_tau"], a["out_ref"], P,
                uopt, ws)
    sim._finite(x, 2 * n)
    sim.adaptive(a["K"], P, g, x[:n], x[n:2 * n], vec[0], vec[1], vec[2], x[2 * n:], vec[3],
                 zb, wc)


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


#: how long the parent waits for the child [s]; past it the child is stopped and
#: whatever it did not cache is compiled in the parent as usual
CHILD_TIMEOUT = 300.0


def _start_child():
    """The child process compiling ``control``, or None when one cannot be started.

    It imports the same planarm as this process (its directory first on the path),
    so that it fills the cache this process reads."""
    if not sys.executable:
        return None
    import planarm

    root = os.path.dirname(os.path.dirname(os.path.abspath(planarm.__file__)))
    path = os.environ.get("PYTHONPATH")
    env = dict(os.environ, PYTHONPATH=root if not path else root + os.pathsep + path)
    try:
        return subprocess.Popen([sys.executable, "-m", "planarm._kernels.warm"], env=env,
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
    except (OSError, ValueError, TypeError):
        return None


@contextlib.contextmanager
def locked_cache_saves():
    """While inside: numba's cache saves hold an exclusive lock (``<index>.lock``).

    ``IndexDataCacheFile.save`` reads a function's index, adds an entry numbered after
    the existing ones and writes the index back: two processes saving entries of
    the same function at the same moment (with different signatures) could leave
    an index that points at the other's code. Parent and child both save under
    the lock. Yields False (and changes nothing) where numba's internals or
    ``fcntl`` are not as expected; the caller then keeps the processes apart."""
    try:
        import fcntl

        from numba.core import caching

        cls = caching.IndexDataCacheFile
        original = cls.save
    except (ImportError, AttributeError):
        yield False
        return

    def save(self, key, data):
        with open(self._index_path + ".lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                original(self, key, data)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    cls.save = save
    try:
        yield True
    finally:
        cls.save = original


def compile_simulator(also=()) -> bool:
    """Compile the simulation kernels, ``control`` in a child process, when the cache is
    cold and a second core is free, while this process compiles the rest and runs each
    callable of ``also``. Returns True when a child was used.

    On a warm cache (or one core) it only runs ``also``. Both processes save to
    numba's cache under :func:`locked_cache_saves` (where that is not possible,
    ``also`` runs after the child). A child that fails or hangs is not fatal: what
    it did not cache is compiled here as usual."""
    child = _start_child() if _cold() and _cores() >= 2 else None
    if child is None:
        for fn in also:
            fn()
        return False
    with locked_cache_saves() as locked:
        try:
            compile_rest()
            if locked:
                for fn in also:
                    fn()
        finally:
            try:
                child.wait(timeout=CHILD_TIMEOUT)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
    if not locked:
        for fn in also:
            fn()
    return child is not None


if __name__ == "__main__":
    with locked_cache_saves():
        compile_control()
