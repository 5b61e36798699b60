"""planarm._kernels.warm: a child process compiles the control laws on a cold cache.

* With an empty cache, ``compile_simulator`` starts a real child; afterwards the
  integrator finds ``control`` in the cache (a hit, no compilation), and compiling
  ``run_rk45`` adds no second signature to the kernels the parent's wrappers
  compiled: the wrappers pass the integrators' argument types (array layouts,
  read-only flags, int64 rather than literal indices).
* numba's cache index update is not atomic across processes: under
  ``locked_cache_saves`` a save waits for another process's lock.
* On a warm cache it starts no child and only runs the caller's callables.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

SCRIPT = r"""
import json
import planarm
from planarm._kernels import sim, warm
from planarm.controllers import make
from planarm.reference import Circle

assert warm._cold()
used = warm.compile_simulator()
cold_after = warm._cold()
kernels = ("reference", "plant_accel", "_record", "_finite", "adaptive")
before = {k: len(getattr(sim, k).signatures) for k in kernels}
arm = planarm.PlanarArm.seed()
planarm.simulate(arm, make("ctc", arm), Circle(), 0.05)
after = {k: len(getattr(sim, k).signatures) for k in kernels}
print(json.dumps({"used": used, "cold_after": cold_after, "before": before, "after": after,
                  "control_hits": sum(sim.control.stats.cache_hits.values()),
                  "control_misses": sum(sim.control.stats.cache_misses.values())}))
"""


def _run(code, cache):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _finish(proc, timeout=600):
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, err
    return out


def test_a_child_compiles_control_for_the_integrator(tmp_path):
    out = _finish(_run(SCRIPT, tmp_path / "cache"))
    got = json.loads(out.strip().splitlines()[-1])
    assert got["used"] is True            # a child was started (two cores, cold cache)
    assert got["cold_after"] is False     # and it left control in the cache
    assert got["control_hits"] == 1 and got["control_misses"] == 0, got
    assert got["before"] == dict.fromkeys(got["before"], 1), got
    assert got["after"] == got["before"], got


def test_cache_saves_wait_for_the_lock_of_another_process(tmp_path):
    # numba's index update is a read-modify-write; under locked_cache_saves a save
    # waits while another process (here: this test) holds the function's lock
    import fcntl
    import threading

    from numba.core import caching

    from planarm._kernels import warm

    cache = caching.IndexDataCacheFile(str(tmp_path), "f-1.py311", ("stamp", 1))
    original = caching.IndexDataCacheFile.save
    done = threading.Event()
    with warm.locked_cache_saves() as locked:
        assert locked
        with open(cache._index_path + ".lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            t = threading.Thread(target=lambda: (cache.save("key", b"data"), done.set()))
            t.start()
            assert not done.wait(0.5)            # blocked behind the lock
            assert cache.load("key") is None
            fcntl.flock(lock, fcntl.LOCK_UN)
        t.join(10)
        assert done.is_set() and cache.load("key") == b"data"
    assert caching.IndexDataCacheFile.save is original   # restored on exit


def test_compile_simulator_does_nothing_but_the_callables_on_a_warm_cache():
    from planarm._kernels import warm

    warm.compile_control()   # loads or compiles into the session's cache
    calls = []
    assert warm.compile_simulator(also=[lambda: calls.append(1)]) is False
    assert calls == [1]
