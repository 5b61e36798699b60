"""Sweep files: parsing, validation messages, sampling, seeds and scenario ids."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import planarm
from planarm import ConfigError
from planarm.sweep import load_sweep, parse_sweep
from planarm.sweep.spec import VARIATION_FIELDS, sample_seeds
from planarm.uncertainty import Variation

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "robustness.toml"


def spec(**parts):
    base = {"sweep": {"experiment": "circle", "seed": 7, "samples": 5},
            "experiment": {"t_final": 0.2},
            "controllers": {"ctc": {}, "smc": {}},
            "parameters": {"payload": {"distribution": "uniform", "low": 0.0, "high": 2.0}}}
    for k, v in parts.items():
        if v is None:
            base.pop(k, None)
        elif isinstance(v, dict) and isinstance(base.get(k), dict) and k != "controllers":
            base[k] = base[k] | v
        else:
            base[k] = v
    return base


def errmsg(data, **kw) -> str:
    with pytest.raises(ConfigError) as e:
        parse_sweep(data, source="s.toml", **kw)
    return str(e.value)


# -- structure ---------------------------------------------------------------------------
def test_counts_controllers_times_grid_times_samples():
    s = parse_sweep(spec(parameters={"wn": {"values": [3.0, 5.0, 8.0]},
                                     "dist_noise": 0.1}))
    assert s.samples == 5 and s.grid_size == 3
    assert len(s.scenarios) == 2 * 3 * 5
    assert len({sc.id for sc in s.scenarios}) == len(s.scenarios)
    # every (controller, grid, sample) once, and the constant reaches every Variation
    assert {(sc.controller, sc.grid, sc.sample) for sc in s.scenarios} == {
        (c, g, k) for c in ("ctc", "smc") for g in range(3) for k in range(5)}
    assert all(sc.variation["dist_noise"] == 0.1 for sc in s.scenarios)
    wn = sorted({sc.gains["wn"] for sc in s.scenarios})
    assert wn == [3.0, 5.0, 8.0]


def test_common_random_numbers_across_controllers_and_grid_points():
    s = parse_sweep(spec(parameters={"wn": {"linspace": [3.0, 6.0, 2]}}))
    by = {}
    for sc in s.scenarios:
        by.setdefault(sc.sample, set()).add((sc.seed, sc.values["payload"]))
    assert all(len(v) == 1 for v in by.values())  # same draw for every controller and wn
    assert len({next(iter(v)) for v in by.values()}) == 5  # and distinct between samples


def test_seeds_come_from_seedsequence_spawn_and_more_samples_keep_the_first():
    children = np.random.SeedSequence(7).spawn(5)
    seeds = sample_seeds(7, 5)
    for child, (draws, vseed) in zip(children, seeds):
        d, v = child.spawn(2)
        assert draws.spawn_key == d.spawn_key == child.spawn_key + (0,)
        assert vseed == int(v.generate_state(1, np.uint64)[0] >> np.uint64(1))
    small = parse_sweep(spec())
    big = parse_sweep(spec(sweep={"samples": 9}))
    assert {sc.id for sc in small.scenarios} < {sc.id for sc in big.scenarios}
    assert {sc.id for sc in small.scenarios} == {
        sc.id for sc in parse_sweep(spec(), samples=5).scenarios}


def test_ids_depend_on_what_is_simulated():
    a = parse_sweep(spec())
    ids = [sc.id for sc in a.scenarios]
    assert ids == [sc.id for sc in parse_sweep(spec()).scenarios]  # deterministic
    for other in (spec(sweep={"seed": 8}), spec(experiment={"t_final": 0.4}),
                  spec(simulation={"control_dt": 0.002})):
        assert not set(ids) & {sc.id for sc in parse_sweep(other).scenarios}
    # other gains for ctc: new ctc scenarios, the same smc ones
    regained = parse_sweep(spec(controllers={"ctc": {"wn": 6.0}, "smc": {}})).scenarios
    for c in ("ctc", "smc"):
        old = {sc.id for sc in a.scenarios if sc.controller == c}
        new = {sc.id for sc in regained if sc.controller == c}
        assert (old == new) == (c == "smc")
    arm2 = planarm.PlanarArm([1.0, 1.0, 0.8], [2.0, 1.5, 1.1])
    assert not set(ids) & {sc.id for sc in parse_sweep(spec(), arm=arm2).scenarios}
    # a reordered file is the same sweep
    reordered = spec()
    reordered = {k: reordered[k] for k in reversed(list(reordered))}
    assert ids == [sc.id for sc in parse_sweep(reordered).scenarios]


def test_distributions_respect_their_bounds_and_shapes():
    s = parse_sweep(spec(sweep={"samples": 400}, parameters={
        "mass_scale": {"distribution": "normal", "mean": 1.0, "std": 0.3, "low": 0.8,
                       "high": 1.2, "per_link": True},
        "dist_noise": {"distribution": "lognormal", "median": 0.5, "sigma": 0.4},
        "viscous": {"distribution": "uniform", "low": 0.1, "high": 0.2}}))
    pts = [sc.values for sc in s.scenarios if sc.controller == "ctc"]
    ms = np.array([p["mass_scale"] for p in pts])
    assert ms.shape == (400, 3) and ms.min() >= 0.8 and ms.max() <= 1.2
    assert np.std(ms[:, 0]) > 0.05  # not collapsed on the mean
    noise = np.array([p["dist_noise"] for p in pts])
    assert noise.min() > 0
    assert abs(np.median(np.log(noise)) - math.log(0.5)) < 0.1
    visc = np.array([p["viscous"] for p in pts])
    assert 0.1 <= visc.min() and visc.max() <= 0.2
    assert s.parameter_columns() == ["payload", "mass_scale_1", "mass_scale_2",
                                     "mass_scale_3", "dist_noise", "viscous"]


def test_scoped_and_unscoped_gains():
    s = parse_sweep(spec(parameters={"smc.eps": {"geomspace": [0.001, 0.1, 3]},
                                     "wn": {"values": [4.0]}}))
    for sc in s.scenarios:
        if sc.controller == "smc":
            assert min(abs(sc.gains["eps"] / e - 1) for e in (0.001, 0.01, 0.1)) < 1e-12
        else:
            assert "eps" not in sc.gains
        assert sc.gains["wn"] == 4.0


def test_controller_tables_labels_laws_and_lists():
    s = parse_sweep(spec(controllers={"fast": {"law": "smc", "lam": 20.0},
                                      "pid": {"ki": [1.0, 2.0, 3.0]}}))
    assert [(c.label, c.law) for c in s.controllers] == [("fast", "smc"), ("pid", "pid")]
    assert s.controllers[0].gains == {"lam": 20.0}
    s2 = parse_sweep(spec(controllers=["ctc", "pdg"]))
    assert [c.label for c in s2.controllers] == ["ctc", "pdg"]


def test_the_example_study():
    s = load_sweep(EXAMPLE)
    assert [c.law for c in s.controllers] == ["ctc", "smc", "pdg", "pid", "ctc"]
    assert s.controllers[4].gains == {"kp": 25.0, "kd": 10.0}
    assert len(s.scenarios) == 5000 and s.experiment.name == "circle"
    assert s.experiment.t_final == 20.0 and s.simulation["control_dt"] == 0.001
    quick = load_sweep(EXAMPLE, samples=3, overrides={"t_final": 1.0})
    assert len(quick.scenarios) == 15 and quick.experiment.t_final == 1.0
    assert quick.sha256 == s.sha256  # the file's hash


def test_every_variation_field_is_known():
    import dataclasses

    assert set(VARIATION_FIELDS) == {f.name for f in dataclasses.fields(Variation)} - {"seed"}


# -- errors name the field, before any work ---------------------------------------------
@pytest.mark.parametrize("data, needle", [
    (spec(parameters={"masss_scale": {"values": [1.0]}}),
     "s.toml: parameters.masss_scale: unknown parameter 'masss_scale'"),
    (spec(parameters={"mass_scale": {"distribution": "normal", "mean": 1.0, "std": 0.6}},
          sweep={"samples": 50}),
     "s.toml: parameters.mass_scale: sample"),
    (spec(parameters={"wn": {"values": []}}), "s.toml: parameters.wn.values: empty grid"),
    (spec(parameters={"wn": {"values": [3.0, 4.0, 3.0]}}),
     "parameters.wn.values: value 2 repeats value 0"),
    (spec(parameters={"wn": {"linspace": [1.0, 2.0, 0]}}),
     "s.toml: parameters.wn.linspace: empty grid"),
    (spec(parameters={"payload": {"values": [0.5, -1.0]}}),
     "s.toml: parameters.payload.values[1]: expected payload >= 0 kg, got -1"),
    (spec(parameters={"mass_scale": {"values": [[1.0, 1.0]]}}),
     "parameters.mass_scale.values[0]: expected 3 values (one per link), got 2"),
    (spec(parameters={"payload": {"distribution": "uniform", "low": 0.0, "high": 1.0,
                                  "per_link": True}}),
     "parameters.payload.per_link: payload takes one value"),
    (spec(parameters={"payload": {"distribution": "beta", "a": 1}}),
     "parameters.payload.distribution: unknown distribution 'beta'"),
    (spec(parameters={"payload": {"distribution": "normal", "mean": 1.0}}),
     "parameters.payload.std: required for a normal distribution"),
    (spec(parameters={"payload": {"distribution": "uniform", "low": 2.0, "high": 1.0}}),
     "parameters.payload: expected low <= high"),
    (spec(parameters={"payload": {"values": [1.0], "linspace": [0, 1, 2]}}),
     "parameters.payload: expected exactly one of"),
    (spec(parameters={"payload": {"distribution": "uniform", "low": 0.0, "high": 1.0,
                                  "mean": 3}}),
     "parameters.payload.mean: unknown key"),
    (spec(parameters={"pid.ks": {"values": [1.0]}}), "no controller labelled 'pid'"),
    (spec(parameters={"smc.kp": {"values": [1.0]}}), "unknown gain 'kp' of 'smc'"),
    (spec(parameters={"seed": {"values": [1]}}), "parameters.seed: the seed is derived"),
    (spec(parameters={"eps": {"values": [0.0]}}), "parameters.eps.values[0]: expected eps > 0"),
    (spec(sweep={"samples": "many"}), "s.toml: sweep.samples: expected an integer"),
    (spec(sweep={"experiment": "square"}), "sweep.experiment: unknown experiment 'square'"),
    (spec(sweep={"batch_size": 0}), "sweep.batch_size: expected a value >= 1"),
    (spec(sweep={"metrics": ["rms"]}), "sweep.metrics: unknown metric 'rms'"),
    (spec(sweep={"colour": 1}), "s.toml: sweep.colour: unknown key"),
    (spec(extra={}), "s.toml: unknown table 'extra'"),
    (spec(controllers={}), "s.toml: controllers: expected at least one controller"),
    (spec(controllers={"best": {}}), "controllers.best.law: unknown controller 'best'"),
    (spec(controllers={"ctc": {"ks": 3.0}}), "controllers.ctc.ks: unknown gain of 'ctc'"),
    (spec(controllers={"smc": {"ks": [1.0, 2.0]}}),
     "controllers.smc.ks: expected 3 values (one per joint), got 2"),
    (spec(experiment={"t_final": -1.0}), "experiment.t_final: expected a value > 0"),
    (spec(experiment={"radiuss": 1.0}), "experiment: experiment 'circle': unknown parameter"),
    (spec(simulation={"control_dt": 0.003}),
     "simulation: expected dt_out (0.01 s) to be a whole number of control_dt"),
    (spec(simulation={"method": "rk45"}), "simulation.method: sweeps run the batched"),
    (spec(simulation={"torque_limit": -5.0}), "simulation.torque_limit: expected a value > 0"),
])
def test_bad_sweep_files_fail_naming_the_field(data, needle):
    assert needle in errmsg(data)


def test_distribution_without_samples_and_impossible_truncation():
    data = spec()
    del data["sweep"]["samples"]
    assert "sweep.samples: required when a parameter has a distribution (payload)" in \
        errmsg(data)
    msg = errmsg(spec(parameters={"payload": {"distribution": "normal", "mean": 0.0,
                                              "std": 1e-3, "low": 5.0, "high": 6.0}}))
    assert "parameters.payload: low/high leave too little probability" in msg


def test_negative_mass_after_sampling_names_the_sample_and_link():
    msg = errmsg(spec(sweep={"samples": 200}, parameters={
        "mass_scale": {"distribution": "normal", "mean": 1.0, "std": 0.5, "per_link": True}}))
    assert "parameters.mass_scale: sample " in msg and ", link " in msg
    assert "expected mass_scale > 0" in msg and "low = " in msg


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_sweep(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep\n")
    with pytest.raises(ConfigError, match=r"bad\.toml: invalid TOML"):
        load_sweep(bad)
    nosweep = tmp_path / "n.toml"
    nosweep.write_text("[controllers.ctc]\n")
    with pytest.raises(ConfigError, match=r"n\.toml: \[sweep\]: required table"):
        load_sweep(nosweep)
    noexp = tmp_path / "e.toml"
    noexp.write_text("[sweep]\nseed = 1\n[controllers.ctc]\n")
    with pytest.raises(ConfigError, match=r"sweep\.experiment: required"):
        load_sweep(noexp)
