"""Gain tuning on the batched kernel and the gains file that `planarm run --gains` reads."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import planarm
from planarm import ConfigError
from planarm.sweep import load_sweep, read_gains, run_sweep, write_gains
from planarm.sweep.tune import _Evaluator, load_tune, tune_gains
from planarm.uncertainty import Variation

TUNE = """
[sweep]
name = "t"
experiment = "circle"
seed = 3
samples = 2

[experiment]
t_final = 0.5

[parameters.payload]
distribution = "uniform"
low = 0.0
high = 1.0

[tune]
controller = "smc"
objective = "rms_task"
statistic = "max"
generations = 4
population = 6
{extra}

[tune.gains]
lam = {{low = 1.0, high = 40.0, scale = "log"}}
ks = {{low = 1.0, high = 300.0, scale = "log", per_link = true}}

[tune.constraints]
peak_torque = {{max = {limit}}}
"""


def tune_file(tmp_path, extra="", limit=240.0, name="tune.toml"):
    p = tmp_path / name
    p.write_text(TUNE.format(extra=extra, limit=limit))
    return p


def independent(law, gains, t_final=0.5, seed=3, samples=2):
    """The tuned statistic recomputed with planarm.simulate (not the batch kernel)."""
    arm = planarm.PlanarArm.seed()
    exp = planarm.experiments.get("circle").replace(t_final=t_final)
    sw = load_sweep_for(t_final, seed, samples)
    out = []
    for sc in sw.scenarios:
        c = planarm.controllers.make(law, arm, model=arm, **gains)
        r = planarm.simulate(arm, c, exp.reference, exp.t_final, qd0=exp.qd0, method="rk4",
                             control_dt=1e-3, variation=Variation(**sc.variation))
        m = r.metrics()
        out.append((m.rms_task, max(m.peak_torque)))
    return np.array(out)


def load_sweep_for(t_final, seed, samples):
    from planarm.sweep import parse_sweep

    return parse_sweep({"sweep": {"experiment": "circle", "seed": seed, "samples": samples},
                        "experiment": {"t_final": t_final}, "controllers": ["smc"],
                        "parameters": {"payload": {"distribution": "uniform", "low": 0.0,
                                                   "high": 1.0}}})


def test_es_improves_on_the_start_and_meets_the_constraint(tmp_path):
    spec = load_tune(tune_file(tmp_path))
    assert spec.dims == 4 and spec.controller.law == "smc"
    ev = _Evaluator(spec, 64, False)
    start_fit = ev(spec.start()[None, :])[0]
    res = tune_gains(spec)
    assert res.evaluations == 4 * 6 and res.scenarios == 4 * 6 * 2
    assert res.feasible and res.objective <= start_fit
    assert set(res.gains) == {"lam", "ks"} and len(res.gains["ks"]) == 3
    assert 1.0 <= res.gains["lam"] <= 40.0
    check = independent("smc", res.gains)
    assert check[:, 0].max() == pytest.approx(res.objective, rel=1e-6)
    assert check[:, 1].max() <= 240.0 * (1 + 1e-9)
    # deterministic: same file, same gains, bit for bit
    again = tune_gains(load_tune(tune_file(tmp_path)), batch_size=5)
    assert again.gains == res.gains and again.objective == res.objective


def test_a_binding_constraint_is_respected(tmp_path):
    loose = tune_gains(load_tune(tune_file(tmp_path, limit=1e6)))
    tight_limit = 150.0
    tight = tune_gains(load_tune(tune_file(tmp_path, limit=tight_limit, name="b.toml")))
    peak = independent("smc", tight.gains)[:, 1].max()
    assert tight.feasible and peak <= tight_limit * (1 + 1e-9)
    assert tight.objective >= loose.objective  # the constraint costs accuracy, never helps


def test_differential_evolution_runs_vectorized(tmp_path):
    spec = load_tune(tune_file(tmp_path), method="de", generations=2)
    res = tune_gains(spec)
    assert res.method == "de" and res.feasible
    assert res.evaluations >= 6 and res.scenarios == 2 * res.evaluations


def test_gains_file_round_trip_and_use_in_a_sweep(tmp_path):
    gains = {"lam": 12.5, "ks": [61.25, 40.0, 22.0], "eps": 0.0125, "switching": "tanh"}
    p = tmp_path / "g.toml"
    write_gains(p, "smc", gains, {"objective": "rms_task", "value": 0.01,
                                  "constraints": {"max(peak_torque) <= 150": 149.0}})
    assert read_gains(p) == ("smc", gains)
    assert read_gains(p, controller="smc")[0] == "smc"
    text = p.read_text()
    assert text.startswith("# planarm gains") and 'controller = "smc"' in text
    sweep = tmp_path / "s.toml"
    sweep.write_text('[sweep]\nexperiment = "circle"\n[experiment]\nt_final = 0.1\n'
                     '[controllers.tuned]\nlaw = "smc"\nfile = "g.toml"\n')
    s = load_sweep(sweep)
    assert s.controllers[0].gains == gains
    run = run_sweep(s, str(tmp_path / "r.sqlite"))
    assert run.computed == 1 and run.failed == 0


@pytest.mark.parametrize("text, msg", [
    ('controller = "smc"\n[gains]\nkp = 1.0\n', "gains.kp: unknown gain of 'smc'"),
    ('controller = "fuzzy"\n', "controller: unknown controller 'fuzzy'"),
    ('[gains]\nlam = 1.0\n', "controller: required, missing"),
    ('controller = "smc"\ncolour = 1\n', "unknown key 'colour'"),
    ('controller = "smc"\n[gains]\nlam = "fast"\n', "gains.lam: expected a number"),
    ('controller = "smc"\n[gains]\nks = []\n', "gains.ks: expected a number"),
    ('controller = "ctc"\n[gains]\nwn = 3.0\n', "holds gains for 'ctc', but the controller "
                                                 "is 'smc'"),
])
def test_gains_file_errors(tmp_path, text, msg):
    p = tmp_path / "g.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        read_gains(p, controller="smc")
    assert str(e.value).startswith(str(p)) and msg in str(e.value)


@pytest.mark.parametrize("edit, msg", [
    (("[tune]\n", "[tuning]\n"), "unknown table 'tuning'"),
    (("generations = 4", "generations = 0"), "tune.generations: expected an integer >= 1"),
    (("population = 6", "population = 1"), "tune.population: expected an integer >= 2"),
    (('statistic = "max"', 'statistic = "p99"'), "tune.statistic: expected one of"),
    (('objective = "rms_task"', 'objective = "beauty"'), "tune.objective: unknown metric"),
    (('controller = "smc"', 'controller = "best"'), "tune.controller: expected a label"),
    (("lam = {low = 1.0, high = 40.0", "kp = {low = 1.0, high = 40.0"),
     "tune.gains.kp: unknown gain of 'smc'"),
    (("lam = {low = 1.0, high = 40.0", "lam = {low = 50.0, high = 40.0"),
     "tune.gains.lam: expected low < high"),
    (('high = 300.0, scale = "log"', 'high = 300.0, scale = "cubic"'),
     "tune.gains.ks.scale: expected 'linear' or 'log'"),
    (("ks = {low = 1.0", "ks = {low = 0.0"), "tune.gains.ks.low: a log scale needs low > 0"),
    # below the gain's own bound: every candidate there failed (lam > 0)
    (('lam = {low = 1.0, high = 40.0, scale = "log"}', "lam = {low = -5.0, high = 40.0}"),
     "tune.gains.lam.low: expected a value > 0 (the bound of lam), got -5"),
    (("peak_torque = {max", "peak_torque = {top"), "constraints.peak_torque.top: unknown key"),
    (("peak_torque = {max", "speed = {max"), "constraints.speed: unknown metric"),
    (('method = "es"', 'method = "anneal"'), None),
])
def test_tune_file_errors(tmp_path, edit, msg):
    text = TUNE.format(extra='method = "es"', limit=200.0)
    assert edit[0] in text
    p = tmp_path / "t.toml"
    p.write_text(text.replace(edit[0], edit[1]))
    with pytest.raises(ConfigError) as e:
        load_tune(p)
    assert str(e.value).startswith(str(p))
    assert (msg or "tune.method: expected one of es, de") in str(e.value)


def test_tuned_and_swept_is_an_error(tmp_path):
    p = tune_file(tmp_path)
    p.write_text(p.read_text().replace("[parameters.payload]",
                                       "[parameters.lam]\nvalues = [3.0]\n[parameters.payload]"))
    with pytest.raises(ConfigError, match="tune.gains.lam: also a \\[parameters\\] entry"):
        load_tune(p)
    nope = tmp_path / "n.toml"
    nope.write_text('[sweep]\nexperiment = "circle"\n')
    with pytest.raises(ConfigError, match=r"\[tune\]: required table"):
        load_tune(nope)


@pytest.mark.parametrize("kw, msg", [
    ({"workers": 0}, "workers: expected an integer >= 1, got 0"),
    ({"workers": 10 ** 6}, "workers: expected at most "),   # was numba's ValueError (exit 1)
    ({"batch_size": 0}, "batch_size: expected an integer >= 1, got 0"),   # was the default
    ({"batch_size": -5}, "batch_size: expected an integer >= 1, got -5"),
])
def test_tune_refuses_workers_and_batch_sizes_it_cannot_use(tmp_path, kw, msg):
    import re

    with pytest.raises(ConfigError, match="^" + re.escape(msg)):
        tune_gains(load_tune(tune_file(tmp_path)), **kw)


def test_a_constraint_bound_that_is_not_finite_is_a_config_error(tmp_path):
    # was accepted: "max(peak_torque) <= nan" printed, exit 0
    with pytest.raises(ConfigError, match=r"tune\.constraints\.peak_torque\.max: expected a "
                                          r"finite number, got nan$"):
        load_tune(tune_file(tmp_path, limit="nan"))


DIVERGING = """
[sweep]
experiment = "setpoint"
seed = 1
samples = 2

[experiment]
t_final = 0.1

[controllers.pd]

[parameters.payload]
distribution = "uniform"
low = 0.0
high = 1.0

[tune]
controller = "pd"
objective = "rms_joint"
statistic = "p95"
method = "es"
generations = 2
population = 4

[tune.gains]
kp = {low = 1.0, high = 500.0, scale = "log"}
kd = {low = 0.1, high = 1e308}
"""


def test_a_tuning_where_every_candidate_fails_is_a_simulation_error(tmp_path):
    # damping gains up to 1e308: every run diverges (was: nan printed and written, exit 0)
    p = tmp_path / "diverging.toml"
    p.write_text(DIVERGING)
    with pytest.raises(planarm.SimulationError, match=r"^tune: none of the 8 candidates ran "
                                                      r"all its scenarios to a finite "
                                                      r"p95\(rms_joint\)"):
        tune_gains(load_tune(p))


def test_cli_tune_writes_a_gains_file(tmp_path):
    p = tune_file(tmp_path)
    out = tmp_path / "best.toml"
    proc = subprocess.run([sys.executable, "-m", "planarm.cli", "tune", str(p), "--out",
                           str(out), "--generations", "2"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "best max(rms_task) = " in proc.stdout and f"--gains {out}" in proc.stdout
    law, gains = read_gains(out)
    assert law == "smc" and set(gains) == {"lam", "ks"}
