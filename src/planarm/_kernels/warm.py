"""First-use compilation of a simulation loop in a second process. Private.

On a cold numba cache the loop of a run (:func:`.sim.run_rk45`,
:func:`.sim.rk4_scenario` or :func:`.sim.rk4_batch`) is the largest piece to
compile. Its type does not depend on the law, the reference or the arm (those
are first-class functions of fixed signatures, see :mod:`.fn`), so a child
process can compile it into the cache from the types alone while this process
compiles the run's law, reference and dynamics; this process then loads the loop
from the cache (:func:`planarm.simulate`'s ``_run``: :func:`start`, then
:func:`wait`). Nothing changes on a warm cache, on one core, or with
``NUMBA_DISABLE_JIT``.

Both processes save to numba's cache under an exclusive lock per function
(:func:`install_cache_lock`): ``IndexDataCacheFile.save`` reads a function's index,
numbers a new entry after the existing ones and writes both back, so two processes
saving entries of the same function at once could leave an index pointing at the
other's code. Where numba's internals are not as expected no child is started.
"""

from __future__ import annotations

import os
import subprocess
import sys

from . import sim

LOOPS = ("run_rk45", "rk4_scenario", "rk4_batch")
#: how long to wait for a child [s]; past it, it is stopped and the loop compiled here
CHILD_TIMEOUT = 300.0
_children: dict[str, subprocess.Popen] = {}
_lock = {"installed": None}


def install_cache_lock() -> bool:
    """Make numba's cache saves hold an exclusive ``flock`` on ``<index>.lock``
    (once per process: :mod:`.sim` does it on import). False where that is not
    possible."""
    if _lock["installed"] is None:
        try:
            import fcntl

            from numba.core import caching

            cls = caching.IndexDataCacheFile
            original = cls.save
        except (ImportError, AttributeError):
            _lock["installed"] = False
            return False
        if getattr(original, "_planarm_lock", False):   # by this module run as __main__
            _lock["installed"] = True
            return True

        def save(self, key, data):
            path = getattr(self, "_index_path", None)
            if path is None:     # numba's internals moved: save unlocked, as numba does
                return original(self, key, data)
            with open(path + ".lock", "a") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)
                try:
                    original(self, key, data)
                finally:
                    fcntl.flock(lock, fcntl.LOCK_UN)

        save._planarm_lock = True      # a second lock would wait on the first
        cls.save = save
        _lock["installed"] = True
    return _lock["installed"]


def cold(name) -> bool:
    """True when the loop ``name`` (or a dispatcher) has nothing in numba's on-disk
    cache."""
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return False
    try:
        d = getattr(sim, name) if isinstance(name, str) else name
        return not d._cache._cache_file._load_index()
    except Exception:   # numba internals moved: behave as on a warm cache
        return False


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def start(names, links: int | None = None) -> None:
    """Start a child compiling those loops of ``names`` that are cold (one child for
    them all), when a second core is free. With ``links``, a child compiling
    ``run_rk45`` first compiles the dynamics of an arm of that many links (this
    process compiles the law, the reference and the loop's right-hand side
    meanwhile, :func:`.sim.rhs`, and then loads them)."""
    todo = [n for n in names if n not in _children and cold(n)]
    if not todo or _cores() < 2 or not sys.executable or not install_cache_lock():
        return
    import planarm

    root = os.path.dirname(os.path.dirname(os.path.abspath(planarm.__file__)))
    path = os.environ.get("PYTHONPATH")
    env = dict(os.environ, PYTHONPATH=root if not path else root + os.pathsep + path)
    try:
        extra = [f"--links={int(links)}"] if links and "run_rk45" in todo else []
        child = subprocess.Popen([sys.executable, "-m", "planarm._kernels.warm", *todo, *extra],
                                 env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL)
    except (OSError, ValueError, TypeError):
        return
    for n in todo:
        _children[n] = child


def busy() -> bool:
    """Whether a child is compiling (its CPU time is not this process's)."""
    return any(c.poll() is None for c in _children.values())


def wait(name: str) -> None:
    """Wait for the child compiling ``name`` (if any). A child that fails or hangs is
    not fatal: the caller compiles what it did not cache."""
    child = _children.get(name)
    if child is None:
        return
    try:
        child.wait(timeout=CHILD_TIMEOUT)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
    finally:
        _children.pop(name, None)


def loop_signature(name: str) -> tuple:
    """The argument types of loop ``name`` as :func:`planarm.simulate` and
    :func:`planarm.simulate_batch` call it (the same for every law and arm)."""
    import numpy as np
    from numba import typeof

    import importlib

    from ..controllers import OpenLoop
    from ..model import PlanarArm
    from ..reference import Setpoint

    S = importlib.import_module("planarm.simulate")   # the module, not the function
    arm = PlanarArm.seed()
    q0 = np.zeros(arm.n)
    method = "rk45" if name == "run_rk45" else "rk4"
    p = S.plan(arm, OpenLoop(), Setpoint(q0), 0.02, q0=q0, method=method)
    if name == "rk4_batch":
        sb = S._stack([p], p.sim.x0.shape[0])
        _, args = S._loop_args(p)
        opts = args[1:6]
        outs = (np.zeros((1, p.t_grid.shape[0])), np.zeros((1, 1, 3 * arm.n)),
                np.zeros((1, 1, arm.n)), np.zeros((1, 1, sim.ref_cols(arm.n))),
                np.zeros((1, sim.acc_size(arm.n))), np.zeros((1, 4)),
                np.zeros(1, dtype=np.int64))
        args = (sb, 0, 1, *opts, *outs, *sim.alloc(arm.n))
    else:
        _, args = S._loop_args(p)
    return tuple(typeof(a) for a in args)


def main(names, links: int | None = None) -> None:
    install_cache_lock()
    if links:
        import numpy as np

        from .fn import dynamics

        for f in dynamics(np.zeros((4, links)), 0.0)[2:]:
            f.compile()
    for name in names:
        getattr(sim, name).compile(loop_signature(name))


if __name__ == "__main__":
    _links = [int(a.split("=", 1)[1]) for a in sys.argv[1:] if a.startswith("--links=")]
    main([n for n in sys.argv[1:] if n in LOOPS], _links[0] if _links else None)
