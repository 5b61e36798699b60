"""planarm._validate: the scalar checks the facades and file readers share."""

import re

import numpy as np
import pytest

from planarm import _validate as v
from planarm.errors import ConfigError
from planarm.uncertainty import Variation


@pytest.mark.parametrize("x, expected", [
    (1, True), (-2.5, True), (float("nan"), True), (True, False), (False, False),
    ("1.0", False), (None, False), ([1.0], False),
])
def test_is_number(x, expected):
    assert v.is_number(x) is expected


@pytest.mark.parametrize("value", [3, np.int64(3), np.int32(8)])
def test_integer_accepts_python_and_numpy_integers(value):
    out = v.integer("n", value, minimum=3)
    assert out == int(value) and type(out) is int


@pytest.mark.parametrize("value, shown", [
    (0, "got 0"), (np.int64(-2), "got -2"), (2.5, "got 2.5"), (2.0, "got 2.0"),
    (True, "got True"), ("3", "got '3'"), (None, "got None"),
])
def test_integer_rejects_with_the_value(value, shown):
    with pytest.raises(ConfigError, match=re.escape(
            f"resolution: expected an integer >= 1 (grid points), {shown}")):
        v.integer("resolution", value, minimum=1, note=" (grid points)")


def test_integer_names_what_it_counts():
    with pytest.raises(ConfigError, match=r"^n: expected an integer number of links >= 1, "
                                          r"got 0$"):
        v.integer("n", 0, minimum=1, what="an integer number of links")


def test_integer_with_whole_floats():
    assert v.integer("seed", 4.0, minimum=0, whole_floats=True) == 4
    assert v.integer("seed", np.float64(2.0), minimum=0, whole_floats=True) == 2
    for bad, shown in ((4.5, "4.5"), (-1.0, "-1.0"), (True, "True"), ("x", "'x'")):
        with pytest.raises(ConfigError, match=re.escape(
                f"seed: expected an integer >= 0, got {shown}")):
            v.integer("seed", bad, minimum=0, whole_floats=True)


def test_variation_seed_is_checked_with_it():
    assert Variation(seed=3.0).seed == 3.0  # a whole float is accepted and kept
    for bad in (-1, 1.5, "x", None):
        with pytest.raises(ConfigError, match="variation: seed: expected an integer >= 0"):
            Variation(seed=bad)
