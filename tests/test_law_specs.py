"""One spec per law: make, parameters, constructors, sweep bounds and the docs table
are derived from it and agree with it; the gain rows are the spec's."""

from __future__ import annotations

import importlib
import inspect
import pathlib
import re
import sys

import numpy as np
import pytest

import planarm
from planarm import controllers as ctl
from planarm.controllers.spec import Rule
from planarm.errors import ConfigError

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED = planarm.PlanarArm.seed()


def test_the_docs_table_is_the_specs_table():
    text = (ROOT / "docs" / "simulation.md").read_text()
    m = re.search(r"<!-- controllers:[^\n]*-->\n(.*?)\n<!-- /controllers -->", text, re.S)
    assert m, "docs/simulation.md lost its generated controller table"
    assert m.group(1) == ctl.markdown_table()


@pytest.mark.parametrize("name", list(ctl.CONTROLLERS))
def test_make_fills_every_gain_of_the_spec(name):
    cls = ctl.CONTROLLERS[name]
    spec = cls.spec
    assert spec.name == name == cls.name
    c = ctl.make(name, SEED)
    assert isinstance(c, cls)
    assert list(c.gains()) == list(spec.names)
    assert ctl.parameters(name) == spec.parameters()
    # the constructor's signature is the spec's gains, in order (or the class's own)
    params = list(inspect.signature(cls).parameters)
    assert params[:len(spec.names)] == list(spec.names)
    # every gain given back by name rebuilds the same controller
    again = cls(**c.gains())
    np.testing.assert_array_equal(again.pack(3), c.pack(3))


@pytest.mark.parametrize("name", list(ctl.CONTROLLERS))
def test_the_gains_array_has_each_gain_in_its_rows(name):
    cls = ctl.CONTROLLERS[name]
    spec = cls.spec
    c = ctl.make(name, SEED)
    G = c.pack(3)
    assert G.shape == (spec.n_rows, 3)
    rows = []
    for g in spec.gains:
        r = spec.row(g.name)
        rows += list(range(r, r + g.rows))
        val = getattr(c, g.name)
        if g.kind == "joint":
            np.testing.assert_array_equal(G[r], np.broadcast_to(val, (3,)))
        elif g.kind == "scalar":
            assert G[r, 0] == val
        elif g.kind == "choice":
            assert g.choices[int(G[r, 0])] == val
        elif g.kind == "task":
            m = val.shape[0]
            np.testing.assert_array_equal(G[r:r + m, :m], val)
        else:
            np.testing.assert_array_equal(G[r:r + 3, :3], np.broadcast_to(val, (3, 3)).T)
    assert rows == list(range(sum(g.rows for g in spec.gains)))   # no overlap, no gap


@pytest.mark.parametrize("name", list(ctl.CONTROLLERS))
def test_the_design_rules_are_the_ones_the_spec_states(name):
    spec = ctl.CONTROLLERS[name].spec
    d = ctl.Design(SEED, zeta=0.7, wn=3.0)
    c = ctl.make(name, SEED, **({"zeta": 0.7, "wn": 3.0} if spec.design else {}))
    M = planarm.design.max_inertia(SEED).m_max
    for g in spec.gains:
        if isinstance(g.default, Rule):
            expected = g.default.fn(d)
            np.testing.assert_allclose(np.asarray(getattr(c, g.name), float)
                                       * (np.eye(3) if g.kind == "task" else 1),
                                       np.asarray(expected, float)
                                       * (np.eye(3) if g.kind == "task" else 1), rtol=1e-12)
            # the text says what the rule computes (independent evaluation here)
            text = g.default.text
            alt = {"wn^2 M_ii,max": 9.0 * M, "2 zeta wn M_ii,max": 4.2 * M,
                   "3 wn^2 M_ii,max": 27.0 * M, "wn^3 M_ii,max": 27.0 * M,
                   "3 wn M_ii,max": 9.0 * M, "2 zeta wn": 4.2, "wn^2": 9.0}
            if text in alt:
                np.testing.assert_allclose(np.asarray(expected, float), alt[text],
                                           rtol=1e-12, err_msg=text)


def test_sweep_bounds_come_from_the_specs():
    from planarm.sweep import spec as sw

    for name, cls in ctl.CONTROLLERS.items():
        for g in cls.spec.gains:
            if g.kind in ("joint", "scalar") and g.lower is not None:
                assert sw._gain_bound(g.name, [name]) == (g.lower, g.strict)
    assert sw._gain_bound("zeta") == (0.0, True)
    assert sw._gain_bound("kx") == (None, False)   # a matrix: checked by make


def test_an_unprefixed_gain_for_laws_of_different_units_is_refused(tmp_path):
    from planarm.sweep import load_sweep

    path = tmp_path / "s.toml"
    path.write_text('[sweep]\nname = "x"\nexperiment = "circle"\n'
                    '[controllers.pd]\n[controllers.ctc]\n'
                    '[parameters.kp]\nvalues = [1.0, 2.0]\n')
    with pytest.raises(ConfigError, match=r"'kp' would set one number for laws whose kp has "
                                          r"different units \(pd: N m/rad; ctc: 1/s\^2\); "
                                          r"give it per controller as \"LABEL.kp\""):
        load_sweep(str(path))
    path.write_text('[sweep]\nname = "x"\nexperiment = "circle"\n'
                    '[controllers.pd]\n[controllers.pdg]\n'
                    '[parameters.kp]\nvalues = [1.0, 2.0]\n')
    assert load_sweep(str(path)) is not None        # same units: one number for both


def test_no_row_number_of_the_gain_layout_outside_the_specs():
    """The compiled laws read rows by the names their spec gives them."""
    src = ROOT / "src" / "planarm"
    for path in list((src / "controllers").glob("*.py")) + [src / "simulate.py"]:
        text = path.read_text()
        assert not re.search(r"\bG\[\d", text), f"{path.name} indexes G by a number"
        assert not re.search(r"\bK\[\d", text), f"{path.name} indexes K by a number"


def test_the_super_twisting_example_reaches_the_sliding_surface():
    """examples/super_twisting.py: with an exact model s' = v, and the super-twisting
    algorithm drives s to zero in finite time; on the report's circle the sliding
    variable ends far below its initial value and tracking is at computed-torque level."""
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        st = importlib.import_module("super_twisting")
        circle = planarm.experiments.get("circle")
        res = planarm.simulate(SEED, st.SuperTwisting(lam=10.0, k1=8.0, k2=20.0),
                               circle.reference, 5.0, method="rk4", control_dt=1e-3)
        s = (res.qd - res.qd_ref) + 10.0 * (res.q - res.q_ref)
        assert np.max(np.abs(s[-100:])) < 1e-3 * np.max(np.abs(s[:5]))
        ctc = planarm.simulate(SEED, ctl.make("ctc", SEED), circle.reference, 5.0,
                               method="rk4", control_dt=1e-3)
        assert res.metrics().rms_task < 2 * ctc.metrics().rms_task
        made = ctl.make("super_twisting:SuperTwisting", SEED)
        assert made.lam.tolist() == 10.0 and made.k2.tolist() == 20.0
    finally:
        sys.path.remove(str(ROOT / "examples"))
        sys.modules.pop("super_twisting", None)


def test_the_custom_controllers_page_runs(tmp_path):
    """docs/custom-controllers.md: its Python blocks, in order, as one script."""
    import os
    import subprocess

    text = (ROOT / "docs" / "custom-controllers.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 4
    script = tmp_path / "custom_controllers_page.py"
    script.write_text("\n".join(blocks))
    env = dict(os.environ, PYTHONPATH=str(ROOT / "examples"))
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                       env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    assert float(p.stdout.split()[-1]) < 1e-2     # the super-twisting law tracks the circle
