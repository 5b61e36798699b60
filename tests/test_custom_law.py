"""Users' own compiled laws: the same semantics and numbers as the built-in laws.

A user law is a Controller subclass with a LawSpec and a numba function of the law
signature; it runs inside the compiled loops of simulate, simulate_batch and sweeps.
The reference is the built-in PD (an independent implementation of the same
formula): the user's PD must give the same results to 1e-12.
"""

from __future__ import annotations

import importlib
import re
import sys
import textwrap

import numpy as np
import pytest

import planarm
from planarm import controllers as ctl
from planarm.errors import ConfigError, SimulationError
from planarm.uncertainty import Variation

SEED = planarm.PlanarArm.seed()

USER_MODULE = '''
import numba
import numpy as np
from planarm.controllers import Controller, Gain, LawSpec

SPEC = LawSpec("user-pd", "user PD", "tau = kp e + kd e' + ff",
               gains=(Gain("kp", "N m/rad", "stiffness", default=[400.0, 150.0, 20.0]),
                      Gain("kd", "N m s/rad", "damping", default=[40.0, 15.0, 2.0]),
                      Gain("ff", "N m", "constant feedforward", default=0.0, lower=None)),
               model=False)
KP, KD, FF = SPEC.row("kp"), SPEC.row("kd"), SPEC.row("ff")


@numba.njit(cache=True)
def user_pd(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    for i in range(q.shape[0]):
        tau[i] = G[KP, i] * (qr[i] - q[i]) + G[KD, i] * (qdr[i] - qd[i]) + G[FF, i]


class UserPD(Controller):
    spec = SPEC
    law = staticmethod(user_pd)


@numba.njit(cache=True)
def nan_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    for i in range(q.shape[0]):
        tau[i] = 0.0
    if t > 0.5:
        tau[1] = np.nan


class NanLaw(Controller):
    spec = LawSpec("nan-law", "NaN", "tau = nan after 0.5 s", model=False)
    law = staticmethod(nan_law)


@numba.njit(cache=True)
def returns_value(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    return q


class ReturnsValue(Controller):
    spec = LawSpec("returns", "returning", "tau returned", model=False)
    law = staticmethod(returns_value)


@numba.njit(cache=True)
def not_compilable(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    tau[0] = "a string"


class NotCompilable(Controller):
    spec = LawSpec("broken", "broken", "no", model=False)
    law = staticmethod(not_compilable)


class PythonPD(Controller):
    spec = SPEC

    def compute(self, t, q, qd, q_ref, qd_ref, qdd_ref):
        return 100.0 * (q_ref - q)
'''


@pytest.fixture(scope="module")
def user(tmp_path_factory):
    d = tmp_path_factory.mktemp("userlaw")
    (d / "planarm_user_laws.py").write_text(textwrap.dedent(USER_MODULE))
    sys.path.insert(0, str(d))
    try:
        yield importlib.import_module("planarm_user_laws"), d
    finally:
        sys.path.remove(str(d))
        sys.modules.pop("planarm_user_laws", None)


def _gains(mod):
    return dict(kp=[400.0, 150.0, 20.0], kd=[40.0, 15.0, 2.0])


@pytest.mark.parametrize("method", ["rk45", "rk4"])
def test_user_pd_equals_the_built_in_pd_in_simulate(user, method):
    mod, _ = user
    circle = planarm.experiments.get("circle").reference
    opts = {"method": method} | ({"control_dt": 1e-3} if method == "rk4" else {})
    ours = planarm.simulate(SEED, mod.UserPD(**_gains(mod)), circle, 2.0, **opts)
    ref = planarm.simulate(SEED, ctl.PD(**_gains(mod)), circle, 2.0, **opts)
    for a in ("q", "qd", "tau"):
        np.testing.assert_allclose(getattr(ours, a), getattr(ref, a), rtol=1e-12, atol=1e-12)
    assert ours.controller["controller"] == "user-pd"


def test_user_law_feedforward_and_limits_act_as_in_the_built_in_loop(user):
    mod, _ = user
    hold = planarm.reference.Setpoint.hold([0.1, 0.2, 0.3])
    res = planarm.simulate(SEED, mod.UserPD(**_gains(mod), ff=[5.0, -100.0, 0.0]), hold, 0.5,
                           torque_limit=[50.0, 20.0, 50.0])
    # the clip acts on the law's output (the feedforward alone exceeds joint 2's limit)
    assert np.max(np.abs(res.tau[:, 1])) <= 20.0 + 1e-12
    assert np.isclose(res.tau[0, 1], -20.0)


def test_user_pd_equals_the_built_in_pd_in_simulate_batch(user):
    mod, _ = user
    circle = planarm.experiments.get("circle").reference
    variations = [Variation(payload=p) for p in (0.0, 0.5, 1.0)]
    mixed = [mod.UserPD(**_gains(mod)), ctl.PD(**_gains(mod)), mod.UserPD(**_gains(mod))]
    ours = planarm.simulate_batch(SEED, mixed, circle, 2.0, variations=variations,
                                  trajectories=True)
    ref = planarm.simulate_batch(SEED, ctl.PD(**_gains(mod)), circle, 2.0,
                                 variations=variations, trajectories=True)
    for key, arr in ref.metrics.items():
        np.testing.assert_allclose(ours.metrics[key], arr, rtol=1e-12, atol=1e-15, err_msg=key)
    np.testing.assert_allclose(ours.q, ref.q, rtol=1e-12, atol=1e-12)
    seq = planarm.simulate_batch(SEED, mixed, circle, 2.0, variations=variations,
                                 parallel=False)
    for key, arr in ref.metrics.items():
        np.testing.assert_allclose(seq.metrics[key], arr, rtol=1e-12, atol=1e-15, err_msg=key)


def test_user_law_in_a_sweep_file_as_module_class(user, tmp_path):
    from planarm.sweep import load_sweep, run_sweep
    from planarm.sweep.db import read_results

    mod, _ = user
    text = textwrap.dedent('''
        [sweep]
        name = "user law"
        experiment = "circle"
        samples = 3
        [experiment]
        t_final = 1.0
        [controllers.mine]
        law = "planarm_user_laws:UserPD"
        [controllers.pd]
        kp = [400.0, 150.0, 20.0]
        kd = [40.0, 15.0, 2.0]
        [parameters.payload]
        distribution = "uniform"
        low = 0.0
        high = 1.0
    ''')
    path = tmp_path / "s.toml"
    path.write_text(text)
    sweep = load_sweep(str(path))
    run_sweep(sweep, str(tmp_path / "s.sqlite"), progress=False)
    df = read_results(str(tmp_path / "s.sqlite"))
    by = {}
    for r in df.to_dict("records"):
        by.setdefault(r["controller"], {})[r["sample"]] = r
    assert set(by) == {"mine", "pd"} and len(by["mine"]) == 3
    for s, r in by["mine"].items():
        assert r["rms_task"] == pytest.approx(by["pd"][s]["rms_task"], rel=1e-12)


def test_a_sweep_of_a_python_compute_law_is_refused_when_read(user):
    # was simulate_batch's "controllers[0]: ... needs compiled controllers" at the run,
    # naming neither the file nor the label
    data = {"sweep": {"experiment": "setpoint"}, "experiment": {"t_final": 0.1},
            "controllers": {"mine": {"law": "planarm_user_laws:PythonPD"}}}
    with pytest.raises(ConfigError, match=re.escape(
            "s.toml: controllers.mine.law: 'planarm_user_laws:PythonPD': PythonPD has no "
            "compiled law (its compute() runs in Python, one run at a time with "
            "planarm.simulate); a sweep runs compiled laws only")):
        planarm.sweep.parse_sweep(data, source="s.toml")


def test_make_and_parameters_take_module_class(user):
    mod, _ = user
    c = ctl.make("planarm_user_laws:UserPD", SEED, kd=1.0)
    assert isinstance(c, mod.UserPD) and c.kd.tolist() == 1.0
    assert list(ctl.parameters("planarm_user_laws:UserPD")) == ["kp", "kd", "ff"]
    with pytest.raises(ConfigError, match="user-pd: kp: expected values >= 0.0"):
        mod.UserPD(kp=-1.0, kd=1.0)
    with pytest.raises(ConfigError, match="cannot import module 'no_such_module_x'"):
        ctl.make("no_such_module_x:Law", SEED)
    with pytest.raises(ConfigError, match="has no 'Nope'"):
        ctl.make("planarm_user_laws:Nope", SEED)


def test_a_nan_torque_is_a_simulation_error_naming_the_law_and_time(user):
    mod, _ = user
    hold = planarm.reference.Setpoint.hold([0.1, 0.2, 0.3])
    for opts in ({"method": "rk45"}, {"method": "rk4"}):
        with pytest.raises(SimulationError, match=r"the torque of the law 'nan-law' stopped "
                                                  r"being finite at t = 0\.5\d* s, joint 2") as e:
            planarm.simulate(SEED, mod.NanLaw(), hold, 1.0, **opts)
        assert e.value.t == pytest.approx(0.5, abs=2e-3)


@pytest.mark.parametrize("cls,what", [("ReturnsValue", "must write tau in place"),
                                      ("NotCompilable", "cannot be compiled")])
def test_a_law_numba_cannot_compile_for_the_signature_is_a_config_error(user, cls, what):
    mod, _ = user
    hold = planarm.reference.Setpoint.hold([0.1, 0.2, 0.3])
    with pytest.raises(ConfigError, match=rf"controller '[a-z]+': its compiled law {cls}\.law"
                                          rf".*{what}"):
        planarm.simulate(SEED, getattr(mod, cls)(), hold, 0.1)
    # evaluated once (Controller.torque, the same compiled code): the same error, not
    # numba's TypingError
    z = np.zeros(3)
    with pytest.raises(ConfigError, match=rf"controller '[a-z]+': its compiled law {cls}\.law"
                                          rf".*{what}"):
        getattr(mod, cls)().torque(SEED, 0.0, z, z, z, z, z)


@pytest.mark.parametrize("kw, msg", [
    (dict(name=3), "Gain: name: expected a name such as 'kp' (a Python identifier"),
    (dict(name="k p"), "Gain: name: expected a name such as 'kp'"),
    (dict(unit=None), "Gain 'kp': unit: expected a str, got None"),
    (dict(kind="x"), "Gain 'kp': kind: expected one of"),
    (dict(default="x"), "Gain 'kp': default: expected a number, numbers, a Rule or None"),
    (dict(default=float("nan")), "Gain 'kp': default: expected finite values, got nan"),
    (dict(default=float("inf")), "Gain 'kp': default: expected finite values, got inf"),
    (dict(lower=float("nan")), "Gain 'kp': lower: expected a finite number, got nan"),
    (dict(strict=1), "Gain 'kp': strict: expected True or False, got 1"),
    (dict(kind="choice"), "Gain 'kp': choices: expected the names a choice gain takes, got none"),
    (dict(kind="choice", choices=("a", "b"), default="c"),
     "Gain 'kp': default: expected one of a, b, got 'c'"),
    (dict(choices=("a",)), "Gain 'kp': choices: only for kind='choice', got kind='joint'"),
])
def test_a_gain_spec_written_wrong_is_a_config_error(kw, msg):
    # were taken, and failed later (or never) where make() or a sweep read them
    args = dict(name="kp", unit="N m/rad", doc="stiffness") | kw
    with pytest.raises(ConfigError, match=re.escape(msg)):
        ctl.Gain(**args)


def test_a_choice_gain_takes_its_choices_as_a_list():
    assert ctl.Gain("mode", "-", "d", kind="choice", choices=["a", "b"],
                    default="a").choices == ("a", "b")


def test_a_gain_may_default_to_inf_where_it_says_so():
    assert ctl.Gain("limit", "rad s", "integral limit", default=float("inf"),
                    finite=False).default_text() == "none (inf)"


@pytest.mark.parametrize("kw, msg", [
    (dict(name=None), "LawSpec: name: expected a short name such as 'my-pd', got None"),
    (dict(title=3), "LawSpec 'x': title: expected a str, got 3"),
    (dict(gains="kp"), "LawSpec 'x': gains: expected a tuple of planarm.controllers.spec.Gain, "
                       "got 'kp'"),
    (dict(gains=(ctl.Gain("kp", "u", "d"), ctl.Gain("kp", "u", "d"))),
     "LawSpec 'x': gains: expected distinct names, got 'kp' twice"),
    (dict(model="yes"), "LawSpec 'x': model: expected True or False, got 'yes'"),
    (dict(task="mode"), "LawSpec 'x': task: expected the name of one of its choice gains"),
    (dict(aliases={"kv": "kd"}), "LawSpec 'x': aliases: expected a dict of old names (not "
                                 "its gains') to its gains' names (none), got {'kv': 'kd'}"),
])
def test_a_law_spec_written_wrong_is_a_config_error(kw, msg):
    args = dict(name="x", title="x", formula="x") | kw
    with pytest.raises(ConfigError, match=re.escape(msg)):
        ctl.LawSpec(**args)


def test_a_spec_lists_its_gains_when_asked_for_another():
    spec = ctl.LawSpec("x", "x", "x", [ctl.Gain("kp", "u", "d")])   # a list is taken
    assert spec.gains == (ctl.Gain("kp", "u", "d"),)
    for ask in (spec.row, spec.gain):
        with pytest.raises(ConfigError, match=re.escape("x: no gain 'kq'; its gains: kp")):
            ask("kq")


@pytest.mark.parametrize("name, what", [(":Good", "module"), ("mylaws:", "class")])
def test_module_class_with_an_empty_part_is_a_config_error(name, what):
    with pytest.raises(ConfigError, match=re.escape(
            f"controller {name!r}: expected 'module:Class' (a module to import and a "
            f"Controller subclass in it), got an empty {what} name")):
        ctl.resolve(name)


def _plain_pd(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    tau[:] = 0.0


@pytest.mark.parametrize("law, got", [(staticmethod(_plain_pd), "function '_plain_pd'"),
                                      (3, "int 3")])
def test_a_law_that_is_not_compiled_is_a_config_error(law, got):
    # forgetting the decorator (was: AttributeError 'function' object has no attribute
    # 'overloads', from deep in the kernels), in simulate, digital control and a batch
    class Plain(ctl.Controller):
        spec = ctl.LawSpec("plain-law", "a law without its decorator", "tau = 0")
    Plain.law = law
    hold = planarm.reference.Setpoint.hold([0.1, 0.2, 0.3])
    msg = (rf"^Plain\.law: expected a numba-compiled function \(decorate it with "
           rf"planarm\.controllers\.law_kernel or numba\.njit\), got {got}$")
    for run in (lambda: planarm.simulate(SEED, Plain(), hold, 0.05),
                lambda: planarm.simulate(SEED, Plain(), hold, 0.05, method="rk4"),
                lambda: planarm.simulate_batch(SEED, [Plain()], hold, 0.05)):
        with pytest.raises(ConfigError, match=msg):
            run()


LAW_SOURCE = '''
def user_pd_law(G, model, t, q, qd, cs, qr, qdr, qddr, z, tlim, tau, zd, w):
    for i in range(q.shape[0]):
        tau[i] = G[0, i] * (qr[i] - q[i]) + G[1, i] * (qdr[i] - qd[i]) + G[2, i]
'''


def _law_from(filename):
    ns = {}
    exec(compile(LAW_SOURCE, filename, "exec"), ns)
    return ns["user_pd_law"]


def test_law_kernel_caches_a_law_defined_in_a_file(user):
    law = ctl.law_kernel(user[0].user_pd.py_func)
    assert law._cache.__class__.__name__ == "FunctionCache"
    assert law.targetoptions["nogil"] and not law.targetoptions["boundscheck"]


def test_law_kernel_compiles_a_law_typed_at_a_prompt_without_caching():
    """numba.njit(cache=True) raises for a function without a file (a plain
    interactive session); law_kernel compiles it for the process instead, and it runs
    as the same law written in a module."""
    import numba

    with pytest.raises(RuntimeError, match="no locator available"):
        numba.njit(cache=True)(_law_from("<stdin>"))
    law = ctl.law_kernel(_law_from("<stdin>"))
    assert law._cache.__class__.__name__ == "NullCache"

    class PromptPD(ctl.Controller):
        spec = ctl.LawSpec(
            "prompt-pd", "PD typed at a prompt", "tau = kp e + kd e' + ff",
            gains=(ctl.Gain("kp", "N m/rad", "stiffness", default=[400.0, 150.0, 20.0]),
                   ctl.Gain("kd", "N m s/rad", "damping", default=[40.0, 15.0, 2.0]),
                   ctl.Gain("ff", "N m", "feedforward", default=0.0, lower=None)),
            model=False)
    PromptPD.law = staticmethod(law)
    ref = planarm.experiments.get("circle").reference
    a = planarm.simulate(SEED, PromptPD(), ref, 0.5, method="rk4", control_dt=1e-3)
    b = planarm.simulate(SEED, ctl.PD(kp=[400.0, 150.0, 20.0], kd=[40.0, 15.0, 2.0]), ref,
                         0.5, method="rk4", control_dt=1e-3)
    assert np.abs(a.q - b.q).max() <= 1e-12


@pytest.mark.parametrize("gain, design, why", [
    ("model", False, "make()'s model argument"),
    ("arm", False, "make()'s arm argument"),
    ("name", False, "an attribute every Controller has"),
    ("pack", False, "an attribute every Controller has"),
    ("spec", False, "an attribute every Controller has"),
    ("wn", True, "a design parameter of make() (the spec has design=True)"),
])
def test_a_gain_named_as_what_a_controller_or_make_has_is_refused(gain, design, why):
    # 'model' was numba-free ValueError "duplicate parameter name"; 'name' replaced the
    # controller's label; 'wn' with design=True was silently taken as the design's wn
    with pytest.raises(ConfigError, match=re.escape(
            f"Clash.spec: gain {gain!r}: expected a name of its own, got {why}")):
        class Clash(ctl.Controller):
            spec = ctl.LawSpec("clash", "c", "f", (ctl.Gain(gain, "u", "d", default=1.0),),
                               design=design, model=False)


def test_wn_is_a_gain_name_where_the_spec_has_no_design():
    class OwnWn(ctl.Controller):
        spec = ctl.LawSpec("ownwn", "c", "f", (ctl.Gain("wn", "rad/s", "d", default=1.0),),
                           model=False)
    assert OwnWn.spec.names == ("wn",)


@pytest.mark.parametrize("fn, msg", [
    (lambda d: 1 / 0, "kp's design rule r failed: ZeroDivisionError: division by zero"),
    (lambda d: "abc", "kp's design rule r gave 'abc'; expected numbers"),
    (lambda d: None, "kp's design rule r gave None; expected numbers"),
])
def test_a_design_rule_that_fails_or_gives_no_numbers_is_a_config_error(fn, msg):
    # were numpy's "ufunc 'isfinite' not supported" TypeError (exit 1 in a sweep)
    class Ruled(ctl.Controller):
        spec = ctl.LawSpec("ruled", "r", "f",
                           (ctl.Gain("kp", "u", "d", default=ctl.Rule("r", fn)),), model=False)
    with pytest.raises(ConfigError, match=re.escape(f"controller 'ruled': {msg}")):
        ctl.make(Ruled, SEED)


def test_a_rule_without_a_function_is_a_config_error():
    with pytest.raises(ConfigError, match=re.escape("Rule 'x': fn: expected a function of a "
                                                    "Design, got None")):
        ctl.Rule("x", None)


def test_an_alias_that_is_a_gains_own_name_is_refused():
    # make(kp=2) then said "give 'kp' or its old name 'kp', not both": never settable
    with pytest.raises(ConfigError, match=re.escape("LawSpec 'x': aliases: expected a dict of "
                                                    "old names (not its gains') to its")):
        ctl.LawSpec("x", "x", "x", (ctl.Gain("kp", "u", "d"),), aliases={"kp": "kp"})


@pytest.mark.parametrize("source, what", [
    ("raise RuntimeError('no hardware')\n", "RuntimeError: no hardware"),
    ("def f(:\n", "SyntaxError: "),
    ("import sys\nsys.exit(3)\n", "SystemExit: 3"),
])
def test_a_module_that_fails_to_import_is_a_config_error(tmp_path, monkeypatch, source, what):
    # only ImportError was caught: the module's own errors were exit 1 "internal error",
    # and sys.exit(3) ended the command with status 3 and no message
    (tmp_path / "brokenlaws.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("brokenlaws", None)
    with pytest.raises(ConfigError, match=re.escape(
            f"controller 'brokenlaws:X': cannot import module 'brokenlaws': {what}")):
        ctl.resolve("brokenlaws:X")
