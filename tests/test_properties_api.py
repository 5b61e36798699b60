"""Property-based tests of the public API (issue 11): every public function that takes
arrays, given random finite and non-finite values (nan, inf, 1e308, -0.0, huge ints),
shapes (scalars, wrong lengths, 2-D for 1-D, empty) and types (str, None, bool,
complex, lists of lists), either returns finite numbers or raises a
:class:`planarm.PlanarmError`: never another exception, never a silent inf/NaN (except
the sentinels a function documents: ``settling_time``'s NaN for "never settles", the
workspace's NaN outside the reachable set, the condition number's inf at a
singularity).

Deterministic (``derandomize=True``, no example database). A case that fails in a
module another change owns is a strict ``xfail`` naming the finding (see ``KNOWN``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import planarm
from planarm import PlanarArm, PlanarmError
from planarm import controllers as ctl
from planarm import metrics as mt
from planarm import reference as ref
from planarm import workspace as ws

#: deterministic, no example database, no deadline (first calls compile kernels)
FAST = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck), print_blob=False,
                phases=[Phase.explicit, Phase.generate] if os.environ.get(
                    "PLANARM_PROPS_NO_SHRINK") else list(Phase))

# -- values ----------------------------------------------------------------------------
#: special numbers worth trying everywhere
SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 1e308, -1e308, 1e200, -1e200, 1e-320, 5e-324,
           math.nan, math.inf, -math.inf, 10**400, -(10**30), 2**63, 3, 0, -7]
#: things that are not numbers
JUNK = [None, "x", "1.0", "", True, False, 1j, 1 + 2j, b"1", [], {}, {"a": 1}, object(),
        [[1.0, 2.0], [3.0]], [None, 1.0], ["a", "b", "c"], np.array(["a"]),
        np.array([1 + 1j, 2.0, 3.0]), [[[]]], slice(1)]

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_subnormal=False)
moderate = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_subnormal=False)
any_float = st.floats(allow_nan=True, allow_infinity=True)
number = st.one_of(st.sampled_from(SPECIAL), any_float, st.integers(), moderate)
junk = st.sampled_from(JUNK)


def vectors(n, elements=number):
    """Lists of numbers of length n (often), of a wrong length, or empty."""
    return st.one_of(
        st.lists(elements, min_size=n, max_size=n),
        st.lists(elements, min_size=0, max_size=n + 2),
    )


def matrices(n, elements=number):
    """Batches (B, n), wrong-width rows, ragged lists of lists, 3-D."""
    return st.one_of(
        st.integers(0, 4).flatmap(
            lambda b: st.lists(st.lists(elements, min_size=n, max_size=n), min_size=b,
                               max_size=b)),
        st.lists(st.lists(elements, min_size=0, max_size=n + 1), min_size=1, max_size=3),
        st.lists(st.lists(st.lists(elements, min_size=n, max_size=n), min_size=1, max_size=2),
                 min_size=1, max_size=2),
    )


def good(n, elements=moderate):
    """A plausible state: (n,) or (B, n) moderate finite numbers, as arrays."""
    return st.one_of(
        st.lists(elements, min_size=n, max_size=n).map(np.array),
        st.integers(1, 3).flatmap(lambda b: st.lists(
            st.lists(elements, min_size=n, max_size=n), min_size=b, max_size=b)).map(np.array),
    )


def anything(n):
    """Anything an array argument could be given: mostly plausible, often not."""
    return st.one_of(good(n), good(n, finite), vectors(n), matrices(n), number, junk)


def scalars():
    """Anything a scalar argument could be given."""
    return st.one_of(moderate, number, junk, vectors(1), st.just([1.0, 2.0]))


# -- the check -------------------------------------------------------------------------
def _arrays(obj, path="result", seen=None):
    """Yield (path, float ndarray) for every number reachable from ``obj``."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return
    seen.add(id(obj))
    if isinstance(obj, (bool, np.bool_, str, bytes, type(None))):
        return
    if isinstance(obj, (int, float, complex, np.number)):
        yield path, np.asarray(obj)
    elif isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fciu":
            yield path, obj
        elif obj.dtype.kind == "O":
            for i, x in enumerate(obj.ravel()):
                yield from _arrays(x, f"{path}[{i}]", seen)
    elif isinstance(obj, dict):
        for k, x in obj.items():
            yield from _arrays(x, f"{path}[{k!r}]", seen)
    elif isinstance(obj, (list, tuple)):
        for i, x in enumerate(obj):
            yield from _arrays(x, f"{path}[{i}]", seen)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(obj, planarm.PlanarArm) and f.name in _ARM_LIMITS:
                value = value[~np.isinf(value)]   # +-inf: a joint limit's documented "none"
            yield from _arrays(value, f"{path}.{f.name}", seen)


_ARM_LIMITS = ("q_min", "q_max", "qd_max", "tau_max")


def assert_finite(out, *, allow_nan=(), allow_inf=()):
    """Every number in ``out`` is finite, except NaN at the paths in ``allow_nan``
    and +-inf at those in ``allow_inf`` (documented sentinels)."""
    for path, a in _arrays(out):
        bad = ~np.isfinite(a)
        if path in allow_nan:
            bad &= ~np.isnan(a)
        if path in allow_inf:
            bad &= ~np.isinf(a)
        assert not np.any(bad), f"{path} has non-finite values: {a[bad] if a.ndim else a}"


def call(fn, *args, allow_nan=(), allow_inf=(), **kwargs):
    """``fn(*args, **kwargs)``: either a PlanarmError, or a finite result (returned)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # numpy's overflow warnings, SingularityWarning
        try:
            out = fn(*args, **kwargs)
        except PlanarmError as exc:
            assert str(exc), f"{type(exc).__name__} without a message"
            return None
    assert_finite(out, allow_nan=allow_nan, allow_inf=allow_inf)
    return out


# -- the cases: one per public function ------------------------------------------------
ARM = PlanarArm.seed()                       # 3 links
ARM2 = PlanarArm([1.0, 0.7], [1.0, 0.5])     # 2 links
ARMS = st.sampled_from([ARM, ARM2])
CASES = {}


def case(name):
    def register(fn):
        CASES[name] = fn
        return fn
    return register


def _arm_states(data, names, arm=None):
    arm = arm or data.draw(ARMS, "arm")
    return arm, [data.draw(anything(arm.n), name) for name in names]


# planarm.__all__: kinematics and dynamics, (arm, q[, qd[, qdd / tau]])
_STATE_FUNCS = {
    "frames": ("q",), "fk": ("q",), "joint_positions": ("q",), "jacobian": ("q",),
    "jacobian_dot": ("q", "qd"), "com_jacobians": ("q",), "manipulability": ("q",),
    "sigma_min": ("q",), "is_singular": ("q",),
    "mass_matrix": ("q",), "coriolis_matrix": ("q", "qd"), "coriolis_vector": ("q", "qd"),
    "gravity_vector": ("q",), "bias": ("q", "qd"), "inverse_dynamics": ("q", "qd", "qdd"),
    "forward_dynamics": ("q", "qd", "tau"), "kinetic_energy": ("q", "qd"),
    "potential_energy": ("q",), "total_energy": ("q", "qd"),
    "linearize": ("q", "qd", "tau"),
}


def _state_case(fname, names):
    def run(data):
        arm, args = _arm_states(data, names)
        call(getattr(planarm, fname), arm, *args)
    return run


for _f, _names in _STATE_FUNCS.items():
    case(_f)(_state_case(_f, _names))


@case("to_control")
def _(data):
    arm, (q,) = _arm_states(data, ("q",))
    call(lambda a, x: np.asarray(planarm.to_control(a, x).A), arm, q)


@case("wrap_angle")
def _(data):
    call(planarm.wrap_angle, data.draw(anything(3)))


@case("ik")
def _(data):
    arm = data.draw(ARMS)
    x, y, phi = (data.draw(scalars()) for _ in range(3))
    call(planarm.ik, arm, x, y, phi, elbow=data.draw(st.sampled_from(["down", "up", "x", 1])))


@case("ik_numeric")
def _(data):
    arm = data.draw(ARMS)
    x, y = data.draw(scalars()), data.draw(scalars())
    phi = data.draw(st.one_of(st.none(), scalars()))
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "q0": anything(arm.n), "damping": scalars(), "tol": scalars(),
        "max_iter": st.one_of(st.integers(-5, 50), junk, st.sampled_from([1e9, 2.5]))}))
    call(planarm.ik_numeric, arm, x, y, phi, **kw)


@case("ik_path")
def _(data):
    arm = ARM
    xs, ys, phis = (data.draw(st.one_of(vectors(4), anything(1))) for _ in range(3))
    call(planarm.ik_path, arm, xs, ys, phis,
         q0=data.draw(st.one_of(st.none(), anything(arm.n))))


@case("PlanarArm")
def _(data):
    n = data.draw(st.integers(1, 4))
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "com": anything(n), "inertia": anything(n), "gravity": scalars(),
        "name": st.one_of(st.text(max_size=5), junk)}))
    call(PlanarArm, data.draw(anything(n)), data.draw(anything(n)), **kw)


# reference and trajectories: constructors, then evaluate() at random times
@case("Setpoint")
def _(data):
    r = call(ref.Setpoint, data.draw(anything(3)))
    if r is not None:
        call(r.evaluate, ARM, data.draw(st.one_of(anything(2), scalars())))


@case("Setpoint.hold")
def _(data):
    call(ref.Setpoint.hold, data.draw(anything(3)))


@case("Circle")
def _(data):
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "center": anything(2), "radius": scalars(), "omega": scalars(), "phi": scalars(),
        "phase": scalars(), "elbow": st.sampled_from(["down", "up", None, "x"])}))
    r = call(ref.Circle, **kw)
    if r is not None:
        call(r.evaluate, ARM, data.draw(st.one_of(anything(2), scalars())))


@case("JointTrajectory")
def _(data):
    t = data.draw(st.one_of(st.just([0.0, 0.5, 1.0]), anything(3)))
    q = data.draw(st.one_of(good(3), anything(3), matrices(3)))
    bc = data.draw(st.sampled_from(["clamped", "natural", "not-a-knot", "x", None]))
    r = call(ref.JointTrajectory, t, q, bc=bc)
    if r is not None:
        call(r.evaluate, ARM, data.draw(st.one_of(anything(2), scalars())))


@case("quintic")
def _(data):
    q0, q1 = data.draw(anything(3)), data.draw(anything(3))
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "qd0": anything(3), "qd1": anything(3), "qdd0": anything(3), "qdd1": anything(3),
        "t0": scalars(), "vmax": anything(3), "amax": anything(3)}))
    r = call(ref.quintic, q0, q1, data.draw(scalars()), **kw)
    if r is not None:
        call(r.evaluate, ARM, data.draw(st.one_of(anything(2), scalars())))


@case("quintic_coefficients")
def _(data):
    call(ref.quintic_coefficients, data.draw(scalars()), data.draw(anything(3)),
         data.draw(anything(3)), data.draw(st.one_of(scalars(), anything(3))))


@case("trapezoidal")
def _(data):
    r = call(ref.trapezoidal, data.draw(anything(3)), data.draw(anything(3)),
             data.draw(st.one_of(scalars(), anything(3))),
             data.draw(st.one_of(scalars(), anything(3))), t0=data.draw(scalars()))
    if r is not None:
        call(r.evaluate, ARM, data.draw(st.one_of(anything(2), scalars())))


@case("task_line")
def _(data):
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "phi0": scalars(), "phi1": st.one_of(st.none(), scalars()), "t0": scalars(),
        "elbow": st.sampled_from(["down", "up", "x"])}))
    p0 = data.draw(st.one_of(st.just((1.5, 0.2)), anything(2)))
    p1 = data.draw(st.one_of(st.just((1.2, -0.3)), anything(2)))
    r = call(ref.task_line, p0, p1, data.draw(scalars()), **kw)
    if r is not None:
        call(r.evaluate, ARM, data.draw(st.one_of(anything(2), scalars())))


@case("FigureEight")
def _(data):
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "center": anything(2), "ax": scalars(), "ay": scalars(), "omega": scalars(),
        "phi": scalars(), "elbow": st.sampled_from(["down", "up", "x"])}))
    r = call(ref.FigureEight, **kw)
    if r is not None:
        call(r.evaluate, ARM, data.draw(st.one_of(anything(2), scalars())))


# metrics: time series in, numbers out
def _series(data, n):
    N = data.draw(st.integers(0, 5))
    return st.one_of(
        st.lists(st.lists(finite, min_size=n, max_size=n), min_size=N, max_size=N).map(np.array),
        anything(n))


def _times(data):
    return data.draw(st.one_of(st.integers(0, 5).map(lambda N: np.linspace(0, 1, N)),
                               anything(4)))


@case("metrics.rms")
def _(data):
    call(mt.rms, data.draw(_series(data, 3)))


@case("metrics.settling_time")
def _(data):
    call(mt.settling_time, _times(data), data.draw(_series(data, 3)), data.draw(anything(3)),
         data.draw(anything(3)), band=data.draw(st.one_of(st.just(0.02), scalars())),
         allow_nan=("result",))


@case("metrics.overshoot")
def _(data):
    call(mt.overshoot, data.draw(_series(data, 3)), data.draw(anything(3)),
         data.draw(anything(3)))


@case("metrics.effort")
def _(data):
    call(mt.effort, _times(data), data.draw(_series(data, 3)))


@case("metrics.chattering")
def _(data):
    call(mt.chattering, _times(data), data.draw(_series(data, 3)))


@case("metrics.chattering_hf")
def _(data):
    call(mt.chattering_hf, _times(data), data.draw(_series(data, 3)))


@case("metrics.compute")
def _(data):
    args = [_times(data), data.draw(_series(data, 3)), data.draw(_series(data, 3)),
            data.draw(_series(data, 3)), data.draw(_series(data, 2)), data.draw(_series(data, 2))]
    call(mt.compute, *args, setpoint=data.draw(st.booleans()),
         allow_nan=("result.settling_time[0]", "result.settling_time[1]",
                    "result.settling_time[2]"))


# workspace
@case("workspace.inner_radius")
def _(data):
    call(ws.inner_radius, data.draw(anything(3)))


@case("workspace.annulus")
def _(data):
    call(ws.annulus, data.draw(ARMS), data.draw(st.one_of(st.none(), scalars())))


@case("workspace.reachable")
def _(data):
    call(ws.reachable, data.draw(ARMS), data.draw(st.one_of(st.none(), scalars())),
         resolution=data.draw(st.one_of(st.integers(-2, 12), junk, st.just(3.0))),
         extent=data.draw(st.one_of(st.none(), anything(4))))


@case("workspace.is_reachable")
def _(data):
    call(ws.is_reachable, data.draw(ARMS), data.draw(anything(2)), data.draw(anything(2)),
         data.draw(st.one_of(st.none(), scalars())))


@case("workspace.condition_number")
def _(data):
    arm = data.draw(ARMS)
    call(ws.condition_number, arm, data.draw(anything(arm.n)),
         data.draw(st.sampled_from(["position", "pose", "x"])), allow_inf=("result",))


@case("workspace.configurations")
def _(data):
    arm = data.draw(ARMS)
    call(ws.configurations, arm, data.draw(anything(2)), data.draw(anything(2)),
         data.draw(st.one_of(st.none(), scalars())),
         phi_samples=data.draw(st.one_of(st.integers(-1, 20), junk)),
         allow_nan=("result",))


def _map_case(fn, allow_inf):
    def run(data):
        arm = data.draw(ARMS)
        call(fn, arm, phi=data.draw(st.one_of(st.none(), scalars())),
             task=data.draw(st.sampled_from(["position", "pose", 3])),
             resolution=data.draw(st.one_of(st.integers(-1, 6), junk)),
             phi_samples=data.draw(st.one_of(st.integers(-1, 12), junk)),
             extent=data.draw(st.one_of(st.none(), anything(4))),
             allow_nan=("result.values", "result.q"),
             allow_inf=("result.values",) if allow_inf else ())
    return run


case("workspace.manipulability_map")(_map_case(ws.manipulability_map, False))
case("workspace.condition_map")(_map_case(ws.condition_map, True))


# environment
@case("environment.Wall")
def _(data):
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "point": anything(2), "normal": anything(2), "stiffness": scalars(),
        "damping": scalars(), "friction": scalars()}))
    w = call(planarm.environment.Wall, **kw)
    if w is not None:
        call(w.penetration, data.draw(moderate), data.draw(moderate))


@case("environment.Obstacle")
def _(data):
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "center": anything(2), "radius": scalars(), "stiffness": scalars(),
        "damping": scalars(), "friction": scalars()}))
    call(planarm.environment.Obstacle, **kw)


@case("environment.contact_eigenvalues")
def _(data):
    q = data.draw(anything(3))
    F = data.draw(st.one_of(good(2, finite), anything(2), matrices(2)))
    call(planarm.environment.contact_eigenvalues, planarm.environment.Wall(friction=0.3),
         ARM, q, F)


# controllers.make: the law's gains given anything
_GAINS = {row["name"]: [g["name"] for g in row["gains"]] for row in ctl.table()}


@case("controllers.make")
def _(data):
    name = data.draw(st.sampled_from(sorted(_GAINS)))
    names = _GAINS[name] + ["zeta", "wn"]
    params = data.draw(st.dictionaries(st.sampled_from(names),
                                       st.one_of(scalars(), anything(3), matrices(3)),
                                       max_size=3))
    c = call(ctl.make, name, ARM, **params)
    if c is not None:              # PID's integral_limit defaults to inf: no limit
        call(c.describe, allow_inf=("result['integral_limit']",))


# simulate, briefly
_SIM_CTRL = {name: ctl.make(name, ARM) for name in ("pd", "ctc", "smc", "pid")}
_SIM_REF = ref.Setpoint([0.3, 0.2, -0.1])


@case("simulate")
def _(data):
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "q0": anything(3), "qd0": anything(3),
        "torque_limit": st.one_of(scalars(), anything(3)),
        "dt_out": st.one_of(st.just(0.01), scalars()),
        "substeps": st.one_of(st.integers(0, 3), junk)}))
    method = data.draw(st.sampled_from(["rk4", "rk45"]))
    if method == "rk45":
        kw.pop("substeps", None)
        # rk45 from a huge finite state never returns (a NaN step passes every test, see
        # tests/test_simulate_hangs.py, which runs those under a timeout): keep its finite
        # initial states moderate here (non-finite and junk ones are still drawn)
        for k in ("q0", "qd0"):
            if k in kw:
                try:
                    a = np.asarray(kw[k], dtype=np.float64)
                except (TypeError, ValueError, OverflowError):
                    continue
                if np.any(np.isfinite(a) & (np.abs(a) > 1e3)):
                    kw[k] = np.where(np.isfinite(a) & (np.abs(a) > 1e3), 1.0, a)
    dt_out = kw.get("dt_out")
    if isinstance(dt_out, float) and math.isfinite(dt_out) and 0 < dt_out < 1e-3:
        kw["dt_out"] = 0.01                   # the output size checks are elsewhere
    t_final = data.draw(st.one_of(st.just(0.05), scalars()))
    if isinstance(t_final, (int, float)) and not isinstance(t_final, bool) \
            and abs(t_final) > 0.2 and (isinstance(t_final, int) or math.isfinite(t_final)):
        t_final = 0.05                        # keep it short: see simulate.size below
    call(planarm.simulate, ARM, _SIM_CTRL[data.draw(st.sampled_from(sorted(_SIM_CTRL)))],
         _SIM_REF, t_final, method=method, **kw,
         allow_inf=("result.controller['integral_limit']",))   # PID's default: no limit


@case("simulate.size")
def _(data):
    """A run whose output cannot be allocated is refused before allocating."""
    t_final = data.draw(st.sampled_from([1e12, 4664451086670684487680, 1e300]))
    call(planarm.simulate, ARM, _SIM_CTRL["pd"], _SIM_REF, t_final,
         method=data.draw(st.sampled_from(["rk4", "rk45"])))


# identification and excitation (issue 15): a short log, plausible or not
_T_ID = np.arange(300) * 0.01
_Q_ID = np.column_stack([np.sin((k + 1) * 0.7 * _T_ID) for k in range(3)])


@case("identify")
def _(data):
    t = data.draw(st.one_of(st.just(_T_ID), anything(300), scalars()), "t")
    q = data.draw(st.one_of(st.just(_Q_ID), st.just(_Q_ID + 1e300), anything(3)), "q")
    tau = data.draw(st.one_of(st.just(_Q_ID * 5.0), anything(3)), "tau")
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "cutoff": scalars(), "qd_threshold": scalars(), "consistent": st.booleans(),
        "friction": st.sampled_from(["viscous", "none", "dry", None])}))
    # NaN is the documented "not identifiable / not fitted" of the per-joint arrays
    call(planarm.identify, ARM, t, q, tau=tau, **kw,
         allow_nan=("result.armature", "result.viscous", "result.coulomb"))


@case("excitation")
def _(data):
    kw = data.draw(st.fixed_dictionaries({}, optional={
        "period": scalars(), "harmonics": st.one_of(st.integers(0, 3), junk),
        "qd_max": st.one_of(scalars(), anything(3)), "qdd_max": scalars(),
        "tau_max": st.one_of(scalars(), anything(3)), "q_limits": anything(2),
        "seed": st.one_of(st.integers(-1, 3), junk)}))
    call(planarm.excitation, ARM2, grid=40, maxiter=3, cycles=1, **kw)


#: known findings not yet fixed: case -> the finding (strict xfail)
KNOWN: dict[str, str] = {}
#: cases that take longer per example: fewer of them
SLOW = {"simulate": 25, "simulate.size": 3, "identify": 30, "excitation": 20,
        "workspace.manipulability_map": 25, "workspace.condition_map": 25,
        "workspace.configurations": 30, "ik_path": 30, "ik_numeric": 40}


def _params():
    for name in sorted(CASES):
        marks = [pytest.mark.xfail(strict=True, reason=KNOWN[name])] if name in KNOWN else []
        yield pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("name", list(_params()))
def test_public_function_returns_finite_or_raises_planarm_error(name):
    run = CASES[name]
    examples = SLOW.get(name, 60)
    # a known failure need not be shrunk (slow): it only has to fail, as it does
    phases = [Phase.explicit, Phase.generate] if name in KNOWN else FAST.phases
    given(data=st.data())(settings(FAST, max_examples=examples, phases=phases)(run))()


def test_every_public_array_function_has_a_case():
    funcs = {n for n in planarm.__all__ if callable(getattr(planarm, n))
             and not isinstance(getattr(planarm, n), type)}
    funcs -= {"simulate_batch"}          # batched: the same checks as simulate per scenario
    assert funcs <= set(CASES), sorted(funcs - set(CASES))
    for mod, prefix in ((mt, "metrics."), (ws, "workspace.")):
        public = {n for n in mod.__all__ if callable(getattr(mod, n))
                  and not isinstance(getattr(mod, n), type)}
        assert {prefix + n for n in public} <= set(CASES), (mod.__name__, public)
