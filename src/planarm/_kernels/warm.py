"""First-use compilation of a simulation loop in a second process. Private.

On a cold numba cache the loop of a run (:func:`.sim.run_rk45`, or
:func:`.sim.rk4_batch`, which runs digital control for :func:`planarm.simulate` and
:func:`planarm.simulate_batch` alike) is the largest piece to compile. Its type does
not depend on the law, the reference or the arm (those are first-class functions of
fixed signatures, see :mod:`.fn`), so a child process can compile it into the cache
from the types alone while this process compiles the run's law, reference and
dynamics; this process then loads the loop from the cache (:func:`planarm.simulate`'s
``_run``: :func:`start`, then :func:`wait`). Nothing changes on a warm cache, on one
core, or with ``NUMBA_DISABLE_JIT``.

Both processes save to numba's cache under an exclusive lock per function
(:func:`install_cache_lock`): ``IndexDataCacheFile.save`` reads a function's index,
numbers a new entry after the existing ones and writes both back, so two processes
saving entries of the same function at once could leave an index pointing at the
other's code. Where numba's internals are not as expected no child is started.

A child holds an exclusive ``flock`` on ``<index>.compiling`` for each loop it
compiles (:func:`_claim`), so that a second process (``planarm reproduce``'s
robustness study beside the report's runs, two sweeps at once) that finds the loop
cold while the child compiles it waits for that child (:func:`wait`) instead of
compiling the same loop again in a child of its own.
"""

from __future__ import annotations

import os
import subprocess
import sys

from .._fork import cores as _cores
from . import sim

LOOPS = ("run_rk45", "rk4_batch")
#: how long to wait for a child [s]; past it, it is stopped and the loop compiled here
CHILD_TIMEOUT = 300.0
_children: dict[str, subprocess.Popen] = {}
#: children compiling only first-class functions (no loop to wait for): kept until they
#: end, so that a forked one is reaped (a Popen reaps itself)
_helpers: list = []
#: loops whose child compiles only their run (``--run-only``): the caller compiles the loop
_run_only: set = set()
#: loops a child of another process compiles: name -> that child's lock file
_elsewhere: dict[str, str] = {}
_lock = {"installed": None}
#: how often :func:`wait` checks whether another process's child is done [s]
POLL = 0.05
#: the niceness increment of a child compiling a loop ahead of its use (:func:`start`)
AHEAD_NICE = 10
#: whether this process is a child holding the locks of the functions it compiles ahead
#: (its own compiles must not wait for them: :func:`wait_for`)
_holding = {"locks": False}


def _forked() -> None:
    """In a process forked from this one (:mod:`planarm._fork`): the children compiling
    loops are its parent's, not its own, so it waits for them as for another
    process's, by their locks (a wait on their ``Popen`` would find no child and
    return at once, and the loop would be compiled a second time)."""
    for name in list(_children):
        path = _lock_file(name)
        if path is not None:
            _elsewhere[name] = path
    _children.clear()
    _helpers.clear()        # its parent's, which it cannot reap
    _run_only.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forked)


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
    cache; for ``rk4_batch``, also when its run of a scenario (:func:`.sim.rk4_run`, by
    address, most of its compilation) has nothing there."""
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return False
    if name == "rk4_batch" and cold(sim._rk4_run):
        return True
    try:
        d = getattr(sim, name) if isinstance(name, str) else name
        return not d._cache._cache_file._load_index()
    except Exception:   # numba internals moved: behave as on a warm cache
        return False


def _lock_file(name) -> str | None:
    """The file a child compiling loop ``name`` (or a dispatcher) holds locked: beside
    its cache index (so per cache directory); None where numba's internals moved."""
    try:
        d = getattr(sim, name) if isinstance(name, str) else name
        index = d._cache._cache_file._index_path
    except AttributeError:
        return None
    return f"{index}.compiling" if isinstance(index, str) else None


def _claim(name, *, record: bool = True) -> int | None:
    """An open descriptor holding the exclusive lock of loop ``name`` (or a
    dispatcher, :func:`_lock_file`) for the child to inherit, -1 when another
    process's child holds it (with ``record``, noted in :data:`_elsewhere` for
    :func:`wait`), None when there is no lock to take (compile as before)."""
    import fcntl

    path = _lock_file(name)
    if path is None:
        return None
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        if record:
            _elsewhere[name] = path
        return -1
    except OSError:
        os.close(fd)
        return None
    return fd


def _kinds() -> dict:
    """The signatures of the first-class functions a child compiles ahead, by kind."""
    from .fn import REF, law_signature

    return {"law": law_signature(), "ref": REF, "contact": sim.CONTACT_SIG,
            "extras": sim.EXTRAS_SIG, "armature": sim.ARMATURE_SIG, "stops": sim.STOPS_SIG,
            "step3": sim.STEP_3_SIG, "step3x": sim.STEP_3_EXTRAS_SIG,
            "step": sim.step_signature(), "run": sim.run_signature()}


def _fn_spec(fn) -> str | None:
    """``kind:module:name`` of an :class:`~.fn.Fn` whose dispatcher a child can import
    (a module-level function of a known signature), else None."""
    py = getattr(fn.dispatcher, "py_func", None)
    kind = next((k for k, sig in _kinds().items() if sig == fn.sig), None)
    if py is None or kind is None or "<" in py.__qualname__:
        return None
    return f"{kind}:{py.__module__}:{py.__qualname__}"


def _fn_of(spec: str):
    """The :class:`~.fn.Fn` of :func:`_fn_spec`'s ``spec``."""
    import importlib

    from .fn import Fn

    kind, module, name = spec.split(":")
    d = importlib.import_module(module)
    for part in name.split("."):
        d = getattr(d, part)
    return Fn(d, _kinds()[kind], "")


def start(names, links: int | None = None, *, ahead: bool = False, fns=()) -> None:
    """Start a child compiling those loops of ``names`` that are cold (one child for
    them all), when a second core is free. With ``links``, a child compiling
    ``run_rk45`` first compiles the dynamics of an arm of that many links (this
    process compiles the law, the reference and the loop's right-hand side
    meanwhile, :func:`.sim.rhs`, and then loads them). A loop that another process's
    child is compiling is not compiled again: :func:`wait` waits for that child.

    ``ahead``: the loops are needed later, not now (``planarm reproduce`` starts the
    rk4 loop's compilation with the study, which runs rk45 first); the child runs at
    a lower priority (``nice`` :data:`AHEAD_NICE`), on the time the cores would
    otherwise be idle, and yields them to the work that is needed now.

    ``fns``: first-class functions (:class:`~.fn.Fn`: laws, references, the contact
    model...) that this process will need later, compiled by the same child first, in
    order, each under the lock of its cache index: a process that needs one the child
    has not finished waits for it (:func:`wait_for`, from ``Fn.compile``) instead of
    compiling it again.

    The rk4 loop (``rk4_batch``) calls its run of one scenario by address
    (:func:`.sim.rk4_run`, most of its compilation): the child compiles that run and,
    ``ahead``, the loop; otherwise the caller compiles the loop around it meanwhile
    (:func:`planarm.simulate`'s ``_run``) and then waits for the child."""
    _helpers[:] = [c for c in _helpers if c.poll() is None]
    todo = [n for n in names if n not in _children and n not in _elsewhere and cold(n)]
    specs = {}
    for f in fns:
        spec = _fn_spec(f)
        if spec is not None and not f.ready and spec not in specs and cold(f.dispatcher):
            specs[spec] = f
    if (not todo and not specs) or _cores() < 2 or not sys.executable or \
            not install_cache_lock():
        return
    fds = {}
    for n in todo:
        fd = _claim(n)
        if fd is not None and fd >= 0:
            fds[n] = fd
    todo = [n for n in todo if n not in _elsewhere]
    fn_args = []
    for spec, f in specs.items():
        fd = _claim(f.dispatcher, record=False)   # another child's: wait_for waits for it
        if fd is not None and fd >= 0:
            fds[spec] = fd
            fn_args.append(f"--fn={spec}@{fd}")
    if not todo and not fn_args:
        for fd in fds.values():
            os.close(fd)
        return
    extra = [f"--links={int(links)}"] if links and "run_rk45" in todo else []
    if ahead:
        extra.append(f"--nice={AHEAD_NICE}")
    elif "rk4_batch" in todo:
        extra.append("--run-only")
        _run_only.add("rk4_batch")
    extra += fn_args
    try:
        # the child inherits the locks: they are released when it exits
        child = _forked_child(todo, extra, tuple(fds.values()))
        if child is None:
            import planarm

            root = os.path.dirname(os.path.dirname(os.path.abspath(planarm.__file__)))
            path = os.environ.get("PYTHONPATH")
            env = dict(os.environ, PYTHONPATH=root if not path else root + os.pathsep + path)
            child = subprocess.Popen([sys.executable, "-m", "planarm._kernels.warm", *todo,
                                      *extra], env=env, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     pass_fds=tuple(fds.values()))
    except (OSError, ValueError, TypeError):
        return
    finally:
        for fd in fds.values():
            os.close(fd)
    for n in todo:
        _children[n] = child
    if not todo:
        _helpers.append(child)


_set_up: list = []


def _compiler_set_up() -> None:
    """Set numba's compiler up in this process (its typing and target contexts: about
    half a second of CPU, which the first compilation in a process pays), so that a
    child forked now inherits it instead of setting it up again; this process, which
    compiles beside the child, would pay it soon anyway. A trivial function, not
    cached."""
    if not _set_up:
        _set_up.append(True)
        import numba

        numba.njit(lambda x: x + 1.0)(1.0)


def _forked_child(todo, extra, locks):
    """The child of :func:`start` forked from this process (:mod:`planarm._fork`), which
    has numba and planarm imported already (a new interpreter spends most of a second
    importing them), or None where forking is not safe here (then :func:`start` starts
    a new interpreter). It runs :func:`main` on the arguments a new interpreter would
    get and holds the ``locks`` it inherits."""
    from .. import _fork

    if not _fork.available():
        return None
    _compiler_set_up()
    null = os.open(os.devnull, os.O_RDWR)
    try:
        child = _fork.Child(lambda jobs, answers: _main(list(todo) + list(extra)),
                            stdout_fd=null, stderr_fd=null, keep=locks)
    except OSError:   # no fork after all (memory, process limit): a new interpreter
        return None
    finally:
        os.close(null)
    child.stdin.close()     # nothing is sent or read: the child only compiles
    child.stdout.close()
    return child


def compiles_loop(name: str) -> bool:
    """Whether a child (this process's, or another process's holding the loop's lock)
    compiles the loop ``name`` itself, so that the caller waits for it and loads the
    loop rather than compiling it too (a ``--run-only`` child compiles only its run)."""
    return name in _elsewhere or (name in _children and name not in _run_only)


def busy() -> bool:
    """Whether a child (this process's or another's, :data:`_elsewhere`) is compiling
    (its CPU time is not this process's)."""
    return bool(_elsewhere) or any(c.poll() is None for c in _children.values())


def _wait_elsewhere(path: str, timeout: float) -> None:
    """Wait until no process holds the lock file ``path`` (at most ``timeout`` s)."""
    import fcntl
    import time

    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        end = time.monotonic() + timeout
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
                return
            except BlockingIOError:
                if time.monotonic() > end:
                    return
                time.sleep(POLL)
            except OSError:
                return
    finally:
        os.close(fd)


def wait_for(dispatcher) -> None:
    """Before compiling ``dispatcher`` here: if another process's child holds the lock of
    its cache index (it compiles it ahead, :func:`start`'s ``fns``), wait until it
    is released (then numba loads the function from the cache)."""
    if _holding["locks"]:        # this process is the child holding the locks
        return
    path = _lock_file(dispatcher)
    if path is None or not os.path.exists(path):
        return
    _elsewhere[path] = path      # busy() while waiting: the announcement counts the wait
    try:
        _wait_elsewhere(path, CHILD_TIMEOUT)
    finally:
        _elsewhere.pop(path, None)


def wait(name: str) -> None:
    """Wait for the child compiling ``name`` (if any: this process's, or another
    process's, see :func:`start`). A child that fails or hangs is not fatal: the
    caller compiles what it did not cache."""
    path = _elsewhere.pop(name, None)
    if path is not None:
        _wait_elsewhere(path, CHILD_TIMEOUT)
        return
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
        _run_only.discard(name)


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
    _, args = S._loop_args(p)
    return tuple(typeof(a) for a in args)


def main(names, links: int | None = None, fns=(), run_only: bool = False) -> None:
    """The child: compile (into numba's cache) the first-class functions ``fns``
    (``(spec, fd)``: releasing each lock ``fd`` once its function is compiled), then,
    with ``links``, an arm's dynamics, then the loops ``names`` (for ``rk4_batch``
    first its run, :func:`.sim.rk4_run`, and with ``run_only`` only that)."""
    install_cache_lock()
    # the module Fn.compile asks (this file also runs as __main__, a module of its own)
    import importlib

    importlib.import_module("planarm._kernels.warm")._holding["locks"] = bool(fns)
    for spec, fd in fns:
        try:
            _fn_of(spec).compile()
        except Exception:   # the process that needs it compiles it and reports the error
            pass
        finally:
            if fd >= 0:
                os.close(fd)
    if links:
        import numpy as np

        from .fn import dynamics

        for f in dynamics(np.zeros((4, links)), 0.0)[2:]:
            f.compile()
    for name in names:
        if name == "rk4_batch":
            sim.rk4_run().compile()
            if run_only:
                continue
        getattr(sim, name).compile(loop_signature(name))


def _main(argv) -> None:
    """The child's command line: loop names, ``--links=N``, ``--nice=N``,
    ``--fn=SPEC@FD``, ``--run-only`` (:func:`start`)."""
    links = [int(a.split("=", 1)[1]) for a in argv if a.startswith("--links=")]
    for a in argv:
        if a.startswith("--nice="):
            os.nice(int(a.split("=", 1)[1]))
    fns = [(a[5:].rsplit("@", 1)[0], int(a.rsplit("@", 1)[1])) for a in argv
           if a.startswith("--fn=")]
    main([n for n in argv if n in LOOPS], links[0] if links else None, fns,
         "--run-only" in argv)


if __name__ == "__main__":
    _main(sys.argv[1:])
