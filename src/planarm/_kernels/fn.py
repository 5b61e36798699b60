"""Compiled functions passed by address: laws, references and an arm's dynamics. Private.

The simulation loops (:mod:`.sim`) take the control law, the reference and the
arm's dynamics as *first-class functions* (numba's ``FunctionType``): values with
a fixed signature, called through a pointer. So a loop is compiled once per
integrator, whatever the law, and a law, a reference or a closed form is compiled
once, on first use, into numba's on-disk cache; nothing is compiled that a run
does not use, and a user's law (any ``@numba.njit`` function of the signature of
:func:`law_signature`) runs inside the compiled loop like the built-in ones.

:class:`Fn` wraps a numba dispatcher and a signature (numba's wrapper-address
protocol): it is what Python passes in, and numba types it as the
``FunctionType`` of its signature. Calls go to the function's native address
(:func:`_use_native_calls`); one costs some tens of nanoseconds more than an
inlined call (its arguments are passed again), which is why references are
evaluated a block of times per call.

Signatures (every array float64 and C-contiguous; ``n`` links):

* dynamics of an arm, the fields of :class:`Dyn`:
  ``gravity(P, g, cs, G, w)``, ``rnea(P, g, cs, qd, qdd, tau, w)``,
  ``forward(P, g, cs, qd, tau, qdd, w) -> bool``, ``mass(P, q, M, w)``
  (``cs`` (2, n) the cosines and sines of the absolute angles, ``w`` a planar
  workspace, see :mod:`.planar`);
* a law (:func:`law_signature`): ``law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim,
  tau, zd, w)``
  writes ``tau`` (n,) and the derivative ``zd`` of the law's own state ``z``;
* :data:`REF`: ``ref(rp, rt, P, i0, dt, out) -> int`` writes the desired joint
  motion at the times ``(i0 + i) dt`` into ``out[i]`` (k, 3, n) and returns the first
  ``i`` where it is undefined, or -1.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import threading
import time
from typing import NamedTuple

import numba.core.event
import numba.experimental.function_type  # noqa: F401  (registers typeof of Fn)
import numpy as np
from numba import types

from . import closed
from . import planar as k

F1 = types.float64[::1]
F2 = types.float64[:, ::1]
F3 = types.float64[:, :, ::1]
F8 = types.float64

GRAVITY = types.void(F2, F8, F2, F1, F2)
RNEA = types.void(F2, F8, F2, F1, F1, F1, F2)
FORWARD = types.boolean(F2, F8, F2, F1, F1, F1, F2)
MASS = types.void(F2, F1, types.float64[:, :], F2)   # M may be a view (layout A)
REF = types.int64(F1, F2, F2, F8, F8, F3)


#: seconds of compiling after which one line on stderr says what is compiled
ANNOUNCE_AFTER = 1.0
_announce = {"pending": []}


def _forked() -> None:
    # in a process forked inside a compiling() scope: the scope and its watcher are the
    # parent's; the child's own first uses announce as in a new process
    _announce["pending"] = []


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forked)


class _CompileCounter(numba.core.event.Listener):
    """Counts numba's ``numba:compile`` events: a function compiled in this process (a
    load from numba's on-disk cache is not one). A first use that takes a second only
    because numba starts up (about a second of CPU on a warm cache) is not announced
    as compiling."""

    count = 0

    def on_start(self, event):
        _CompileCounter.count += 1

    def on_end(self, event):
        pass


numba.core.event.register("numba:compile", _CompileCounter())


@contextlib.contextmanager
def compiling(what):
    """Around a first use that may compile: if it takes more than
    :data:`ANNOUNCE_AFTER` seconds of this process's CPU time (loading numba's cache
    takes little, however loaded the machine), or of waiting for the child process
    compiling a loop (:mod:`.warm`), one line on stderr names what is compiled
    (``what``, an :class:`Fn` or text, and whatever else the caller announced with
    :func:`will_compile`) and says that it happens once."""
    pending = _announce["pending"]
    if isinstance(what, Fn):
        if what.ready:
            yield
            return
        what = what.label
    pending.append(what)
    if len(pending) > 1:   # an outer compiling() owns the watcher
        yield
        return
    done = threading.Event()
    start = time.process_time()
    wall = time.perf_counter()
    compiles = _CompileCounter.count
    said = threading.Event()

    def watch(stop):
        from . import warm

        while not stop.wait(0.1):
            # this process's CPU time while it compiles, or the wall time while a child
            # compiles for it
            if (time.process_time() - start > ANNOUNCE_AFTER
                    and _CompileCounter.count > compiles) or (
                    warm.busy() and time.perf_counter() - wall > ANNOUNCE_AFTER):
                names = [n for n in dict.fromkeys(pending) if n]
                if not names:    # only loading so far (an unnamed outer scope)
                    continue
                text = names[0] if len(names) == 1 else \
                    ", ".join(names[:-1]) + " and " + names[-1]
                print(f"planarm: compiling {text} (first use only; cached for later runs) ...",
                      file=sys.stderr, flush=True)
                said.set()
                return

    from .. import _fork

    watcher = {}

    def run():
        stop = threading.Event()
        thread = threading.Thread(target=watch, args=(stop,), daemon=True)
        watcher.update(thread=thread, stop=stop)
        _fork.pausable(thread, pause)
        thread.start()

    def end():
        watcher["stop"].set()
        # gone before the caller goes on: a process with no other thread may fork (a
        # child compiling ahead, :mod:`.warm`; the report's helpers)
        watcher["thread"].join(1.0)
        _fork.pausable(watcher["thread"], None)

    def pause():
        # while this process forks (planarm._fork.Child): the thread stops, and a new one
        # watches on afterwards (unless the line was printed or the scope ended meanwhile)
        end()
        return lambda: None if said.is_set() or done.is_set() else run()

    run()
    try:
        yield
    finally:
        done.set()
        pending.clear()
        end()


def will_compile(what: str) -> None:
    """Add ``what`` to the line of an enclosing :func:`compiling` (not an empty label)."""
    if _announce["pending"] and what:
        _announce["pending"].append(what)


class Fn(types.WrapperAddressProtocol):
    """A compiled function of a fixed signature, passed to the loops by address.

    Compiled (or loaded from numba's cache) on first use; ``label`` names it in
    the compile announcement and in errors."""

    def __init__(self, dispatcher, sig, label: str):
        self.dispatcher = dispatcher
        self.sig = sig
        self.label = label
        self._addr = None

    def compile(self) -> None:
        """Compile (or load) for the signature now; raises numba's errors."""
        if self._addr is None:
            if not hasattr(self.dispatcher, "overloads"):   # NUMBA_DISABLE_JIT: Python
                self._addr = 0
                return
            if tuple(self.sig.args) not in self.dispatcher.overloads:
                from . import warm

                warm.wait_for(self.dispatcher)   # a child compiling it ahead
                will_compile(self.label)
                t0 = time.perf_counter()
                self.dispatcher.compile(self.sig)
                self.compile_seconds = time.perf_counter() - t0
            cres = self.dispatcher.overloads[tuple(self.sig.args)]
            self._addr = cres.library.get_pointer_to_function(
                cres.fndesc.llvm_cfunc_wrapper_name)

    @property
    def ready(self) -> bool:
        """Compiled (or loaded) in this process."""
        return self._addr is not None

    def __wrapper_address__(self):
        self.compile()
        return self._addr

    def signature(self):
        return self.sig

    def __call__(self, *args):
        """Call from Python (tests, single evaluations)."""
        self.compile()
        return self.dispatcher(*args)

    def __repr__(self):
        return f"Fn({self.label})"

    def __getstate__(self):
        """Pickled without what belongs to this process: the compiled addresses and
        the numba type's token (:func:`_fn_type`); another process finds its own."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("_native", "_nbtype")}
        state["_addr"] = None
        return state


def _native_address(fn: "Fn") -> int:
    """The address of ``fn``'s compiled function in numba's own calling convention
    (looked up once: numba asks for it every time it unboxes ``fn``)."""
    addr = getattr(fn, "_native", None)
    if addr is None:
        fn.compile()
        cres = fn.dispatcher.overloads[tuple(fn.sig.args)]
        addr = fn._native = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    return addr


def _use_native_calls() -> bool:
    """Let numba call an :class:`Fn` at its native address, as it calls a dispatcher
    passed as a first-class function, instead of through the C wrapper (which
    marshals every argument again: ~25 ns a call). Where numba's internals are not as
    expected nothing changes and calls take the wrapper."""
    try:
        from numba.experimental import function_type as ft

        original = ft._get_jit_address
    except (ImportError, AttributeError):   # pragma: no cover - numba moved it
        return False
    if getattr(original, "_planarm", False):
        return True

    def get_jit_address(func, sig):
        if isinstance(func, Fn):
            return _native_address(func)
        return original(func, sig)

    get_jit_address._planarm = True
    ft._get_jit_address = get_jit_address
    wrapper = getattr(ft, "_get_wrapper_address", None)
    if wrapper is not None and not getattr(wrapper, "_planarm", False):
        def get_wrapper_address(func, sig):
            # an Fn's signature is precise (numba checks it, type by type, at every
            # unboxing: about 10 us a call for a loop's 14 functions)
            if type(func) is Fn and func._addr is not None:
                return func._addr
            return wrapper(func, sig)

        get_wrapper_address._planarm = True
        ft._get_wrapper_address = get_wrapper_address
    return True


class Dyn(NamedTuple):
    """An arm's parameters and its dynamics as compiled functions (see module doc):
    what a law reads as ``model`` and the loops as the plant."""

    P: np.ndarray
    g: float
    gravity: Fn
    rnea: Fn
    forward: Fn
    mass: Fn


def _fns(n: int):
    if n in closed.SIZES:
        src = (getattr(closed, f"gravity_cs_{n}"), getattr(closed, f"rnea_cs_{n}"),
               getattr(closed, f"forward_dynamics_cs_{n}"), getattr(closed, f"mass_matrix_{n}"))
        how = f"{n}-link closed-form"
    else:
        src = (k.gravity_cs_general, k.rnea_cs_general, k.forward_dynamics_cs_general,
               k.mass_matrix_general)
        how = "recursive"
    return tuple(Fn(d, s, f"the {how} dynamics") for d, s in zip(
        src, (GRAVITY, RNEA, FORWARD, MASS)))


_DYN: dict[int, tuple] = {}


def dynamics(P: np.ndarray, g: float) -> Dyn:
    """The :class:`Dyn` of the arm with parameters ``P`` (4, n): the closed forms for
    n in ``closed.SIZES``, the recursive algorithms otherwise."""
    n = P.shape[1]
    if n not in _DYN:
        _DYN[n] = _fns(n)
    return Dyn(np.ascontiguousarray(P, dtype=np.float64).copy(), float(g), *_DYN[n])


@functools.lru_cache(maxsize=None)
def dyn_type():
    """numba's type of a :class:`Dyn` (the same for every arm)."""
    from numba import typeof

    return typeof(dynamics(np.zeros((4, 3)), 0.0))


def law_signature():
    """The signature of a control law (built on first use)."""
    return types.void(F2, dyn_type(), F8, F1, F1, F2, F1, F1, F1, F1, F1, F1, F1, F2)


NATIVE_CALLS = _use_native_calls()


# -- typing the loops' arguments at each call ------------------------------------------------
#: numba types of :class:`Fn` signatures, each with its integer token (never reused)
_FN_TYPES: dict = {}
#: numba types of the structures typed by :func:`fast_typeof`, by their keys
_STRUCT_TYPES: dict = {}


def _fn_type(fn: "Fn"):
    """``fn``'s numba type and token, computed once per :class:`Fn` (numba builds and
    hashes a new ``FunctionType`` of the whole signature every time it types one)."""
    got = fn.__dict__.get("_nbtype")
    if got is None:
        ty = types.FunctionType(fn.sig)
        token = _FN_TYPES.setdefault(ty, (ty, len(_FN_TYPES)))
        got = fn._nbtype = token
    return got


def _key(v):
    """A hashable key that determines numba's type of ``v`` (a field of a structure the
    loops take), or None where it is not one of the kinds below."""
    t = type(v)
    if t is np.ndarray:
        f = v.flags
        return (v.dtype, v.ndim, f.c_contiguous, f.f_contiguous, f.writeable, f.aligned)
    if t is Fn:
        return ("fn", _fn_type(v)[1])
    if t is bool or t is float or t is np.float64:
        return t
    if t in _FAST:
        keys = tuple(_key(x) for x in v)
        return None if None in keys else (t, keys)
    return None


_FAST: set = set()


def fast_typeof(cls) -> None:
    """Register a quicker numba ``typeof`` for the NamedTuple class ``cls``: its type is
    looked up by a key of its fields' kinds (arrays by dtype, dimensions, layout,
    writeability and alignment, as numba types them; :class:`Fn` by signature)
    instead of being rebuilt at every call, which costs numba about half a
    millisecond for a :class:`~.sim.Sim`. Fields of other kinds take numba's own
    path."""
    from numba.core.typing.typeof import _typeof_tuple, typeof_impl

    _FAST.add(cls)

    @typeof_impl.register(cls)
    def _typeof(val, c):
        key = _key(val)
        if key is None:
            return _typeof_tuple(val, c)
        ty = _STRUCT_TYPES.get(key)
        if ty is None:
            ty = _STRUCT_TYPES[key] = _typeof_tuple(val, c)
        return ty


def _register_fn_typeof() -> None:
    from numba.core.typing.typeof import typeof_impl

    @typeof_impl.register(Fn)
    def _typeof_fn(val, c):
        return _fn_type(val)[0]


_register_fn_typeof()
fast_typeof(Dyn)
