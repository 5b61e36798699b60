"""Every loop ends: an overflowing state is a SimulationError naming the time, never a
hang (each case runs in a subprocess under a timeout), and max_steps bounds the
integrator's attempts, rejected steps included."""

from __future__ import annotations

import subprocess
import sys

import pytest

import planarm
from planarm.errors import SimulationError

CASE = """
import planarm
from planarm.errors import SimulationError
arm = planarm.PlanarArm.seed()
ref = planarm.reference.Setpoint.hold([0.1, 0.2, 0.3])
try:
    planarm.simulate(arm, planarm.controllers.make({law!r}, arm), ref, 1.0, qd0={qd0},
                     method={method!r})
except SimulationError as exc:
    print("SimulationError:", exc)
"""


@pytest.mark.parametrize("law", ["open", "ctc"])
@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_an_overflowing_velocity_ends_with_a_simulation_error(law, method):
    p = subprocess.run([sys.executable, "-c", CASE.format(law=law, qd0=[1e300, 0.0, 0.0],
                                                          method=method)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    out = p.stdout.strip()
    assert out.startswith("SimulationError: simulation failed: "), (out, p.stderr)
    assert "at t = 0" in out and "joint" in out, out


def test_max_steps_bounds_the_attempts():
    arm = planarm.PlanarArm.seed()
    ref = planarm.reference.Setpoint([0.5, 0.2, -0.1])
    with pytest.raises(SimulationError, match="more than the allowed number of steps"):
        planarm.simulate(arm, planarm.controllers.make("pd", arm), ref, 1.0, max_steps=5)
