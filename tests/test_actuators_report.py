"""The actuator study of the report's beyond section (planarm.report.actuators) and the
page that shows it (docs/actuators.md): its numbers are simulate's, its table is the
one the study computes, its sweep file runs."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import planarm
from planarm.report import actuators as ra
from planarm.uncertainty import Variation

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "actuators.md"
SEED = planarm.PlanarArm.seed()
CIRCLE = planarm.experiments.get("circle")


@pytest.fixture(scope="module")
def study():
    return ra.run_actuators()


def test_every_cell_of_the_study_is_simulate_of_its_option(study):
    picks = [(None, "ctc"), (0, "ctc"), (2, "smc"), (6, "pd"), (len(ra.OPTIONS) - 1, "smc")]
    for i, c in picks:
        v = Variation() if i is None else Variation(**ra.OPTIONS[i][3])
        one = planarm.simulate(SEED, planarm.controllers.make(c, SEED), CIRCLE.reference,
                               CIRCLE.t_final, q0=CIRCLE.q0, method="rk4",
                               control_dt=ra.CONTROL_DT, variation=v)
        got = study.ideal[c] if i is None else study.rms[(i, c)]
        assert got == pytest.approx(one.metrics().rms_task, rel=1e-12), (i, c)
    for i in range(len(ra.OPTIONS)):
        for c in ra.CONTROLLERS:
            assert study.ratio(i, c) == study.rms[(i, c)] / study.ideal[c]


def test_the_table_and_the_figure(study):
    import matplotlib.figure

    t = ra.actuator_table(study)
    assert t.columns[:2] == ["option", "value"] and len(t.columns) == 2 + 2 * 3
    assert len(t.rows) == 1 + len(ra.OPTIONS)
    assert t.rows[0][:4] == ["ideal", "—", study.ideal["pd"], 1.0]
    assert "VSC moves to" in t.verdict and "under the current limit" in t.verdict
    fig = ra.actuator_figure(study).draw()
    assert isinstance(fig, matplotlib.figure.Figure)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"
    xs = np.concatenate([line.get_xdata() for line in ax.lines if len(line.get_xdata()) ==
                         len(ra.OPTIONS)])
    want = [study.ratio(i, c) for c in ra.CONTROLLERS for i in range(len(ra.OPTIONS))]
    np.testing.assert_allclose(xs, want)


def test_the_page_shows_the_table_the_study_computes(study):
    text = PAGE.read_text(encoding="utf-8")
    assert ra.markdown(study) in text
    assert "python -m planarm.report.actuators" in text


def test_the_page_s_sweep_file_runs_and_its_rows_are_simulate(tmp_path):
    from planarm.sweep import load_sweep, run_sweep
    from planarm.sweep.db import read_results

    toml = re.search(r"```toml\n(.*?)```", PAGE.read_text(encoding="utf-8"), re.S).group(1)
    path = tmp_path / "actuators.toml"
    path.write_text(toml)
    run_sweep(load_sweep(str(path)), str(tmp_path / "a.sqlite"), progress=False)
    rows = read_results(str(tmp_path / "a.sqlite")).to_dict("records")
    assert len(rows) == 2 * 3 * 4
    for row in rows[::7]:
        v = Variation(gear_ratio=100.0, rotor_inertia=row["rotor_inertia"],
                      delay=int(row["delay"]))
        ctrl = planarm.controllers.make(row["controller"], SEED)
        one = planarm.simulate(SEED, ctrl, CIRCLE.reference, CIRCLE.t_final, q0=CIRCLE.q0,
                               method="rk4", control_dt=1e-3, variation=v)
        assert row["rms_task"] == pytest.approx(one.metrics().rms_task, rel=1e-9), row
