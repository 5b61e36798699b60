"""planarm._kernels.warm compiles the kernels with the signatures the integrators use.

If a wrapper passed a different array layout or read-only flag than the
integrator, the child process of ``compile_simulator`` would fill the cache with
an entry nobody looks up (and the first run would not get faster). In a fresh
process with an empty cache: after the wrappers, compiling ``run_rk45`` adds no
second signature to any of the kernels they compiled.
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
warm.compile_control()
warm.compile_rest()
kernels = ("control", "task_control", "adaptive", "reference", "plant_accel", "_record",
           "_finite")
before = {k: len(getattr(sim, k).signatures) for k in kernels}
arm = planarm.PlanarArm.seed()
planarm.simulate(arm, make("ctc", arm), Circle(), 0.05)
after = {k: len(getattr(sim, k).signatures) for k in kernels}
print(json.dumps({"before": before, "after": after, "cold_after": warm._cold()}))
"""


def test_wrappers_compile_the_signatures_the_integrator_uses(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["before"] == dict.fromkeys(got["before"], 1)
    assert got["after"] == got["before"], got
    assert got["cold_after"] is False   # control is now in the cache


def test_compile_simulator_does_nothing_on_a_warm_cache():
    from planarm._kernels import warm

    warm.compile_control()   # loads or compiles into the session's cache
    calls = []
    assert warm.compile_simulator(also=[lambda: calls.append(1)]) is False
    assert calls == [1]
