"""PlanarArm's typed constructor: the ``__init__`` that mypy reads (declared under
``TYPE_CHECKING`` in planarm/model.py, taking array_like values) agrees with the
dataclass's fields, and a user's code type-checks against it."""
import ast
import dataclasses
import inspect
import pathlib
import subprocess
import sys
import textwrap

from planarm.model import PlanarArm

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODEL = ROOT / "src" / "planarm" / "model.py"


def _typed_init():
    """The ``def __init__`` inside ``if TYPE_CHECKING:`` in PlanarArm's body."""
    tree = ast.parse(MODEL.read_text(encoding="utf-8"))
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "PlanarArm")
    blocks = [n for n in cls.body if isinstance(n, ast.If)
              and isinstance(n.test, ast.Name) and n.test.id == "TYPE_CHECKING"]
    assert len(blocks) == 1, "expected one `if TYPE_CHECKING:` block in PlanarArm"
    inits = [n for n in blocks[0].body if isinstance(n, ast.FunctionDef)
             and n.name == "__init__"]
    assert len(inits) == 1, "expected the typed __init__ in PlanarArm's TYPE_CHECKING block"
    return inits[0]


def test_typed_init_names_the_fields_in_order_with_their_defaults():
    init = _typed_init()
    args = init.args
    assert args.args[0].arg == "self"
    names = [a.arg for a in args.args[1:]]
    runtime = inspect.signature(PlanarArm.__init__).parameters
    fields = [f.name for f in dataclasses.fields(PlanarArm) if f.init]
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


def test_user_code_type_checks_against_the_constructor(tmp_path):
    """mypy --strict accepts lists for the arrays and reads the fields as float64 arrays
    (not optional), and refuses a string for gravity, naming the argument."""
    snippet = tmp_path / "user.py"
    snippet.write_text(textwrap.dedent("""\
        import numpy as np
        from numpy.typing import NDArray
        import planarm

        arm = planarm.PlanarArm([1.0, 0.5], [1.0, 1.0], q_max=2.0, tau_max=(5.0, 3.0))
        total: NDArray[np.float64] = arm.com + arm.inertia + arm.q_max - arm.q_min
        reveal_type(arm.tau_max)
        other = arm.replace(masses=[2.0, 2.0])
        bad = planarm.PlanarArm([1.0], [1.0], gravity="9.81")
        """), encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                           "--cache-dir", str(tmp_path / "cache"), snippet.name],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    out = proc.stdout
    assert proc.returncode == 1, out + proc.stderr
    lines = [ln for ln in out.splitlines() if ln.startswith("user.py:")]
    assert len(lines) == 2, out
    assert "user.py:7: note: Revealed type is" in lines[0], out
    assert "numpy.dtype[numpy.float64]" in lines[0] and "None" not in lines[0], out
    assert "user.py:9: error: Argument \"gravity\" to \"PlanarArm\"" in lines[1], out
    assert "[arg-type]" in lines[1], out
