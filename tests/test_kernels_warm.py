"""First use on a cold numba cache: the loop compiled by a child process from its
types is the one the run loads; one line on stderr says what is compiled, once."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys

import numpy as np
import pytest

import planarm
from planarm._kernels import warm

S = importlib.import_module("planarm.simulate")
SEED = planarm.PlanarArm.seed()


def _types(args):
    from numba import typeof

    return tuple(typeof(a) for a in args)


@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_the_child_compiles_the_signature_every_run_uses(method):
    """The loop's type is the same whatever the law, reference, arm and plant extras."""
    name = "run_rk45" if method == "rk45" else "rk4_batch"
    want = warm.loop_signature(name)
    arm4 = planarm.PlanarArm([0.5] * 4, [1.0] * 4)
    wall = planarm.experiments.get("press").environment
    for arm, law, ref, opts in [
            (SEED, "smc", planarm.experiments.get("circle").reference, {}),
            (SEED, "adaptive", planarm.experiments.get("circle").reference, {}),
            (arm4, "pid", planarm.reference.Setpoint.hold([0.1] * 4),
             {"variation": planarm.uncertainty.Variation(viscous=0.3)}),
            (SEED, "cartesian", planarm.experiments.get("press").reference,
             {"environment": wall, "q0": planarm.experiments.get("press").q0})]:
        ctrl = planarm.controllers.make(law, arm)
        p = S.plan(arm, ctrl, ref, 0.1, method=method, **opts)
        assert _types(S._loop_args(p)[1]) == want, (law, method)


def test_simulate_and_simulate_batch_share_one_rk4_loop_signature():
    """simulate's digital control is a batch of one: the loop simulate_batch calls (two
    scenarios, no trajectories) has the type of simulate's, so one compiled rk4 loop
    serves both."""
    want = warm.loop_signature("rk4_batch")
    p = S.plan(SEED, planarm.controllers.make("ctc", SEED),
               planarm.experiments.get("circle").reference, 0.1, method="rk4")
    loop, args = S._loop_args(p)
    assert loop is planarm._kernels.sim.rk4_batch and _types(args) == want
    sb = S._stack([p, p], p.sim.x0.shape[0])
    outs = (np.zeros((2, 11)), np.zeros((1, 1, 9)), np.zeros((1, 1, 3)),
            np.zeros((1, 1, 14)), np.zeros((2, 23)), np.zeros((2, 4)),
            np.zeros(2, dtype=np.int64))
    got = _types((sb, 0, 2, 0.1, 0.01, 1e-3, 1, False, *outs,
                  *planarm._kernels.sim.alloc(3, 0, 100), *planarm._kernels.sim.rk4_steps(sb),
                  planarm._kernels.sim.rk4_run()))
    assert got == want


def _cold_run(tmp_path, code):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=600)


CODE = """
import planarm
from planarm._kernels import sim
res = planarm.experiments.get("setpoint").run("pd")
print(dict(sim.run_rk45.stats.cache_hits) != {}, dict(sim.run_rk45.stats.cache_misses) == {})
"""


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="the child needs a second core")
def test_a_cold_first_run_loads_the_loop_its_child_compiled(tmp_path):
    p = _cold_run(tmp_path, CODE)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["True", "True"], (p.stdout, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("planarm: compiling")]
    assert len(lines) == 1, p.stderr
    assert "the rk45 loop" in lines[0] and "the PD law" in lines[0]
    assert lines[0].endswith("(first use only; cached for later runs) ...")
    again = _cold_run(tmp_path, CODE)      # warm now: nothing compiled, nothing said
    assert again.returncode == 0 and again.stderr == "", again.stderr


def test_cache_saves_hold_the_lock():
    from numba.core import caching

    assert warm.install_cache_lock()
    assert caching.IndexDataCacheFile.save.__qualname__.endswith("install_cache_lock.<locals>.save")


def _burn(seconds):
    import time

    t0 = time.process_time()
    while time.process_time() - t0 < seconds:
        sum(range(1000))


def test_a_slow_first_use_that_compiles_nothing_is_not_announced(monkeypatch, capsys):
    """A first use whose CPU time passes the threshold without a compile (numba's own
    start-up on a warm cache, about a second) says nothing; a real compile does."""
    import numba

    from planarm._kernels import fn

    monkeypatch.setattr(fn, "ANNOUNCE_AFTER", 0.05)
    with fn.compiling("the nothing kernel"):
        _burn(0.4)
    assert capsys.readouterr().err == ""

    @numba.njit   # a new function: compiled here, not loaded (no cache=True)
    def fresh(x):
        return x * 2.0 + 1.0

    with fn.compiling("the fresh kernel"):
        fresh(1.0)
        _burn(0.4)
    err = capsys.readouterr().err
    assert err.startswith("planarm: compiling the fresh kernel (first use only"), err


BATCH_CODE = """
import planarm
from planarm.uncertainty import Variation
arm = planarm.PlanarArm.seed()
circle = planarm.experiments.get("circle")
ctrls = [planarm.controllers.make(c, arm) for c in ("ctc", "smc")]
br = planarm.simulate_batch(arm, ctrls, circle.reference, 0.5, q0=circle.q0,
                            variations=[Variation(payload=0.5)] * 2)
print(br.status.tolist())
"""


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="the child needs a second core")
def test_a_cold_first_batch_announces_everything_it_compiles_in_one_line(tmp_path):
    """The reference (compiled while planning), the loop and both laws: one line."""
    p = _cold_run(tmp_path, BATCH_CODE)
    assert p.returncode == 0 and p.stdout.split() == ["[0,", "0]"], (p.stdout, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("planarm: compiling")]
    assert len(lines) == 1, p.stderr
    for what in ("the digital-control (rk4) loop", "the computed-torque law",
                 "the sliding-mode law", "the circle reference"):
        assert what in lines[0], lines[0]
    again = _cold_run(tmp_path, BATCH_CODE)
    assert again.returncode == 0 and again.stderr == "", again.stderr


def _locked_elsewhere(name):
    """The lock file of loop ``name``, held as another process's child would hold it
    (a second open file description: flock sees it as another holder)."""
    import fcntl

    path = warm._lock_file(name)
    assert path is not None
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return fd


def test_a_loop_another_process_compiles_is_waited_for_not_compiled_again(monkeypatch):
    import threading
    import time

    monkeypatch.setattr(warm, "cold", lambda name: True)
    monkeypatch.setattr(warm, "_cores", lambda: 2)
    monkeypatch.setattr(warm, "_children", {})
    monkeypatch.setattr(warm, "_elsewhere", {})
    monkeypatch.setattr(warm, "CHILD_TIMEOUT", 120.0)

    def no_child(*args, **kwargs):
        raise AssertionError("a second child was started for a loop compiled elsewhere")

    monkeypatch.setattr(subprocess, "Popen", no_child)
    monkeypatch.setattr(warm, "_forked_child", lambda *a: None)   # a new interpreter
    fd = _locked_elsewhere("rk4_batch")
    released = threading.Event()

    def release():
        time.sleep(0.3)
        released.set()
        os.close(fd)          # the other child exits: its lock goes

    try:
        warm.start(["rk4_batch"])
        assert "rk4_batch" in warm._elsewhere and warm.busy()
        threading.Thread(target=release, daemon=True).start()
        warm.wait("rk4_batch")
        assert released.is_set()       # returned only once the lock was free
        assert not warm.busy() and warm._elsewhere == {}
    finally:
        if not released.is_set():
            os.close(fd)


def test_the_child_holds_the_lock_of_each_loop_it_compiles(monkeypatch):
    import fcntl

    monkeypatch.setattr(warm, "cold", lambda name: True)
    monkeypatch.setattr(warm, "_cores", lambda: 2)
    monkeypatch.setattr(warm, "_children", {})
    monkeypatch.setattr(warm, "_elsewhere", {})
    seen = {}

    class Child:
        def __init__(self, args, **kwargs):
            seen["args"], seen["fds"] = args, kwargs.get("pass_fds", ())
            probe = os.open(warm._lock_file("rk4_batch"), os.O_RDONLY)
            try:           # held (by the descriptor the child inherits) while it runs
                with pytest.raises(BlockingIOError):
                    fcntl.flock(probe, fcntl.LOCK_SH | fcntl.LOCK_NB)
            finally:
                os.close(probe)

        def poll(self):
            return 0

    monkeypatch.setattr(subprocess, "Popen", Child)
    monkeypatch.setattr(warm, "_forked_child", lambda *a: None)   # a new interpreter
    warm.start(["rk4_batch"])
    assert "rk4_batch" in seen["args"] and len(seen["fds"]) == 1
    assert warm._children["rk4_batch"] is not None
    probe = os.open(warm._lock_file("rk4_batch"), os.O_RDONLY)
    try:           # this process kept no copy: the lock is the child's alone
        fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(probe)


def test_a_loop_compiled_ahead_runs_in_a_child_at_a_lower_priority(monkeypatch, tmp_path):
    monkeypatch.setattr(warm, "cold", lambda name: True)
    monkeypatch.setattr(warm, "_cores", lambda: 2)
    monkeypatch.setattr(warm, "_children", {})
    monkeypatch.setattr(warm, "_elsewhere", {})
    monkeypatch.setattr(warm, "_claim", lambda name: None)
    seen = []

    class Child:
        def __init__(self, args, **kwargs):
            seen.append(args)

        def poll(self):
            return 0

    monkeypatch.setattr(subprocess, "Popen", Child)
    monkeypatch.setattr(warm, "_forked_child", lambda *a: None)   # a new interpreter
    warm.start(["rk4_batch"], ahead=True)
    warm._children.clear()
    warm.start(["rk4_batch"])
    assert f"--nice={warm.AHEAD_NICE}" in seen[0] and "rk4_batch" in seen[0]
    assert not any(a.startswith("--nice") for a in seen[1])
    # needed now, the child compiles the loop's run and the caller the loop around it
    assert "--run-only" in seen[1] and "--run-only" not in seen[0]
    monkeypatch.undo()
    # the child applies it to itself (here: a child that compiles nothing)
    p = subprocess.run([sys.executable, "-c",
                        "import os, runpy, sys; sys.argv = ['warm', '--nice=3'];"
                        "runpy.run_module('planarm._kernels.warm', run_name='__main__');"
                        "print(os.nice(0))"], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)))
    assert p.returncode == 0, p.stderr
    assert int(p.stdout.split()[-1]) == os.nice(0) + 3


AHEAD_CODE = """
import time
from planarm._kernels import fn, warm
from planarm.controllers import CONTROLLERS
from planarm.reference import Setpoint
law, ref = CONTROLLERS["gravity"].kernel(), Setpoint.kernel
warm.start([], fns=[law, ref])
before = fn._CompileCounter.count
law.compile()
ref.compile()
print(fn._CompileCounter.count - before)
"""


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="the child needs a second core")
def test_functions_compiled_ahead_by_a_child_are_waited_for_not_compiled_twice(tmp_path):
    """The parent needs the law while the child still compiles it: it waits for the
    child's lock and then loads the law from numba's cache (no compile here), and the
    child's own compiles do not wait for the locks it holds (which would hang)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    p = subprocess.run([sys.executable, "-c", AHEAD_CODE], capture_output=True, text=True,
                       env=env, timeout=240)   # a wait that never ends fails here
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["0"], (p.stdout, p.stderr)


BATCH_ORDER_CODE = """
import planarm
from numba.core import event
from planarm.uncertainty import Variation
order = []
class L(event.Listener):
    def on_start(self, e):
        order.append(getattr(e.data["dispatcher"], "__name__", "?"))
    def on_end(self, e):
        pass
event.register("numba:compile", L())
arm = planarm.PlanarArm.seed()
ctc = planarm.controllers.make("pdg", arm)
ref = planarm.experiments.get("setpoint").reference
br = planarm.simulate_batch(arm, ctc, ref, 0.05, variations=[Variation(), Variation(viscous=0.5)])
print(" ".join(order))
"""


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="the child needs a second core")
def test_a_first_batch_compiles_every_calls_functions_before_it_waits_for_the_loop(tmp_path):
    """Two scenarios that run in two compiled calls (one plant with friction: the
    three-link step with extras; one ideal): on a cold cache both steps compile here
    before the loop around the run, which waits for the child compiling the run; the
    second call's step is not left for after the first call."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    p = subprocess.run([sys.executable, "-c", BATCH_ORDER_CODE], capture_output=True,
                       text=True, env=env, timeout=400)
    assert p.returncode == 0, p.stderr
    order = p.stdout.split()
    assert "rk4_batch" in order, order
    loop = order.index("rk4_batch")
    for step in ("rk4_step_3", "rk4_step_3_extras"):
        assert step in order[:loop], (step, order)


def test_numba_is_set_up_before_a_compiling_child_is_forked(monkeypatch, forkable):
    """The child inherits numba's compiler set up (its typing and target contexts),
    instead of spending the first half second of its compilation on it."""
    from planarm import _fork

    seen = []

    class Child:
        def __init__(self, run, **kw):
            seen.append(bool(warm._set_up))
            raise OSError("no fork in this test")

    monkeypatch.setattr(warm, "_set_up", [])
    monkeypatch.setattr(_fork, "Child", Child)
    # a fork that fails after all: None, for start() to start a new interpreter instead
    assert warm._forked_child(["rk4_batch"], [], ()) is None
    assert seen == [True]


def test_the_beyond_sections_kernels_can_be_compiled_by_a_child():
    from planarm.report.beyond import ahead_kernels

    fns = ahead_kernels()
    assert len(fns) >= 5
    for f in fns:
        spec = warm._fn_spec(f)
        assert spec is not None, f.label
        g = warm._fn_of(spec)
        assert g.dispatcher is f.dispatcher and g.sig == f.sig, spec


def test_a_forked_process_waits_for_its_parents_compiling_child_by_its_lock(monkeypatch,
                                                                             forkable):
    """planarm reproduce forks its robustness study while the parent's child may still
    compile the rk4 loop: the forked process is not that child's parent, so it must
    wait on the child's lock, not return at once and compile the loop again."""
    import select

    from planarm import _fork

    monkeypatch.setattr(warm, "_elsewhere", {})
    other = subprocess.Popen(["sleep", "60"])     # stands for the compiling child
    monkeypatch.setattr(warm, "_children", {"rk4_batch": other})
    fd = _locked_elsewhere("rk4_batch")           # its lock, held until released below

    def forked(jobs, answers):
        answers.write(f"{sorted(warm._children)} {sorted(warm._elsewhere)}\n".encode())
        answers.flush()
        warm.wait("rk4_batch")
        answers.write(b"done\n")
        answers.flush()

    child = None
    try:
        child = _fork.Child(forked)
        assert child.stdout.readline() == b"[] ['rk4_batch']\n"
        ready, _, _ = select.select([child.stdout], [], [], 1.0)
        assert not ready               # still waiting: the lock is held
        os.close(fd)
        fd = None
        ready, _, _ = select.select([child.stdout], [], [], 60.0)
        assert ready and child.stdout.readline() == b"done\n"
        assert child.wait() == 0
    finally:
        if fd is not None:
            os.close(fd)
        if child is not None:
            child.kill()
            child.wait()
        other.kill()
        other.wait()


def test_a_child_compiling_the_rk4_run_only_leaves_the_loop_to_the_caller(tmp_path):
    """``--run-only``: the child compiles the rk4 loop's run of a scenario (by address,
    most of the loop's compilation) into the cache, not the loop, which the caller
    compiles meanwhile; ahead, it compiles both."""
    code = ("import sys; from planarm._kernels import sim, warm; "
            "print(warm.cold(sim._rk4_run), warm.cold('rk4_batch'))")
    for flag, want in (["--run-only"], "False True"), ([], "False False"):
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / f"cache{len(flag)}"))
        subprocess.run([sys.executable, "-m", "planarm._kernels.warm", "rk4_batch", *flag],
                       env=env, check=True, timeout=600)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=120)
        assert out.stdout.split() == want.split(), (flag, out.stdout, out.stderr)


def test_with_the_loop_cached_a_child_compiles_the_reference_and_this_process_the_law(
        monkeypatch):
    """A first use whose loop is in the cache: the run's references go to a child
    (planning the run needs them at once), and this process compiles the law first;
    a law that does not compile is left to the run, which reports it."""
    started, compiled = [], []

    class Law:
        def __init__(self, fails):
            self.fails = fails

        def compile(self):
            compiled.append(self)
            if self.fails:
                raise TypeError("not compilable")

    monkeypatch.setattr(S, "_compiled", lambda loop: False)
    monkeypatch.setattr(warm, "cold", lambda name: not isinstance(name, str))
    monkeypatch.setattr(warm, "start", lambda names, links=None, **kw: started.append(
        (list(names), list(kw.get("fns", ())))))
    ref = planarm.experiments.get("figure8").reference.kernel
    good, bad = Law(False), Law(True)
    with S._first_use("run_rk45", True, 3, [bad, good], [ref]):
        assert compiled == [bad, good]
    assert started == [([], [ref])]
    monkeypatch.setattr(warm, "cold", lambda name: True)     # the loop too: as before
    started.clear()
    compiled.clear()
    with S._first_use("run_rk45", True, 3, [good], [ref]):
        pass
    assert started == [(["run_rk45"], [])] and compiled == []


def test_the_child_is_forked_where_that_is_safe_and_holds_its_lock(tmp_path):
    """In a process with no other thread the child compiling the rk4 loop's run is
    forked from it (planarm and numba already imported); the loop's lock is held
    while it runs, and the run, not the loop, lands in the cache."""
    code = """
import fcntl, os
from planarm import _fork
from planarm._kernels import sim, warm
warm.start(["rk4_batch"])
child = warm._children["rk4_batch"]
probe = os.open(warm._lock_file("rk4_batch"), os.O_RDONLY)
try:
    fcntl.flock(probe, fcntl.LOCK_SH | fcntl.LOCK_NB)
    held = False
except BlockingIOError:
    held = True
warm.wait("rk4_batch")
print(type(child) is _fork.Child, held, child.returncode, warm.cold(sim._rk4_run),
      warm.cold("rk4_batch"), child.stdin.closed and child.stdout.closed)
"""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.stdout.split() == ["True", "True", "0", "False", "True", "True"], out.stderr


def test_the_rk4_loop_is_cold_while_its_run_is(monkeypatch):
    """rk4_batch calls its run by address: with the loop in the cache and the run not
    (a run-only child stopped before it saved), the loop counts as cold, so that a
    first use starts a child for the run again."""
    from planarm._kernels import sim

    class Cached:
        def __init__(self, index):
            self._cache = type("C", (), {"_cache_file": type("F", (), {
                "_load_index": staticmethod(lambda: index)})()})()

    monkeypatch.setattr(sim, "rk4_batch", Cached({"k": 1}))
    monkeypatch.setattr(sim, "_rk4_run", Cached({}))
    assert warm.cold("rk4_batch")
    monkeypatch.setattr(sim, "_rk4_run", Cached({"k": 1}))
    assert not warm.cold("rk4_batch")


def test_only_a_child_compiling_the_loop_itself_is_waited_for_before_compiling_it(
        monkeypatch):
    monkeypatch.setattr(warm, "_children", {"rk4_batch": object()})
    monkeypatch.setattr(warm, "_elsewhere", {})
    monkeypatch.setattr(warm, "_run_only", {"rk4_batch"})
    assert not warm.compiles_loop("rk4_batch")      # its run only: compile the loop here
    monkeypatch.setattr(warm, "_run_only", set())
    assert warm.compiles_loop("rk4_batch")          # ahead: it compiles the loop too
    monkeypatch.setattr(warm, "_children", {})
    monkeypatch.setattr(warm, "_elsewhere", {"rk4_batch": "/some/lock"})
    assert warm.compiles_loop("rk4_batch")          # another process's child
    assert not warm.compiles_loop("run_rk45")


def test_the_regressors_first_compile_is_announced_once(tmp_path):
    # about 4 s of compiling (planarm.excitation, planarm.identify) said nothing
    code = ("import planarm, planarm.regressor as r, planarm._kernels.fn as fn\n"
            "fn.ANNOUNCE_AFTER = 0.05\n"
            "r.regressor(planarm.PlanarArm.seed(), [0.1, 0.2, 0.3], [0, 0, 0], [0, 0, 0],"
            " [0, 0, 0])\n")
    cold, warm = _cold_run(tmp_path, code), _cold_run(tmp_path, code)
    assert cold.returncode == 0 and warm.returncode == 0, cold.stderr
    assert cold.stderr.splitlines() == ["planarm: compiling the regressor (first use only; "
                                        "cached for later runs) ..."], cold.stderr
    assert warm.stderr == ""


def test_validations_kernels_are_announced_together(tmp_path):
    # four kernels of under a second each (about two together) said nothing; one scope
    # names them (the threshold lowered, so that a fast machine announces as well)
    code = ("import planarm.validation, planarm._kernels.fn as fn\n"
            "fn.ANNOUNCE_AFTER = 0.05\n"
            "planarm.validation.section3()\n")
    cold, warm = _cold_run(tmp_path, code), _cold_run(tmp_path, code)
    assert cold.returncode == 0 and warm.returncode == 0, cold.stderr
    lines = cold.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("planarm: compiling the forward "
                                                   "kinematics kernel"), cold.stderr
    assert lines[0].endswith("(first use only; cached for later runs) ...")
    assert warm.stderr == ""
