"""Environments pass through simulate_batch and sweeps: a sweep of the press
experiment simulates the wall (its rows equal simulate with the wall, not without)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import planarm
from planarm.uncertainty import Variation

SEED = planarm.PlanarArm.seed()


def _simulate(exp, payload, wall):
    ctrl = planarm.controllers.make("cartesian", SEED, model=SEED)
    return planarm.simulate(SEED, ctrl, exp.reference, 1.0, q0=exp.q0, qd0=exp.qd0,
                            method="rk4", control_dt=1e-3,
                            variation=Variation(payload=payload),
                            environment=exp.environment if wall else None)


def test_a_press_sweep_row_equals_simulate_with_the_wall(tmp_path):
    from planarm.sweep import load_sweep, run_sweep
    from planarm.sweep.db import read_results

    path = tmp_path / "press.toml"
    path.write_text(textwrap.dedent('''
        [sweep]
        name = "press"
        experiment = "press"
        [experiment]
        t_final = 1.0
        [controllers.cartesian]
        [parameters.payload]
        values = [0.0, 0.8]
    '''))
    run_sweep(load_sweep(str(path)), str(tmp_path / "p.sqlite"), progress=False)
    rows = read_results(str(tmp_path / "p.sqlite")).sort_values("payload").to_dict("records")
    exp = planarm.experiments.get("press")
    assert exp.environment is not None
    for row, payload in zip(rows, (0.0, 0.8)):
        assert row["payload"] == payload
        with_wall = _simulate(exp, payload, True).metrics()
        without = _simulate(exp, payload, False).metrics()
        assert row["rms_task"] == pytest.approx(with_wall.rms_task, rel=1e-9)
        assert row["peak_torque_1"] == pytest.approx(with_wall.peak_torque[0], rel=1e-9)
        assert abs(row["rms_task"] - without.rms_task) > 1e-3 * without.rms_task


def test_simulate_batch_takes_one_environment_or_one_per_scenario():
    exp = planarm.experiments.get("press")
    ctrl = planarm.controllers.make("cartesian", SEED)
    br = planarm.simulate_batch(SEED, [ctrl, ctrl], exp.reference, 1.0, q0=exp.q0,
                                environment=[exp.environment, None], trajectories=True)
    one = planarm.simulate(SEED, ctrl, exp.reference, 1.0, q0=exp.q0, method="rk4",
                           control_dt=1e-3, environment=exp.environment)
    free = planarm.simulate(SEED, ctrl, exp.reference, 1.0, q0=exp.q0, method="rk4",
                            control_dt=1e-3)
    np.testing.assert_allclose(br.q[0], one.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(br.q[1], free.q, rtol=0, atol=1e-12)
    with pytest.raises(planarm.ConfigError, match="environment: expected 2 entries"):
        planarm.simulate_batch(SEED, [ctrl, ctrl], exp.reference, 1.0,
                               environment=[exp.environment])
