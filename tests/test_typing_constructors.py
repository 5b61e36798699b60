"""Typed constructors: the ``__init__`` that mypy reads for a dataclass whose
``__post_init__`` converts its array_like arguments (declared under ``TYPE_CHECKING``:
PlanarArm in planarm/model.py, the references in planarm/reference.py) agrees with the
dataclass's fields, and a user's code type-checks against it."""
import ast
import dataclasses
import inspect
import pathlib
import subprocess
import sys
import textwrap

import pytest

from planarm import reference
from planarm.model import PlanarArm

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "planarm"

#: (source file, class) of every dataclass with a typed constructor
TYPED_INITS = [("model.py", PlanarArm), ("reference.py", reference.Setpoint),
               ("reference.py", reference.JointTrajectory),
               ("reference.py", reference.PolyTrajectory),
               ("reference.py", reference.TaskPath)]


def _typed_init(source, name):
    """The ``def __init__`` inside ``if TYPE_CHECKING:`` in the body of class ``name``."""
    tree = ast.parse((SRC / source).read_text(encoding="utf-8"))
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == name)
    blocks = [n for n in cls.body if isinstance(n, ast.If)
              and isinstance(n.test, ast.Name) and n.test.id == "TYPE_CHECKING"]
    assert len(blocks) == 1, f"expected one `if TYPE_CHECKING:` block in {name}"
    inits = [n for n in blocks[0].body if isinstance(n, ast.FunctionDef)
             and n.name == "__init__"]
    assert len(inits) == 1, f"expected the typed __init__ in {name}'s TYPE_CHECKING block"
    return inits[0]


@pytest.mark.parametrize("source, cls", TYPED_INITS, ids=[c.__name__ for _, c in TYPED_INITS])
def test_typed_init_names_the_fields_in_order_with_their_defaults(source, cls):
    args = _typed_init(source, cls.__name__).args
    assert args.args[0].arg == "self"
    assert not (args.kwonlyargs or args.vararg or args.kwarg or args.posonlyargs)
    names = [a.arg for a in args.args[1:]]
    runtime = inspect.signature(cls.__init__).parameters
    fields = [f.name for f in dataclasses.fields(cls) if f.init]
    assert names == fields == list(runtime)[1:]
    defaults = dict(zip(names[len(names) - len(args.defaults):],
                        (ast.literal_eval(d) for d in args.defaults)))
    want = {name: p.default for name, p in runtime.items()
            if p.default is not inspect.Parameter.empty}
    assert defaults == want


def test_runtime_fields_are_unchanged_by_the_type_checking_block():
    """Nothing of the TYPE_CHECKING block exists at run time: no _params field."""
    names = [f.name for f in dataclasses.fields(PlanarArm)]
    assert names == ["lengths", "masses", "com", "inertia", "gravity", "name",
                     "q_min", "q_max", "qd_max", "tau_max"]
    arm = PlanarArm([1.0, 0.5], [1.0, 1.0])
    assert arm.params.shape == (4, 2) and not arm.params.flags.writeable


def test_user_code_type_checks_against_the_constructors(tmp_path):
    """mypy --strict accepts lists for the arrays and reads the fields as float64 arrays
    (PlanarArm's not optional), and refuses a string for gravity and an unknown elbow,
    naming the argument."""
    snippet = tmp_path / "user.py"
    snippet.write_text(textwrap.dedent("""\
        import numpy as np
        from numpy.typing import NDArray
        import planarm
        from planarm.reference import JointTrajectory, Setpoint, TaskPath, quintic

        arm = planarm.PlanarArm([1.0, 0.5], [1.0, 1.0], q_max=2.0, tau_max=(5.0, 3.0))
        total: NDArray[np.float64] = arm.com + arm.inertia + arm.q_max - arm.q_min
        reveal_type(arm.tau_max)
        other = arm.replace(masses=[2.0, 2.0])
        bad = planarm.PlanarArm([1.0], [1.0], gravity="9.81")
        s = Setpoint([0.1, 0.2])
        reveal_type(s.q_d)
        j = JointTrajectory([0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]], bc="natural")
        path = TaskPath([0.0, 1.0], np.zeros((1, 2, 3)), elbow="sideways")
        poly = quintic([0.0, 0.0], [1.0, 0.5], 2.0, vmax=[1.0, 1.0])
        ends: NDArray[np.float64] = poly.breaks + j.t
        """), encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                           "--cache-dir", str(tmp_path / "cache"), snippet.name],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    out = proc.stdout
    assert proc.returncode == 1, out + proc.stderr
    lines = {int(ln.split(":")[1]): ln for ln in out.splitlines()
             if ln.startswith("user.py:")}
    assert sorted(lines) == [8, 10, 12, 14], out
    for k in (8, 12):
        assert "note: Revealed type is" in lines[k], out
        assert "numpy.dtype[numpy.float64]" in lines[k] and "None" not in lines[k], out
    assert "error: Argument \"gravity\" to \"PlanarArm\"" in lines[10], out
    assert "error: Argument \"elbow\" to \"TaskPath\"" in lines[14], out
    assert all("[arg-type]" in lines[k] for k in (10, 14)), out
