"""RK4 against a stiff contact: the stability check of planarm.environment and the
ContactStiffnessWarning simulate issues after an rk4 run in contact (issue 11)."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

import planarm
from planarm import ConfigError, PlanarArm, controllers as ctl, experiments as ex
from planarm.environment import (ContactStiffnessWarning, Obstacle, Wall, contact_eigenvalues,
                                 rk4_stable, stable_substeps)

ARM = PlanarArm.seed()
PRESS = ex.PRESS
FRICTION_WALL = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e6, damping=500.0,
                     friction=0.5)


def _rk4_growth(z, steps=400):
    """|y_N| of classical RK4 on y' = lambda y, y_0 = 1, h lambda = z, step by step."""
    lam, h, y = z, 1.0, 1.0 + 0j
    f = lambda y: lam * y   # noqa: E731
    for _ in range(steps):
        k1 = f(y)
        k2 = f(y + h / 2 * k1)
        k3 = f(y + h / 2 * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return abs(y)


def test_rk4_stability_region_matches_the_method_itself():
    # the real-axis limit, from the stability polynomial's root |R(x)| = 1
    R = lambda x: 1 + x + x**2 / 2 + x**3 / 6 + x**4 / 24   # noqa: E731
    x0 = brentq(lambda x: R(x) - 1.0, -3.0, -2.0)
    assert x0 == pytest.approx(-2.7853, abs=1e-4)
    assert rk4_stable(x0 + 1e-6) and not rk4_stable(x0 - 1e-6)
    # against integrating y' = lambda y with RK4 itself, on and off the real axis
    for z in (-0.5, -2.7, -2.9, -121.0, 2.8j, 2.9j, -1 + 2j, -2 + 2.5j, 0.1):
        assert bool(rk4_stable(z)) == (_rk4_growth(z) <= 1.0), z


def test_stable_substeps_is_the_smallest_that_is_stable():
    for lam in ([-121e3], [-157e3, -145 + 748j, -145 - 748j], [2.9e3j], [-1.0]):
        s = stable_substeps(lam, 1e-3)
        z = np.asarray(lam) * 1e-3
        assert np.all(rk4_stable(z / s))
        assert s == 1 or not np.all(rk4_stable(z / (s - 1)))
    assert stable_substeps([0.0], 1e-3) == 1
    with pytest.raises(ConfigError, match="no substeps up to 1000000 make RK4 stable"):
        stable_substeps([-1e12], 1.0)
    # found without trying the million (a stiffness of 1e300: was int() of an inf)
    with pytest.raises(ConfigError, match="no substeps up to 1000000 make RK4 stable"):
        stable_substeps([-1e300], 1e-3)


@pytest.mark.parametrize("args, msg", [
    (([np.nan], 1e-3), "lam: expected finite eigenvalues, got (nan+0j)"),
    (("x", 1e-3), "lam: expected eigenvalues (complex numbers) [1/s], got 'x'"),
    (([-1.0], 0.0), "control_dt: expected a value > 0, got 0.0"),
])
def test_stable_substeps_refuses_what_has_no_answer(args, msg):
    # were ValueErrors from int() or complex(), or 1 for a control period of 0
    with pytest.raises(ConfigError, match="^" + re.escape(msg) + "$"):
        stable_substeps(*args)


def test_contact_eigenvalues_against_the_quadratic_of_the_normal_mode():
    """Frictionless wall with normal -x: the contact's modes solve
    s^2 + b a s + k a = 0, a = x-row of J M^-1 J^T; out of contact they are zero."""
    q = np.array(planarm.ik(ARM, 1.81, 0.2, 0.1))
    wall = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e6, damping=500.0)
    F = np.array([[-10.0, 0.0], [0.0, 0.0]])
    lam = contact_eigenvalues(wall, ARM, np.stack([q, q]), F)
    J = planarm.jacobian(ARM, q)[:2]
    a = (J @ np.linalg.solve(planarm.mass_matrix(ARM, q), J.T))[0, 0]
    roots = np.roots([1.0, 500.0 * a, 1e6 * a])
    got = lam[0][np.abs(lam[0]) > 1e-6]
    np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(roots), rtol=1e-9)
    np.testing.assert_array_equal(lam[1], 0)
    # friction adds the sticking mode -(mu f_n / v_s) * (t-row of A) when A is diagonal there
    fr = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e6, damping=0.0, friction=0.5)
    lam_f = contact_eigenvalues(fr, ARM, q, F[:1])
    real = lam_f[0][np.abs(lam_f[0].imag) < 1e-9 * np.abs(lam_f[0])]
    c_over_m = 0.5 * 10.0 / 1e-3 * np.linalg.eigvalsh(
        J @ np.linalg.solve(planarm.mass_matrix(ARM, q), J.T)).max()
    assert np.min(real.real) >= -c_over_m * (1 + 1e-9)       # bounded by the largest 1/m
    assert np.min(real.real) < -0.05 * c_over_m               # and of that order


def test_contact_eigenvalues_refuses_mismatched_input():
    with pytest.raises(ConfigError, match=re.escape("force: expected shape (2, 2) to match q, "
                                                    "got (1, 2)")):
        contact_eigenvalues(FRICTION_WALL, ARM, np.zeros((2, 3)), np.zeros((1, 2)))
    with pytest.raises(ConfigError, match="environment: expected a planarm.environment.Wall"):
        contact_eigenvalues("wall", ARM, np.zeros(3), np.zeros((1, 2)))


def _press(environment, **kw):
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        res = planarm.simulate(ARM, ctl.make("cartesian", ARM), PRESS.reference, 1.0,
                               q0=PRESS.q0, qd0=PRESS.qd0, environment=environment, **kw)
    return res, [w for w in record if issubclass(w.category, ContactStiffnessWarning)]


@pytest.fixture(scope="module")
def rk45_press():
    res, warned = _press(FRICTION_WALL, method="rk45")
    assert not warned                                # rk45 is never warned about
    return res


def test_rk4_at_1khz_on_a_wall_with_friction_warns_and_its_substeps_agree_with_rk45(
        rk45_press):
    res, warned = _press(FRICTION_WALL, method="rk4")
    assert len(warned) == 1
    msg = str(warned[0].message)
    assert msg.startswith("rk4: the step h = control_dt / substeps = 0.001 s is too long for "
                          "the contact with the wall (stiffness 1e+06 N/m, damping 500 N s/m, "
                          "friction 0.5): at t = ")
    z = float(re.search(r"h\*lambda = (-?[\d.e+]+)", msg).group(1))
    assert z < -2.79                                 # far outside: about -100 or beyond
    assert warned[0].filename == __file__            # points at the caller of simulate
    need = int(re.search(r"substeps = (\d+) would be stable at control_dt = 0.001 s", msg)
               .group(1))
    assert need > 20

    good, warned_again = _press(FRICTION_WALL, method="rk4", substeps=need)
    assert not warned_again
    ref = rk45_press
    err_bad = np.max(np.abs(res.q - ref.q))
    err_good = np.max(np.abs(good.q - ref.q))
    # the stable run agrees with rk45 up to the zero-order hold of the 1 kHz controller;
    # the unstable one is an order of magnitude off
    assert err_good < 3e-3 and err_bad > 10 * err_good
    np.testing.assert_allclose(good.force[-20:], ref.force[-20:], rtol=1e-2, atol=0.05)
    assert np.max(np.abs(res.force[-20:] - ref.force[-20:])) > 10 * np.max(
        np.abs(good.force[-20:] - ref.force[-20:]))


def test_no_warning_for_stable_settings():
    frictionless = PRESS.environment                 # the press wall: 1e6 N/m, no friction
    res, warned = _press(frictionless, method="rk4")
    assert not warned
    assert np.any(res.force != 0)                    # it did touch the wall
    lam = contact_eigenvalues(frictionless, ARM, res.q, res.force)
    assert np.all(rk4_stable(1e-3 * lam))
    _, warned = _press(Obstacle(center=(3.5, 0.0), radius=0.2, friction=0.5), method="rk4")
    assert not warned                                # never touched


def test_the_warning_also_covers_an_obstacle():
    ob = Obstacle(center=(2.0, 0.0), radius=0.2, stiffness=1e6, damping=500.0, friction=0.5)
    _, warned = _press(ob, method="rk4")
    assert len(warned) == 1
    assert "the contact with the obstacle (stiffness 1e+06 N/m" in str(warned[0].message)


def test_contact_eigenvalues_refuse_overflowing_forces():
    with pytest.raises(ConfigError, match="force: the contact's linearisation overflows "
                                          "float64 for these forces"):
        contact_eigenvalues(FRICTION_WALL, ARM, [0.1, 0.2, 0.3], [[-1e308, 0.0]])
    with pytest.raises(ConfigError, match=re.escape("force: expected finite values [N], "
                                                    "got nan")):
        contact_eigenvalues(FRICTION_WALL, ARM, [0.1, 0.2, 0.3], [[np.nan, 0.0]])
    with pytest.raises(ConfigError, match="Wall: normal: expected two finite numbers, got"):
        Wall(normal=[[1.0, 2.0], [3.0]])


# -- simulate_batch (and so sweeps) warn as simulate does ------------------------------
def _press_batch(environments, **kw):
    ctrl = ctl.make("cartesian", ARM)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        br = planarm.simulate_batch(ARM, [ctrl] * len(environments), PRESS.reference, 1.0,
                                    q0=PRESS.q0, qd0=PRESS.qd0, environment=environments,
                                    **kw)
    return br, [w for w in record if issubclass(w.category, ContactStiffnessWarning)]


@pytest.fixture(scope="module")
def rk4_press_warning():
    """The message simulate gives for the rk4 press on the wall with friction."""
    _, warned = _press(FRICTION_WALL, method="rk4")
    assert len(warned) == 1
    return str(warned[0].message)


def test_a_batch_without_trajectories_warns_from_a_probe_as_simulate_does(rk4_press_warning):
    br, warned = _press_batch([PRESS.environment, FRICTION_WALL, FRICTION_WALL])
    assert len(warned) == 1
    msg = str(warned[0].message)
    # the probe of scenario 1 (the first on that wall) is simulate's own run
    assert msg == f"scenario 1, checked on a probe run of it alone: {rk4_press_warning}"
    assert warned[0].filename == __file__            # points at the caller
    assert np.all(br.status == 0)


def test_a_batch_with_trajectories_checks_every_scenario_on_its_record(rk4_press_warning):
    br, warned = _press_batch([PRESS.environment, FRICTION_WALL, FRICTION_WALL],
                              trajectories=True)
    assert len(warned) == 1
    assert str(warned[0].message) == (f"scenario 1 (and 1 more scenarios): "
                                      f"{rk4_press_warning}")
    need = int(re.search(r"substeps = (\d+) would be stable", rk4_press_warning).group(1))
    _, warned = _press_batch([FRICTION_WALL, PRESS.environment], substeps=need,
                             trajectories=True)
    assert not warned


def test_a_batch_on_stable_contacts_or_none_does_not_warn():
    br, warned = _press_batch([PRESS.environment, None])
    assert not warned
    br, warned = _press_batch([PRESS.environment, PRESS.environment], trajectories=True)
    assert not warned
    assert np.any(br.q[0] != 0)


def test_the_probes_are_the_stiffest_distinct_environments(monkeypatch):
    """With more distinct environments than probes, the stiffest are probed: a soft
    wall past the limit goes unprobed, and the stiff wall with friction is found."""
    import importlib

    S = importlib.import_module("planarm.simulate")   # the module, not the function
    monkeypatch.setattr(S, "BATCH_PROBES", 1)
    soft = Wall(point=(1.8, 0.0), normal=(-1.0, 0.0), stiffness=1e4, damping=50.0)
    _, warned = _press_batch([soft, FRICTION_WALL])
    assert len(warned) == 1
    assert str(warned[0].message).startswith("scenario 1, checked on a probe run")


@pytest.mark.parametrize("z, msg", [
    ("x", "rk4_stable: z: expected numbers h lambda (real or complex), got 'x'"),
    ([1.0, None], "rk4_stable: z: expected numbers h lambda (real or complex), got [1.0, None]"),
])
def test_rk4_stable_refuses_what_is_not_a_number(z, msg):
    # a string was numpy's "complex() arg is a malformed string" (NaN stays "not stable":
    # the eigenvalues of a state that diverged, as its internal callers pass them)
    with pytest.raises(ConfigError, match=re.escape(msg)):
        rk4_stable(z)
    assert rk4_stable([-1.0, np.nan]).tolist() == [True, False]
