"""Bugs that annotating the modules for mypy --strict found, each with its fix's test."""
import pytest

from planarm import ConfigError
from planarm.reference import trapezoidal


@pytest.mark.parametrize("kw, message", [
    ({"vmax": None, "amax": 2.0},
     "trapezoidal: vmax: expected a speed limit [rad/s] (a number or one per joint) or an "
     "arm with qd_max, got None"),
    ({"vmax": 1.0, "amax": None},
     "trapezoidal: amax: expected an acceleration limit [rad/s^2] (a number or one per "
     "joint), got None"),
])
def test_trapezoidal_without_a_limit_is_a_config_error(kw, message):
    """Without an arm, vmax=None (and amax=None in any case) raised TypeError ('NoneType'
    object is not subscriptable) from inside the timing; now a ConfigError naming it."""
    with pytest.raises(ConfigError) as exc:
        trapezoidal([0.0, 0.0], [1.0, 0.5], **kw)
    assert str(exc.value) == message
