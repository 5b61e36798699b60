"""Tests of :mod:`planarm.report.linear`, the report's linear-control study: its
tables against independent runs of the same laws, its region of attraction
against single simulations of the sweep's starts, its figures drawn from its
results, and its argument errors."""

from __future__ import annotations

import numpy as np
import pytest

import planarm
from planarm.errors import ConfigError
from planarm.report.linear import (ROA_LAWS, ROA_LIMIT, ROA_TOL, linear_figures,
                                   linear_tables, run_linear)

ARM = planarm.PlanarArm.seed()


@pytest.fixture(scope="module")
def study():
    return run_linear(ARM, grid=3, roa_time=4.0)


def test_tables_equal_independent_runs(study):
    lin, roa = linear_tables(study)
    sp = planarm.experiments.get("setpoint")
    m = sp.run("lqr", ARM, method="rk4", control_dt=1e-3).metrics()
    row = next(r for r in lin.rows if r[0] == "setpoint: LQR")
    assert row[1:] == pytest.approx([m.rms_task, max(m.final_joint), max(m.peak_torque)],
                                    rel=1e-12)
    assert [r[0] for r in lin.rows] == [
        "setpoint: PD", "setpoint: computed torque", "setpoint: LQR", "circle: PD",
        "circle: computed torque", "circle: TVLQR"]
    assert "times less" in lin.verdict and "TVLQR's task RMS error" in lin.verdict
    assert [r[0] for r in roa.rows] == ["PD + gravity", "computed torque", "LQR"]
    for r, name in zip(roa.rows, ROA_LAWS):
        assert r[1] == pytest.approx(100 * study.converged[name].mean())
        assert r[2] == pytest.approx(100 * study.converged_limited[name].mean())


def test_region_of_attraction_equals_single_simulations(study):
    # the batched sweep against planarm.simulate, start by start (rk4, 1 kHz)
    sp = planarm.experiments.get("setpoint")
    q_r = np.asarray(sp.reference.q_d)
    d = study.offsets
    assert d.tolist() == pytest.approx([-np.pi, 0.0, np.pi])
    for name in ("ctc", "lqr"):
        for i, j in ((0, 0), (1, 2), (2, 1)):
            q0 = q_r + np.array([d[j], d[i], 0.0])
            for limit, maps in ((None, study.converged),
                                (list(ROA_LIMIT), study.converged_limited)):
                r = planarm.simulate(ARM, planarm.controllers.make(name, ARM), sp.reference,
                                     4.0, q0=q0, method="rk4", control_dt=1e-3,
                                     torque_limit=limit)
                ok = bool(np.all(np.abs(r.q[-1] - q_r) < ROA_TOL))
                assert maps[name][i, j] == ok, (name, i, j, limit)


def test_figures_draw_the_results(study):
    import matplotlib
    matplotlib.use("Agg")

    figs = {f.id: f for f in linear_figures(study)}
    assert set(figs) == {"beyond_linear", "beyond_linear_roa"}
    assert all(f.section == "beyond" for f in figs.values())
    fig = figs["beyond_linear"].draw()
    r = study.results[("circle", "tvlqr")]
    e = np.linalg.norm(r.x[:, :2] - r.x_ref[:, :2], axis=1)
    np.testing.assert_allclose(fig.axes[1].lines[2].get_ydata(), np.maximum(e, 1e-9))
    fig = figs["beyond_linear_roa"].draw()
    assert [ax.get_title() for ax in fig.axes] == [
        f"{t}: {100 * study.converged_limited[n].mean():.0f} %"
        for t, n in zip(("PD + gravity", "computed torque", "LQR"), ROA_LAWS)]


def test_bad_arguments():
    with pytest.raises(ConfigError, match="grid: expected an integer >= 2, got 1"):
        run_linear(ARM, grid=1)
    with pytest.raises(ConfigError, match="roa_time: expected a value > 0, got 0.0"):
        run_linear(ARM, roa_time=0.0)
