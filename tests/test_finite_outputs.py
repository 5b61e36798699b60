"""The public API returns finite numbers or raises a PlanarmError that names the input
(issue 11): results that overflow float64, arms too large for float64, non-numeric
gains and fields, and users' Python controllers that return nonsense or diverge."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import planarm
from planarm import controllers as ctl
from planarm import dynamics, kinematics
from planarm._kernels import batch as kb
from planarm.errors import ConfigError, PlanarmError, SimulationError
from planarm.uncertainty import Variation

SEED = planarm.PlanarArm.seed()
Z = np.zeros(3)


# -- results that overflow float64 ---------------------------------------------------------

@pytest.mark.parametrize("call, pattern", [
    (lambda: planarm.coriolis_vector(SEED, Z, [1e200, 0, 0]),
     r"^coriolis_vector: expected inputs small enough for a finite result, got nan at joint 1 "
     r"for q = \[0, 0, 0\], qd = \[1e\+200, 0, 0\]: the arithmetic overflowed float64 "
     r"\(the largest input is qd joint 1 = 1e\+200\)$"),
    (lambda: planarm.coriolis_matrix(SEED, [0.3, 0.3, 0.3], [1.7e308, 1.7e308, 0]),
     r"^coriolis_matrix: .* got nan at element \[0, 0\] for q = \[0\.3, 0\.3, 0\.3\], "
     r"qd = \[1\.7e\+308, 1\.7e\+308, 0\]: .*largest input is qd joint 1 = 1\.7e\+308\)$"),
    (lambda: planarm.bias(SEED, Z, [0, 1e200, 0]),
     r"^bias: .* at joint \d .*largest input is qd joint 2 = 1e\+200\)$"),
    (lambda: planarm.inverse_dynamics(SEED, Z, Z, [1e308, 0, 0]),
     r"^inverse_dynamics: .* got -?inf at joint \d .*qdd = \[1e\+308, 0, 0\].*largest input "
     r"is qdd joint 1 = 1e\+308\)$"),
    (lambda: planarm.forward_dynamics(SEED, Z, Z, [1e308, 0, 0]),
     r"^forward_dynamics: .* got -?inf at joint 2 for q = \[0, 0, 0\], qd = \[0, 0, 0\], "
     r"tau = \[1e\+308, 0, 0\]: .*largest input is tau joint 1 = 1e\+308\)$"),
    (lambda: planarm.kinetic_energy(SEED, Z, [0, 0, 1e200]),
     r"^kinetic_energy: .* got inf for q = \[0, 0, 0\], qd = \[0, 0, 1e\+200\]: .*largest "
     r"input is qd joint 3 = 1e\+200\)$"),
    (lambda: planarm.total_energy(SEED, Z, [0, 0, 1e200]), r"^kinetic_energy: .* got inf "),
    (lambda: planarm.fk(SEED, [1e308, 1e308, 0.0]),
     r"^fk: .* got nan at x for q = \[1e\+308, 1e\+308, 0\]: .*largest input is q joint 1 = "
     r"1e\+308\)$"),
    (lambda: planarm.jacobian_dot(SEED, Z, [1e308, 1e308, 0]),
     r"^jacobian_dot: .* got -?inf at element \[\d, \d\] .*largest input is qd joint 1 = "
     r"1e\+308\)$"),
    # a batch names the state
    (lambda: planarm.coriolis_vector(SEED, np.zeros((3, 3)),
                                     [[0, 0, 0], [1, 2, 3], [0, 1e200, 0]]),
     r"^coriolis_vector: .* got nan at state 2, joint 1 for q = \[0, 0, 0\], "
     r"qd = \[0, 1e\+200, 0\]: .*largest input is qd joint 2 = 1e\+200\)$"),
    (lambda: planarm.manipulability(SEED, [1e308, 1e308, 0.0]), r"^jacobian: "),
])
def test_an_overflowing_result_is_refused_naming_the_input(call, pattern):
    with pytest.raises(ConfigError, match=pattern):
        call()


@pytest.mark.parametrize("scale", [1e50, 1e100, 1e150])
def test_large_inputs_below_overflow_are_not_refused(scale):
    # C(q, qd) qd is quadratic and the inverse dynamics with qd = 0 linear in qdd: the
    # results at large but representable inputs follow from the ones at unit scale
    q = np.array([0.3, -0.7, 1.1])
    qd = np.array([0.5, -1.0, 2.0])
    np.testing.assert_allclose(planarm.coriolis_vector(SEED, q, scale * qd),
                               scale**2 * planarm.coriolis_vector(SEED, q, qd), rtol=1e-12)
    tau = planarm.inverse_dynamics(SEED, q, Z, scale * qd) - planarm.gravity_vector(SEED, q)
    np.testing.assert_allclose(tau, scale * (planarm.inverse_dynamics(SEED, q, Z, qd)
                                             - planarm.gravity_vector(SEED, q)), rtol=1e-9)
    qdd = planarm.forward_dynamics(SEED, q, Z, scale * qd)
    np.testing.assert_allclose(planarm.mass_matrix(SEED, q) @ qdd, scale * qd, rtol=1e-9)


# every public function of dynamics and kinematics checks its result once: the kernel it
# calls is replaced by one that writes NaN (or inf) and the function must refuse it
_KERNELS = [
    ("mass_matrix", "mass_matrix", (Z,)),
    ("coriolis_matrix", "coriolis_matrix", (Z, Z)),
    ("coriolis_vector", "rnea", (Z, Z)),
    ("gravity_vector", "gravity", (Z,)),
    ("bias", "rnea", (Z, Z)),
    ("inverse_dynamics", "rnea", (Z, Z, Z)),
    ("forward_dynamics", "forward_dynamics", (Z, Z, Z)),
    ("kinetic_energy", "kinetic_energy", (Z, Z)),
    ("potential_energy", "potential_energy", (Z,)),
    ("frames", "frames", (Z,)),
    ("fk", "fk", (Z,)),
    ("joint_positions", "joint_points", (Z,)),
    ("jacobian", "jacobian", (Z,)),
    ("jacobian_dot", "jacobian_dot", (Z, Z)),
    ("com_jacobians", "com_jacobians", (Z,)),
]


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("func, kernel, args", _KERNELS)
def test_every_public_function_checks_its_result(monkeypatch, func, kernel, args, bad):
    real = getattr(kb, kernel)

    def poisoned(*a):
        status = real(*a)
        a[-1].reshape(-1)[-1] = bad          # the last element of the output
        return status

    monkeypatch.setattr(kb, kernel, poisoned)
    fn = getattr(planarm, func)
    with pytest.raises(ConfigError, match=rf"^{func}: expected inputs small enough for a "
                                          rf"finite result, got {bad} "):
        fn(SEED, *args)


def test_the_public_functions_are_all_in_the_table():
    checked = {f for f, _, _ in _KERNELS} | {"total_energy"}
    assert set(dynamics.__all__) <= checked
    array_fns = set(kinematics.__all__) - {"ik", "ik_numeric", "ik_path", "wrap_angle",
                                           "manipulability", "sigma_min", "is_singular"}
    assert array_fns <= checked   # the last three go through jacobian


def test_wrap_angle_refuses_infinity_and_keeps_nan():
    with pytest.raises(ConfigError, match=r"^wrap_angle: a: expected finite angles \[rad\], "
                                          r"got inf at index \[1\]$"):
        planarm.wrap_angle([0.0, np.inf])
    with pytest.raises(ConfigError, match=r"^wrap_angle: a: expected finite angles \[rad\], "
                                          r"got -inf$"):
        planarm.wrap_angle(-np.inf)
    with pytest.raises(ConfigError, match=r"^wrap_angle: a: expected angles \[rad\], "
                                          r"got 'x'$"):
        planarm.wrap_angle("x")
    w = planarm.wrap_angle([np.nan, 3 * np.pi])
    assert np.isnan(w[0]) and w[1] == pytest.approx(np.pi)


# -- arms too large for float64 ------------------------------------------------------------

@pytest.mark.parametrize("kwargs, pattern", [
    (dict(lengths=[1e308, 1, 1], masses=[1, 1, 1]),
     r"^link 1: inertia: the default m L\^2 / 12 of mass 1 kg and length 1e\+308 m "
     r"overflows float64 \(got inf\); expected a length and mass whose product fits, "
     r"or give inertia$"),
    (dict(lengths=[1, 1e200], masses=[1, 1]), r"^link 2: inertia: the default m L\^2 / 12 "),
    (dict(lengths=[1, 5], masses=[1, 1e308]),
     r"^link 2: inertia: the default m L\^2 / 12 of mass 1e\+308 kg and length 5 m"),
    (dict(lengths=[1, 1], masses=[1, 1e308]),
     r"^masses, lengths, inertia: expected an arm whose inertia bound "),
    (dict(lengths=[1.7e308, 1.7e308], masses=[1, 1], inertia=[0, 0]),
     r"^lengths: expected lengths whose sum \(the reach\) fits in float64, got a sum of inf"),
    (dict(lengths=[1, 1], masses=[1.7e308, 1.7e308], inertia=[0, 0]),
     r"^masses: expected masses whose sum fits in float64, got a sum of inf"),
    (dict(lengths=[1e154, 1e154], masses=[1, 1], inertia=[0, 0]),
     r"^masses, lengths, inertia: expected an arm whose inertia bound sum\(masses\) reach\^2 "
     r"\+ sum\(inertia\) fits in float64, got inf \(total mass 2 kg, reach 2e\+154 m\)$"),
    (dict(lengths=[1, 1], masses=[1e300, 1], inertia=[0, 0], gravity=1e10),
     r"^gravity: expected gravity torques that fit in float64, got the bound g sum\(masses\) "
     r"reach = inf \(g 1e\+10 m/s\^2"),
])
def test_an_arm_too_large_for_float64_is_refused_naming_the_field(kwargs, pattern):
    with pytest.raises(ConfigError, match=pattern):
        planarm.PlanarArm(**kwargs)


def test_a_large_arm_below_the_bound_has_finite_dynamics():
    # homogeneous links: M scales with the square of the lengths, G with the lengths
    s = 1e100
    big = planarm.PlanarArm(SEED.lengths * s, SEED.masses)
    q = np.array([0.2, -0.4, 0.9])
    np.testing.assert_allclose(planarm.mass_matrix(big, q), s**2 * planarm.mass_matrix(SEED, q),
                               rtol=1e-12)
    np.testing.assert_allclose(planarm.gravity_vector(big, q),
                               s * planarm.gravity_vector(SEED, q), rtol=1e-12)


# -- non-numeric values ----------------------------------------------------------------------

@pytest.mark.parametrize("call, pattern", [
    (lambda: ctl.make("smc", SEED, eps="x"), r"^smc: eps: expected a number, got 'x'$"),
    (lambda: ctl.make("smc", SEED, eps=None), r"^smc: eps: expected a number, got None$"),
    (lambda: ctl.make("smc", SEED, eps=[1, 2, 3]),
     r"^smc: eps: expected a number \(one value for all joints\), got \[1, 2, 3\] of shape "
     r"\(3,\)$"),
    (lambda: ctl.make("pid", SEED, integral_limit=[1, 2, 3]),
     r"^pid: integral_limit: expected a number \(one value for all joints\), got \[1, 2, 3\] "
     r"of shape \(3,\)$"),
    (lambda: ctl.make("pd", SEED, kp=None),
     r"^pd: kp: expected a number or one number per joint, got None$"),
    (lambda: ctl.make("pd", SEED, kp=True),
     r"^pd: kp: expected a number or one number per joint, got True \(a bool\)$"),
    (lambda: ctl.make("pd", SEED, kp=[1.0, False, 2.0]),
     r"^pd: kp: expected a number or one number per joint, got False \(a bool\) at index "
     r"\[1\]$"),
    (lambda: ctl.make("pd", SEED, kp=np.array([True, False, True])),
     r"^pd: kp: expected a number or one number per joint, got True \(a bool\) at index "
     r"\[0\]$"),
    (lambda: ctl.make("pd", SEED, kp=1 + 2j),
     r"^pd: kp: expected a number or one number per joint, got \(1\+2j\) \(a complex "
     r"number\)$"),
    (lambda: ctl.make("pd", SEED, kp="10"),
     r"^pd: kp: expected a number or one number per joint, got '10'$"),
    (lambda: ctl.make("pd", SEED, kp=[1, None, 3]),
     r"^pd: kp: expected a number or one number per joint, got None at index \[1\]$"),
    (lambda: ctl.make("pd", SEED, kp=[1, [2], 3]),
     r"^pd: kp: expected a number or one number per joint, got nested sequences of unequal "
     r"lengths: \[1, \[2\], 3\]$"),
    (lambda: ctl.make("pd", SEED, kp=[[1, 2, 3]]),
     r"^pd: kp: expected one number per joint, got shape \(1, 3\): \[\[1, 2, 3\]\]$"),
    (lambda: ctl.make("pd", SEED, kp=[1, 2]),
     r"^pd: kp: expected 3 values \(one per joint\), got 2$"),
    (lambda: ctl.make("pd", SEED, kp={"a": 1}),
     r"^pd: kp: expected a number or one number per joint, got \{'a': 1\}$"),
    (lambda: ctl.make("pd", SEED, zeta="x"),
     r"^controller 'pd': zeta: expected a number, got 'x'$"),
    (lambda: ctl.PD(kp="x", kd=1.0),
     r"^pd: kp: expected a number or one number per joint, got 'x'$"),
    (lambda: ctl.make("osc", SEED, kp="x"),
     r"^osc: kp: expected a number, 3 numbers or a 3x3 matrix, got 'x'$"),
    (lambda: ctl.make("osc", SEED, kp=[[1, 0, 0], [0, 1, None], [0, 0, 1]]),
     r"^osc: kp: expected a number, 3 numbers or a 3x3 matrix, got None at index \[1, 2\]$"),
    (lambda: ctl.make("osc", SEED, task=["pose"]),
     r"^osc: task: expected one of 'position', 'pose', got \['pose'\]$"),
    (lambda: ctl.make("adaptive", SEED, gamma=[1, "a", 1]),
     r"^adaptive: gamma: expected a number, 3 numbers or shape \(n, 3\), got 'a' at index "
     r"\[1\]$"),
    (lambda: Variation(mass_scale="x"),
     r"^variation: mass_scale: expected a number or one number per link, got 'x'$"),
    (lambda: Variation(viscous=[0.1, None, 0.1]),
     r"^variation: viscous: expected a number or one number per link, got None at index "
     r"\[1\]$"),
    (lambda: Variation(coulomb=True),
     r"^variation: coulomb: expected a number or one number per link, got True \(a bool\)$"),
    (lambda: Variation(payload="x"), r"^variation: payload: expected a number, got 'x'$"),
    (lambda: Variation(coulomb_width=None),
     r"^variation: coulomb_width: expected a number, got None$"),
    (lambda: Variation(dist_frequency=1j),
     r"^variation: dist_frequency: expected a number, got 1j \(a complex number\)$"),
    (lambda: planarm.PlanarArm([1.0, True], [1.0, 1.0]),
     r"^lengths: expected a sequence of numbers, got \[1\.0, True\]$"),
    (lambda: planarm.PlanarArm([1.0, 1.0], [1.0, 1.0], gravity=True),
     r"^gravity: expected a number, got True \(a bool\)$"),
    (lambda: planarm.PlanarArm([1.0, 1.0], [1.0, 1.0], com=[0.5, 1j]),
     r"^com: expected a sequence of numbers, got \[0\.5, 1j\]$"),
    (lambda: planarm.ik(SEED, "1.0", 0.5, 0.0), r"^x: expected a number, got '1\.0'$"),
    (lambda: planarm.ik(SEED, 1.0, False, 0.0), r"^y: expected a number, got False \(a bool\)$"),
    (lambda: planarm.ik_numeric(SEED, 1.0, 0.5, tol="1e-9"),
     r"^tol: expected a number, got '1e-9'$"),
    (lambda: planarm.ik_path(SEED, ["a", 1.0], [0.0, 1.0], 0.0),
     r"^ik_path: x: expected numbers \[m\], got 'a' at index \[0\]$"),
    (lambda: planarm.is_singular(SEED, Z, tol="x"), r"^tol: expected a number, got 'x'$"),
    (lambda: planarm.fk(SEED, ["0", "0", "0"]),
     r"^q: expected numbers of shape \(3,\) or \(B, 3\), got '0' at index \[0\]$"),
    (lambda: planarm.mass_matrix(SEED, [0.0, None, 0.0]),
     r"^q: expected numbers of shape \(3,\) or \(B, 3\), got None at index \[1\]$"),
    (lambda: planarm.gravity_vector(SEED, [0.0, 1j, 0.0]),
     r"^q: expected numbers of shape \(3,\) or \(B, 3\), got 1j \(a complex number\) at "
     r"index \[1\]$"),
    (lambda: planarm.coriolis_vector(SEED, Z, [[0, 0, 0], [0, 0]]),
     r"^qd: expected numbers of shape \(3,\) or \(B, 3\), got nested sequences of unequal "
     r"lengths"),
    (lambda: planarm.fk(SEED, [0.0, 10**400, 0.0]),
     r"^q: expected numbers of shape \(3,\) or \(B, 3\) \(finite float64\), got an integer "
     r"beyond float64 in \[0\.0, 10{40}"),
])
def test_a_non_numeric_value_is_refused_naming_the_field(call, pattern):
    with pytest.raises(ConfigError, match=pattern):
        call()


# -- users' Python controllers ---------------------------------------------------------------

class _Returns(ctl.Controller):
    name = "returns"

    def __init__(self, value):
        super().__init__()
        self.value = value

    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        return self.value


class _NoCompute(ctl.Controller):
    pass


@pytest.mark.parametrize("value, pattern", [
    ("abc", r"^returns: compute\(\) of class _Returns at t = 0 s: expected 3 torques \[N m\], "
            r"got 'abc'$"),
    (None, r"^returns: compute\(\) of class _Returns at t = 0 s: expected 3 torques \[N m\], "
           r"got None$"),
    ([1.0, "x", 2.0], r"^returns: compute\(\) of class _Returns at t = 0 s: expected 3 "
                      r"torques \[N m\], got 'x' at index \[1\]$"),
    (np.zeros(2), r"^returns: compute\(\) must return 3 torques, got shape \(2,\) \(class "
                  r"_Returns, at t = 0 s\): \[0\.0, 0\.0\]$"),
    (np.zeros((3, 1)), r"^returns: compute\(\) must return 3 torques, got shape \(3, 1\) "),
])
@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_a_python_compute_returning_nonsense_is_a_config_error(value, pattern, method):
    with pytest.raises(ConfigError, match=pattern):
        planarm.simulate(SEED, _Returns(value), planarm.reference.Hold(Z), 0.1, method=method)
    with pytest.raises(ConfigError, match=pattern):
        _Returns(value).torque(SEED, 0.0, Z, Z, Z, Z, Z)


def test_a_controller_without_compute_or_law_is_refused_naming_its_class():
    pattern = (r"^custom \(class _NoCompute\): a Controller without a compiled law must "
               r"override compute\(t, q, qd, q_ref, qd_ref, qdd_ref\) to return the joint "
               r"torques; this class defines neither$")
    for call in (lambda: planarm.simulate(SEED, _NoCompute(), planarm.reference.Hold(Z), 0.1),
                 lambda: _NoCompute().torque(SEED, 0.0, Z, Z, Z, Z, Z),
                 lambda: _NoCompute().compute(0.0, Z, Z, Z, Z, Z)):
        with pytest.raises(ConfigError, match=pattern):
            call()


def test_torque_of_a_python_controller_refuses_non_finite_values():
    pattern = (r"^returns \(class _Returns\): compute\(\) returned a non-finite torque nan at "
               r"joint 2, t = 0\.5 s$")
    with pytest.raises(SimulationError, match=pattern) as info:
        _Returns([0.0, np.nan, 0.0]).torque(SEED, 0.5, Z, Z, Z, Z, Z)
    assert info.value.t == 0.5
    np.testing.assert_array_equal(_Returns([1, 2, 3]).torque(SEED, 0.0, Z, Z, Z, Z, Z), [1, 2, 3])


# Each case runs in one subprocess under a timeout, each under its own alarm: a hang
# fails the test instead of stalling the suite.
_LOOP_CASES = textwrap.dedent("""
    import json, signal, sys
    import numpy as np
    import planarm
    from planarm import controllers as ctl

    class Const(ctl.Controller):
        name = "const"
        def __init__(self, value):
            super().__init__()
            self.value = value
        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
            return np.asarray(self.value, dtype=float) if t > self.after else np.zeros(3)
        after = -1.0

    class PythonPD(ctl.Controller):
        name = "python-pd"
        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
            return 50.0 * (q_ref - q) + 10.0 * (qd_ref - qd)

    def alarm(*_):
        raise TimeoutError("hung")

    signal.signal(signal.SIGALRM, alarm)
    arm = planarm.PlanarArm.seed()
    late = Const([0.0, 1e200, 0.0])
    late.after = 0.05
    late_nan = Const([0.0, np.nan, 0.0])
    late_nan.after = 0.05
    cases = {
        "1e200-rk45": (Const(np.full(3, 1e200)), {}),
        "1e200-rk4": (Const(np.full(3, 1e200)), {"method": "rk4"}),
        "1e200-late-rk45": (late, {}),
        "nan-rk45": (Const([0.0, 0.0, np.nan]), {}),
        "nan-late-rk45": (late_nan, {}),
        "inf-rk4": (Const([np.inf, 0.0, 0.0]), {"method": "rk4"}),
        "max-steps": (PythonPD(), {"max_steps": 5}),
        "qd0-rk45": (PythonPD(), {"qd0": [1e300, 0.0, 0.0]}),
        "qd0-rk4": (PythonPD(), {"qd0": [1e300, 0.0, 0.0], "method": "rk4"}),
    }
    out = {}
    for name, (c, kw) in cases.items():
        signal.alarm(120)
        try:
            planarm.simulate(arm, c, planarm.reference.Setpoint([0.5, 0.2, -0.1]), 1.0, **kw)
            out[name] = "no error"
        except Exception as exc:
            out[name] = f"{type(exc).__name__}: {exc}"
        finally:
            signal.alarm(0)
    print(json.dumps(out))
""")


@pytest.fixture(scope="module")
def loop_outcomes():
    p = subprocess.run([sys.executable, "-c", _LOOP_CASES], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case, pattern", [
    ("1e200-rk45", r"^SimulationError: simulation failed: the step size collapsed at "
                   r"t = [0-9.e+-]+ s, joint \d \(velocity\)"),
    ("1e200-rk4", r"^SimulationError: simulation failed: the state stopped being finite at "
                  r"t = 0 s, joint \d \(velocity\)"),
    ("1e200-late-rk45", r"^SimulationError: simulation failed: the (step size collapsed|state "
                        r"stopped being finite) at t = 0\.05\d* s, joint \d \(velocity\)"),
    ("nan-rk45", r"^SimulationError: simulation failed: the torque of the law 'const' stopped "
                 r"being finite at t = 0 s, joint 3"),
    # at RK45's trial stages a non-finite torque rejects the step (a NaN derivative),
    # until the step collapses or a trial state stops being finite
    ("nan-late-rk45", r"^SimulationError: simulation failed: the (step size collapsed|state "
                      r"stopped being finite) at t = 0\.0[45]\d* s, joint \d \(velocity\)"),
    ("inf-rk4", r"^SimulationError: simulation failed: the torque of the law 'const' stopped "
                r"being finite at t = 0 s, joint 1"),
    ("max-steps", r"^SimulationError: simulation failed: more than the allowed number of "
                  r"steps by t = [0-9.e+-]+ s, joint \d \(velocity\)"),
    # C(q, qd) qd overflows at the start: the time is 0, not the NaN of a first step
    ("qd0-rk45", r"^SimulationError: simulation failed: the state stopped being finite at "
                 r"t = 0 s, joint 1 \(velocity\)"),
    ("qd0-rk4", r"^SimulationError: simulation failed: the state stopped being finite at "
                r"t = 0 s, joint 1 \(velocity\)"),
])
def test_every_python_loop_ends_with_a_simulation_error(loop_outcomes, case, pattern):
    assert re.match(pattern, loop_outcomes[case]), loop_outcomes[case]


def test_the_python_rk45_loop_is_scipys_rk45_per_output_interval():
    # the independent reference: solve_ivp on each output interval, the controller and
    # forward dynamics evaluated through the public API
    class PythonPD(ctl.Controller):
        name = "python-pd"

        def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
            return 50.0 * (q_ref - q) + 10.0 * (qd_ref - qd)

    target = np.array([0.5, 0.2, -0.1])
    res = planarm.simulate(SEED, PythonPD(), planarm.reference.Setpoint(target), 0.2, q0=Z,
                           dt_out=0.05, rtol=1e-8, atol=1e-10)

    def f(t, x):
        tau = 50.0 * (target - x[:3]) - 10.0 * x[3:]
        return np.concatenate([x[3:], planarm.forward_dynamics(SEED, x[:3], x[3:], tau)])

    x = np.zeros(6)
    want = [x]
    for t0, t1 in zip(res.t[:-1], res.t[1:]):
        x = solve_ivp(f, (t0, t1), x, method="RK45", rtol=1e-8, atol=1e-10).y[:, -1]
        want.append(x)
    np.testing.assert_allclose(np.hstack([res.q, res.qd]), np.array(want), rtol=0,
                               atol=1e-12)


# -- property: a finite result or a PlanarmError, never anything else ------------------------

_ELEMENTS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-10.0, 10.0),
    st.integers(-10**3, 10**3),
    st.booleans(), st.none(), st.text(max_size=3), st.complex_numbers(max_magnitude=10),
)
_VALUES = st.one_of(
    _ELEMENTS,
    st.lists(_ELEMENTS, min_size=0, max_size=4),
    st.lists(st.lists(_ELEMENTS, min_size=2, max_size=4), min_size=1, max_size=3),
    st.lists(st.floats(-1e300, 1e300), min_size=3, max_size=3),
    st.lists(st.lists(st.floats(-1e200, 1e200), min_size=3, max_size=3), min_size=1,
             max_size=3),
)

_ARRAY_FUNCS = {
    **{name: 2 if name in ("coriolis_matrix", "coriolis_vector", "bias", "kinetic_energy",
                           "total_energy") else 3 if name in ("inverse_dynamics",
                                                              "forward_dynamics") else 1
       for name in dynamics.__all__},
    "frames": 1, "fk": 1, "joint_positions": 1, "jacobian": 1, "jacobian_dot": 2,
    "com_jacobians": 1, "manipulability": 1, "sigma_min": 1, "is_singular": 1,
}


def _all_finite(x) -> bool:
    return bool(np.all(np.isfinite(np.asarray(x, dtype=np.float64))))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(_ARRAY_FUNCS)), values=st.lists(_VALUES, min_size=3,
                                                                   max_size=3))
def test_array_functions_return_finite_numbers_or_a_planarm_error(name, values):
    fn = getattr(planarm, name)
    try:
        out = fn(SEED, *values[:_ARRAY_FUNCS[name]])
    except PlanarmError:
        return
    assert _all_finite(out), (name, values, out)


@settings(max_examples=200, deadline=None)
@given(law=st.sampled_from(["pd", "pid", "smc", "ctc", "osc", "adaptive"]),
       gain=st.sampled_from(["kp", "kd", "ki", "eps", "ks", "lam", "integral_limit", "gamma",
                             "task"]),
       value=_VALUES)
def test_gains_are_valid_or_a_config_error(law, gain, value):
    if gain not in ctl.parameters(law):
        return
    try:
        c = ctl.make(law, SEED, **{gain: value})
    except ConfigError:
        return
    G = c.pack(SEED.n)
    unbounded = [c.spec.row(g.name) for g in c.spec.gains if not g.finite]  # inf: no bound
    assert not np.isnan(G).any(), (law, gain, value)
    assert _all_finite(np.delete(G, unbounded, axis=0)), (law, gain, value)


@settings(max_examples=200, deadline=None)
@given(field=st.sampled_from(["mass_scale", "viscous", "payload", "coulomb_width", "noise_q",
                              "dist_frequency"]),
       value=_VALUES)
def test_variations_are_valid_or_a_config_error(field, value):
    try:
        var = Variation(**{field: value})
        plant = var.plant(SEED)
        U, uopt, dsin = var.pack(SEED.n)
    except ConfigError:
        return
    assert _all_finite(plant.params) and _all_finite(U) and _all_finite(uopt)


@settings(max_examples=200, deadline=None)
@given(lengths=_VALUES, masses=_VALUES, gravity=_ELEMENTS)
def test_arms_are_valid_or_a_config_error(lengths, masses, gravity):
    try:
        arm = planarm.PlanarArm(lengths, masses, gravity=gravity)
    except ConfigError:
        return
    q = np.full(arm.n, 0.3)
    assert _all_finite(planarm.mass_matrix(arm, q)) and _all_finite(planarm.gravity_vector(arm, q))


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(qd=["a", 0, 0]), r"^ctc: torque: qd: expected numbers of shape \(3,\) or \(B, 3\), "
                           r"got 'a' at index \[0\]$"),
    (dict(q=np.zeros((2, 3))), r"^ctc: torque: q: expected one state of shape \(3,\), got "
                               r"shape \(2, 3\)$"),
    (dict(q_ref=[0.0, np.nan, 0.0]), r"^ctc: torque: q_ref: expected finite values, got nan "
                                     r"at joint 2$"),
    (dict(t="0"), r"^ctc: torque: t: expected a number, got '0'$"),
    (dict(z=[1.0, 2.0]), r"^ctc: torque: z: expected 3 finite numbers \(the law's state\), "
                         r"got \[1\.0, 2\.0\]$"),
    (dict(torque_limit="x"), r"^ctc: torque: torque_limit: expected a number or 3 numbers "
                             r"\[N m\], got 'x'$"),
    (dict(torque_limit=[1.0, 2.0]), r"^ctc: torque: torque_limit: expected a number or 3 "
                                    r"numbers > 0 \[N m\], got \[1\.0, 2\.0\]$"),
])
def test_torque_of_a_compiled_law_refuses_bad_inputs(kwargs, pattern):
    c = ctl.make("ctc", SEED)
    args = dict(t=0.0, q=Z, qd=Z, q_ref=Z, qd_ref=Z, qdd_ref=Z) | kwargs
    extra = {k: args.pop(k) for k in ("z", "torque_limit") if k in args}
    with pytest.raises(ConfigError, match=pattern):
        c.torque(SEED, args["t"], args["q"], args["qd"], args["q_ref"], args["qd_ref"],
                 args["qdd_ref"], **extra)


def test_torque_of_a_compiled_law_is_finite_or_a_simulation_error():
    c = ctl.make("ctc", SEED)
    # the computed torque is M qdd_ref + C qd + G + gains: an overflow in C qd is refused
    with pytest.raises(SimulationError, match=r"^ctc \(class ComputedTorque\): the law's "
                                              r"torque is not finite \(nan at joint 1, t = 0 "
                                              r"s\): its inputs or gains are too large for "
                                              r"float64$"):
        c.torque(SEED, 0.0, Z, [1e200, 0.0, 0.0], Z, Z, Z)
    # and below the overflow it is the inverse dynamics at the reference (zero error)
    qd = np.array([0.5, -1.0, 2.0])
    np.testing.assert_allclose(c.torque(SEED, 0.0, Z, qd, Z, qd, Z),
                               planarm.inverse_dynamics(SEED, Z, qd, Z), rtol=1e-12)


# -- inverse kinematics of far targets ---------------------------------------------------------

def test_far_targets_are_unreachable_with_finite_distances():
    arm2 = planarm.PlanarArm([1.0, 1.0], [1.0, 1.0])
    # the residual of a target 1e308 m away is its distance, not inf (nor a NaN solution)
    with pytest.raises(planarm.ConvergenceError, match=r"residual 1\.41e\+308 \(target "
                                                       r"\(1e\+308, -1e\+308\), reach 2 m\)"):
        planarm.ik_numeric(arm2, 1e308, -1e308, max_iter=50)
    with pytest.raises(planarm.UnreachableError, match=r"the wrist centre \(1e\+300, 0\) is "
                                                       r"1e\+300 m from the base"):
        planarm.ik(SEED, 1e300, 0.0, 0.0)


_COORD = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-4.0, 4.0),
                   st.booleans(), st.none(), st.text(max_size=2))


@settings(max_examples=150, deadline=None)
@given(x=_COORD, y=_COORD, phi=st.one_of(st.none(), _COORD), n=st.sampled_from([2, 3, 4]))
def test_inverse_kinematics_is_finite_or_a_planarm_error(x, y, phi, n):
    arm = planarm.PlanarArm([1.0, 0.8, 0.6, 0.4][:n], [1.0] * n)
    calls = [lambda: planarm.ik_numeric(arm, x, y, phi, max_iter=40)]
    if n == 3 and phi is not None:
        calls.append(lambda: planarm.ik(arm, x, y, phi))
    if phi is not None:
        calls.append(lambda: planarm.ik_path(arm, [x], [y], phi) if n == 3 else
                     planarm.ik_path(arm, [x, x], [y, y], phi))
    for call in calls:
        try:
            q = call()
        except PlanarmError:
            continue
        assert _all_finite(q), (x, y, phi, n, q)
