"""The controller interface shared by the built-in laws and users' own controllers."""

from __future__ import annotations

import inspect
from typing import ClassVar

import numba as _nb
import numpy as np

from .. import _validate as v
from .._kernels import fn as kfn
from .._kernels import sim as ks
from ..errors import ConfigError, SimulationError
from ..model import PlanarArm
from .spec import LawSpec

__all__ = ["Controller", "gain", "law_kernel"]

#: how the built-in laws are compiled (no NRT: they allocate nothing; see
#: planarm._kernels.planar). A user's law may be any ``numba.njit`` function.
law_kernel = _nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False)
law_kernel.__doc__ = """Compile a law as the built-in laws are: ``numba.njit(cache=True,
nogil=True, boundscheck=False, _nrt=False)`` (a decorator; the law allocates nothing)."""


def gain(owner: str, name: str, value, *, minimum: float = 0.0, positive: bool = False):
    """A per-joint gain as a read-only float64 array (a scalar is kept as shape ())."""
    from .spec import Gain, _joint

    return _joint(owner, Gain(name, "", "", lower=minimum, strict=positive), value)


def _label(controller) -> str:
    """The controller's name and class, for messages: ``bad (class Bad)``."""
    cls = type(controller).__name__
    name = getattr(controller, "name", None)
    return cls if name in (None, cls) else f"{name} (class {cls})"


def require_compute(controller) -> None:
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


def checked_torques(controller, value, n: int, t) -> np.ndarray:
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
BUILT_IN: dict = {}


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
    law: ClassVar = None

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        spec = cls.__dict__.get("spec")
        if spec is not None:
            if not isinstance(spec, LawSpec):
                raise ConfigError(f"{cls.__name__}.spec: expected a planarm.controllers."
                                  f"LawSpec, got {type(spec).__name__}")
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

    def __init__(self, *args, model: PlanarArm | None = None, **gains):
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
        values = {}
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
    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        """Joint torques [N m] for one state (user controllers override this)."""
        require_compute(self)
        raise ConfigError(f"{_label(self)}: compute() must be overridden")  # pragma: no cover

    def extra_state(self, model: PlanarArm) -> np.ndarray:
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
        if cls.__dict__.get("_fn") is None:
            if cls.law is None:
                raise ConfigError(f"{cls.__name__}: has no compiled law")
            cls._fn = kfn.Fn(cls.law, kfn.law_signature(),
                             f"the {cls.spec.title} law" if cls.spec else cls.__name__)
        return cls._fn

    def gains(self) -> dict:
        """The gains by name, as given to the constructor (validated)."""
        return {g: getattr(self, g) for g in (self.spec.names if self.spec else ())}

    def pack(self, n: int) -> np.ndarray:
        """The gains array ``G`` of the compiled law (rows in :attr:`spec`)."""
        return self.spec.pack(self.gains(), n, self.name)

    def pack_for(self, model: PlanarArm, reference, t_final: float,
                 control_dt: float | None) -> np.ndarray:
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

    def torque(self, plant: PlanarArm, t, q, qd, q_ref, qd_ref, qdd_ref, z=None,
               torque_limit=None) -> np.ndarray:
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
            fn.compile()
        fn.dispatcher(self.pack(n), kfn.dynamics(model.params, model.gravity), float(t),
                      arrs[0], arrs[1], cs, *arrs[2:], zz, tlim, tau, zd,
                      np.zeros(ks.control_work_shape(n)))
        if not np.isfinite(tau).all():
            j = int(np.argmin(np.isfinite(tau)))
            raise SimulationError(f"{_label(self)}: the law's torque is not finite ({tau[j]} at "
                                  f"joint {j + 1}, t = {float(t):.6g} s): its inputs or gains are "
                                  f"too large for float64", t=float(t))
        return np.clip(tau, -tlim, tlim)

    def describe(self) -> dict:
        """Name and parameters, for results and reports."""
        d = {"controller": self.name}
        for g, val in self.gains().items():
            d[g] = val.tolist() if isinstance(val, np.ndarray) else val
        if self.model is not None:
            d["model"] = self.model.to_dict()
        return d

    def __repr__(self):
        parts = []
        for g, val in self.gains().items():
            parts.append(f"{g}={np.round(val, 6).tolist() if isinstance(val, np.ndarray) else val!r}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def _repr_html_(self):
        from .._display import controller_html

        return controller_html(self)
