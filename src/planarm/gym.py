r"""Gymnasium environments on planarm's compiled plant (``pip install planarm[gym]``).

Importing this module registers

* ``planarm/Reach-v0``: from a random start at rest, bring the end effector to a
  random reachable target;
* ``planarm/Track-v0``: follow the report's circle (centre (1.5, 0) m, radius
  0.5 m, 0.5 rad/s), starting on it at rest, for 20 s.

One step is one control tick (``control_dt``, default 1 ms): the action, joint
torques [N m] (n,), is clipped to the torque limits and held while the plant
advances by classical RK4 (``substeps`` steps per tick), the plant of
``planarm.simulate(method="rk4")`` with the same friction and disturbances.

Spaces (n links; ``float64``):

* action: ``Box(-torque_limit, torque_limit, (n,))``: by default
  (``torque_limit="arm"``) the arm's ``tau_max``, 100 N m for a joint without one;
  ``torque_limit=None``: the arm's ``tau_max`` alone (unbounded without one);
* observation, Reach: ``[cos q, sin q, qd, p - p*, p*]`` (3n + 4): the joint
  angles' cosines and sines, the joint rates [rad/s], ``p`` the end effector's
  position and ``p*`` the target [m];
* observation, Track: ``[cos q, sin q, qd, q_r - q, qd_r - qd, p - p_r]``
  (5n + 2), ``q_r, qd_r`` the circle's joint reference (by IK on the
  controller's nominal model), ``p_r`` its point.

Reward per step: :math:`r = -\|p - p^*\| - c_\tau \|\tau\|^2` (``p*`` the target or
the circle's point at the step's end), ``c_tau = 1e-4`` by default. Reach
terminates when :math:`\|p - p^*\| < 1` cm and :math:`\|\dot q\| < 0.05` rad/s;
both truncate after ``max_steps`` (Reach 2,000 = 2 s, Track 20,000 = 20 s) and
terminate if the simulation fails (a non-finite state).

Joint limits: an arm's position limits (``q_min``, ``q_max``) are joint stops, as in
:func:`planarm.simulate` (:mod:`planarm.limits`; ``joint_stops=False`` leaves them out,
a :class:`planarm.limits.JointStops` sets their stiffness and damping; a stop too
stiff for the RK4 step warns, as :func:`planarm.simulate` does). For an arm with
position limits, stops or not, Reach draws its start and the configuration whose tip
is its target within them (per joint, [-pi, pi] narrowed to the limits; a joint
whose limits miss [-pi, pi], the first 2 pi of its range); for an arm without, a
start in [-pi, pi] per joint and a target at 0.2-0.9 of the reach in any direction
(``arm.without_limits()`` gives those draws). Track, with stops, refuses a reference
that starts beyond them.

Uncertainty: ``variation`` (:class:`planarm.uncertainty.Variation`) changes the
plant (masses, payload, friction, disturbances); its ``noise_q``, ``noise_qd``
add Gaussian noise to the observed angles and rates, drawn from the
environment's ``np_random``. Resets are reproducible from ``reset(seed=...)``.

:class:`VectorReach` and :class:`VectorTrack` (``gymnasium.vector.VectorEnv``)
step all their environments in one compiled call; step for step they equal as
many single environments reset with the seeds ``seed + i``, and autoreset the
next step after an episode ends (Gymnasium's ``NEXT_STEP`` mode).

Examples
--------
>>> import gymnasium as gym, numpy as np, planarm.gym
>>> env = gym.make("planarm/Reach-v0")
>>> obs, info = env.reset(seed=1)
>>> obs.shape
(13,)
>>> obs, r, terminated, truncated, info = env.step(np.zeros(3))
>>> bool(r < 0)
True
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:   # pragma: no cover - the optional extra
    raise ImportError("planarm.gym needs gymnasium: pip install 'planarm[gym]'") from exc

from . import _validate as v
from ._kernels import gym as kg
from .environment import MAX_SUBSTEPS, ContactStiffnessWarning
from .errors import ConfigError
from .limits import JointStops, check_stop_step, resolve
from .model import PlanarArm
from .uncertainty import Variation

if TYPE_CHECKING:
    from .reference import Reference

__all__ = ["ReachEnv", "TrackEnv", "VectorReach", "VectorTrack"]

_TASKS = ("reach", "track")

_Arr = NDArray[np.float64]
_Bool = NDArray[np.bool_]
_Int = NDArray[np.int64]
#: the rows (environments) a call works on: indices into the batch
_Rows = Sequence[int | np.integer[Any]] | NDArray[np.integer[Any]]
#: the plant's arrays the kernels take first (P, g, U, uopt, dsin, tlim, js, has_stops),
#: and their workspace
_PlantArrays = tuple[_Arr, float, _Arr, _Arr, _Arr, _Arr, _Arr, bool]
#: the torque limit of a joint without ``tau_max`` under the default ``torque_limit="arm"``
DEFAULT_TORQUE_LIMIT = 100.0
_Work = tuple[_Arr, _Arr, _Arr, _Arr, _Arr, _Arr, _Arr]


def _start_range(arm: PlanarArm) -> tuple[_Arr, _Arr]:
    """Per joint, the range [rad] Reach draws its starts and its targets' configurations
    from: [-pi, pi], narrowed to the arm's position limits (a joint whose limits lie
    beyond +-pi: the first 2 pi of its range)."""
    lo = np.asarray(arm.q_min, dtype=float)
    hi = np.asarray(arm.q_max, dtype=float)
    a, b = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    beyond = a >= b   # the limits miss [-pi, pi]: both beyond one of its ends
    a = np.where(beyond, np.where(np.isfinite(lo), lo, hi - 2 * np.pi), a)
    b = np.where(beyond, np.where(np.isfinite(lo), np.minimum(hi, lo + 2 * np.pi), hi), b)
    return a, b


class _Plant:
    """The compiled plant shared by the environments: a Sim of the (varied) arm."""

    def __init__(self, arm: PlanarArm, variation: Variation | None,
                 torque_limit: ArrayLike | None | str, control_dt: float, substeps: int,
                 joint_stops: bool | JointStops) -> None:
        from . import controllers
        from .reference import Hold
        from .simulate import plan

        self.arm = v.check_arm(arm)
        self.n = arm.n
        if isinstance(torque_limit, str):
            if torque_limit != "arm":
                raise ConfigError(f"torque_limit: expected 'arm' (the arm's tau_max, "
                                  f"{DEFAULT_TORQUE_LIMIT:g} N m where it has none), None "
                                  f"(tau_max alone) or a number or one per joint [N m], got "
                                  f"{torque_limit!r}")
            tau_max = np.asarray(arm.tau_max, dtype=float)
            torque_limit = np.where(np.isfinite(tau_max), tau_max, DEFAULT_TORQUE_LIMIT)
        if variation is not None and not isinstance(variation, Variation):
            raise ConfigError(f"variation: expected a planarm.uncertainty.Variation, got "
                              f"{type(variation).__name__}")
        self.variation = variation or Variation()
        unmodelled = [f for f in ("rotor_inertia", *self.variation.digital_options)
                      if f in self.variation.actuator_options]
        if unmodelled:   # the environment's plant kernel has no armature, sensors or delay
            raise ConfigError(f"variation: {', '.join(unmodelled)}: not modelled by the Gym "
                              f"environments (gear ratio, current limit and motor friction "
                              f"are); simulate the arm with planarm.simulate instead")
        self.control_dt = v.finite_scalar("control_dt", control_dt, positive=True)
        self.substeps = v.integer("substeps", substeps, minimum=1)
        if self.substeps > MAX_SUBSTEPS:   # every step() takes them all: 10**12 hung
            raise ConfigError(f"substeps: expected at most {MAX_SUBSTEPS:,} RK4 steps a "
                              f"control period, got {self.substeps:,}")
        #: where the Reach starts and targets are drawn, per joint: within [-pi, pi] and
        #: the arm's position limits (:meth:`_Task.initial`)
        self.q_low, self.q_high = _start_range(arm)
        with warnings.catch_warnings():   # the stops' step is checked below, for gym
            warnings.simplefilter("ignore", ContactStiffnessWarning)
            p = plan(arm, controllers.OpenLoop(), Hold(np.clip(0.0, self.q_low, self.q_high)),
                     self.control_dt, method="rk4", dt_out=self.control_dt,
                     control_dt=self.control_dt, substeps=self.substeps,
                     torque_limit=torque_limit, variation=self.variation,
                     joint_stops=joint_stops)
        # over configurations within the limits; the warning names the caller's line
        check_stop_step(resolve(joint_stops, p.plant), p.plant, self.control_dt,
                        self.substeps, otherwise="a softer stop: joint_stops="
                        "planarm.limits.JointStops(stiffness=...)", stacklevel=4)
        self.plant = p.plant
        self.tlim = p.sim.tlim.copy()
        #: whether the plant has joint stops (an arm with position limits, joint_stops on)
        self.has_stops = bool(p.sim.has_stops)
        self.arrays: _PlantArrays = (p.sim.plant.P, float(p.sim.plant.g), p.sim.U,
                                     p.sim.uopt, p.sim.dsin, self.tlim,
                                     np.ascontiguousarray(p.sim.js), self.has_stops)
        self.work: _Work = kg.work(self.n)
        self.noise_q = np.broadcast_to(np.asarray(self.variation.noise_q, float), (self.n,))
        self.noise_qd = np.broadcast_to(np.asarray(self.variation.noise_qd, float), (self.n,))
        self.noisy = bool(np.any(self.noise_q > 0) or np.any(self.noise_qd > 0))

    def step(self, X: _Arr, A: _Arr, t: _Arr, ok: _Bool) -> None:
        kg.step_many(*self.arrays, X, A, t, self.control_dt / self.substeps, self.substeps,
                     ok, *self.work)

    def ee(self, X: _Arr) -> _Arr:
        """End-effector positions (B, 2) of the states X (B, 2n)."""
        n = self.n
        th = np.cumsum(X[:, :n], axis=1)
        L = self.plant.lengths
        return np.stack([np.cos(th) @ L, np.sin(th) @ L], axis=1)


def _action_space(tlim: _Arr, n: int) -> spaces.Box:
    return spaces.Box(-tlim, tlim, (n,), dtype=np.float64)


def _check_action(action: ArrayLike, n: int, batch: int | None = None) -> _Arr:
    shape = (n,) if batch is None else (batch, n)
    a = v.numbers("action", action, f"joint torques of shape {shape} [N m]", strict=False)
    if a.shape != shape:
        raise ConfigError(f"action: expected joint torques of shape {shape} [N m], got shape "
                          f"{a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"action: expected finite torques, got {a.tolist()}")
    return a


class _Task:
    """What Reach and Track share between the single and the vector environments:
    the initial states, targets, observations and rewards of B environments."""

    def __init__(self, task: str, plant: _Plant, max_steps: int, ctrl_cost: float,
                 reference: Reference | None = None) -> None:
        self.task = task
        self.code = kg.TRACK if task == "track" else kg.REACH
        self.P = plant
        from .simulate import MAX_OUTPUT_BYTES, MAX_STEPS

        self.max_steps = v.integer("max_steps", max_steps, minimum=1)
        if self.max_steps > MAX_STEPS:
            raise ConfigError(f"max_steps: expected an integer from 1 to 2**53, got "
                              f"{self.max_steps}")
        self.ctrl_cost = v.finite_scalar("ctrl_cost", ctrl_cost, minimum=0.0)
        n = plant.n
        row = (2 * n + 2) * 8   # a step of Track's reference table [bytes]
        if task == "track" and (self.max_steps + 1) * row > MAX_OUTPUT_BYTES:
            raise ConfigError(f"max_steps: Track tabulates its reference at every step, and "
                              f"{self.max_steps:,} steps need "
                              f"{(self.max_steps + 1) * row / 2 ** 30:.3g} GiB; expected at "
                              f"most {MAX_OUTPUT_BYTES // row - 1:,} steps (1 GiB)")
        self.L = np.ascontiguousarray(plant.plant.lengths, dtype=np.float64)
        if task == "track":
            from .experiments import CIRCLE

            from .reference import Reference

            if reference is not None and not isinstance(reference, Reference):
                raise ConfigError(f"reference: expected a planarm.reference.Reference, got "
                                  f"{type(reference).__name__}")
            ref = CIRCLE.reference if reference is None else reference
            t = np.arange(self.max_steps + 1) * plant.control_dt
            qr, qdr, _ = ref.evaluate(plant.arm, t)
            self.qr, self.qdr = np.ascontiguousarray(qr), np.ascontiguousarray(qdr)
            th = np.cumsum(self.qr, axis=1)
            L = plant.arm.lengths
            self.pr = np.ascontiguousarray(np.stack([np.cos(th) @ L, np.sin(th) @ L], axis=1))
            lo, hi, q = plant.arm.q_min, plant.arm.q_max, self.qr[0]
            beyond = np.flatnonzero((q < lo) | (q > hi))
            if plant.has_stops and beyond.size:   # it starts on the reference, not in a stop
                j = int(beyond[0])
                raise ConfigError(f"reference: the track starts with joint {j + 1} at "
                                  f"{q[j]:.6g} rad, beyond its limits [{lo[j]:.6g}, "
                                  f"{hi[j]:.6g}] rad (inside the joint stop); expected a "
                                  f"reference that starts within the arm's limits (or "
                                  f"joint_stops=False)")
            self.obs_dim = 5 * n + 2
        else:
            self.qr = self.qdr = np.zeros((1, n))
            self.pr = np.zeros((1, 2))
            self.obs_dim = 3 * n + 4
        hi = np.full(self.obs_dim, np.inf)
        self.observation_space = spaces.Box(-hi, hi, dtype=np.float64)

    def initial(self, rng: np.random.Generator) -> tuple[_Arr, _Arr]:
        """One environment's initial state (2n,) and target (2,) from ``rng``."""
        n = self.P.n
        if self.task == "track":
            return np.concatenate([self.qr[0], np.zeros(n)]), self.pr[0].copy()
        if self.P.arm.has_position_limits:
            # the start, and the target as the tip of a configuration, within the limits
            q = rng.uniform(self.P.q_low, self.P.q_high)
            th = np.cumsum(rng.uniform(self.P.q_low, self.P.q_high))
            L = self.P.arm.lengths
            return np.concatenate([q, np.zeros(n)]), np.array([np.cos(th) @ L, np.sin(th) @ L])
        reach = float(np.sum(self.P.arm.lengths))
        q = rng.uniform(-np.pi, np.pi, n)
        r = rng.uniform(0.2, 0.9) * reach
        a = rng.uniform(-np.pi, np.pi)
        return np.concatenate([q, np.zeros(n)]), np.array([r * np.cos(a), r * np.sin(a)])

    def noise(self, NQ: _Arr, NQD: _Arr, rows: _Rows,
              rngs: list[np.random.Generator]) -> None:
        """Draw the observation noise of the environments ``rows`` from their rngs."""
        n = self.P.n
        for b in rows:
            NQ[b] = self.P.noise_q * rngs[b].standard_normal(n)
            NQD[b] = self.P.noise_qd * rngs[b].standard_normal(n)

    def observe(self, X: _Arr, NQ: _Arr, NQD: _Arr, target: _Arr, k: _Int, rows: _Rows,
                obs: _Arr) -> None:
        kg.observe_many(self.code, self.L, X, NQ, NQD, target, k, self.qr, self.qdr, self.pr,
                        rows, obs)

    def reward(self, X: _Arr, A: _Arr, target: _Arr, k: _Int, ok: _Bool, r: _Arr,
               term: _Bool, trunc: _Bool, dist: _Arr) -> None:
        kg.rewards(self.code, self.L, X, A, target, k, self.pr, self.max_steps,
                   self.ctrl_cost, ok, r, term, trunc, dist)


class _Batch:
    """The arrays of B environments."""

    def __init__(self, B: int, n: int, obs_dim: int) -> None:
        self.X = np.zeros((B, 2 * n))
        self.A = np.zeros((B, n))
        self.time = np.zeros(B)
        self.ok = np.ones(B, dtype=np.bool_)
        self.k = np.zeros(B, dtype=np.int64)
        self.target = np.zeros((B, 2))
        self.NQ = np.zeros((B, n))
        self.NQD = np.zeros((B, n))
        self.obs = np.zeros((B, obs_dim))
        self.r = np.zeros(B)
        self.term = np.zeros(B, dtype=np.bool_)
        self.trunc = np.zeros(B, dtype=np.bool_)
        self.dist = np.zeros(B)
        self.all = np.arange(B)


#: whether this process has compiled (or loaded) the kernels the environments call
_WARM = {"done": False}


def _compiling() -> Any:
    """The scope of building an environment: its plant's reference and the
    environments' kernels compile on a first use, announced together in one line."""
    from ._kernels import fn as kfn

    return kfn.compiling("")


def _warm_up(plant: _Plant, task: _Task) -> None:
    """Compile (or load from numba's cache) every kernel the environments call, once a
    process, on a throwaway batch of one (the environments' own state and random
    streams untouched), where a compile of more than a second says so on stderr in
    one line. Their types do not depend on the arm, the task or the batch's size."""
    if _WARM["done"]:
        return
    from ._kernels import fn as kfn

    with kfn.compiling("the Gymnasium environments' plant, rewards and observations"):
        b, P, T = _Batch(1, plant.n, task.obs_dim), plant, task
        rows = np.zeros(1, dtype=np.int64)
        kg.tick(*P.arrays, b.X, b.A, b.time, b.k, P.control_dt, P.substeps, b.ok, *P.work,
                T.code, T.L, b.target, T.qr, T.qdr, T.pr, T.max_steps, T.ctrl_cost, b.r,
                b.term, b.trunc, b.dist, b.obs)
        P.step(b.X, b.A, b.time, b.ok)
        T.observe(b.X, b.NQ, b.NQD, b.target, b.k, rows, b.obs)
        T.reward(b.X, b.A, b.target, b.k, b.ok, b.r, b.term, b.trunc, b.dist)
    _WARM["done"] = True


class _PlanarmEnv(gym.Env):
    metadata = {"render_modes": []}
    _task = "reach"
    _steps = 2000

    def __init__(self, arm: PlanarArm | None = None, *,
                 torque_limit: ArrayLike | None | str = "arm",
                 variation: Variation | None = None, control_dt: float = 1e-3,
                 substeps: int = 1, max_steps: int | None = None, ctrl_cost: float = 1e-4,
                 reference: Reference | None = None,
                 joint_stops: bool | JointStops = True) -> None:
        arm = PlanarArm.seed() if arm is None else arm
        with _compiling():   # one line for all a first environment compiles
            self._plant = _Plant(arm, variation, torque_limit, control_dt, substeps, joint_stops)
            steps = self._steps if max_steps is None else max_steps
            self._t = _Task(self._task, self._plant, steps, ctrl_cost, reference)
            self.action_space = _action_space(self._plant.tlim, arm.n)
            self.observation_space = self._t.observation_space
            self._b = _Batch(1, arm.n, self._t.obs_dim)
            _warm_up(self._plant, self._t)
        self._zero = np.zeros(1, dtype=np.int64)
        self._was_reset = False   # step() before reset() is refused, as Gymnasium's are

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[_Arr, dict[str, Any]]:
        super().reset(seed=seed)
        b = self._b
        x, target = self._t.initial(self.np_random)
        b.X[0], b.target[0], b.time[0], b.k[0], b.ok[0] = x, target, 0.0, 0, True
        if self._plant.noisy:
            self._t.noise(b.NQ, b.NQD, (0,), [self.np_random])
        self._t.observe(b.X, b.NQ, b.NQD, b.target, b.k, self._zero, b.obs)
        self._was_reset = True
        return b.obs[0].copy(), {"target": target.copy()}

    def step(self, action: ArrayLike) -> tuple[_Arr, float, bool, bool, dict[str, Any]]:
        if not self._was_reset:
            raise ConfigError(f"{type(self).__name__}.step: expected reset() to be called "
                              f"first, got step() before any reset() (cannot call env.step() "
                              f"before calling env.reset())")
        b, P, T = self._b, self._plant, self._t
        b.A[0] = _check_action(action, P.n)
        kg.tick(*P.arrays, b.X, b.A, b.time, b.k, P.control_dt, P.substeps, b.ok, *P.work,
                T.code, T.L, b.target, T.qr, T.qdr, T.pr, T.max_steps, T.ctrl_cost, b.r,
                b.term, b.trunc, b.dist, b.obs)
        if P.noisy:   # the noise drawn after the step, observed again with it
            T.noise(b.NQ, b.NQD, (0,), [self.np_random])
            if b.ok[0]:
                T.observe(b.X, b.NQ, b.NQD, b.target, b.k, self._zero, b.obs)
        return (b.obs[0].copy(), float(b.r[0]), bool(b.term[0]), bool(b.trunc[0]),
                {"distance": float(b.dist[0])})


class ReachEnv(_PlanarmEnv):
    """``planarm/Reach-v0`` (module docstring): reach a random target from a random
    start at rest. Keyword arguments: ``arm`` (default the report's),
    ``torque_limit`` [N m] (``"arm"``: the arm's ``tau_max``, 100 where it has none;
    None: ``tau_max`` alone, unbounded where it has none; a number or one per joint),
    ``variation``, ``control_dt`` [s], ``substeps``, ``max_steps`` (2,000),
    ``ctrl_cost`` (1e-4), ``joint_stops`` (True: the arm's position limits are stops,
    as in :func:`planarm.simulate`)."""

    _task = "reach"
    _steps = 2000


class TrackEnv(_PlanarmEnv):
    """``planarm/Track-v0`` (module docstring): follow the report's circle (or
    ``reference``) from rest on it; ``max_steps`` 20,000 (20 s); other keyword
    arguments as :class:`ReachEnv`'s."""

    _task = "track"
    _steps = 20000


class _VectorEnv(gym.vector.VectorEnv):
    _task = "reach"
    _steps = 2000
    metadata = {"render_modes": [], "autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, arm: PlanarArm | None = None, *,
                 torque_limit: ArrayLike | None | str = "arm",
                 variation: Variation | None = None, control_dt: float = 1e-3,
                 substeps: int = 1, max_steps: int | None = None, ctrl_cost: float = 1e-4,
                 reference: Reference | None = None,
                 joint_stops: bool | JointStops = True) -> None:
        arm = PlanarArm.seed() if arm is None else arm
        self.num_envs = v.integer("num_envs", num_envs, minimum=1)
        v.fits_memory("num_envs", f"num_envs = {self.num_envs:,}",   # the batch's arrays
                      8.0 * self.num_envs * (40 * (arm.n if isinstance(arm, PlanarArm) else 3)
                                             + 64), "environments' states and observations")
        with _compiling():   # one line for all a first environment compiles
            self._plant = _Plant(arm, variation, torque_limit, control_dt, substeps, joint_stops)
            steps = self._steps if max_steps is None else max_steps
            self._t = _Task(self._task, self._plant, steps, ctrl_cost, reference)
            n, B = arm.n, self.num_envs
            self.single_action_space = _action_space(self._plant.tlim, n)
            self.single_observation_space = self._t.observation_space
            self.action_space = gym.vector.utils.batch_space(self.single_action_space, B)
            self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, B)
            self._b = _Batch(B, n, self._t.obs_dim)
            _warm_up(self._plant, self._t)
        self._done = np.zeros(B, dtype=np.bool_)
        self._rngs = [np.random.default_rng() for _ in range(B)]
        #: the environments reset at least once (step() refuses to run before all are)
        self._was_reset = np.zeros(B, dtype=np.bool_)
        self._all_reset = False

    def _reset_rows(self, rows: _Rows) -> None:
        b = self._b
        for i in rows:
            x, target = self._t.initial(self._rngs[i])
            b.X[i], b.target[i], b.time[i], b.k[i], b.ok[i] = x, target, 0.0, 0, True

    def reset(self, *, seed: int | Sequence[int] | None = None,
              options: dict[str, Any] | None = None) -> tuple[_Arr, dict[str, Any]]:
        """Reset every environment; ``seed`` (int) seeds environment i with
        ``seed + i``, as ``gymnasium.vector.SyncVectorEnv`` does.

        ``options={"reset_mask": mask}`` (bool, (num_envs,)) resets only the
        environments where ``mask`` is True (Gymnasium's partial reset; with a
        ``seed``, only those are reseeded); the others keep their state and
        their observation."""
        B = self.num_envs
        mask = np.ones(B, dtype=np.bool_)
        for key, value in (options or {}).items():
            if key != "reset_mask":
                raise ConfigError(f"options: expected only the key 'reset_mask', got "
                                  f"{key!r}")
            mask = np.asarray(value)
            if mask.shape != (B,) or mask.dtype != np.bool_:
                raise ConfigError(f"options['reset_mask']: expected a bool array of shape "
                                  f"({B},), got {mask.dtype} of shape {mask.shape}")
        rows = np.flatnonzero(mask)
        if seed is not None:
            # (np.ndim tells an int from a sequence of them, which mypy cannot follow)
            seeds = ([int(cast(int, seed)) + i for i in range(B)] if np.ndim(seed) == 0
                     else list(cast("Sequence[int]", seed)))
            if len(seeds) != B:
                raise ConfigError(f"seed: expected one int or {B} (one per "
                                  f"environment), got {len(seeds)}")
            for i in rows:
                self._rngs[i] = gym.utils.seeding.np_random(seeds[i])[0]
        b = self._b
        if self._plant.noisy:   # each environment draws its start, then its noise
            for i in rows:
                self._reset_rows((i,))
                self._t.noise(b.NQ, b.NQD, (i,), self._rngs)
        else:
            self._reset_rows(rows)
        self._done[rows] = False
        self._was_reset[rows] = True
        self._all_reset = bool(self._was_reset.all())
        if len(rows) == B:
            self._t.observe(b.X, b.NQ, b.NQD, b.target, b.k, b.all, b.obs)
        else:
            obs = np.empty((len(rows), b.obs.shape[1]))
            self._t.observe(b.X, b.NQ, b.NQD, b.target, b.k, rows, obs)
            b.obs[rows] = obs
        return b.obs.copy(), {"target": b.target.copy()}

    def step(self, actions: ArrayLike) -> tuple[_Arr, _Arr, _Bool, _Bool, dict[str, Any]]:
        if not self._all_reset:
            never = np.flatnonzero(~self._was_reset)
            shown = ", ".join(map(str, never[:10])) + (", ..." if len(never) > 10 else "")
            which = f"environment{'s' * (len(never) > 1)} {shown}"
            raise ConfigError(f"{type(self).__name__}.step: expected reset() to be called "
                              f"first, got step() with {len(never)} of the {self.num_envs} "
                              f"environments never reset ({which}; cannot call env.step() "
                              f"before calling env.reset())")
        b, P, T = self._b, self._plant, self._t
        b.A[:] = _check_action(actions, P.n, self.num_envs)
        done = self._done
        if not done.any():   # the common step: plant, reward, observation in one call
            kg.tick(*P.arrays, b.X, b.A, b.time, b.k, P.control_dt, P.substeps, b.ok,
                    *P.work, T.code, T.L, b.target, T.qr, T.qdr, T.pr, T.max_steps,
                    T.ctrl_cost, b.r, b.term, b.trunc, b.dist, b.obs)
            if P.noisy:   # the noise drawn after the step, observed again with it
                T.noise(b.NQ, b.NQD, b.all, self._rngs)
                T.observe(b.X, b.NQ, b.NQD, b.target, b.k, b.all, b.obs)
                b.obs[~b.ok] = 0.0
            np.logical_or(b.term, b.trunc, out=done)
            return (b.obs.copy(), b.r.copy(), b.term.copy(), b.trunc.copy(),
                    {"distance": b.dist.copy()})
        P.step(b.X, b.A, b.time, b.ok)
        b.k += 1
        np.multiply(b.k, P.control_dt, out=b.time)
        T.reward(b.X, b.A, b.target, b.k, b.ok, b.r, b.term, b.trunc, b.dist)
        if done.any():   # NEXT_STEP autoreset: these are reset instead of stepped
            dead = np.flatnonzero(done)
            live = np.flatnonzero(~done)
            if P.noisy:
                T.noise(b.NQ, b.NQD, live, self._rngs)
                for i in dead:
                    self._reset_rows((i,))
                    T.noise(b.NQ, b.NQD, (i,), self._rngs)
            else:
                self._reset_rows(dead)
            b.r[dead], b.term[dead], b.trunc[dead] = 0.0, False, False
            T.reward(b.X[dead], b.A[dead], b.target[dead], b.k[dead], b.ok[dead],
                     np.empty(len(dead)), np.empty(len(dead), np.bool_),
                     np.empty(len(dead), np.bool_), dd := np.empty(len(dead)))
            b.dist[dead] = dd
        elif P.noisy:
            T.noise(b.NQ, b.NQD, b.all, self._rngs)
        T.observe(b.X, b.NQ, b.NQD, b.target, b.k, b.all, b.obs)
        b.obs[~b.ok] = 0.0
        self._done = b.term | b.trunc
        return (b.obs.copy(), b.r.copy(), b.term.copy(), b.trunc.copy(),
                {"distance": b.dist.copy()})


class VectorReach(_VectorEnv):
    """``num_envs`` Reach environments stepped in one compiled call
    (``gymnasium.vector.VectorEnv``); keyword arguments as :class:`ReachEnv`'s."""

    _task = "reach"
    _steps = 2000


class VectorTrack(_VectorEnv):
    """``num_envs`` Track environments stepped in one compiled call; keyword
    arguments as :class:`TrackEnv`'s."""

    _task = "track"
    _steps = 20000


def _register() -> None:
    for name, env, vec in (("planarm/Reach-v0", ReachEnv, VectorReach),
                           ("planarm/Track-v0", TrackEnv, VectorTrack)):
        if name not in gym.registry:
            gym.register(name, entry_point=f"{__name__}:{env.__name__}",
                         vector_entry_point=f"{__name__}:{vec.__name__}")


_register()
