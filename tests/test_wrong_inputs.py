"""Wrong inputs once accepted (issue 11's list) are refused with a message that names
the field."""

from __future__ import annotations

import pytest

import planarm
from planarm.errors import ConfigError
from planarm.uncertainty import Variation

SEED = planarm.PlanarArm.seed()


@pytest.mark.parametrize("make,msg", [
    (lambda: planarm.PlanarArm([[1, 1], [1, 1]], [1, 1, 1, 1]),
     r"lengths: expected one number per link \(a flat sequence\), got shape \(2, 2\)"),
    (lambda: planarm.PlanarArm([1, 1], [1, 1], name=42), "name: expected a string, got 42"),
    (lambda: Variation(mass_scale=[1, 1]).plant(SEED),
     r"variation: mass_scale: expected one value or 3 \(one per link\), got 2"),
    (lambda: planarm.ik_numeric(SEED, 1.0, 0.5, tol=float("nan")),
     "tol: expected a finite number, got nan"),
    (lambda: planarm.ik_numeric(SEED, 1.0, 0.5, max_iter=-5),
     "max_iter: expected an integer >= 1, got -5"),
    (lambda: planarm.experiments.get("setpoint").run("pd", substeps=1.5),
     r"substeps: only used with method='rk4' .* got substeps=1\.5"),
    (lambda: planarm.experiments.get("setpoint").run("pd", substeps=4),
     r"substeps: only used with method='rk4' .* got substeps=4"),
])
def test_refused_with_the_field_named(make, msg):
    with pytest.raises(ConfigError, match=msg):
        make()
