"""Tests of planarm.model: PlanarArm construction, defaults, immutability, validation."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planarm
from planarm import ConfigError, PlanarArm, PlanarmError

# -- construction and defaults ---------------------------------------------------------


def test_minimal_construction_and_types():
    arm = PlanarArm([1.0, 0.5], [2.0, 3.0])
    assert arm.n == 2
    for name in ("lengths", "masses", "com", "inertia"):
        a = getattr(arm, name)
        assert isinstance(a, np.ndarray)
        assert a.dtype == np.float64
        assert a.shape == (2,)
    assert arm.gravity == 9.81
    assert isinstance(arm.gravity, float)
    assert arm.name == "planar arm"


def test_integer_and_tuple_inputs_are_converted():
    arm = PlanarArm((1, 2), (3, 4), gravity=10)
    assert arm.lengths.tolist() == [1.0, 2.0]
    assert arm.masses.dtype == np.float64
    assert arm.gravity == 10.0 and isinstance(arm.gravity, float)


def test_default_com_is_half_length_and_inertia_is_slender_rod():
    lengths = np.array([1.0, 0.7, 0.3])
    masses = np.array([2.0, 1.1, 0.4])
    arm = PlanarArm(lengths, masses)
    np.testing.assert_allclose(arm.com, lengths / 2, rtol=0, atol=0)
    np.testing.assert_allclose(arm.inertia, masses * lengths**2 / 12, rtol=1e-15)


def test_explicit_com_and_inertia_are_kept():
    arm = PlanarArm([1.0, 2.0], [1.0, 1.0], com=[0.0, 2.0], inertia=[0.0, 0.3])
    assert arm.com.tolist() == [0.0, 2.0]
    assert arm.inertia.tolist() == [0.0, 0.3]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0.01, 10.0), st.floats(0.01, 10.0)), min_size=1, max_size=8))
def test_defaults_hold_for_any_valid_arm(links):
    lengths = [a for a, _ in links]
    masses = [m for _, m in links]
    arm = PlanarArm(lengths, masses)
    assert arm.n == len(links)
    np.testing.assert_allclose(arm.com, np.array(lengths) / 2)
    np.testing.assert_allclose(arm.inertia, np.array(masses) * np.array(lengths) ** 2 / 12)
    np.testing.assert_allclose(arm.reach, sum(lengths), rtol=1e-12)
    assert arm.params.shape == (4, arm.n)


def test_seed_arm_is_table_2():
    arm = PlanarArm.seed()
    assert arm.n == 3
    assert arm.lengths.tolist() == [1.0, 1.0, 0.8]
    assert arm.masses.tolist() == [2.0, 1.5, 1.0]
    assert arm.gravity == 9.81
    # section 2.2: homogeneous links, centre of mass at mid-link, I = m l^2 / 12
    np.testing.assert_allclose(arm.com, [0.5, 0.5, 0.4], rtol=1e-15)
    np.testing.assert_allclose(arm.inertia, [2.0 / 12, 1.5 / 12, 1.0 * 0.64 / 12], rtol=1e-15)
    # "maximum reach of a1 + a2 + a3 = 2.8 m"
    assert arm.reach == 2.8
    assert arm.name == "report RRR arm"
    assert PlanarArm.seed() == arm


def test_params_layout():
    arm = PlanarArm([1.0, 0.5], [2.0, 3.0], com=[0.1, 0.2], inertia=[0.3, 0.4])
    P = arm.params
    assert P.shape == (4, 2) and P.dtype == np.float64 and P.flags.c_contiguous
    np.testing.assert_array_equal(P[0], arm.lengths)
    np.testing.assert_array_equal(P[1], arm.masses)
    np.testing.assert_array_equal(P[2], arm.com)
    np.testing.assert_array_equal(P[3], arm.inertia)


def test_to_dict_and_repr():
    arm = PlanarArm([1.0, 0.5], [2.0, 3.0], gravity=1.62, name="moon arm")
    d = arm.to_dict()
    assert d["name"] == "moon arm" and d["gravity"] == 1.62
    assert len(d["links"]) == 2
    assert d["links"][1] == {"length": 0.5, "mass": 3.0, "com": 0.25, "inertia": 3.0 * 0.25 / 12}
    assert all(type(v) is float for link in d["links"] for v in link.values())
    r = repr(arm)
    assert r.startswith("PlanarArm(") and "lengths=[1, 0.5]" in r and "gravity=1.62" in r


# -- immutability ----------------------------------------------------------------------


@pytest.mark.parametrize("name", ["lengths", "masses", "com", "inertia", "params"])
def test_arrays_are_read_only(name):
    arm = PlanarArm.seed()
    a = getattr(arm, name)
    assert not a.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        a[0] = 123.0
    assert getattr(PlanarArm.seed(), name).tolist() == a.tolist()


@pytest.mark.parametrize("name", ["lengths", "masses", "com", "inertia", "gravity", "name", "n"])
def test_attributes_are_frozen(name):
    arm = PlanarArm.seed()
    with pytest.raises((dataclasses.FrozenInstanceError, AttributeError)):
        setattr(arm, name, 1.0)
    assert arm == PlanarArm.seed()


def test_inputs_are_copied():
    lengths = np.array([1.0, 2.0])
    masses = np.array([1.0, 1.0])
    com = np.array([0.5, 0.5])
    inertia = np.array([0.1, 0.1])
    arm = PlanarArm(lengths, masses, com=com, inertia=inertia)
    lengths[0] = masses[0] = com[0] = inertia[0] = 99.0
    assert arm.lengths[0] == 1.0 and arm.masses[0] == 1.0
    assert arm.com[0] == 0.5 and arm.inertia[0] == 0.1
    # and the caller's arrays stay writeable
    assert lengths.flags.writeable


# -- replace, equality, hash -----------------------------------------------------------


def test_replace_returns_new_arm_and_leaves_original():
    arm = PlanarArm.seed()
    moon = arm.replace(gravity=1.62, name="moon")
    assert moon.gravity == 1.62 and moon.name == "moon"
    assert arm.gravity == 9.81 and arm.name == "report RRR arm"
    np.testing.assert_array_equal(moon.params, arm.params)
    assert moon != arm


def test_replace_keeps_com_and_inertia_unless_none():
    arm = PlanarArm.seed()
    heavier = arm.replace(masses=[4.0, 3.0, 2.0])
    # documented: com and inertia keep their given values
    np.testing.assert_array_equal(heavier.inertia, arm.inertia)
    np.testing.assert_array_equal(heavier.com, arm.com)
    recomputed = arm.replace(masses=[4.0, 3.0, 2.0], inertia=None)
    np.testing.assert_allclose(recomputed.inertia, [4.0 / 12, 3.0 / 12, 2.0 * 0.64 / 12])
    longer = arm.replace(lengths=[2.0, 2.0, 2.0], com=None, inertia=None)
    np.testing.assert_allclose(longer.com, [1.0, 1.0, 1.0])


def test_replace_validates():
    arm = PlanarArm.seed()
    with pytest.raises(ConfigError, match=r"link 2: mass must be > 0 kg, got -1"):
        arm.replace(masses=[1.0, -1.0, 1.0])
    # kept com (0.5) no longer fits a 0.3 m first link
    with pytest.raises(ConfigError, match=r"link 1: com must lie in \[0, 0\.3\] m"):
        arm.replace(lengths=[0.3, 1.0, 0.8])
    # a field the arm does not have (was dataclasses' TypeError)
    with pytest.raises(ConfigError, match=r"^PlanarArm\.replace: unknown field 'foo'; expected "
                                          r"lengths, masses, com, inertia, gravity, name, q_min, "
                                          r"q_max, qd_max, tau_max$"):
        arm.replace(foo=1)


def test_equality_and_hash():
    a = PlanarArm.seed()
    b = PlanarArm([1.0, 1.0, 0.8], [2.0, 1.5, 1.0])
    assert a == b and hash(a) == hash(b)
    assert len({a, b}) == 1
    assert {a: 1}[b] == 1
    assert a != a.replace(gravity=9.80)
    assert a != a.replace(masses=[2.0, 1.5, 1.1])
    assert a != PlanarArm([1.0, 1.0], [2.0, 1.5])
    assert a != "report RRR arm"
    assert (a == 3) is False


def test_equal_arms_have_equal_hashes_with_signed_zeros():
    # Python's contract: a == b implies hash(a) == hash(b). com and inertia may be 0.
    a = PlanarArm([1.0], [1.0], com=[0.0], inertia=[0.0])
    b = PlanarArm([1.0], [1.0], com=[-0.0], inertia=[-0.0])
    assert a == b
    assert hash(a) == hash(b)


# -- validation: every error path names the link and the field --------------------------


def _raises(match, *args, **kwargs):
    with pytest.raises(ConfigError, match=match) as info:
        PlanarArm(*args, **kwargs)
    assert isinstance(info.value, ValueError) and isinstance(info.value, PlanarmError)
    return str(info.value)


@pytest.mark.parametrize("bad", [0.0, -0.5])
def test_non_positive_length(bad):
    _raises(rf"^link 2: length must be > 0 m, got {bad}$", [1.0, bad, 1.0], [1.0, 1.0, 1.0])


@pytest.mark.parametrize("bad", [0.0, -2.0])
def test_non_positive_mass(bad):
    _raises(rf"^link 3: mass must be > 0 kg, got {bad}$", [1.0, 1.0, 1.0], [1.0, 1.0, bad])


def test_negative_inertia():
    _raises(r"^link 1: inertia must be >= 0 kg m\^2, got -0\.1$", [1.0, 1.0], [1.0, 1.0],
            inertia=[-0.1, 0.1])


@pytest.mark.parametrize("bad", [-0.01, 1.5])
def test_com_outside_link(bad):
    _raises(rf"^link 2: com must lie in \[0, 1\.2\] m \(the link's length\), got {bad}$",
            [1.0, 1.2], [1.0, 1.0], com=[0.5, bad])


def test_com_on_the_link_ends_is_allowed():
    arm = PlanarArm([1.0, 1.2], [1.0, 1.0], com=[0.0, 1.2])
    assert arm.com.tolist() == [0.0, 1.2]


@pytest.mark.parametrize("field, kwargs", [
    ("masses", dict(masses=[1.0, 1.0])),
    ("com", dict(com=[0.5])),
    ("inertia", dict(inertia=[0.1, 0.1, 0.1, 0.1])),
])
def test_mismatched_sizes(field, kwargs):
    args = dict(lengths=[1.0, 1.0, 1.0], masses=[1.0, 1.0, 1.0]) | kwargs
    got = len(kwargs[next(iter(kwargs))])
    _raises(rf"^{field}: expected 3 values \(one per link\), got {got}$", **args)


@pytest.mark.parametrize("field, singular, kwargs, link", [
    ("lengths", "length", dict(lengths=[1.0, np.nan]), 2),
    ("lengths", "length", dict(lengths=[np.inf, 1.0]), 1),
    ("masses", "mass", dict(masses=[1.0, np.inf]), 2),
    ("masses", "mass", dict(masses=[np.nan, 1.0]), 1),
    ("com", "com", dict(com=[0.5, np.nan]), 2),
    ("inertia", "inertia", dict(inertia=[-np.inf, 0.1]), 1),
])
def test_non_finite_values(field, singular, kwargs, link):
    args = dict(lengths=[1.0, 1.0], masses=[1.0, 1.0]) | kwargs
    bad = kwargs[field][link - 1]
    msg = _raises(r"must be finite", **args)
    assert msg == f"link {link}: {singular} must be finite, got {bad}"


def test_zero_links():
    _raises(r"^lengths: expected at least one link, got 0$", [], [])


def test_scalar_and_non_numeric_sequences():
    _raises(r"^lengths: expected a sequence of numbers, got the scalar 1\.0$", 1.0, [1.0])
    _raises(r"^masses: expected a sequence of numbers, got the scalar 2$", [1.0], 2)
    _raises(r"^lengths: expected a sequence of numbers, got \['a'\]$", ["a"], [1.0])
    _raises(r"^masses: expected a sequence of numbers, got \[1\.0, 'x'\]$", [1.0, 1.0],
            [1.0, "x"])


@pytest.mark.parametrize("bad, pattern", [
    (-9.81, r"^gravity: expected a finite value >= 0 m/s\^2, got -9\.81$"),
    (np.nan, r"^gravity: expected a finite value >= 0 m/s\^2, got nan$"),
    (np.inf, r"^gravity: expected a finite value >= 0 m/s\^2, got inf$"),
    ("down", r"^gravity: expected a number, got 'down'$"),
    (None, r"^gravity: expected a number, got None$"),
])
def test_bad_gravity(bad, pattern):
    _raises(pattern, [1.0], [1.0], gravity=bad)


def test_zero_gravity_is_allowed():
    assert PlanarArm([1.0], [1.0], gravity=0.0).gravity == 0.0


def test_errors_are_exported_from_the_package():
    assert planarm.ConfigError is ConfigError
    assert issubclass(planarm.UnreachableError, ValueError)
    assert issubclass(planarm.ConvergenceError, RuntimeError)
    assert issubclass(planarm.SimulationError, RuntimeError)
    for exc in (planarm.ConfigError, planarm.UnreachableError, planarm.ConvergenceError,
                planarm.SimulationError):
        assert issubclass(exc, PlanarmError)
    e = planarm.SimulationError("diverged", t=1.5, partial=[1])
    assert e.t == 1.5 and e.partial == [1] and str(e) == "diverged"
    assert re.search("diverged", repr(e))
