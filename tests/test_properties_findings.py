"""The failures tests/test_properties_api.py found in metrics, references and the
workspace, each pinned with its message (issue 11)."""

from __future__ import annotations

import re

import numpy as np
import pytest

import planarm
from planarm import ConfigError, PlanarArm
from planarm import metrics as mt
from planarm import reference as ref
from planarm import workspace as ws

ARM = PlanarArm.seed()


def refuse(message, fn, *args, **kwargs):
    with pytest.raises(ConfigError, match=re.escape(message)):
        fn(*args, **kwargs)


def test_metrics_refuse_what_is_not_a_time_series():
    t = np.linspace(0, 1, 3)
    refuse("tau: expected shape (N, k) with N >= 1, got (3,)", mt.effort, t, np.ones(3))
    refuse("t: expected shape (2,), got (3,)", mt.effort, t, np.ones((2, 1)))
    refuse("t: expected finite values, got nan", mt.chattering, [0.0, np.nan], np.ones((2, 1)))
    refuse("t: expected non-decreasing times [s], got a step from 1 down to 0.5",
           mt.effort, [0.0, 1.0, 0.5], np.ones((3, 1)))
    refuse("e: expected numbers of shape (N, k), got 'x'", mt.rms, "x")
    refuse("e: expected numbers of shape (N, k), got [[1], [10000", mt.rms, [[1], [10**400]])
    refuse("q_final: expected shape (3,), got (2,)", mt.overshoot, np.zeros((2, 3)),
           [1.0, 1.0], [0.0, 0.0, 0.0])
    refuse("band: expected a finite number >= 0, got 'x'", mt.settling_time, t,
           np.zeros((3, 1)), [1.0], [0.0], band="x")
    refuse("xy: expected shape (3, 2), got (3, 3)", mt.compute, t, np.zeros((3, 1)),
           np.zeros((3, 1)), np.zeros((3, 1)), np.zeros((3, 3)), np.zeros((3, 2)))


def test_metrics_refuse_an_overflowing_result_and_scale_the_rms():
    t = np.linspace(0, 1, 3)
    refuse("effort: the effort overflows float64 for these inputs; expected smaller values",
           mt.effort, t, np.full((3, 2), 1e200))
    refuse("chattering: the total variation overflows float64",
           mt.chattering, t, np.array([[1e308], [-1e308], [1e308]]))
    # the RMS of finite values is at most their maximum: never inf
    np.testing.assert_allclose(mt.rms(np.full((4, 1), 1e200)), [1e200], rtol=1e-15)
    np.testing.assert_allclose(mt.rms(np.array([[3.0e300], [-4.0e300]])),
                               [np.sqrt(12.5) * 1e300], rtol=1e-15)


def test_reference_times_and_boundary_values_are_checked():
    refuse("Circle.evaluate: t: expected finite times [s], shape (N,), got shape (1, 2)",
           ref.Circle().evaluate, ARM, [[0.0, 0.0]])
    refuse("Setpoint.evaluate: t: expected finite times [s], shape (N,), got [nan]",
           ref.Setpoint([0.0, 0.0, 0.0]).evaluate, ARM, [np.nan])
    refuse("Setpoint: q_d: expected joint angles (finite float64), got an integer beyond "
           "float64 in [1, 1000", ref.Setpoint, [1, 10**400, 0])
    refuse("quintic: T: expected a value > 0, got 0.0", ref.quintic_coefficients, 0.0, 0.0, 1.0)
    refuse("quintic: expected boundary values of matching shapes, got p0 (1, 3), p1 (2,)",
           ref.quintic_coefficients, 1.0, [[0.0, 0.0, 0.0]], [1.0, 2.0])
    refuse("quintic: the coefficients overflow float64 for T = 1e-300 s",
           ref.quintic_coefficients, 1e-300, 0.0, 1.0)
    refuse("quintic: q1: expected finite numbers, got <object", ref.quintic, [0.0], object(), 1.0)
    refuse("quintic: qd0: expected a number or shape (3,), got shape (2,)", ref.quintic,
           [0.0] * 3, [1.0] * 3, 1.0, qd0=[0.0, 0.0])
    refuse("trapezoidal: vmax: expected a number or 3 numbers > 0 (one per joint), got "
           "shape (2,)", ref.trapezoidal, [0.0] * 3, [1.0] * 3, [1.0, 1.0], 1.0)
    refuse("trapezoidal: q1 - q0 overflows float64", ref.trapezoidal, [-1e308], [1e308], 1.0,
           1.0)
    refuse("task_line: p0: expected two finite numbers (x, y), got [1.0, 2.0, 3.0]",
           ref.task_line, [1.0, 2.0, 3.0], (1.2, 0.0), 1.0)
    refuse("task_line: phi1: expected a finite number, got inf", ref.task_line, (1.5, 0.2),
           (1.2, -0.3), 1.0, phi1=np.inf)


def test_workspace_positions_and_lengths_are_checked():
    refuse("lengths: expected finite numbers [m], got {}", ws.inner_radius, {})
    refuse("lengths: expected finite numbers [m], got inf", ws.inner_radius, [1.0, np.inf])
    refuse("x: expected finite numbers [m], got slice(None, 1, None)", ws.is_reachable, ARM,
           slice(1), 0.0)
    refuse("x, y: expected shapes that broadcast together, got (2,) and (3,)",
           ws.configurations, ARM, [1.0, 1.2], [0.0, 0.1, 0.2])
    refuse("x, y: expected finite positions [m], got nan in y", ws.is_reachable, ARM, 1.0,
           np.nan)


def test_int_beyond_float_is_a_config_error():
    refuse("q: expected numbers of shape (3,) or (B, 3) (finite float64), got an integer "
           "beyond float64 in [1, 1000", planarm.fk, ARM, [1, 10**400, 0])
    refuse("Circle: radius: expected a finite number, got 1000", ref.Circle, radius=10**400)
