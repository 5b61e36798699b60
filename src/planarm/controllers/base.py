"""The controller interface shared by the built-in laws and users' own controllers."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar

import numba as _nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _validate as v
from .._kernels import fn as kfn
from .._kernels import sim as ks
from ..errors import ConfigError, SimulationError
from ..model import PlanarArm
from .spec import LawSpec

if TYPE_CHECKING:
    from ..reference import Reference

__all__ = ["Controller", "gain", "law_kernel"]

#: the arrays a compiled law takes (float64; the annotation numba ignores)
LawArray = NDArray[np.float64]

#: how the built-in laws are compiled (no NRT: they allocate nothing; see
#: planarm._kernels.planar). A user's law may be any ``numba.njit`` function.
#: (``_nrt`` is a numba option its type stubs do not list)
_LAW_FLAGS: dict[str, Any] = {"nogil": True, "boundscheck": False, "_nrt": False}


def law_kernel(law: Callable[..., Any]) -> Any:
    """Compile a law as the built-in laws are (a decorator).

    ``numba.njit(cache=True, nogil=True, boundscheck=False, _nrt=False)``: the law
    allocates nothing, and numba caches it on disk so that the next process loads it.
    numba caches only functions defined in a file or a Jupyter cell; a law defined
    elsewhere (a plain interactive session, a doctest) is compiled once per process
    instead, where ``numba.njit(cache=True)`` would raise.

    Parameters
    ----------
    law : callable
        A function of the law signature ``law(G, model, t, q, qd, cs, qr, qdr, qddr,
        z, tlim, tau, zd, w)`` that writes the torques into ``tau`` (see "Writing
        your own controller" in the docs).

    Returns
    -------
    numba dispatcher
        The compiled law, for a :class:`Controller` subclass's ``law``.

    Examples
    --------
    Gravity compensation, ``tau = G(q)``, written as a law and run from rest: the arm
    does not move.

    >>> import planarm
    >>> from planarm.controllers import Controller, LawSpec, law_kernel
    >>> from planarm.reference import Setpoint
    >>> @law_kernel
    ... def hold_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    ...     model.gravity(model.P, model.g, cs, tau, w)
    >>> class Hold(Controller):
    ...     spec = LawSpec("hold-g", "gravity compensation", "tau = G(q)")
    ...     law = staticmethod(hold_law)
    >>> arm = planarm.PlanarArm.seed()
    >>> ref = Setpoint.hold([0.3, -0.2, 0.1])
    >>> res = planarm.simulate(arm, Hold(), ref, 0.5)
    >>> bool(abs(res.q[-1] - res.q[0]).max() < 1e-9)
    True
    """
    try:
        return _nb.njit(cache=True, **_LAW_FLAGS)(law)
    except RuntimeError as exc:
        # numba's cache locators know files and notebook cells only
        if "no locator available" not in str(exc):
            raise
    return _nb.njit(**_LAW_FLAGS)(law)


def gain(owner: str, name: str, value: ArrayLike, *, minimum: float = 0.0,
         positive: bool = False) -> NDArray[np.float64]:
    """A per-joint gain as a read-only float64 array (a scalar is kept as shape ())."""
    from .spec import Gain, _joint

    return _joint(owner, Gain(name, "", "", lower=minimum, strict=positive), value)


def _label(controller: object) -> str:
    """The controller's name and class, for messages: ``bad (class Bad)``."""
    cls = type(controller).__name__
    name = getattr(controller, "name", None)
    return cls if name in (None, cls) else f"{name} (class {cls})"


def require_compute(controller: object) -> None:
    """A ConfigError unless ``controller`` can be evaluated: a compiled law, or a
    :meth:`Controller.compute` overridden in Python."""
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller: expected a planarm.controllers.Controller, got "
                          f"{type(controller).__name__}")
    if controller.compiled:
        return
    if type(controller).compute is Controller.compute:
        raise ConfigError(
            f"{_label(controller)}: a Controller without a compiled law must override "
            f"compute(t, q, qd, q_ref, qd_ref, qdd_ref) to return the joint torques; this "
            f"class defines neither")


def checked_torques(controller: Controller, value: object, n: int, t: float) -> NDArray[np.float64]:
    """What a Python ``compute()`` returned as float64 torques of shape (n,), or a
    ConfigError naming the controller and its class, the time and what it returned (a
    string, None, a wrong shape). Non-finite values are returned: the caller decides."""
    name, cls, t = controller.name, type(controller).__name__, float(t)
    a = v.numbers(f"{name}: compute() of class {cls} at t = {t:.6g} s", value,
                  f"{n} torques [N m]")
    if a.shape != (n,):
        raise ConfigError(f"{name}: compute() must return {n} torques, got shape {a.shape} "
                          f"(class {cls}, at t = {t:.6g} s): {v.shown(value)}")
    return a


#: the built-in laws, short name -> class, in the order their modules define them
BUILT_IN: dict[str, type[Controller]] = {}


def law_error(controller: Controller, exc: Exception) -> str:
    """The message of a compiled law that numba cannot compile (simulate's and
    :meth:`Controller.torque`'s)."""
    first = str(exc).strip().splitlines()
    detail = next((ln.strip() for ln in first if ln.strip() and not ln.startswith("-")), "")
    return (f"controller {controller.name!r}: its compiled law {type(controller).__name__}.law "
            f"cannot be compiled for the law signature law(G, model, t, q, qd, cs, qr, qdr, "
            f"qddr, z, tlim, tau, zd, w) -> None (it must write tau in place and return "
            f"nothing): {detail[:300]}")


class Controller:
    """Base class of controllers: ``tau = law(t, q, qd, q_ref, qd_ref, qdd_ref)``.

    A controller whose class has a ``spec`` (:class:`planarm.controllers.LawSpec`) and
    a compiled ``law`` runs inside the compiled simulation loop: the built-in laws,
    and users' own compiled laws (see docs/custom-controllers.md)::

        class MyPD(planarm.controllers.Controller):
            spec = LawSpec("my-pd", "my PD", "tau = kp e + kd e'",
                           gains=(Gain("kp", "N m/rad", "stiffness"),
                                  Gain("kd", "N m s/rad", "damping")), model=False)
            law = staticmethod(my_pd_law)   # a numba.njit function, signature below

    The law's signature is ``law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim,
    tau, zd, w)``: it writes the torques ``tau`` [N m] (n,) and, for a law with
    its own state, the derivative ``zd`` of that state ``z``; ``G`` holds the gains
    in the rows of the spec (``spec.row("kp")``); ``model`` is the controller's
    model of the arm (``model.P``, ``model.g`` and the compiled ``model.gravity``,
    ``model.rnea``, ``model.forward``, ``model.mass``); ``cs`` (2, n) the cosines
    and sines of the absolute angles of ``q``; ``w`` a scratch workspace.

    A controller without a compiled law overrides :meth:`compute` in Python; it is
    then simulated by a Python loop (slower, same result semantics)::

        class MyPD(planarm.controllers.Controller):
            name = "my-pd"
            def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
                return 50.0 * (q_ref - q) + 10.0 * (qd_ref - qd)

    Parameters
    ----------
    *args, **gains
        The gains of the class's spec, by position (in the spec's order) or name.
    model : PlanarArm, optional
        The controller's own model of the arm (for model-based laws and for
        solving task-space references). Default: the plant being simulated.

    Examples
    --------
    A law in Python, and the built-in compiled PD with the same gains:

    >>> import numpy as np, planarm
    >>> class MyPD(planarm.controllers.Controller):
    ...     name = "my-pd"
    ...     def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
    ...         return 50.0 * (q_ref - q) + 10.0 * (qd_ref - qd)
    >>> arm = planarm.PlanarArm.seed()
    >>> state = (0.0, [0.1, 0.2, 0.3], [1.0, 0.0, -1.0], [0.5, 0.5, 0.5], [0.0] * 3, [0.0] * 3)
    >>> mine = MyPD().torque(arm, *state)
    >>> builtin = planarm.controllers.PD(kp=50.0, kd=10.0).torque(arm, *state)
    >>> mine.round(12).tolist(), bool(np.allclose(mine, builtin))
    ([10.0, 15.0, 20.0], True)
    >>> MyPD().compiled, planarm.controllers.PD(kp=50.0, kd=10.0).compiled
    (False, True)
    """

    name: ClassVar[str] = "custom"
    spec: ClassVar[LawSpec | None] = None
    law: ClassVar[Any] = None
    _fn: ClassVar[kfn.Fn | None]
    __signature__: ClassVar[inspect.Signature]

    def __init_subclass__(cls, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        spec = cls.__dict__.get("spec")
        if spec is not None:
            if not isinstance(spec, LawSpec):
                raise ConfigError(f"{cls.__name__}.spec: expected a planarm.controllers."
                                  f"LawSpec, got {type(spec).__name__}")
            # a gain is an attribute of the controller and a keyword of make(): it must
            # not take a name either already has
            taken = set(dir(Controller)) | {"arm", "model", "self"} | (
                {"zeta", "wn"} if spec.design else set())
            clash = [g.name for g in spec.gains if g.name in taken]
            if clash:
                why = ("a design parameter of make() (the spec has design=True)"
                       if clash[0] in ("zeta", "wn") else
                       f"make()'s {clash[0]} argument" if clash[0] in ("arm", "model") else
                       "an attribute every Controller has")
                raise ConfigError(f"{cls.__name__}.spec: gain {clash[0]!r}: expected a name "
                                  f"of its own, got {why}")
            if "name" not in cls.__dict__:
                cls.name = spec.name
            if cls.__module__.startswith("planarm.controllers.") and cls.law is not None:
                BUILT_IN[spec.name] = cls   # a built-in law: registered where it is defined
            if "__init__" not in cls.__dict__:
                params = []
                for g in spec.gains:
                    dflt = (inspect.Parameter.empty if g.default is None or
                            hasattr(g.default, "fn") else g.default)
                    params.append(inspect.Parameter(
                        g.name, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=dflt))
                params.append(inspect.Parameter("model", inspect.Parameter.KEYWORD_ONLY,
                                                default=None))
                cls.__signature__ = inspect.Signature(params)
        cls._fn = None

    def __init__(self, *args: Any, model: PlanarArm | None = None, **gains: Any) -> None:
        if model is not None:
            v.check_arm(model, f"{self.name}: model")
        self.model = model
        spec = self.spec
        if spec is None:
            if args or gains:
                raise ConfigError(f"{self.name}: takes no gains (its class has no spec), got "
                                  f"{', '.join(list(map(repr, args)) + sorted(gains))}")
            return
        if len(args) > len(spec.gains):
            raise ConfigError(f"{self.name}: expected at most {len(spec.gains)} gains by "
                              f"position ({', '.join(spec.names)}), got {len(args)}")
        gains = spec.canonical(gains, self.name)
        for g, a in zip(spec.gains, args):
            if g.name in gains:
                raise ConfigError(f"{self.name}: {g.name} given twice")
            gains[g.name] = a
        unknown = sorted(set(gains) - set(spec.names))
        if unknown:
            raise ConfigError(f"{self.name}: unknown gain {unknown[0]!r}; accepted: "
                              f"{', '.join(spec.names) or 'none'}")
        values: dict[str, Any] = {}
        for g in spec.gains:
            if g.name in gains:
                values[g.name] = gains[g.name]
            elif g.default is None or hasattr(g.default, "fn"):
                raise ConfigError(f"{self.name}: {g.name} is required ({g.doc} [{g.unit}]; "
                                  f"planarm.controllers.make designs it: {g.default_text()})")
            else:
                values[g.name] = g.default
        for key, val in spec.validate(values, self.name).items():
            setattr(self, key, val)

    # -- what subclasses provide ---------------------------------------------------
    def compute(self, t: float, q: NDArray[np.float64], qd: NDArray[np.float64],
                q_ref: NDArray[np.float64], qd_ref: NDArray[np.float64],
                qdd_ref: NDArray[np.float64]) -> ArrayLike:
        """Joint torques [N m] for one state (user controllers override this)."""
        require_compute(self)
        raise ConfigError(f"{_label(self)}: compute() must be overridden")  # pragma: no cover

    def extra_state(self, model: PlanarArm) -> NDArray[np.float64]:
        """Initial values of the law's own states beyond the n-vector ``z[:n]`` (the
        adaptive law's parameter estimates); empty for the others."""
        return np.zeros(0)

    # -- shared machinery ----------------------------------------------------------
    @property
    def compiled(self) -> bool:
        """True when the law runs in the compiled loop."""
        return self.spec is not None and type(self).law is not None

    @classmethod
    def kernel(cls) -> kfn.Fn:
        """The compiled law as a first-class function (compiled on first use)."""
        fn: kfn.Fn | None = cls.__dict__.get("_fn")
        if fn is None:
            if cls.law is None:
                raise ConfigError(f"{cls.__name__}: has no compiled law")
            # not a numba dispatcher (with NUMBA_DISABLE_JIT a law is a plain function)
            if not hasattr(cls.law, "overloads") and not (
                    getattr(_nb.config, "DISABLE_JIT", 0) and callable(cls.law)):
                raise ConfigError(f"{cls.__name__}.law: expected a numba-compiled function "
                                  f"(decorate it with planarm.controllers.law_kernel or "
                                  f"numba.njit), got {type(cls.law).__name__} "
                                  f"{getattr(cls.law, '__name__', cls.law)!r}")
            fn = cls._fn = kfn.Fn(cls.law, kfn.law_signature(),
                                  f"the {cls.spec.title} law" if cls.spec else cls.__name__)
        return fn

    def gains(self) -> dict[str, Any]:
        """The gains by name, as given to the constructor (validated)."""
        return {g: getattr(self, g) for g in (self.spec.names if self.spec else ())}

    def pack(self, n: int) -> NDArray[np.float64]:
        """The gains array ``G`` of the compiled law (rows in :attr:`spec`)."""
        assert self.spec is not None, f"{self.name}: has no spec"
        return self.spec.pack(self.gains(), n, self.name)

    def pack_for(self, model: PlanarArm, reference: Reference, t_final: float,
                 control_dt: float | None) -> NDArray[np.float64]:
        """The gains array ``G`` of one run: the law on ``model`` (the controller's
        model of the plant) following ``reference`` for ``t_final`` seconds, with the
        control period ``control_dt`` (None in continuous control). By default
        :meth:`pack`; a law whose gains are designed on the model and the reference
        (:class:`planarm.controllers.LQR`, :class:`~planarm.controllers.TVLQR`)
        overrides it and appends its designed gains after the spec's rows."""
        return self.pack(model.n)

    def model_for(self, plant: PlanarArm) -> PlanarArm:
        """The controller's model of ``plant`` (its own ``model``, or the plant)."""
        m = plant if self.model is None else self.model
        if m.n != plant.n:
            raise ConfigError(f"{self.name}: model has {m.n} links but the plant has {plant.n}")
        return m

    def torque(self, plant: PlanarArm, t: float, q: ArrayLike, qd: ArrayLike,
               q_ref: ArrayLike, qd_ref: ArrayLike, qdd_ref: ArrayLike,
               z: ArrayLike | None = None,
               torque_limit: ArrayLike | None = None) -> NDArray[np.float64]:
        """Evaluate the law once (the same compiled code the simulator runs).

        Returns tau [N m], shape (n,). ``z`` is the law's state (the PID integral).
        """
        n = plant.n
        arrs = []
        for name, a in zip(("q", "qd", "q_ref", "qd_ref", "qdd_ref"),
                           (q, qd, q_ref, qd_ref, qdd_ref)):
            arr, single = v.states(plant, f"{self.name}: torque: {name}", a)
            if not single:
                raise ConfigError(f"{self.name}: torque: {name}: expected one state of shape "
                                  f"({n},), got shape {arr.shape}")
            arrs.append(arr[0])
        t = v.finite_scalar(f"{self.name}: torque: t", t)
        if not self.compiled:   # compute() gets what the simulator passes: float arrays
            require_compute(self)
            tau = checked_torques(self, self.compute(t, *arrs), n, t)
            if not np.isfinite(tau).all():
                j = int(np.argmin(np.isfinite(tau)))
                raise SimulationError(f"{_label(self)}: compute() returned a non-finite torque "
                                      f"{tau[j]} at joint {j + 1}, t = {float(t):.6g} s",
                                      t=float(t))
            return tau
        model = self.model_for(plant)
        zz = (np.concatenate([np.zeros(n), self.extra_state(model)]) if z is None
              else np.ascontiguousarray(v.numbers(f"{self.name}: torque: z", z,
                                                  "the law's state (numbers)")))
        n_z = n + self.extra_state(model).shape[0]
        if zz.shape != (n_z,) or not np.isfinite(zz).all():
            raise ConfigError(f"{self.name}: torque: z: expected {n_z} finite numbers (the "
                              f"law's state), got {v.shown(z)}")
        if torque_limit is None:
            tlim = np.full(n, np.inf)
        else:
            tl = v.numbers(f"{self.name}: torque: torque_limit", torque_limit,
                           f"a number or {n} numbers [N m]")
            if tl.ndim > 1 or tl.ndim == 1 and tl.shape[0] != n or np.isnan(tl).any() \
                    or (tl <= 0).any():
                raise ConfigError(f"{self.name}: torque: torque_limit: expected a number or "
                                  f"{n} numbers > 0 [N m], got {v.shown(torque_limit)}")
            tlim = np.broadcast_to(tl, (n,)).copy()
        tau = np.empty(n)
        zd = np.empty(4 * n)
        cs = np.empty((2, n))
        ks.angles_cs(arrs[0], n, cs)
        fn = self.kernel()
        with kfn.compiling(fn):
            try:
                fn.compile()
            except Exception as exc:   # numba's TypingError and friends
                raise ConfigError(law_error(self, exc)) from None
        fn.dispatcher(self.pack(n), kfn.dynamics(model.params, model.gravity), float(t),
                      arrs[0], arrs[1], cs, *arrs[2:], zz, tlim, tau, zd,
                      np.zeros(ks.control_work_shape(n)))
        if not np.isfinite(tau).all():
            j = int(np.argmin(np.isfinite(tau)))
            raise SimulationError(f"{_label(self)}: the law's torque is not finite ({tau[j]} at "
                                  f"joint {j + 1}, t = {float(t):.6g} s): its inputs or gains are "
                                  f"too large for float64", t=float(t))
        return np.clip(tau, -tlim, tlim)

    def describe(self) -> dict[str, Any]:
        """Name and parameters, for results and reports."""
        d: dict[str, Any] = {"controller": self.name}
        for g, val in self.gains().items():
            d[g] = val.tolist() if isinstance(val, np.ndarray) else val
        if self.model is not None:
            d["model"] = self.model.to_dict()
        return d

    def __repr__(self) -> str:
        parts = []
        for g, val in self.gains().items():
            shown = np.round(val, 6).tolist() if isinstance(val, np.ndarray) else val
            parts.append(f"{g}={shown!r}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def _repr_html_(self) -> str:
        from .._display import controller_html

        return controller_html(self)
