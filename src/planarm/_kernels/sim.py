"""Compiled closed-loop simulation: the plant, the integrators and the loop. Private.

The public side is :func:`planarm.simulate` (validation, packing, the Result).
Everything a run needs travels in one :class:`Sim` (a NamedTuple, built once by
:func:`planarm.simulate`): the plant's and the controller model's dynamics
(:class:`.fn.Dyn`), the control law and its gains, the reference, torque limits,
the plant's extras and the initial state. The law and the reference are
first-class functions (:mod:`.fn`), so each loop here is compiled once per
integrator for every law; the laws sit beside their classes in
:mod:`planarm.controllers`.

Plant extras (see :class:`planarm.uncertainty.Variation`): ``U (8, n)`` rows
viscous, coulomb, smoothing width, constant, amplitude and phase of the
sinusoidal disturbance, measurement-noise std of q and qd; ``uopt (12,)``
active flag, sinusoid frequency [Hz], band-limited-noise flag, seed, then the
environment: kind (0 none, 1 wall, 2 round obstacle), a wall's point and outward
normal (px, py, nx, ny) or an obstacle's centre and radius (cx, cy, R),
stiffness, damping, friction coefficient (uopt[9:12]); ``dsin (S, 3, n)``
amplitude, frequency [Hz], phase of the noise sinusoids.

Actuators and sensors (the rest of :class:`~planarm.uncertainty.Variation`): ``act
(ACT_ROWS, n)`` rows ``ACT_ARMATURE`` (reflected rotor inertia ``N^2 J_m`` [kg m^2]),
``ACT_QSTEP`` (the encoder's step at the joint [rad], 0 none), ``ACT_ALPHA`` (the
velocity filter's gain per tick, 0 none); ``aopt (AOPT_SIZE,)`` flags
``AOPT_ARMATURE``, ``AOPT_QUANTISED``, ``AOPT_FILTERED`` and the delay in ticks
``AOPT_DELAY``. With armature the plant's accelerations come from ``armature``
(:func:`forward_armature`: its mass matrix plus the armature on the diagonal, RNEA
and a Cholesky solve) instead of its closed-form forward dynamics; without it,
``NO_ARMATURE`` is never called. The current limit is folded into ``tlim`` and
the motor friction into ``U``'s viscous and Coulomb rows by
:func:`planarm.simulate`.

Joint stops (see :mod:`planarm.limits`): ``js (4, n)`` rows q_min, q_max, stiffness,
damping, applied by the first-class function ``stops`` (STOPS) when ``has_stops``;
runs without them take the same path as before and compile nothing for them.

The integrator state is ``x = [q, qd, z]``, ``z`` the law's own state (n + its
extra states; its derivative ``zd`` is zero for laws without one).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numba as nb
import numpy as np

from numba import types

from . import closed
from . import planar as k
from .fn import (F1, F2, F3, F8, FORWARD, GRAVITY, MASS, REF, RNEA, Dyn, Fn, dyn_type,
                 fast_typeof, law_signature)

#: per-step functions and the integrators allocate nothing and run without NRT
#: reference counting (see planar.py): with it, every array passed to or viewed in
#: them costs two atomic updates per call, more than the arithmetic. Their
#: workspace is allocated once by the caller (:func:`alloc`).
_step = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False)
#: the same, inlined (numba IR) into the caller: for the innermost loops, so that a
#: caller specialised on the number of links gets them unrolled
_inline = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False, inline="always")
#: the same for functions called only from compiled code: without the CPython wrapper
#: (boxing and unboxing every argument), which numba would otherwise generate and
#: optimise for each; about 15 % of a loop's first compilation
_inner = nb.njit(cache=True, nogil=True, boundscheck=False, _nrt=False, no_cpython_wrapper=True)

# environment kinds
ENV_NONE, ENV_WALL, ENV_DISK = range(3)
#: smoothing speed of contact friction [m/s]
V_SLIP = 1e-3
# status codes
OK, NONFINITE, STEP_COLLAPSE, SINGULAR, MAX_STEPS, BAD_TORQUE = range(6)
# rows of act (n per row) and entries of aopt (see the module doc)
ACT_ARMATURE, ACT_QSTEP, ACT_ALPHA = range(3)
ACT_ROWS = 3
AOPT_ARMATURE, AOPT_QUANTISED, AOPT_FILTERED, AOPT_DELAY = range(4)
AOPT_SIZE = 4
# rows of the loops' vector workspace ``vec`` (see :func:`alloc`): the velocity
# filter's state, then the delay line (one row per tick of delay)
VEC_FILTER = 12
VEC_DELAY = 13


@_step
def forward_armature(plant, act, q, cs, qd, tau, qdd, ws):
    """Plant accelerations with reflected rotor inertia (armature ``a = act[ACT_ARMATURE]``):
    ``(M(q) + diag(a)) qdd = tau - (C qd + G)``, from the plant's mass matrix and RNEA
    (``ws``'s scratch matrix and right-hand-side row) and a Cholesky solve. False if
    the matrix is not positive definite."""
    n = qd.shape[0]
    M = ws[k.MROW:k.MROW + n, :n]
    plant.mass(plant.P, q, M, ws)
    for i in range(n):
        qdd[i] = 0.0
    rhs = ws[k.RHS, :n]
    plant.rnea(plant.P, plant.g, cs, qd, qdd, rhs, ws)   # C qd + G
    for i in range(n):
        rhs[i] = tau[i] - rhs[i]
        M[i, i] += act[ACT_ARMATURE, i]
    return k.cholesky_solve(M, rhs, qdd)


@_step
def no_armature(plant, act, q, cs, qd, tau, qdd, ws):
    """Never called (the loops test ``aopt[AOPT_ARMATURE]`` first)."""
    return False


#: the armature's forward dynamics as a first-class function (chosen per run; the
#: signature takes the plant's :class:`~.fn.Dyn`)
ARMATURE_SIG = types.boolean(dyn_type(), F2, F1, F2, F1, F1, F1, F2)
NO_ARMATURE = Fn(no_armature, ARMATURE_SIG, "")   # trivial: not announced
ARMATURE = Fn(forward_armature, ARMATURE_SIG, "the armature dynamics")
#: act and aopt of a run without actuator options (the Sim's defaults)
NO_ACT = np.zeros((ACT_ROWS, 1))
NO_AOPT = np.zeros(AOPT_SIZE)


@_step
def no_stops(js, q, qd, buf):
    """No joint stops: ``buf`` unchanged."""
    return


#: the joint stops' torque as a first-class function (STOPS below; NO_STOPS without)
STOPS_SIG = types.void(F2, F1, F1, F1)
NO_STOPS = Fn(no_stops, STOPS_SIG, "")   # trivial: not announced
NO_JS = np.zeros((4, 1))


class Sim(NamedTuple):
    """One simulation, as the loops read it."""

    plant: Dyn            # the true arm
    model: Dyn            # the controller's model of it
    law: Fn               # the control law (signature fn.law_signature())
    G: np.ndarray         # the law's gains (rows named by its spec)
    reference: Fn         # signature fn.REF
    rp: np.ndarray        # the reference's parameters (m,)
    rt: np.ndarray        # and table (r, c)
    circle: bool          # rp is a circle's: metrics take its exact task point
    tlim: np.ndarray      # torque limits (n,), inf where none
    contact: Fn           # the environment's force (CONTACT; NO_CONTACT without one)
    extras: Fn            # friction and disturbances (EXTRAS; NO_EXTRAS without them)
    U: np.ndarray         # plant extras (8, n), see the module doc
    uopt: np.ndarray      # (12,)
    dsin: np.ndarray      # (S, 3, n)
    x0: np.ndarray        # initial state [q, qd, z]
    armature: Fn = NO_ARMATURE   # forward dynamics with armature (ARMATURE_SIG)
    act: np.ndarray = NO_ACT     # actuators and sensors (ACT_ROWS, n), see the module doc
    aopt: np.ndarray = NO_AOPT   # their flags and the delay (AOPT_SIZE,)
    stops: Fn = NO_STOPS         # the joint stops' torque (STOPS; NO_STOPS without them)
    js: np.ndarray = NO_JS       # joint stops (4, n): q_min, q_max, stiffness, damping
    has_stops: bool = False      # whether the plant has joint stops


class SimBatch(NamedTuple):
    """B simulations of one law and one reference, their arrays stacked on axis 0."""

    plant: Dyn            # functions (and the first scenario's parameters)
    model: Dyn
    Pp: np.ndarray        # (B, 4, n) plants
    gp: np.ndarray        # (B,)
    Pm: np.ndarray        # (B, 4, n) models
    gm: np.ndarray        # (B,)
    law: Fn
    G: np.ndarray         # (B, r, c)
    reference: Fn
    rp: np.ndarray        # (B, m)
    rt: np.ndarray        # (B, r, c)
    circle: bool
    tlim: np.ndarray      # (B, n)
    contact: Fn
    extras: Fn
    U: np.ndarray         # (B, 8, n)
    uopt: np.ndarray      # (B, 12)
    dsin: np.ndarray      # (B, S, 3, n)
    x0: np.ndarray        # (B, m)
    armature: Fn
    act: np.ndarray       # (B, ACT_ROWS, n)
    aopt: np.ndarray      # (B, AOPT_SIZE)
    stops: Fn
    js: np.ndarray        # (B, 4, n)
    has_stops: bool


fast_typeof(Sim)
fast_typeof(SimBatch)


@_inline
def scenario(sb, b):
    """Scenario ``b`` of a :class:`SimBatch` as a :class:`Sim`."""
    pl = sb.plant
    mo = sb.model
    return Sim(Dyn(sb.Pp[b], sb.gp[b], pl.gravity, pl.rnea, pl.forward, pl.mass),
               Dyn(sb.Pm[b], sb.gm[b], mo.gravity, mo.rnea, mo.forward, mo.mass),
               sb.law, sb.G[b], sb.reference, sb.rp[b], sb.rt[b], sb.circle,
               sb.tlim[b], sb.contact, sb.extras, sb.U[b], sb.uopt[b], sb.dsin[b], sb.x0[b],
               sb.armature, sb.act[b], sb.aopt[b], sb.stops, sb.js[b], sb.has_stops)


# -- the law, once per evaluation -----------------------------------------------------------
@_inline
def angles_cs(q, n, cs):
    """Cosines and sines of the absolute angles ``q_0 + ... + q_k`` into ``cs`` (2, n)."""
    th = 0.0
    for j in range(n):
        th += q[j]
        cs[0, j] = np.cos(th)
        cs[1, j] = np.sin(th)


@_inline
def control(s, t, q, qd, cs, qr, qdr, qddr, z, tau, zd, w):
    """The law's torques ``tau`` clipped to the limits, and the derivative ``zd`` of
    its state. Returns the index of the first joint whose torque is not finite, or -1.
    """
    for i in range(zd.shape[0]):
        zd[i] = 0.0
    s.law(s.G, s.model, t, q, qd, cs, qr, qdr, qddr, z, s.tlim, tau, zd, w)
    bad = -1
    for i in range(tau.shape[0]):
        ti = tau[i]
        if not np.isfinite(ti):
            if bad < 0:
                bad = i
        elif ti > s.tlim[i]:
            tau[i] = s.tlim[i]
        elif ti < -s.tlim[i]:
            tau[i] = -s.tlim[i]
    return bad


#: ticks of the reference evaluated per call in digital control (a call by address costs
#: about as much as a circle's evaluation)
REF_BLOCK = 64


def control_work_shape(n: int) -> tuple[int, int]:
    """Shape of the law's workspace ``w``: the planar kernels' rows, then, from row
    ``MROW + n`` on, the laws' own scratch (see planarm.controllers.Controller)."""
    return (k.MROW + n + 24 + 2 * n, max(n + 1, 9, 3 * n))



# -- the closed loop ---------------------------------------------------------------------
#: most ticks for which :func:`alloc` sizes ``rb`` to hold a batch's whole reference
#: (:func:`rk4_batch`): 14 MB for three links
REF_TABLE_MAX = 200_000


def alloc(n, delay=0, ticks=0):
    """Workspace of one simulation: plant and controller kernels' ``ws, wc``, the
    vectors ``vec`` (qr, qdr, qddr, tau, -, a, qdd, tau + extras, measured q, qd,
    -, -, the velocity filter's state ``VEC_FILTER``, then ``delay`` rows of the
    delay line from ``VEC_DELAY``),
    the controller-state derivative ``zb`` (4n), the stage derivatives ``kst``,
    three state buffers (sized for the largest state, 6n) and the cosines and
    sines of RK4's stage angles ``cs`` (4, n), and a block of reference values ``rb``
    (REF_BLOCK, 3, n); with ``ticks`` (a batch's control ticks, at most
    :data:`REF_TABLE_MAX`) ``rb`` holds ``ticks + 1`` rows, the reference at every tick,
    which :func:`rk4_batch` evaluates once for the scenarios that share it. Allocated
    in Python (a compiled allocation costs a second of first-run compilation)."""
    ws = np.empty((k.MROW + n, n + 1))
    wc = np.zeros(control_work_shape(n))
    vec = np.zeros((VEC_DELAY + int(delay), n))
    zb = np.zeros(4 * n)
    kst = np.empty((7, 6 * n))
    x = np.empty(6 * n)
    xs = np.empty(6 * n)
    xn = np.empty(6 * n)
    cs = np.empty((4, n))
    rows = int(ticks) + 1 if REF_BLOCK <= int(ticks) <= REF_TABLE_MAX else REF_BLOCK
    rb = np.empty((rows, 3, n))
    return ws, wc, vec, zb, kst, x, xs, xn, cs, rb


def step_signature():
    """The signature of the general RK4 step of the plant (:func:`rk4_general_step`)."""
    return types.boolean(_sim_type(), F8, F8, F1, F1, F2, F1, F2, F2, F1, F1, types.boolean)


def rk4_steps(sb) -> tuple:
    """``(step3, step3x, step)`` of :func:`rk4_batch` for the scenarios of ``sb``
    (:class:`SimBatch`): :func:`rk4_step_3`, :func:`rk4_step_3_extras` and
    :func:`rk4_general_step` as first-class functions, each replaced by a stand-in
    that is never called (:func:`no_step_3`, ...) where no scenario takes it (the
    tests of :func:`_takes`). So the rk4 loop's first compilation
    does not include the plant's step: the three-link step (the largest part, the
    closed-form dynamics inlined) compiles in this process while a child compiles the
    loop (:mod:`.warm`), and the other steps only for the plants that need them."""
    three = ((sb.Pp.shape[2] == 3) & (sb.uopt[:, 4] == ENV_NONE)
             & (sb.aopt[:, AOPT_ARMATURE] == 0.0))
    extras = (sb.uopt[:, 0] != 0.0) | bool(sb.has_stops)
    return (STEP_3 if np.any(three & ~extras) else NO_STEP_3,
            STEP_3_EXTRAS if np.any(three & extras) else NO_STEP_3_EXTRAS,
            general_step(None if not three.all() else no_step))


def run_signature():
    """The signature of :func:`_rk4_run` by address (:func:`rk4_run`)."""
    return types.int64(_sim_type(), F8, F8, F8, types.int64, types.boolean, F1, F2, F2, F2, F1,
                       F1, F2, F2, F2, F1, F2, F1, F1, F1, F2, F3, types.int64,
                       types.FunctionType(STEP_3_SIG), types.FunctionType(STEP_3_EXTRAS_SIG),
                       types.FunctionType(step_signature()))


def rk4_run() -> Fn:
    """:func:`_rk4_run` (one scenario of :func:`rk4_batch`) by address (built on first
    use: its signature types a Sim)."""
    return _by_address(_rk4_run, run_signature)


def general_step(fn=None) -> Fn:
    """:func:`rk4_general_step` (or its stand-in ``fn``, :func:`no_step`) by address
    (its signature types a Sim: built on first use)."""
    return _by_address(rk4_general_step if fn is None else fn, step_signature)


TWO_PI = 2.0 * np.pi


@_step
def no_contact(Pp, uopt, q, qd, ws, F):
    """No environment: no force."""
    F[0] = 0.0
    F[1] = 0.0
    return False


@_step
def no_extras(U, uopt, dsin, t, qd, tau, buf):
    """No friction or disturbance: ``buf = tau``."""
    for i in range(qd.shape[0]):
        buf[i] = tau[i]


@_step
def contact_force(Pp, uopt, q, qd, ws, F):
    """Environment force on the end effector into ``F`` (2,) [N]; True when in contact.

    A wall (point p0, outward normal n) or a round obstacle (centre c, radius R) is
    a spring-damper along the normal where the end effector penetrates it,
    ``f_n = max(0, k delta - b v_n)``, with Coulomb friction ``mu f_n`` along the
    surface, smoothed by ``tanh(v_t / V_SLIP)``. Leaves positions and velocities of
    ``q, qd`` in ``ws``."""
    F[0] = 0.0
    F[1] = 0.0
    kind = uopt[4]
    if kind == ENV_NONE:
        return False
    n = q.shape[0]
    k.positions(Pp, q, ws)
    k.velocities(Pp, qd, ws)
    px = ws[k.PX, n]
    py = ws[k.PY, n]
    vx = ws[k.VPX, n]
    vy = ws[k.VPY, n]
    if kind == ENV_WALL:
        nx = uopt[7]
        ny = uopt[8]
        delta = (uopt[5] - px) * nx + (uopt[6] - py) * ny
    else:
        dx = px - uopt[5]
        dy = py - uopt[6]
        r = np.sqrt(dx * dx + dy * dy)
        if r == 0.0:
            return False
        nx = dx / r
        ny = dy / r
        delta = uopt[7] - r
    if delta <= 0.0:
        return False
    vn = vx * nx + vy * ny
    fn = uopt[9] * delta - uopt[10] * vn
    if fn <= 0.0:
        return False
    tx = -ny
    ty = nx
    ft = -uopt[11] * fn * np.tanh((vx * tx + vy * ty) / V_SLIP)
    F[0] = fn * nx + ft * tx
    F[1] = fn * ny + ft * ty
    return True


@_step
def applied_torque(U, uopt, dsin, t, qd, tau, buf):
    """``tau`` plus the plant's torque disturbances minus its friction, into ``buf``."""
    n = qd.shape[0]
    w0 = TWO_PI * uopt[1] * t
    for i in range(n):
        d = U[3, i] + U[4, i] * np.sin(w0 + U[5, i])
        if uopt[2] != 0.0:
            for j in range(dsin.shape[0]):
                d += dsin[j, 0, i] * np.sin(TWO_PI * dsin[j, 1, i] * t + dsin[j, 2, i])
        buf[i] = tau[i] + d - U[0, i] * qd[i] - U[1, i] * np.tanh(qd[i] / U[2, i])


@_step
def stop_torque(js, q, qd, buf):
    """Add the joint stops' torques to ``buf``: where joint i is beyond its stop by
    ``delta > 0`` (``q - q_max`` or ``q_min - q``), a unilateral spring-damper pushes
    it back with ``max(0, k delta + b delta_dot)`` (it never pulls the joint into the
    stop). ``js`` (4, n): q_min, q_max (+-inf: none), stiffness k, damping b."""
    for i in range(q.shape[0]):
        d = q[i] - js[1, i]
        if d > 0.0:
            f = js[2, i] * d + js[3, i] * qd[i]
            if f > 0.0:
                buf[i] -= f
        else:
            d = js[0, i] - q[i]
            if d > 0.0:
                f = js[2, i] * d - js[3, i] * qd[i]
                if f > 0.0:
                    buf[i] += f


#: the environment and the plant's extras as first-class functions (chosen per run)
CONTACT_SIG = types.boolean(F2, F1, F1, F1, F2, F1)
EXTRAS_SIG = types.void(F2, F1, F3, F8, F1, F1, F1)
NO_CONTACT = Fn(no_contact, CONTACT_SIG, "")   # trivial: not announced
CONTACT = Fn(contact_force, CONTACT_SIG, "the contact model")
NO_EXTRAS = Fn(no_extras, EXTRAS_SIG, "")
EXTRAS = Fn(applied_torque, EXTRAS_SIG, "friction and disturbances")
STOPS = Fn(stop_torque, STOPS_SIG, "the joint stops")


@_inner
def plant_accel(s, t, q, qd, cs, tau, qdd, ws, buf):
    """Plant accelerations under ``tau`` plus friction, disturbances, the
    environment's force ``J^T F`` and the joint stops' torques (False if M
    singular). ``cs`` (2, n) holds the cosines and sines of q's absolute angles;
    ``buf`` (n,) scratch."""
    n = q.shape[0]
    plant = s.plant
    P = plant.P
    uopt = s.uopt
    armature = s.aopt[AOPT_ARMATURE] != 0.0
    if uopt[0] == 0.0 and uopt[4] == ENV_NONE and not s.has_stops:
        if armature:
            return s.armature(plant, s.act, q, cs, qd, tau, qdd, ws)
        return plant.forward(P, plant.g, cs, qd, tau, qdd, ws)
    if uopt[0] != 0.0:
        s.extras(s.U, uopt, s.dsin, t, qd, tau, buf)
    else:
        for i in range(n):
            buf[i] = tau[i]
    if uopt[4] != ENV_NONE:
        F = ws[k.RHS, :2]   # the workspace is n + 1 >= 2 wide
        if s.contact(P, uopt, q, qd, ws, F):
            fx = F[0]
            fy = F[1]
            ex = ws[k.PX, n]
            ey = ws[k.PY, n]
            for j in range(n):
                buf[j] += -(ey - ws[k.PY, j]) * fx + (ex - ws[k.PX, j]) * fy
    if s.has_stops:
        s.stops(s.js, q, qd, buf)
    if armature:
        return s.armature(plant, s.act, q, cs, qd, buf, qdd, ws)
    return plant.forward(P, plant.g, cs, qd, buf, qdd, ws)


@_inner
def closed_rhs(s, x, t, xdot, ws, wc, vec, zb, cs, rb):
    """State derivative of the continuous closed loop (reference, law, plant).

    ``vec[3]`` keeps the torque applied; ``cs`` (4, n) scratch. Returns a status
    code; for ``BAD_TORQUE`` the joint is left in ``vec[4, 0]``.
    """
    n = s.plant.P.shape[1]
    q = x[:n]
    qd = x[n:2 * n]
    r1 = rb[0:1]
    if s.reference(s.rp, s.rt, s.model.P, t, 1.0, r1) >= 0:
        return SINGULAR
    for i in range(n):
        vec[0, i] = r1[0, 0, i]
        vec[1, i] = r1[0, 1, i]
        vec[2, i] = r1[0, 2, i]
    csq = cs[0:2]
    angles_cs(q, n, csq)
    bad = control(s, t, q, qd, csq, vec[0], vec[1], vec[2], x[2 * n:], vec[3], zb, wc)
    if bad >= 0:
        vec[4, 0] = bad
        return BAD_TORQUE
    if not plant_accel(s, t, q, qd, csq, vec[3], vec[6], ws, vec[7]):
        return SINGULAR
    for i in range(n):
        xdot[i] = qd[i]
        xdot[n + i] = vec[6, i]
    for i in range(xdot.shape[0] - 2 * n):   # the law's own states
        xdot[2 * n + i] = zb[i]
    return OK



@functools.cache
def _sim_type():
    """numba's type of a :class:`Sim` (the same for every law, reference and arm: their
    functions are first-class, their parameters float64 arrays)."""
    from numba import typeof

    d = Dyn(np.zeros((4, 1)), 0.0, *(Fn(None, sig, "") for sig in
                                      (GRAVITY, RNEA, FORWARD, MASS)))
    law = Fn(None, law_signature(), "")
    one = np.zeros(1)
    return typeof(Sim(d, d, law, np.zeros((1, 1)), Fn(None, REF, ""), one, np.zeros((1, 1)),
                      False, one, NO_CONTACT, NO_EXTRAS, np.zeros((8, 1)), np.zeros(12),
                      np.zeros((1, 3, 1)), one, NO_ARMATURE, NO_ACT, NO_AOPT, NO_STOPS,
                      NO_JS, False))


#: the functions whose signature types a Sim, by address (:func:`_by_address`)
_BY_ADDRESS: dict = {}


def _by_address(fn, signature) -> Fn:
    """``fn`` as a first-class function of the signature ``signature()``, built once, on
    first use (a signature that types a :class:`Sim` is not built on import)."""
    if fn not in _BY_ADDRESS:
        _BY_ADDRESS[fn] = Fn(fn, signature(), "")
    return _BY_ADDRESS[fn]


def rhs() -> Fn:
    """:func:`closed_rhs` as a first-class function (what :func:`run_rk45` calls; one
    for every law and arm).

    Passed by address, it is compiled apart from the loop: on a cold cache in this
    process while a child compiles the loop (:mod:`.warm`), and the loop's first
    compilation does not optimise its code again. A call costs some tens of
    nanoseconds, against the law, the reference and the plant it evaluates."""
    return _by_address(closed_rhs, lambda: types.int64(_sim_type(), F1, F8, F1, F2, F2, F2,
                                                       F1, F2, F3))


@_inner
def plant_rhs(s, x, t, xdot, tau, ws, qdd, buf, cs):
    """Derivative of ``[q, qd]`` under the held torque ``tau`` (digital control);
    ``cs`` (2, n) scratch."""
    n = s.plant.P.shape[1]
    angles_cs(x, n, cs)
    if not plant_accel(s, t, x[:n], x[n:2 * n], cs, tau, qdd, ws, buf):
        return False
    for i in range(n):
        xdot[i] = x[n + i]
        xdot[n + i] = qdd[i]
    return True


#: |d| up to which a stage's angle increment d is rotated in by the Taylor polynomials
#: of sin d and cos d - 1 below (truncation < 2.4e-18 absolute there, < 1e-17
#: relative); libm beyond
ROT_MAX = 0.25


@_inline
def _rotate_angles(n, cs0, v, c, cs):
    """Cosines and sines of the absolute angles of ``q + c v`` into ``cs`` (2, n), from
    those of ``q`` in ``cs0``: with ``d_k = c (v_0 + ... + v_k)``,
    ``cos(th + d) = C + (C (cos d - 1) - S sin d)`` and
    ``sin(th + d) = S + (S (cos d - 1) + C sin d)``; to rounding the same as
    ``cos``/``sin`` of the sum, for a few multiply-adds instead of a ``sincos``.
    The polynomials hold for ``|d| <= ROT_MAX``; past it (a step of a quarter
    radian) the loop is redone with libm (kept out of the first loop, whose
    branch would cost as much as the polynomials)."""
    d = 0.0
    big = False
    for j in range(n):
        d += v[j]
        dj = c * d
        big |= abs(dj) > ROT_MAX
        cs[0, j], cs[1, j] = _rotate(cs0[0, j], cs0[1, j], dj)
    if big:
        d = 0.0
        for j in range(n):
            d += v[j]
            cs[0, j], cs[1, j] = _rotate_libm(cs0[0, j], cs0[1, j], c * d)


@_inline
def _rotate(C, S, d):
    """``(cos(th + d), sin(th + d))`` from ``C, S = cos th, sin th`` by the Taylor
    polynomials of ``sin d`` and ``cos d - 1`` (:func:`_rotate_angles`; ``|d| <=
    ROT_MAX``)."""
    x = d * d
    sn = d * (1.0 + x * (-1.0 / 6.0 + x * (1.0 / 120.0 + x * (-1.0 / 5040.0 + x * (
        1.0 / 362880.0 + x * (-1.0 / 39916800.0))))))
    cm = x * (-0.5 + x * (1.0 / 24.0 + x * (-1.0 / 720.0 + x * (1.0 / 40320.0 + x * (
        -1.0 / 3628800.0 + x * (1.0 / 479001600.0))))))
    return C + (C * cm - S * sn), S + (S * cm + C * sn)


@_inline
def _rotate_libm(C, S, d):
    """:func:`_rotate` with libm's ``sin d`` and ``cos d - 1``, for any ``d``."""
    sn = np.sin(d)
    cm = np.cos(d) - 1.0
    return C + (C * cm - S * sn), S + (S * cm + C * sn)


@_inline
def _rotate_3(C0, S0, C1, S1, C2, S2, v0, v1, v2, c):
    """:func:`_rotate_angles` of three links on values: the cosines and sines of the
    absolute angles of ``q + c v`` from those of ``q``."""
    d = 0.0
    d += v0
    d0 = c * d
    d += v1
    d1 = c * d
    d += v2
    d2 = c * d
    if abs(d0) > ROT_MAX or abs(d1) > ROT_MAX or abs(d2) > ROT_MAX:
        C0, S0 = _rotate_libm(C0, S0, d0)
        C1, S1 = _rotate_libm(C1, S1, d1)
        C2, S2 = _rotate_libm(C2, S2, d2)
    else:
        C0, S0 = _rotate(C0, S0, d0)
        C1, S1 = _rotate(C1, S1, d1)
        C2, S2 = _rotate(C2, S2, d2)
    return C0, S0, C1, S1, C2, S2


@_inline
def _takes(s):
    """Which RK4 step a scenario takes: ``(three, extras)``, whether it is a
    three-link arm without an environment or armature, and whether it has friction,
    disturbances or joint stops (:func:`rk4_steps` decides alike in Python)."""
    three = s.plant.P.shape[1] == 3 and s.uopt[4] == ENV_NONE and s.aopt[AOPT_ARMATURE] == 0.0
    return three, s.uopt[0] != 0.0 or s.has_stops


@_inline
def _rk4_step(s, three, extras, step3, step3x, step, t, h, x, tau, kst, xs, cs, ws, qdd, buf,
              fresh):
    """One classical RK4 step of length ``h`` of the plant ``x[:2n] = [q, qd]`` under
    the held torque ``tau``, in place; False if M is singular at a stage. ``fresh``:
    ``cs[0:2]`` already holds the cosines and sines of x's absolute angles.

    The three-link arm (the report's) without an environment or armature, the hot
    loop of the digital-control and batch benchmarks, takes ``step3``
    (:func:`rk4_step_3`), or with friction, disturbances or joint stops ``step3x``
    (:func:`rk4_step_3_extras`); every other plant ``step``
    (:func:`rk4_general_step`). :func:`_rk4_run` passes them by address
    (:func:`rk4_steps`), :func:`rk4_plant_step` calls them directly."""
    if three and not extras:
        return step3(s.plant.P, s.plant.g, t, h, x, tau, cs, fresh)
    if three:
        return step3x(s.plant.P, s.plant.g, s.extras, s.U, s.uopt, s.dsin, s.stops, s.js,
                      s.has_stops, t, h, x, tau, xs, cs, buf, fresh)
    return step(s, t, h, x, tau, kst, xs, cs, ws, qdd, buf, fresh)


@_step
def rk4_plant_step(s, t, h, x, tau, kst, xs, cs, ws, qdd, buf, fresh):
    """One RK4 step of the plant of ``s`` (:class:`Sim`), the step :func:`_rk4_run`
    takes (:func:`_rk4_step`), callable from Python; ``qdd``, ``buf`` (n,) scratch."""
    three, extras = _takes(s)
    return _rk4_step(s, three, extras, rk4_step_3, rk4_step_3_extras, rk4_general_step, t, h,
                     x, tau, kst, xs, cs, ws, qdd, buf, fresh)


@_inner
def rk4_general_step(s, t, h, x, tau, kst, xs, cs, ws, qdd, buf, fresh):
    """:func:`_rk4_step` of any plant: each stage is :func:`plant_rhs` (``fresh`` is
    not used)."""
    n = s.plant.P.shape[1]
    ok = True
    for stage in range(4):
        if stage == 0:
            for j in range(2 * n):
                xs[j] = x[j]
        else:
            c = h if stage == 3 else 0.5 * h
            for j in range(2 * n):
                xs[j] = x[j] + c * kst[stage - 1, j]
        ts = t + (0.0 if stage == 0 else (h if stage == 3 else 0.5 * h))
        ok &= plant_rhs(s, xs, ts, kst[stage], tau, ws, qdd, buf, cs[2:4])
    _rk4_combine(2 * n, h, x, kst)
    return ok


@_inner
def no_step(s, t, h, x, tau, kst, xs, cs, ws, qdd, buf, fresh):
    """The general step :func:`rk4_steps` passes when a batch takes none (never
    called)."""
    return False


@_inner
def no_step_3(P, g, t, h, x, tau, cs, fresh):
    """The three-link step :func:`rk4_steps` passes when a batch takes none (never
    called)."""
    return False


@_inner
def no_step_3_extras(P, g, extras, U, uopt, dsin, stops, js, has_stops, t, h, x, tau, xs, cs,
                     buf, fresh):
    """The same for the three-link step with extras."""
    return False


@_inline
def _rk4_combine(m, h, x, kst):
    for j in range(m):
        x[j] += h / 6.0 * (kst[0, j] + 2.0 * kst[1, j] + 2.0 * kst[2, j] + kst[3, j])


@_inner
def rk4_step_3(P, g, t, h, x, tau, cs, fresh):
    """:func:`_rk4_step` of a three-link arm without an environment, armature,
    friction, disturbances or joint stops (:func:`_rk4_step_3`; the hooks' arrays it
    does not read are stood in for by its own)."""
    return _rk4_step_3(P, g, False, False, no_extras, cs, x, cs, no_stops, cs, t, h, x, tau, x,
                       cs, tau, fresh)


@_inner
def rk4_step_3_extras(P, g, extras, U, uopt, dsin, stops, js, has_stops, t, h, x, tau, xs,
                      cs, buf, fresh):
    """:func:`_rk4_step` of a three-link arm without an environment or armature,
    with friction and disturbances (``extras``) or joint stops (:func:`_rk4_step_3`)."""
    return _rk4_step_3(P, g, uopt[0] != 0.0, has_stops, extras, U, uopt, dsin, stops, js, t, h,
                       x, tau, xs, cs, buf, fresh)


@_inline
def _rk4_step_3(P, g, extra, stopped, extras, U, uopt, dsin, stops, js, t, h, x, tau, xs, cs,
                buf, fresh):
    """:func:`_rk4_step` of a three-link arm without an environment or armature;
    ``extra``: with friction and disturbances (``extras(U, uopt, dsin, ...)``),
    ``stopped``: with joint stops (``stops(js, ...)``).

    The dynamics depend on q only through the cosines and sines of the absolute
    angles: they are computed once per step and rotated to each stage's angles
    (:func:`_rotate_3`), and the stages call the closed form on values
    (``closed.forward_dynamics_values_3``): each stage's velocities, accelerations
    and angles are carried to the next in registers, not stored and loaded back,
    and the stages' derivatives are summed as they come, in :func:`_rk4_combine`'s
    order. Friction, disturbances and joint stops read the stage's velocities and
    angles from ``xs`` and leave its torque in ``buf``.
    The stages are a loop, so that numba compiles one copy of the closed form (LLVM
    unrolls it). Together this more than halves the step's time. (Other sizes would
    need their own copy, each adding seconds of first-call compilation; they take
    the general path.) ``cs[0:2]`` holds the step's cosines and sines.

    Called by address (:func:`rk4_steps`) with the plant's parameters and, only when
    it has them, its extras, not the whole :class:`Sim`: each array argument is passed
    as its fields (pointer, shapes, strides), and a call with a Sim's costs about
    40 ns a step, one with the extras' about 18, one without them 5.
    """
    n = 3
    cs0 = cs[0:2]
    if not fresh:
        angles_cs(x, n, cs0)
    hooks = extra or stopped
    C0 = cs0[0, 0]
    S0 = cs0[1, 0]
    C1 = cs0[0, 1]
    S1 = cs0[1, 1]
    C2 = cs0[0, 2]
    S2 = cs0[1, 2]
    v0 = x[3]
    v1 = x[4]
    v2 = x[5]
    ok = True
    # the stage's velocities w and accelerations a (the previous stage's, at the top)
    w0, w1, w2 = v0, v1, v2
    a0 = a1 = a2 = 0.0
    p0 = p1 = p2 = 0.0      # the stages' velocities summed (the derivative of q)
    r0 = r1 = r2 = 0.0      # and their accelerations
    for stage in range(4):
        c = 0.0 if stage == 0 else (h if stage == 3 else 0.5 * h)
        if stage == 0:
            D0, T0, D1, T1, D2, T2 = C0, S0, C1, S1, C2, S2
        else:
            if stopped:   # the stage's angles, q + c (the previous stage's velocities)
                xs[0] = x[0] + c * w0
                xs[1] = x[1] + c * w1
                xs[2] = x[2] + c * w2
            D0, T0, D1, T1, D2, T2 = _rotate_3(C0, S0, C1, S1, C2, S2, w0, w1, w2, c)
            w0 = v0 + c * a0
            w1 = v1 + c * a1
            w2 = v2 + c * a2
        if hooks:
            xs[3] = w0
            xs[4] = w1
            xs[5] = w2
            qds = xs[n:2 * n]
            if extra:
                extras(U, uopt, dsin, t + c, qds, tau, buf)
            else:
                for j in range(n):
                    buf[j] = tau[j]
            if stopped:
                if stage == 0:
                    for j in range(n):
                        xs[j] = x[j]
                stops(js, xs[:n], qds, buf)
            t0 = buf[0]
            t1 = buf[1]
            t2 = buf[2]
        else:
            t0 = tau[0]
            t1 = tau[1]
            t2 = tau[2]
        good, a0, a1, a2 = closed.forward_dynamics_values_3(P, g, D0, T0, D1, T1, D2, T2,
                                                             w0, w1, w2, t0, t1, t2)
        ok = ok and good
        if stage == 0:
            p0, p1, p2, r0, r1, r2 = w0, w1, w2, a0, a1, a2
        elif stage == 3:
            p0 = p0 + w0
            p1 = p1 + w1
            p2 = p2 + w2
            r0 = r0 + a0
            r1 = r1 + a1
            r2 = r2 + a2
        else:
            p0 = p0 + 2.0 * w0
            p1 = p1 + 2.0 * w1
            p2 = p2 + 2.0 * w2
            r0 = r0 + 2.0 * a0
            r1 = r1 + 2.0 * a1
            r2 = r2 + 2.0 * a2
    h6 = h / 6.0
    x[0] += h6 * p0
    x[1] += h6 * p1
    x[2] += h6 * p2
    x[3] += h6 * r0
    x[4] += h6 * r1
    x[5] += h6 * r2
    return ok


@_inner
def _record(i, t, x, n, vec, out_t, out_x, out_tau, out_ref, Pp, Pm, uopt, contact, ws,
            placed):
    """Output sample i: state, torque, reference and (columns 2n, 2n+1 of
    ``out_ref``) the environment's force at this state, then (columns 2n+2 to
    2n+7, :data:`REF_COLS`) the plant's end-effector pose (x, y, phi) and the
    model's at the joint reference (the Result's ``x`` and, but for a circle,
    ``x_ref``). ``placed``: ``ws`` already holds the plant's positions at ``x``
    (the contact model leaves them so)."""
    out_t[i] = t
    for j in range(out_x.shape[1]):
        out_x[i, j] = x[j]
    for j in range(n):
        out_tau[i, j] = vec[3, j]
        out_ref[i, j] = vec[0, j]
        out_ref[i, n + j] = vec[1, j]
    out_ref[i, 2 * n] = 0.0
    out_ref[i, 2 * n + 1] = 0.0
    if uopt[4] != ENV_NONE:
        F = ws[k.SCR, :2]
        contact(Pp, uopt, x[:n], x[n:2 * n], ws, F)
        out_ref[i, 2 * n] = F[0]
        out_ref[i, 2 * n + 1] = F[1]
    if out_ref.shape[1] > 2 * n + 2:
        if not placed:
            k.positions(Pp, x[:n], ws)
        out_ref[i, 2 * n + 2] = ws[k.PX, n]
        out_ref[i, 2 * n + 3] = ws[k.PY, n]
        out_ref[i, 2 * n + 4] = ws[k.TH, n - 1]
        k.positions(Pm, vec[0], ws)
        out_ref[i, 2 * n + 5] = ws[k.PX, n]
        out_ref[i, 2 * n + 6] = ws[k.PY, n]
        out_ref[i, 2 * n + 7] = ws[k.TH, n - 1]


#: :func:`_record` by address, for :func:`run_rk45` (compiled apart from it, as
#: :func:`rhs`)
RECORD = Fn(_record, types.void(types.int64, F8, F1, types.int64, F2, F1, F2, F2, F2, F2, F2,
                                F1, types.FunctionType(CONTACT_SIG), F2, types.boolean), "")


#: the signatures of the three-link steps (:func:`rk4_step_3`, :func:`rk4_step_3_extras`)
STEP_3_SIG = types.boolean(F2, F8, F8, F8, F1, F1, F2, types.boolean)
STEP_3_EXTRAS_SIG = types.boolean(F2, F8, types.FunctionType(EXTRAS_SIG), F2, F1, F3,
                                  types.FunctionType(STOPS_SIG), F2, types.boolean, F8, F8,
                                  F1, F1, F1, F2, F1, types.boolean)
#: the three-link steps by address (:func:`rk4_steps`) and their stand-ins
STEP_3 = Fn(rk4_step_3, STEP_3_SIG, "")
NO_STEP_3 = Fn(no_step_3, STEP_3_SIG, "")
STEP_3_EXTRAS = Fn(rk4_step_3_extras, STEP_3_EXTRAS_SIG, "")
NO_STEP_3_EXTRAS = Fn(no_step_3_extras, STEP_3_EXTRAS_SIG, "")


def ref_cols(n: int) -> int:
    """Columns of the loops' ``out_ref``: qr, qdr, force (2), pose, reference pose."""
    return 2 * n + 8


@_inner
def _finite(x, m):
    """Index of the first non-finite entry among x[:m], or -1 (the buffers are longer
    than the state; their tails are never written). First without a branch per
    entry: ``sum x_j * 0`` is 0 when every entry is finite, NaN otherwise."""
    z = 0.0
    for j in range(m):
        z += x[j] * 0.0
    if z == 0.0:
        return -1
    for j in range(m):
        if not np.isfinite(x[j]):
            return j
    return -1


# metric accumulators, per scenario: index layout for an n-link arm
def acc_size(n: int) -> int:
    return 5 * n + 8


@_inner
def _accumulate(i, t, x, vec, Pp, Pm, circle, rp, ws, wc, acc, dt_out):
    """Add output sample i to the metric sums (same definitions as planarm.metrics).
    ``ws`` holds the plant's positions at ``x`` (:func:`.planar.positions`).

    Layout: [0:n] sum e^2, [n:2n] max |e|, [2n:3n] final |e|, [3n:4n] peak |tau|,
    [4n:5n] previous tau, then sum e_xy^2, max e_xy, final e_xy, effort, total
    variation, previous sum tau^2, count, spare.
    """
    n = Pp.shape[1]
    b = 5 * n
    ex = ws[k.PX, n]
    ey = ws[k.PY, n]
    if circle:
        ang = rp[3] * t + rp[6]
        dx = rp[0] + rp[2] * np.cos(ang)
        dy = rp[1] + rp[2] * np.sin(ang)
    else:
        k.positions(Pm, vec[0], wc)
        dx = wc[k.PX, n]
        dy = wc[k.PY, n]
    e2 = (ex - dx) ** 2 + (ey - dy) ** 2
    acc[b] += e2
    et = np.sqrt(e2)
    if et > acc[b + 1]:
        acc[b + 1] = et
    acc[b + 2] = et
    f = 0.0
    tv = 0.0
    for j in range(n):
        e = x[j] - vec[0, j]
        acc[j] += e * e
        ae = abs(e)
        if ae > acc[n + j]:
            acc[n + j] = ae
        acc[2 * n + j] = ae
        tj = vec[3, j]
        if abs(tj) > acc[3 * n + j]:
            acc[3 * n + j] = abs(tj)
        f += tj * tj
        if i > 0:
            tv += abs(tj - acc[4 * n + j])
        acc[4 * n + j] = tj
    if i > 0:
        acc[b + 3] += 0.5 * (f + acc[b + 5]) * dt_out
        acc[b + 4] += tv
    acc[b + 5] = f
    acc[b + 6] += 1.0


# Dormand-Prince 5(4) tableau (Dormand & Prince 1980), first same as last
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0.0],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
])
# error estimate: 5th-order minus embedded 4th-order weights (7 stages)
_E = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


@_step
def run_rk45(s, t_final, dt_out, rtol, atol, h_max, max_steps, out_t, out_x, out_tau, out_ref,
             info, ws, wc, vec, zb, kst, x, xs, xn, cs, rb, closed_rhs, record):
    """Adaptive Dormand-Prince 5(4); steps are shortened to land on each output time.

    The controller is evaluated at every stage (continuous time, as in Simulink).
    ``info`` (4,) receives: number of outputs written, failure time, failing
    state index, accepted steps. ``closed_rhs`` and ``record`` are
    :func:`closed_rhs` and :func:`_record` by address (:func:`rhs`, :data:`RECORD`).
    Returns a status code.
    """
    n = s.plant.P.shape[1]
    x0 = s.x0
    m = x0.shape[0]
    for j in range(m):
        x[j] = x0[j]
    n_out = out_t.shape[0]
    t = 0.0
    st = closed_rhs(s, x[:m], t, kst[0, :m], ws, wc, vec, zb, cs, rb)
    # the sample indices are typed int64 (np.int64): numba would compile _record again
    # for every integer literal it sees passed
    record(np.int64(0), t, x, n, vec, out_t, out_x, out_tau, out_ref, s.plant.P, s.model.P,
            s.uopt, s.contact, ws, False)
    info[0] = 1.0
    if st != OK:
        info[1] = t
        info[2] = vec[4, 0] if st == BAD_TORQUE else -1.0
        return st
    # initial step (Hairer's heuristic, simplified)
    d0 = 0.0
    d1 = 0.0
    for j in range(m):
        sc = atol + rtol * abs(x[j])
        d0 += (x[j] / sc) ** 2
        d1 += (kst[0, j] / sc) ** 2
    d0 = np.sqrt(d0 / m)
    d1 = np.sqrt(d1 / m)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h = min(h, h_max, dt_out)
    if not h > 0.0:   # NaN or 0: the state's derivative at t = 0 is not finite
        info[1] = t
        info[2] = float(_finite(kst[0], m))
        return NONFINITE
    steps = 0
    attempts = 0      # accepted and rejected: max_steps bounds the work, not the progress
    i_out = np.int64(1)
    while i_out < n_out:
        attempts += 1
        t_next = i_out * dt_out
        if t_next > t_final:
            t_next = t_final
        land = False
        if t + h >= t_next - 1e-12 * max(1.0, t_next):
            h = t_next - t
            land = True
        if not h >= 1e-13 * max(1.0, abs(t)) or attempts > max_steps:   # NaN included
            info[1] = t
            info[2] = -1.0
            return STEP_COLLAPSE if attempts <= max_steps else MAX_STEPS
        for stage in range(1, 7):
            for j in range(m):
                acc = 0.0
                for r in range(stage):
                    acc += _A[stage, r] * kst[r, j]
                xs[j] = x[j] + h * acc
            if stage == 6:
                for j in range(m):
                    xn[j] = xs[j]
            st = closed_rhs(s, xs[:m], t + _C[stage] * h, kst[stage, :m], ws, wc, vec, zb, cs,
                            rb)
            if st != OK:
                break
        err = 0.0
        if st == OK:
            for j in range(m):
                e = 0.0
                for r in range(7):
                    e += _E[r] * kst[r, j]
                sc = atol + rtol * max(abs(x[j]), abs(xn[j]))
                err += (h * e / sc) ** 2
            err = np.sqrt(err / m)
        if st != OK or not np.isfinite(err):
            bad = _finite(xs, m)
            if h < 1e-10 * max(1.0, abs(t)):
                info[1] = t
                if bad >= 0:
                    info[2] = float(bad)
                    return NONFINITE
                info[2] = vec[4, 0] if st == BAD_TORQUE else -1.0
                return st
            h *= 0.1
            continue
        if err <= 1.0:
            t = t_next if land else t + h
            for j in range(m):
                x[j] = xn[j]
                kst[0, j] = kst[6, j]
            steps += 1
            if land:
                # the controller output at the recorded state
                closed_rhs(s, x[:m], t, kst[0, :m], ws, wc, vec, zb, cs, rb)
                record(i_out, t, x, n, vec, out_t, out_x, out_tau, out_ref, s.plant.P,
                        s.model.P, s.uopt, s.contact, ws, False)
                i_out += 1
                info[0] = float(i_out)
            fac = 5.0 if err == 0.0 else min(5.0, 0.9 * err ** -0.2)
        else:
            fac = max(0.2, 0.9 * err ** -0.2)
        h = min(h * fac, h_max)
    info[3] = float(steps)
    return OK


@_inline
def _sensors(act, first, qm, qdm, qf):
    """The encoder and the velocity filter on the measured ``qm, qdm`` (n,), in place:
    ``qm`` to the nearest multiple of ``act[ACT_QSTEP]``, ``qdm`` through
    ``qf += alpha (qdm - qf)`` (``qf = qdm`` at the first tick), joints with a zero
    step or gain untouched."""
    for j in range(qm.shape[0]):
        dq = act[ACT_QSTEP, j]
        if dq > 0.0:
            qm[j] = dq * np.floor(qm[j] / dq + 0.5)
        a = act[ACT_ALPHA, j]
        if a > 0.0:
            if first:
                qf[j] = qdm[j]
            else:
                qf[j] += a * (qdm[j] - qf[j])
            qdm[j] = qf[j]


@_inner
def _rk4_run(s, t_final, dt_out, control_dt, substeps, record, out_t, out_x, out_tau,
             out_ref, acc, info, ws, wc, vec, zb, kst, x, xs, xn, cs, rb, ref_at, step3, step3x,
             step):
    """Digital control: the controller runs every ``control_dt`` with zero-order hold
    on measured states (possibly noisy, then quantised by the encoder, the velocity
    low-pass filtered: :func:`_sensors`); the torque it computes is applied after
    ``aopt[AOPT_DELAY]`` ticks (a delay line in ``vec``); the plant is integrated by
    ``substeps`` classical RK4 steps per tick.

    The PID integral is updated once per tick (forward Euler). ``dt_out`` must be
    a whole number of ticks. With ``record`` the outputs are written to the
    ``out_*`` arrays; the metric sums (:func:`_accumulate`) are always kept in
    ``acc``. Returns a status code; ``info`` as in :func:`run_rk45`.

    ``ref_at`` -2: the reference is evaluated here, :data:`REF_BLOCK` ticks at a time
    into ``rb``; otherwise ``rb`` already holds it at every tick (``ticks + 1`` rows)
    and ``ref_at`` is the first tick where it is undefined, or -1.

    The plant's RK4 steps ``step3, step3x, step`` (:func:`_rk4_step`) are compiled
    apart from this loop and passed by address (:func:`rk4_steps`).
    """
    n = s.plant.P.shape[1]
    three, extras = _takes(s)
    x0 = s.x0
    U = s.U
    m = x0.shape[0]
    for j in range(m):
        x[j] = x0[j]
    for j in range(acc.shape[0]):
        acc[j] = 0.0
    noisy = False
    for j in range(n):
        if U[6, j] > 0.0 or U[7, j] > 0.0:
            noisy = True
    if noisy:
        np.random.seed(int(s.uopt[3]))
    aopt = s.aopt
    sensed = aopt[AOPT_QUANTISED] != 0.0 or aopt[AOPT_FILTERED] != 0.0
    exact = not noisy and aopt[AOPT_QUANTISED] == 0.0   # the law sees x's angles
    delay = int(aopt[AOPT_DELAY])
    for r in range(VEC_DELAY, VEC_DELAY + delay):
        for j in range(n):
            vec[r, j] = 0.0   # no torque before the first computed one arrives
    ticks = int(round(t_final / control_dt))
    per_out = int(round(dt_out / control_dt))
    h = control_dt / substeps
    z = x[2 * n:m]
    qm = vec[8]
    qdm = vec[9]
    cs0 = cs[0:2]
    tabled = ref_at != -2
    undefined_at = ref_at if ref_at >= 0 else ticks + 1
    to_out = 1   # ticks to the next output sample
    for tick in range(ticks + 1):
        t = tick * control_dt
        for j in range(n):
            qm[j] = x[j]
            qdm[j] = x[n + j]
        if noisy:
            for j in range(n):
                qm[j] += U[6, j] * np.random.standard_normal()
                qdm[j] += U[7, j] * np.random.standard_normal()
        if sensed:
            _sensors(s.act, tick == 0, qm, qdm, vec[VEC_FILTER])
        j = tick if tabled else tick % REF_BLOCK
        if j == 0 and not tabled:   # the reference at the next block of ticks
            nb_ = min(REF_BLOCK, ticks + 1 - tick)
            bad = s.reference(s.rp, s.rt, s.model.P, float(tick), control_dt, rb[:nb_])
            undefined_at = tick + bad if bad >= 0 else ticks + 1
        if tick == undefined_at:
            info[1] = t
            return SINGULAR
        for i in range(n):
            vec[0, i] = rb[j, 0, i]
            vec[1, i] = rb[j, 1, i]
            vec[2, i] = rb[j, 2, i]
        if n == 3:
            angles_cs(qm, 3, cs0)   # unrolled
        else:
            angles_cs(qm, n, cs0)
        bad = control(s, t, qm, qdm, cs0, vec[0], vec[1], vec[2], z, vec[3], zb, wc)
        if bad >= 0:
            info[1] = t
            info[2] = float(bad)
            return BAD_TORQUE
        if delay > 0:   # apply the torque of tick - delay; keep this tick's
            line = vec[VEC_DELAY + tick % delay]
            for i in range(n):
                ti = line[i]
                line[i] = vec[3, i]
                vec[3, i] = ti
        to_out -= 1
        if to_out == 0:   # tick % per_out == 0
            to_out = per_out
            i_out = tick // per_out
            # the plant's positions at x, for the metrics and the record; with the
            # cosines and sines the law had when it saw x's angles
            if exact:
                k.positions_cs(s.plant.P, x[:n], cs0, ws)
            else:
                k.positions(s.plant.P, x[:n], ws)
            _accumulate(i_out, t, x, vec, s.plant.P, s.model.P, s.circle, s.rp, ws, wc, acc,
                        dt_out)
            if record:
                _record(i_out, t, x, n, vec, out_t, out_x, out_tau, out_ref, s.plant.P,
                        s.model.P, s.uopt, s.contact, ws, True)
            info[0] = float(i_out + 1)
        if tick == ticks:
            break
        for j in range(m - 2 * n):
            z[j] += control_dt * zb[j]
        for sub in range(substeps):
            # cs0 holds the angles of the measured state: x's unless noisy or
            # quantised, at the tick
            ok = _rk4_step(s, three, extras, step3, step3x, step, t, h, x, vec[3], kst, xs, cs,
                           ws, vec[6], vec[7], sub == 0 and exact)
            t += h
            bad = _finite(x, m)
            if not ok or bad >= 0:
                info[1] = t
                info[2] = float(bad)
                return NONFINITE if bad >= 0 else SINGULAR
    info[3] = float(ticks * substeps)
    return OK


@_step
def rk4_batch(sb, lo, hi, t_final, dt_out, control_dt, substeps, record, out_t, out_x, out_tau,
              out_ref, acc, info, status, ws, wc, vec, zb, kst, x, xs, xn, cs, rb, step3, step3x,
              step, run):
    """Digital control (:func:`_rk4_run`) of the scenarios ``lo <= b < hi`` of ``sb``
    (:class:`SimBatch`), one after another; releases the GIL, so that threads run
    ranges in parallel (:func:`planarm.simulate_batch`). :func:`planarm.simulate` runs
    digital control here too, as a batch of one: one compiled rk4 loop for both.

    Each scenario seeds its own random state, so its numbers do not depend on
    the batch or the thread that runs it. With ``record`` False the ``out_*``
    arrays have a leading dimension of 1 (unused). The work buffers are the
    range's own (:func:`alloc`).

    When ``rb`` holds a row per tick (``alloc(n, delay, ticks)``), the reference is
    evaluated there for a whole run, at the same times as the blocks of ``rb``
    otherwise, once for each run of scenarios with equal reference parameters and
    controller model (a sweep of the plant's uncertainty shares one): the numbers
    are the same, for a fifth less work per tick. ``step3, step3x, step``: the
    plant's RK4 steps (:func:`rk4_steps`); ``run``: :func:`_rk4_run` by address
    (:func:`rk4_run`), compiled apart from this loop: on a cold cache a child compiles
    it while this process compiles the loop (:mod:`.warm`).
    """
    ticks = int(round(t_final / control_dt))
    table = rb.shape[0] > ticks
    held = -1          # the scenario whose reference rb holds
    ref_at = -2
    for b in range(lo, hi):
        r = b if record else 0
        s = scenario(sb, b)
        if table:
            if held < 0 or not _same_reference(sb, held, b):
                ref_at = s.reference(s.rp, s.rt, s.model.P, 0.0, control_dt, rb[:ticks + 1])
                held = b
        status[b] = run(s, t_final, dt_out, control_dt, substeps, record, out_t[r],
                        out_x[r], out_tau[r], out_ref[r], acc[b], info[b], ws, wc, vec, zb,
                        kst, x, xs, xn, cs, rb, ref_at, step3, step3x, step)


@_inner
def _same_reference(sb, a, b):
    """Whether scenarios ``a`` and ``b`` of ``sb`` have the same reference: its
    parameters, table and the controller model it is solved for, entry by entry."""
    for i in range(sb.rp.shape[1]):
        if sb.rp[a, i] != sb.rp[b, i]:
            return False
    for i in range(sb.rt.shape[1]):
        for j in range(sb.rt.shape[2]):
            if sb.rt[a, i, j] != sb.rt[b, i, j]:
                return False
    for i in range(sb.Pm.shape[1]):
        for j in range(sb.Pm.shape[2]):
            if sb.Pm[a, i, j] != sb.Pm[b, i, j]:
                return False
    return True


# every process saves to numba's cache under a lock (:func:`.warm.install_cache_lock`):
# several processes compiling at once (a sweep's workers, commands run side by side)
# would otherwise number two entries of one function alike
from . import warm as _warm  # noqa: E402

_warm.install_cache_lock()
