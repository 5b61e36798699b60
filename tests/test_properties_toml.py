"""Property-based tests of the file parsers (issue 11): random arm files and sweep
files, of a valid structure with random values and random junk, given to
:func:`planarm.io.load_arm` and :func:`planarm.sweep.load_sweep` (and their dict
forms), either parse or raise a :class:`planarm.PlanarmError`: never another
exception, never an arm or sweep holding a non-finite number.

Deterministic (``derandomize=True``, no example database). A case that fails in a
module another change owns is a strict ``xfail`` naming the finding (see ``KNOWN``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from planarm import PlanarArm, PlanarmError
from planarm.io import arm_from_dict, load_arm
from planarm.sweep import load_sweep, parse_sweep

SETTINGS = settings(max_examples=80, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck), print_blob=False,
                    phases=[Phase.explicit, Phase.generate] if os.environ.get(
                        "PLANARM_PROPS_NO_SHRINK") else list(Phase))


# -- a small TOML writer: every value TOML can hold, including nan and inf ---------------
def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def _value(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, list):
        return "[" + ", ".join(_value(v) for v in x) + "]"
    if isinstance(x, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in x.items()) + "}"
    raise TypeError(type(x))


def to_toml(doc: dict) -> str:
    """``doc`` as TOML: top-level scalars first, then tables and arrays of tables."""
    lines, tables = [], []
    for k, v in doc.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(t, dict) for t in v):
            tables.extend((k, t, "array") for t in v)
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    for entry in tables:
        name, table = entry[0], entry[1]
        lines.append(f"[[{_key(name)}]]" if len(entry) == 3 else f"[{_key(name)}]")
        for k, v in table.items():
            lines.append(f"{_key(k)} = {_value(v)}")
    return "\n".join(lines) + "\n"


# -- values: plausible, extreme, of the wrong type ---------------------------------------
TOML_SPECIAL = [0, 1, -1, 0.0, -0.0, 1.0, 0.5, 2.0, 1e308, -1e308, 1e-320, math.nan,
                math.inf, -math.inf, 2**63 - 1, -(2**63), 10**6, True, False, "", "x",
                "1.0", "nan", [], [1.0], [1.0, 2.0, 3.0], [[1.0]], ["a"], {}, {"a": 1}]
scalar = st.one_of(
    st.sampled_from(TOML_SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(min_value=-5.0, max_value=5.0),
    st.text(max_size=6),
)
value = st.recursive(scalar, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=8)
positive = st.one_of(st.floats(min_value=0.05, max_value=3.0), value)


def maybe(strategy):
    """Usually the plausible value, sometimes anything."""
    return st.one_of(strategy, strategy, strategy, value)


def junk_keys(table):
    """A table with, sometimes, a key it does not know."""
    return st.tuples(table, st.one_of(st.just({}), st.dictionaries(
        st.text(min_size=1, max_size=5), value, max_size=1))).map(lambda t: {**t[0], **t[1]})


link = junk_keys(st.fixed_dictionaries(
    {"length": maybe(st.floats(0.1, 2.0)), "mass": maybe(st.floats(0.1, 3.0))},
    optional={"com": maybe(st.floats(0.0, 1.0)), "inertia": maybe(st.floats(0.0, 0.5))}))
arm_doc = junk_keys(st.fixed_dictionaries(
    {"links": st.one_of(st.lists(link, min_size=1, max_size=4), value)},
    optional={"name": maybe(st.text(max_size=8)), "gravity": maybe(st.floats(0.0, 20.0))}))

EXPERIMENTS = ["setpoint", "hold", "circle", "press", "nope", 3]
LAWS = ["pd", "pdg", "pid", "ctc", "smc", "gravity", "open", "impedance", "x"]
PARAMS = ["payload", "mass_scale", "length_scale", "wn", "zeta", "kp", "kd", "ks", "eps",
          "friction_viscous", "dist_noise", "noise_q", "smc.eps", "ctc.kp", "nonsense"]
grid = st.one_of(
    st.fixed_dictionaries({"values": maybe(st.lists(st.floats(0.1, 10.0), min_size=1,
                                                    max_size=3))}),
    st.fixed_dictionaries({"linspace": maybe(st.tuples(st.floats(0.1, 2.0), st.floats(0.1, 5.0),
                                                       st.integers(1, 3)).map(list))}),
    st.fixed_dictionaries({"geomspace": maybe(st.tuples(st.floats(0.01, 1.0),
                                                        st.floats(0.1, 5.0),
                                                        st.integers(1, 3)).map(list))}),
    st.fixed_dictionaries({"distribution": maybe(st.sampled_from(["uniform", "normal",
                                                                  "lognormal", "beta"])),
                           "low": maybe(st.floats(0.0, 1.0)), "high": maybe(st.floats(1.0, 2.0))},
                          optional={"mean": maybe(st.floats(0.5, 1.5)),
                                    "std": maybe(st.floats(0.0, 0.3)),
                                    "median": value, "sigma": value,
                                    "per_link": maybe(st.booleans())}),
    value,
)
sweep_doc = junk_keys(st.fixed_dictionaries(
    {"sweep": junk_keys(st.fixed_dictionaries(
        {"experiment": maybe(st.sampled_from(EXPERIMENTS))},
        optional={"seed": maybe(st.integers(0, 2**32)), "samples": maybe(st.integers(1, 3)),
                  "name": maybe(st.text(max_size=5)), "batch_size": maybe(st.integers(1, 8)),
                  "metrics": maybe(st.lists(st.sampled_from(
                      ["rms_task", "peak_torque", "chattering", "rms_joint", "bogus"]),
                      max_size=2))})),
     "controllers": st.one_of(st.dictionaries(
         st.sampled_from(LAWS), st.dictionaries(st.sampled_from(["kp", "kd", "ks", "law", "eps"]),
                                                value, max_size=2), min_size=1, max_size=2),
         value)},
    optional={
        "experiment": junk_keys(st.fixed_dictionaries({}, optional={
            "t_final": maybe(st.floats(0.01, 0.2))})),
        "simulation": junk_keys(st.fixed_dictionaries({}, optional={
            "control_dt": maybe(st.sampled_from([0.001, 0.002, 0.005])),
            "substeps": maybe(st.integers(1, 3)), "dt_out": maybe(st.just(0.01)),
            "torque_limit": value})),
        "parameters": st.dictionaries(st.sampled_from(PARAMS), grid, max_size=3),
    }))


# -- the check ------------------------------------------------------------------------
def _numbers(obj, path, seen):
    if id(obj) in seen or isinstance(obj, (bool, str, bytes, type(None))):
        return
    seen.add(id(obj))
    if isinstance(obj, (int, float, np.number)):
        yield path, np.asarray(obj, dtype=np.float64)
    elif isinstance(obj, np.ndarray) and obj.dtype.kind in "fiu":
        yield path, obj
    elif isinstance(obj, dict):
        for k, x in obj.items():
            yield from _numbers(x, f"{path}[{k!r}]", seen)
    elif isinstance(obj, (list, tuple)):
        for i, x in enumerate(obj):
            yield from _numbers(x, f"{path}[{i}]", seen)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if isinstance(obj, PlanarArm) and f.name in ("q_min", "q_max", "qd_max", "tau_max"):
                # +-inf is the documented "no limit" of a joint limit; NaN never is
                assert not np.isnan(value).any(), f"{path}.{f.name} holds NaN: {value}"
                continue
            yield from _numbers(value, f"{path}.{f.name}", seen)


def check(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` raises a PlanarmError or returns only finite numbers."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            out = fn(*args, **kwargs)
        except PlanarmError as exc:
            assert str(exc)
            return None
    for path, a in _numbers(out, "result", set()):
        assert np.all(np.isfinite(a)), f"{path} holds a non-finite value: {a}"
    return out


_DIR = tempfile.TemporaryDirectory(prefix="planarm-props-")


def _write(name: str, text: str) -> str:
    path = os.path.join(_DIR.name, name)
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    return path


def _mangle(text: str, data) -> str:
    """Sometimes junk in the text itself: a cut, a stray character, deep nesting."""
    how = data.draw(st.sampled_from(["none", "none", "cut", "insert", "nest", "dup"]))
    if how == "cut" and text:
        return text[:data.draw(st.integers(0, len(text) - 1))]
    if how == "insert":
        i = data.draw(st.integers(0, len(text)))
        return text[:i] + data.draw(st.sampled_from(["[", "]", "=", '"', "\x00", "\n[a", "é",
                                                     "{", ",", "\ufeff"])) + text[i:]
    if how == "nest":
        # deeper than about 400 is a RecursionError in tomllib: a known finding, tested
        # on its own below (test_deeply_nested_toml_is_a_config_error)
        depth = data.draw(st.sampled_from([1, 50, 300]))
        return text + f"deep = {'[' * depth}{']' * depth}\n"
    if how == "dup":
        return text + text
    return text


# -- the tests ------------------------------------------------------------------------
#: known findings not yet fixed: test -> the finding (strict xfail)
KNOWN: dict[str, str] = {}


def _mark(name):
    return pytest.mark.xfail(strict=True, reason=KNOWN[name]) if name in KNOWN else (
        lambda f: f)


@_mark("arm_file")
@SETTINGS
@given(doc=arm_doc, data=st.data())
def test_random_arm_files_parse_or_raise_planarm_error(doc, data):
    check(arm_from_dict, doc, source="arm.toml")
    check(load_arm, _write("arm.toml", _mangle(to_toml(doc), data)))


@_mark("sweep_file")
@settings(SETTINGS, max_examples=60,
          phases=[Phase.explicit, Phase.generate] if "sweep_file" in KNOWN else SETTINGS.phases)
@given(doc=sweep_doc, data=st.data())
def test_random_sweep_files_parse_or_raise_planarm_error(doc, data):
    check(parse_sweep, doc, source="sweep.toml")
    check(load_sweep, _write("sweep.toml", _mangle(to_toml(doc), data)))


def test_the_writer_round_trips_through_tomllib():
    import tomllib

    doc = {"a": 1, "b": [1.0, math.inf], "name": 'q"x', "t": {"k y": -0.0, "n": {"z": [1]}},
           "links": [{"length": 1.0}, {"mass": 2}]}
    back = tomllib.loads(to_toml(doc))
    assert back["b"][1] == math.inf and back["t"]["k y"] == 0.0 and back["links"][1] == {"mass": 2}
    assert back["name"] == 'q"x' and back["t"]["n"] == {"z": [1]}


@pytest.mark.parametrize("loader", [load_arm, load_sweep], ids=["arm", "sweep"])
@pytest.mark.parametrize("depth", [2_000, 100_000])
def test_deeply_nested_toml_is_a_config_error(loader, depth):
    path = _write("deep.toml", f"deep = {'[' * depth}{']' * depth}\n")
    with pytest.raises(PlanarmError, match="deep.toml"):
        loader(path)
