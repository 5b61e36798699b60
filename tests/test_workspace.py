"""Tests of planarm.workspace: the reachable set, the maps and ``planarm workspace``.

References are independent of the module: closed forms typed from the geometry
(two-link ``w = a1 a2 |sin q2|``, annulus areas), scipy optimisation over the joint
torus for the radii, :func:`planarm.ik` / :func:`planarm.ik_numeric` for which
points are reachable and for the configurations, ``numpy.linalg.cond`` of
:func:`planarm.jacobian`, and the real ``planarm`` executable.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import subprocess
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy.optimize import minimize, minimize_scalar

import planarm
from planarm import ConfigError, PlanarArm, UnreachableError, cli
from planarm.io import save_arm
from planarm.workspace import (annulus, condition_map, condition_number, configurations,
                               inner_radius, is_reachable, manipulability_map, reachable)

SEED = PlanarArm.seed()
ARM2 = PlanarArm([1.0, 0.5], [1.0, 1.0], name="two-link")
ARM2B = PlanarArm([0.6, 1.1], [1.0, 1.0], name="two-link, long second")
ARM3 = PlanarArm([1.2, 0.7, 0.5], [1.0, 1.0, 1.0], name="uneven three-link")
ARM4 = PlanarArm([1.0, 0.8, 0.6, 0.4], [1.0, 1.0, 1.0, 1.0], name="four-link")
ARM4L = PlanarArm([3.0, 1.0, 0.5, 0.4], [1.0, 1.0, 1.0, 1.0], name="four-link, long first")


def _w_two_link(a1, a2, x, y):
    """Two-link manipulability from the target alone: a1 a2 |sin q2|, law of cosines."""
    c2 = (x * x + y * y - a1 * a1 - a2 * a2) / (2 * a1 * a2)
    return a1 * a2 * np.sqrt(np.clip(1.0 - c2 * c2, 0.0, None))


# -- the reachable set -------------------------------------------------------------
@pytest.mark.parametrize("lengths", [[1.0], [1.0, 0.5], [0.6, 1.1], [1.0, 1.0, 0.8],
                                     [3.0, 1.0, 0.5], [1.0, 0.8, 0.6, 0.4],
                                     [0.5, 4.0, 1.0, 0.7], [1.0, 1.0, 1.0, 1.0, 3.5]])
def test_radii_are_the_extremes_of_the_tip_distance(lengths):
    """r_min and r_max against scipy minimising / maximising |p(q)| over the joint torus."""
    arm = PlanarArm(lengths, np.ones(len(lengths)))
    rng = np.random.default_rng(1)

    def d2(q):
        return float(np.sum(planarm.fk(arm, q)[:2] ** 2))

    starts = rng.uniform(-np.pi, np.pi, (40, arm.n))
    lo = min(minimize(d2, q0, method="BFGS", options={"gtol": 1e-12}).fun for q0 in starts)
    hi = max(-minimize(lambda q: -d2(q), q0, method="BFGS").fun for q0 in starts)
    ann = annulus(arm)
    assert ann.centre == (0.0, 0.0)
    assert ann.r_inner == pytest.approx(math.sqrt(max(lo, 0.0)), abs=1e-6)
    assert ann.r_outer == pytest.approx(math.sqrt(hi), rel=1e-9)
    assert inner_radius(lengths) == ann.r_inner


def test_inner_radius_is_not_the_two_link_formula():
    # |a1 - a2| would give 2.0 for (3, 1, 0.5); folding links 2 and 3 back gives 1.5
    assert inner_radius([3.0, 1.0, 0.5]) == pytest.approx(1.5)
    assert np.hypot(*planarm.fk(PlanarArm([3.0, 1.0, 0.5], [1, 1, 1]), [0.2, np.pi, 0.0])[:2]) \
        == pytest.approx(1.5)
    assert inner_radius([1.0, 0.8, 0.6, 0.4]) == 0.0
    assert inner_radius([2.0, 1.0, 1.0]) == 0.0


@pytest.mark.parametrize("arm", [ARM2, ARM2B, SEED, ARM4L])
def test_reachable_area_is_the_annulus_area(arm):
    a = arm.lengths
    r_out = a.sum()
    r_in = max(0.0, 2 * a.max() - a.sum())
    exact = np.pi * (r_out**2 - r_in**2)
    errs = []
    for res in (101, 401):
        ws = reachable(arm, resolution=res)
        assert ws.area == pytest.approx(exact, rel=1e-12)
        h = ws.x[0, 1] - ws.x[0, 0]
        err = abs(ws.grid_area - exact)
        # cells cut by the two circles: at most perimeter x cell diagonal
        assert err <= 2 * np.pi * (r_out + r_in) * h * np.sqrt(2)
        errs.append(err)
    assert errs[1] < errs[0]


@pytest.mark.parametrize("arm, phi", [(SEED, 0.0), (SEED, 2.3), (ARM3, -0.7), (ARM3, 1.9)])
def test_three_link_fixed_phi_is_the_shifted_wrist_annulus(arm, phi):
    """The mask equals the set where planarm.ik succeeds; its annulus is the wrist-centre
    annulus [|a1 - a2|, a1 + a2] shifted by a3 along phi."""
    a1, a2, a3 = arm.lengths
    ws = reachable(arm, phi, resolution=61, extent=(-3, 3, -3, 3))
    assert ws.annulus.centre == pytest.approx((a3 * np.cos(phi), a3 * np.sin(phi)))
    assert ws.annulus.r_inner == pytest.approx(abs(a1 - a2))
    assert ws.annulus.r_outer == pytest.approx(a1 + a2)
    assert ws.area == pytest.approx(4 * np.pi * a1 * a2)
    checked = 0
    for x, y, inside in zip(ws.x.ravel(), ws.y.ravel(), ws.mask.ravel()):
        rw = np.hypot(x - a3 * np.cos(phi), y - a3 * np.sin(phi))
        if min(abs(rw - (a1 + a2)), abs(rw - abs(a1 - a2))) < 1e-7:
            continue  # on a boundary circle, within rounding
        try:
            q = planarm.ik(arm, x, y, phi)
            ok = True
            assert np.allclose(planarm.fk(arm, q)[:2], [x, y], atol=1e-9)
        except UnreachableError:
            ok = False
        assert inside == ok, (x, y)
        checked += 1
    assert checked > 3000 and 0 < ws.mask.sum() < ws.mask.size


@pytest.mark.parametrize("phi", [0.4, -2.5])
def test_four_link_fixed_phi_annulus_by_sampling(phi):
    """n = 4: joint-space samples stay inside the shifted annulus of links 1-3 and fill it."""
    arm = ARM4L
    ann = annulus(arm, phi)
    rng = np.random.default_rng(2)
    Q = rng.uniform(-np.pi, np.pi, (20000, 4))
    Q[:, 3] = phi - Q[:, :3].sum(axis=1)
    P = planarm.fk(arm, Q)
    assert np.allclose(planarm.wrap_angle(P[:, 2] - phi), 0.0, atol=1e-12)
    assert is_reachable(arm, P[:, 0], P[:, 1], phi).all()
    d = np.hypot(P[:, 0] - ann.centre[0], P[:, 1] - ann.centre[1])
    assert d.min() == pytest.approx(ann.r_inner, abs=0.05)      # 3 - 1 - 0.5 = 1.5
    assert d.max() == pytest.approx(ann.r_outer, abs=0.05)      # 4.5
    assert ann.r_inner == pytest.approx(1.5) and ann.r_outer == pytest.approx(4.5)
    # and points of the annulus, near both circles, are reached by the numerical IK
    for rho in (1.5 + 1e-3, 2.7, 4.5 - 1e-3):
        for t in (0.3, 2.0, 4.0):
            x, y = ann.centre[0] + rho * np.cos(t), ann.centre[1] + rho * np.sin(t)
            q = planarm.ik_numeric(arm, x, y, phi)
            assert np.allclose(planarm.fk(arm, q)[:2], [x, y], atol=1e-9)
    # just outside both circles is not reachable
    for rho in (1.5 - 1e-3, 4.5 + 1e-3):
        assert not is_reachable(arm, ann.centre[0] + rho, ann.centre[1], phi)


def test_is_reachable_scalars_arrays_and_boundary():
    assert is_reachable(ARM2, 1.5, 0.0) is True           # outer circle included
    assert is_reachable(ARM2, 0.0, -0.5) is True          # inner circle included
    assert is_reachable(ARM2, 1.5 + 1e-6, 0.0) is False
    assert is_reachable(ARM2, 0.5 - 1e-6, 0.0) is False
    out = is_reachable(ARM2, np.array([0.0, 1.0, 2.0]), 0.0)
    assert out.dtype == bool and out.tolist() == [False, True, False]
    # one link at a fixed phi: the single point a1 (cos phi, sin phi)
    one = PlanarArm([0.7], [1.0])
    assert is_reachable(one, 0.7 * np.cos(1.0), 0.7 * np.sin(1.0), 1.0)
    assert not is_reachable(one, 0.7, 0.0, 1.0)
    assert annulus(one, 1.0).area == 0.0


# -- maps ----------------------------------------------------------------------------
@pytest.mark.parametrize("arm", [ARM2, ARM2B])
@pytest.mark.parametrize("elbow", ["down", "up"])
def test_two_link_manipulability_is_a1_a2_abs_sin_q2(arm, elbow):
    a1, a2 = arm.lengths
    m = manipulability_map(arm, resolution=81, elbow=elbow)
    ref = _w_two_link(a1, a2, m.x, m.y)
    r = np.hypot(m.x, m.y)
    outside = (r < abs(a1 - a2) - 1e-9) | (r > a1 + a2 + 1e-9)
    assert np.all(np.isnan(m.values[outside]))
    assert np.all(np.isfinite(m.values[~outside]))
    # the closed form loses half its digits at the circles (sqrt(1 - c2^2), c2 -> +-1)
    assert np.allclose(m.values[~outside], ref[~outside], rtol=0, atol=1e-7)
    inner = ~outside & (ref > 1e-3)
    assert inner.sum() > 0.9 * (~outside).sum()
    assert np.allclose(m.values[inner], ref[inner], rtol=1e-10, atol=0)
    # the configurations reach the grid points
    ok = ~outside
    assert np.allclose(planarm.fk(arm, m.q[ok])[:, :2], np.column_stack([m.x[ok], m.y[ok]]),
                       atol=1e-12)
    assert m.extremes()["max"]["value"] == pytest.approx(a1 * a2, rel=1e-3)


def test_zero_manipulability_on_the_boundary():
    a1, a2 = ARM2.lengths
    t = np.linspace(0, 2 * np.pi, 37)
    for rho in (a1 + a2, a1 - a2):
        x, y = rho * np.cos(t), rho * np.sin(t)
        q = configurations(ARM2, x, y)
        assert np.allclose(planarm.fk(ARM2, q)[:, :2], np.column_stack([x, y]), atol=1e-12)
        assert np.all(planarm.manipulability(ARM2, q, "position") < 1e-12)
        assert np.all(_w_two_link(a1, a2, x, y) < 1e-6)       # the closed form agrees
    # and it tends to zero continuously from inside
    x = (a1 + a2) * (1 - np.logspace(-2, -8, 7))
    w = planarm.manipulability(ARM2, configurations(ARM2, x, 0.0 * x), "position")
    assert np.all(np.diff(w) < 0) and w[-1] < 1e-3
    assert np.allclose(w, _w_two_link(a1, a2, x, 0 * x), atol=1e-12)
    # a grid whose corner points lie on the outer circle (extent chosen for it)
    s = (a1 + a2) / np.sqrt(2)
    m = manipulability_map(ARM2, resolution=11, extent=(-s, s, -s, s))
    assert np.all(m.values[[0, 0, -1, -1], [0, -1, 0, -1]] < 1e-12)
    # three links stretched: all columns of J_v parallel
    R = SEED.reach
    q = configurations(SEED, R * np.cos(t), R * np.sin(t))
    assert np.all(planarm.manipulability(SEED, q, "position") < 1e-12)


@pytest.mark.parametrize("arm", [SEED, ARM3])
@pytest.mark.parametrize("phi", [0.5, -2.0])
@pytest.mark.parametrize("elbow", ["down", "up"])
@pytest.mark.parametrize("task", ["position", "pose"])
def test_fixed_phi_maps_against_ik_and_numpy_cond(arm, phi, elbow, task):
    w = manipulability_map(arm, phi=phi, task=task, elbow=elbow, resolution=31)
    k = condition_map(arm, phi=phi, task=task, elbow=elbow, resolution=31)
    assert np.array_equal(np.isnan(w.values), np.isnan(k.values))
    assert np.array_equal(np.isnan(w.values), ~is_reachable(arm, w.x, w.y, phi))
    rows = slice(0, 2) if task == "position" else slice(0, 3)
    idx = np.argwhere(np.isfinite(w.values))
    assert len(idx) > 300
    for i, j in idx:
        q = planarm.ik(arm, w.x[i, j], w.y[i, j], phi, elbow=elbow)
        J = planarm.jacobian(arm, q)[rows]
        ref_w = np.sqrt(max(np.linalg.det(J @ J.T), 0.0))
        # planarm.ik's arccos loses half the digits on the boundary circles
        assert w.values[i, j] == pytest.approx(ref_w, rel=1e-9, abs=1e-7)
        if np.linalg.matrix_rank(J) < J.shape[0]:
            assert k.values[i, j] == np.inf
            continue
        ref = np.linalg.cond(J)
        if ref < 1e6:
            assert k.values[i, j] == pytest.approx(ref, rel=1e-6)
        else:
            assert k.values[i, j] > 1e5


def test_condition_number_function_against_numpy():
    rng = np.random.default_rng(3)
    Q = rng.uniform(-np.pi, np.pi, (50, 3))
    for task, rows in (("position", slice(0, 2)), ("pose", slice(0, 3))):
        ref = np.array([np.linalg.cond(planarm.jacobian(SEED, q)[rows]) for q in Q])
        assert np.allclose(condition_number(SEED, Q, task), ref, rtol=1e-10)
    # numerically rank deficient (numpy.linalg.matrix_rank) -> inf
    for arm, q, rows in ((ARM2, [0.3, 0.0], 2), (ARM2, [-1.0, np.pi], 2),
                         (SEED, [0.7, 0.0, 0.0], 2), (SEED, [0.2, 0.0, 1.0], 3)):
        J = planarm.jacobian(arm, q)[:rows]
        assert np.linalg.matrix_rank(J) < rows
        task = "position" if rows == 2 else "pose"
        assert condition_number(arm, q, task) == np.inf
    assert condition_number(ARM2, [0.3, 0.4], "pose") == np.inf  # 2 joints, 3 rows


@pytest.mark.parametrize("arm", [ARM2, ARM2B])
def test_two_link_condition_map_against_numpy_cond(arm):
    k = condition_map(arm, resolution=41)
    idx = np.argwhere(np.isfinite(k.values))
    for i, j in idx:
        x, y = k.x[i, j], k.y[i, j]
        a1, a2 = arm.lengths
        c2 = np.clip((x * x + y * y - a1**2 - a2**2) / (2 * a1 * a2), -1, 1)
        q2 = np.arccos(c2)
        q1 = np.arctan2(y, x) - np.arctan2(a2 * np.sin(q2), a1 + a2 * np.cos(q2))
        ref = np.linalg.cond(planarm.jacobian(arm, [q1, q2])[:2])
        if ref < 1e6:
            assert k.values[i, j] == pytest.approx(ref, rel=1e-6)
    assert np.nanmin(k.values) >= 1.0


def _dense_best(arm, x, y, task):
    """Reference for phi=None: maximise w over phi with planarm.ik on both branches,
    a dense scan then a bounded scalar refinement."""
    rows = slice(0, 2) if task == "position" else slice(0, 3)

    def w(phi, elbow):
        try:
            q = planarm.ik(arm, x, y, phi, elbow=elbow)
        except UnreachableError:
            return -1.0
        J = planarm.jacobian(arm, q)[rows]
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))

    phis = np.linspace(-np.pi, np.pi, 2001)
    best = -1.0
    for elbow in ("down", "up"):
        vals = np.array([w(p, elbow) for p in phis])
        k = int(np.argmax(vals))
        best = max(best, vals[k])
        if vals[k] > 0:
            lo, hi = phis[max(k - 1, 0)], phis[min(k + 1, len(phis) - 1)]
            r = minimize_scalar(lambda p: -w(p, elbow), bounds=(lo, hi), method="bounded",
                                options={"xatol": 1e-12})
            best = max(best, -r.fun)
    return best


@pytest.mark.parametrize("arm", [SEED, ARM3])
def test_three_link_free_phi_is_the_best_orientation(arm):
    m = manipulability_map(arm, resolution=25)
    idx = np.argwhere(np.isfinite(m.values))
    rng = np.random.default_rng(4)
    for i, j in idx[rng.choice(len(idx), 12, replace=False)]:
        x, y = m.x[i, j], m.y[i, j]
        ref = _dense_best(arm, x, y, "position")
        assert m.values[i, j] == pytest.approx(ref, rel=1e-7, abs=1e-9)
        q = m.q[i, j]
        assert np.allclose(planarm.fk(arm, q)[:2], [x, y], atol=1e-12)
        assert planarm.manipulability(arm, q, "position") == pytest.approx(m.values[i, j])
    # the condition map is evaluated at the same (maximum-manipulability) configurations
    k = condition_map(arm, resolution=25)
    assert np.allclose(k.q, m.q, equal_nan=True)
    ok = np.isfinite(k.values)
    ref = [np.linalg.cond(planarm.jacobian(arm, q)[:2]) for q in m.q[ok]]
    assert np.allclose(k.values[ok], ref, rtol=1e-8)


def test_three_link_free_phi_pose_task_closed_form():
    """Pose task: w = a1 a2 |sin q2|, best = a1 a2 wherever the wrist can sit at
    sqrt(a1^2 + a2^2) from the base, i.e. |p| within a3 of that distance."""
    a1, a2, a3 = SEED.lengths
    m = manipulability_map(SEED, task="pose", resolution=41)
    r = np.hypot(m.x, m.y)
    rw = np.hypot(a1, a2)
    full = (np.abs(r - rw) <= a3 - 1e-6) & np.isfinite(m.values)
    assert full.sum() > 500
    assert np.allclose(m.values[full], a1 * a2, rtol=1e-9)
    # outside that ring the wrist is closest to rw at distance |r - rw| - a3 away
    far = (np.abs(r - rw) > a3 + 1e-6) & np.isfinite(m.values)
    assert far.sum() > 50
    wr = np.where(r > rw, r - a3, r + a3)
    assert np.allclose(m.values[far], _w_two_link(a1, a2, wr[far], 0 * wr[far]), atol=1e-7)


@pytest.mark.parametrize("arm", [ARM4, ARM4L])
@pytest.mark.parametrize("phi", [None, 0.5])
def test_redundant_arms_solve_every_reachable_point(arm, phi):
    m = manipulability_map(arm, phi=phi, resolution=41)
    inside = is_reachable(arm, m.x, m.y, phi)
    assert m.settings["unsolved"] == 0
    assert np.array_equal(np.isfinite(m.values), inside)
    P = planarm.fk(arm, m.q[inside])
    assert np.allclose(P[:, :2], np.column_stack([m.x[inside], m.y[inside]]), atol=1e-9)
    if phi is not None:
        assert np.allclose(planarm.wrap_angle(P[:, 2] - phi), 0.0, atol=1e-9)
    assert np.allclose(m.values[inside], planarm.manipulability(arm, m.q[inside], "position"))


def test_extremes_and_to_dict():
    m = condition_map(ARM2, resolution=21)
    e = m.extremes()
    i, j = np.unravel_index(np.nanargmin(m.values), m.values.shape)
    assert e["min"]["value"] == m.values[i, j] and e["min"]["x"] == m.x[i, j]
    finite = m.values[np.isfinite(m.values)]
    assert e["max"]["value"] == finite.max()
    assert e["singular"] == int(np.isposinf(m.values).sum()) > 0   # boundary grid points
    d = json.loads(json.dumps(m.to_dict(), allow_nan=False))
    assert d["measure"] == "condition" and d["unit"] == "1"
    assert len(d["values"]) == 21 and len(d["values"][0]) == 21
    assert d["x"] == pytest.approx(m.x[0].tolist()) and d["y"] == pytest.approx(m.y[:, 0])
    assert d["values"][0][0] is None                                 # a corner: outside
    assert d["annulus"]["r_inner"] == 0.5 and d["arm"]["links"][1]["length"] == 0.5
    r = json.loads(json.dumps(reachable(SEED, 0.3, resolution=9).to_dict(), allow_nan=False))
    assert np.array(r["mask"]).shape == (9, 9) and r["phi"] == 0.3


def test_plots_are_figures_with_colour_bar_and_boundary():
    for m in (manipulability_map(SEED, resolution=21),
              condition_map(SEED, phi=0.4, resolution=21),
              condition_map(ARM2, resolution=21)):
        fig = m.plot()
        assert isinstance(fig, Figure)
        assert len(fig.axes) == 2                      # the map and its colour bar
        ax, cbar = fig.axes
        assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
        unit = "[m$^2$]" if m.measure == "manipulability" else "[-]"
        assert unit in cbar.get_ylabel()
        assert any(line.get_label() == "workspace boundary" for line in ax.get_lines())
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
    assert isinstance(reachable(ARM2, resolution=11).plot(), Figure)


@pytest.mark.parametrize("call, message", [
    (lambda: manipulability_map(SEED, resolution=1), "resolution: expected an integer >= 2"),
    (lambda: manipulability_map(SEED, resolution=10.0), "resolution: expected an integer"),
    (lambda: reachable(SEED, resolution=True), "resolution: expected an integer"),
    (lambda: condition_map(SEED, task="orientation"), "task: expected one of"),
    (lambda: manipulability_map(SEED, phi=0.1, elbow="left"), "elbow: expected one of"),
    (lambda: manipulability_map(SEED, phi=float("nan")), "phi: expected a finite number"),
    (lambda: manipulability_map(ARM2, phi=0.3), "2-link arm at a fixed orientation"),
    (lambda: manipulability_map(ARM2, task="pose"), "'pose' needs at least 3 joints"),
    (lambda: condition_map(PlanarArm([1.0], [1.0])), "1-link arm"),
    (lambda: manipulability_map(SEED, phi_samples=4), "phi_samples: expected an integer >= 8"),
    (lambda: manipulability_map(SEED, extent=(1, 0, 0, 1)), "extent: expected finite"),
    (lambda: reachable("arm"), "arm: expected a planarm.PlanarArm, got str"),
    (lambda: configurations(SEED, [0.0, np.inf], 0.0), "x, y: expected finite"),
])
def test_errors(call, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call()


# -- the command line ----------------------------------------------------------------
_SCRIPT = Path(sys.executable).with_name("planarm")
BASE = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "planarm.cli"]

# run as the real executable, concurrently (each start-up costs a second or two) ...
COMMANDS = {
    "plain": ["workspace"],
    "json": ["workspace", "--json", "--resolution", "41"],
    "phi_out": ["workspace", "--phi", "30", "--deg", "--measure", "condition",
                "--resolution", "31", "--out", "{dir}/ws.png", "--json"],
    "err_resolution": ["workspace", "--resolution", "1"],
    "err_measure": ["workspace", "--measure", "speed"],
    "err_arm2_phi": ["workspace", "--arm", "{arm2}", "--phi", "0.3"],
}
# ... and more cases through planarm.cli.main in this process (same code after start-up)
IN_PROCESS = {
    "phi_out_text": ["workspace", "--phi", "0.5", "--resolution", "21",
                     "--out", "{dir}/ws_text.png"],
    "arm2_json": ["workspace", "--arm", "{arm2}", "--json", "--resolution", "21"],
    "err_out_suffix": ["workspace", "--out", "{dir}/map.jpg"],
    "err_out_dir": ["workspace", "--resolution", "5", "--out", "{dir}/missing/ws.png"],
    "err_resolution_float": ["workspace", "--resolution", "2.5"],
    "err_task": ["workspace", "--task", "orientation"],
}


@dataclass
class _Run:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("workspace_cli")
    save_arm(ARM2, d / "arm2.toml")
    fmt = {"dir": str(d), "arm2": str(d / "arm2.toml")}
    env = dict(os.environ, PYTHONWARNINGS="ignore", MPLBACKEND="Agg")

    def run(argv):
        return subprocess.run(BASE + [a.format(**fmt) for a in argv], capture_output=True,
                              text=True, timeout=300, env=env)

    with ThreadPoolExecutor(max_workers=len(COMMANDS)) as ex:
        out = dict(zip(COMMANDS, ex.map(run, COMMANDS.values())))
    for name, argv in IN_PROCESS.items():
        o, e = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(o), contextlib.redirect_stderr(e):
            rc = cli.main([a.format(**fmt) for a in argv])
        out[name] = _Run(rc, o.getvalue(), e.getvalue())
    return out, d


def _ok(res):
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    return res.stdout


def test_cli_plain(cli_runs):
    out = _ok(cli_runs[0]["plain"])
    assert "reach 2.8 m" in out
    assert "inner radius 0 m, outer radius 2.8 m" in out
    assert f"area {np.pi * 2.8**2:.6g} m^2" in out
    m = manipulability_map(SEED, resolution=101)                 # the CLI's default grid
    e = m.extremes()
    assert "101 x 101 grid" in out and f"{int(np.isfinite(m.values).sum())} reachable" in out
    assert f"max {e['max']['value']:.6g} at (x, y) = ({e['max']['x']:.4g}, " in out
    assert f"min {e['min']['value']:.6g} at" in out


def test_cli_json_matches_the_library(cli_runs):
    d = json.loads(_ok(cli_runs[0]["json"]))
    m = manipulability_map(SEED, resolution=41)
    e = m.extremes()
    assert d["reach"] == 2.8 and d["inner_radius"] == 0.0 and d["phi"] is None
    assert d["area"] == pytest.approx(np.pi * 2.8**2)
    assert d["points"] == int(np.isfinite(m.values).sum())
    for key in ("max", "min"):
        assert d[key]["value"] == pytest.approx(e[key]["value"], rel=1e-12, abs=1e-15)
        assert (d[key]["x"], d[key]["y"]) == pytest.approx((e[key]["x"], e[key]["y"]))
    assert d["measure"] == "manipulability" and d["measure_unit"] == "m^2"


def test_cli_fixed_phi_condition_with_png(cli_runs):
    runs, folder = cli_runs
    d = json.loads(_ok(runs["phi_out"]))
    phi = np.deg2rad(30.0)
    a1, a2, a3 = SEED.lengths
    assert d["phi"] == 30.0 and d["unit"] == "deg"
    assert d["centre"] == pytest.approx([a3 * np.cos(phi), a3 * np.sin(phi)])
    assert d["inner_radius"] == 0.0 and d["outer_radius"] == 2.0
    assert d["area"] == pytest.approx(4 * np.pi * a1 * a2)
    m = condition_map(SEED, phi=phi, resolution=31)
    assert d["min"]["value"] == pytest.approx(m.extremes()["min"]["value"], rel=1e-12)
    assert d["max"]["value"] == pytest.approx(m.extremes()["max"]["value"], rel=1e-12)
    png = folder / "ws.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert d["out"] == str(png)
    text = _ok(runs["phi_out_text"])
    assert f"wrote {folder / 'ws_text.png'}" in text and (folder / "ws_text.png").exists()
    assert "shifted by a3 = 0.8 m along phi" in text
    # atomic write: nothing but the two PNGs and the arm file is left in the folder
    assert sorted(p.name for p in folder.iterdir()) == ["arm2.toml", "ws.png", "ws_text.png"]


def test_cli_two_link_arm(cli_runs):
    d = json.loads(_ok(cli_runs[0]["arm2_json"]))
    assert d["n"] == 2 and d["inner_radius"] == 0.5 and d["outer_radius"] == 1.5
    assert d["area"] == pytest.approx(np.pi * (1.5**2 - 0.5**2))
    assert d["max"]["value"] == pytest.approx(0.5, rel=1e-2)       # a1 a2 |sin q2| <= 0.5


@pytest.mark.parametrize("name, message", [
    ("err_resolution", "resolution: expected an integer >= 2"),
    ("err_measure", "--measure: expected one of 'manipulability', 'condition', got 'speed'"),
    ("err_out_suffix", "--out: expected a file name ending in .png"),
    ("err_out_dir", "no such directory"),
    ("err_arm2_phi", "2-link arm at a fixed orientation"),
    ("err_resolution_float", "invalid int value: '2.5'"),
    ("err_task", "--task: expected one of 'position', 'pose', got 'orientation'"),
])
def test_cli_bad_input_exits_2_with_one_line(cli_runs, name, message):
    res = cli_runs[0][name]
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planarm") and message in lines[0]


def test_workspace_grids_that_cannot_fit_in_memory_are_refused():
    # raw MemoryErrors from numpy
    import planarm.workspace as W

    arm = planarm.PlanarArm.seed()
    with pytest.raises(ConfigError, match="^resolution: expected a request that fits"):
        W.reachable(arm, resolution=2**40)
    with pytest.raises(ConfigError, match="^phi_samples: expected a request that fits"):
        W.configurations(arm, 1.0, 0.0, phi_samples=10**12)


def test_arms_with_position_limits_are_refused_and_other_limits_are_not(tmp_path):
    # the reachable set and the maps are those of free joints: an arm with position
    # limits was analysed as if it had none (is_reachable True beyond the limits)
    limited = SEED.replace(q_min=[-0.5, -np.inf, -0.7], q_max=[0.5, np.inf, 0.7])
    calls = [lambda a: annulus(a), lambda a: annulus(a, 0.0), lambda a: reachable(a),
             lambda a: is_reachable(a, 1.0, 0.0), lambda a: configurations(a, 1.0, 0.5),
             lambda a: manipulability_map(a, resolution=5),
             lambda a: condition_map(a, phi=0.0, resolution=5)]
    for call in calls:
        with pytest.raises(ConfigError, match=r"^workspace: expected an arm with free joints "
                                              r".* whole turn on joints 1, 3; .*without_limits"):
            call(limited)
        call(limited.without_limits())   # the free joints' workspace
    # limits that span a whole turn leave a joint free (a URDF's +-pi survives its round
    # trip); narrower ones on any joint are refused
    for lo, hi in ((-np.pi, np.pi), (-2 * np.pi, 2 * np.pi), (-10.0, 10.0)):
        whole = SEED.replace(q_min=[lo] * 3, q_max=[hi] * 3)
        assert annulus(whole) == annulus(SEED)
        assert bool(is_reachable(planarm.io.from_urdf(planarm.io.to_urdf(whole)), 2.8, 0.0))
    with pytest.raises(ConfigError, match=r"narrower than a whole turn on joint 2; "):
        annulus(SEED.replace(q_min=[-np.pi, -3.0, -np.pi], q_max=[np.pi, 3.0, np.pi]))
    # velocity and torque limits leave the kinematic workspace as it is
    rate = SEED.replace(qd_max=[2.0, 2.0, 2.0], tau_max=[50.0, 50.0, 50.0])
    assert annulus(rate) == annulus(SEED)
    assert bool(is_reachable(rate, 2.8, 0.0)) and condition_number(rate, [0.1, 0.2, 0.3]) > 0
    # the command line: one line, exit status 2
    save_arm(SEED.replace(q_min=[-1.0, -1.0, -1.0], q_max=[1.0, 1.0, 1.0]),
             tmp_path / "limited.toml")
    res = subprocess.run(BASE + ["workspace", "--arm", str(tmp_path / "limited.toml")],
                         capture_output=True, text=True)
    assert res.returncode == 2 and res.stdout == "", res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planarm: error: workspace: expected an "
                                                   "arm with free joints"), lines


# -- bad input that used to pass unchecked (a numpy error, a MemoryError, or a result) ---
@pytest.mark.parametrize("num, got", [(-1, "-1"), (0, "0"), (1, "1"), (1.0, "1.0"),
                                      (2.5, "2.5"), (True, "True"), ("10", "'10'"),
                                      (None, "None")])
def test_boundary_num_must_be_an_integer_of_at_least_two(num, got):
    # num=-1 was numpy's "Number of samples, -1, must be non-negative", 0 and 1 gave
    # empty or one-point "circles", floats and strings were truncated by int()
    message = f"^num: expected an integer >= 2 (points per circle), got {got}$"
    for ws in (annulus(SEED), reachable(SEED, resolution=5), annulus(ARM4L)):
        with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
            ws.boundary(num=num)


def test_boundary_num_that_cannot_fit_in_memory_is_refused():
    # was numpy's MemoryError (7.28 TiB for 10**12 points)
    with pytest.raises(ConfigError, match=r"^num: expected a request that fits in this "
                                          r"machine's .* GiB of memory, got num = "
                                          r"1,000,000,000,000, whose circles of "
                                          r"1,000,000,000,000 points would need"):
        annulus(SEED).boundary(num=10**12)


def test_boundary_with_a_valid_num_is_unchanged():
    ann = annulus(ARM4L)                                     # r_inner = 1.1 > 0
    for num in (2, 7, 361, np.int64(50), 100.0, np.float64(50)):   # whole floats too
        circles = ann.boundary(num=num)
        assert len(circles) == 2 and all(c.shape == (int(num), 2) for c in circles)
        t = np.linspace(0.0, 2 * np.pi, int(num))
        np.testing.assert_array_equal(circles[0], ann.r_outer * np.column_stack(
            [np.cos(t), np.sin(t)]))
        np.testing.assert_allclose(np.hypot(*circles[1].T), ann.r_inner, rtol=1e-15)
    assert [c.shape for c in reachable(SEED, resolution=5).boundary()] == [(361, 2)]


_FIGSIZE = (r"^figsize: expected \(width, height\): two finite numbers > 0 \[inches\], or "
            r"\(width, height, unit\), got ")


@pytest.mark.parametrize("figsize, got", [
    ((0, -1), r"\(0, -1\), whose width is 0.0$"),
    ((4.0, -1.0), r"\(4.0, -1.0\), whose height is -1.0$"),
    ((4.0, float("inf")), r"\(4.0, inf\), whose height is inf$"),
    ((float("nan"), 3.0), r"\(nan, 3.0\), whose width is nan$"),
    ((4.0,), r"\(4.0,\)$"),
    ((4.0, 3.0, 2.0), r"\(4.0, 3.0, 2.0\)$"),
    ("ab", r"'ab'$"),
    (None, r"None$"),
    ((True, 3.0), r"True \(a bool\) at index \[0\]$"),
    ((4.0, "3"), r"'3' at index \[1\]$"),
])
def test_plot_figsize_must_be_two_finite_positive_inches(figsize, got):
    # was matplotlib's ValueError or TypeError (or, for a bool, a figure 1 inch wide)
    m = manipulability_map(ARM2, resolution=5)
    for plot in (m.plot, reachable(ARM2, resolution=5).plot):
        with pytest.raises(ConfigError, match=_FIGSIZE + got):
            plot(figsize=figsize)


def test_plot_with_a_valid_figsize_is_unchanged():
    m = condition_map(ARM2, resolution=5)
    r = reachable(ARM2, resolution=5)
    for figsize in ((3, 2), (3.5, 2.25), np.array([4.0, 3.0]), [2, 2]):
        for fig in (m.plot(figsize=figsize), r.plot(figsize=figsize)):
            assert tuple(fig.get_size_inches()) == tuple(float(x) for x in figsize)
    assert tuple(m.plot().get_size_inches()) == (6.4, 5.2)
    assert tuple(r.plot().get_size_inches()) == (5.6, 5.0)
    import matplotlib

    if tuple(int(x) for x in matplotlib.__version__.split(".")[:2]) >= (3, 11):
        # matplotlib's own (width, height, unit) passes through
        fig = m.plot(figsize=(10, 8, "cm"))
        np.testing.assert_allclose(fig.get_size_inches(), (10 / 2.54, 8 / 2.54))


@pytest.mark.parametrize("kappa_max, got", [(1.0, "1.0"), (-5, "-5"), (float("nan"), "nan"),
                                            ("100", "'100'"), (None, "None")])
def test_plot_kappa_max_must_be_a_number_above_one(kappa_max, got):
    m = condition_map(ARM2, resolution=5)
    with pytest.raises(ConfigError, match="^" + re.escape(
            f"kappa_max: expected a number > 1 (kappa >= 1), got {got}") + "$"):
        m.plot(kappa_max=kappa_max)
    assert isinstance(m.plot(kappa_max=10), Figure)
    assert isinstance(m.plot(kappa_max=float("inf")), Figure)   # as before
    # the manipulability map does not use it: not checked there, as before
    assert isinstance(manipulability_map(ARM2, resolution=5).plot(kappa_max=1), Figure)


@pytest.mark.parametrize("lengths, message", [
    ([1, -3], "lengths: expected link lengths > 0 [m], got -3.0 at index [1]"),
    ([0.0, 1.0], "lengths: expected link lengths > 0 [m], got 0.0 at index [0]"),
    ([1.0, np.inf], "lengths: expected finite numbers [m], got inf at index [1]"),
    ([np.nan], "lengths: expected finite numbers [m], got nan at index [0]"),
    (None, "lengths: expected finite numbers [m], got None"),
    (["1.0", 2.0], "lengths: expected finite numbers [m], got '1.0' at index [0]"),
    ([1.0, True], "lengths: expected finite numbers [m], got True (a bool) at index [1]"),
])
def test_inner_radius_refuses_what_are_not_link_lengths(lengths, message):
    # [1, -3] gave 0.0, None gave "got nan"
    with pytest.raises(ConfigError, match="^" + re.escape(message) + "$"):
        inner_radius(lengths)


def test_inner_radius_of_valid_lengths_is_unchanged():
    assert inner_radius([3.0, 1.0, 0.5]) == 1.5 and inner_radius((1, 0.8, 0.6, 0.4)) == 0.0
    assert inner_radius(np.array([0.5, 4.0, 1.0, 0.7])) == pytest.approx(1.8)
    assert inner_radius([2.5]) == 2.5
    # as before: none is 0.0 (a one-link arm's sub-chain), a scalar one length, and
    # nested lengths are flattened
    assert inner_radius([]) == 0.0 and inner_radius(np.empty(0)) == 0.0
    assert inner_radius(0.5) == 0.5 and inner_radius([[3, 1]]) == 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")                      # no overflow warning either
        assert inner_radius([1e308, 1e308, 1e308]) == 0.0   # the others' sum is inf
    # annulus() still takes a one-link arm's empty sub-chain at a fixed phi (radius 0)
    ann = annulus(PlanarArm([1.0], [1.0]), phi=0.0)
    assert ann.r_inner == 0.0 and ann.r_outer == 0.0 and ann.centre == (1.0, 0.0)


@pytest.mark.parametrize("extent, side", [
    ((-1e308, 1e308, -1.0, 1.0), "width xmax - xmin"),
    ((-1.0, 1.0, -1e308, 1e308), "height ymax - ymin"),
    (np.array([-1.0, 1.0, -1.5e308, 1e308]), "height ymax - ymin"),
])
def test_an_extent_too_wide_for_float64_is_blamed_on_extent(extent, side):
    # was "x, y: expected finite positions" (the grid's NaN from an inf spacing)
    shown = repr(extent.tolist() if isinstance(extent, np.ndarray) else extent)
    message = (f"extent: expected a box whose {side} fits in float64, got {shown} "
               f"({side} = inf)")
    for call in (lambda: manipulability_map(SEED, resolution=5, extent=extent),
                 lambda: condition_map(ARM2, resolution=5, extent=extent),
                 lambda: reachable(SEED, resolution=5, extent=extent)):
        with pytest.raises(ConfigError, match="^" + re.escape(message) + "$"):
            call()


@pytest.mark.parametrize("extent, got", [
    (("0", "1", "0", "1"), "(xmin, xmax, ymin, ymax) in m, got ('0', '1', '0', '1')"),
    ((0, 1, True, 2), "(xmin, xmax, ymin, ymax) in m, got (0, 1, True, 2)"),
    (5.0, "(xmin, xmax, ymin, ymax) in m, got 5.0"),
    ((0.0, 1.0, 0.0), "finite (xmin, xmax, ymin, ymax) with xmin < xmax and ymin < ymax, got "
                      "(0.0, 1.0, 0.0)"),
    ((0.0, 1.0, 0.0, np.nan), "finite (xmin, xmax, ymin, ymax) with xmin < xmax and "
                              "ymin < ymax, got (0.0, 1.0, 0.0, nan)"),
])
def test_extent_other_bad_values(extent, got):
    with pytest.raises(ConfigError, match="^" + re.escape(f"extent: expected {got}") + "$"):
        reachable(SEED, resolution=5, extent=extent)


def test_a_wide_but_finite_extent_is_unchanged():
    big = (-8e307, 8e307, -1.0, 1.0)                        # width 1.6e308: finite
    ws = reachable(SEED, resolution=5, extent=big)
    assert np.all(np.isfinite(ws.x)) and ws.x[0, 0] == -8e307 and ws.x[0, -1] == 8e307
    assert ws.mask[:, 2].all() and int(ws.mask.sum()) == 5   # only x = 0 is reachable
    from fractions import Fraction

    for extent in ([-3, 3, -3, 3], np.array([-3.0, 3.0, -3.0, 3.0]),
                   (x for x in (-3, 3, -3, 3)), [Fraction(-3), 3, -3, Fraction(3)]):
        m = manipulability_map(SEED, resolution=7, extent=extent)
        assert m.settings["extent"] == [-3.0, 3.0, -3.0, 3.0]
