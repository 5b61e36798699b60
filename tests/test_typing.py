"""The typed API: the PEP 561 marker ships, and the mypy configuration hides no module's
errors beyond the compiled kernels and the documented list of modules not yet checked.

``mypy`` and ``ruff check`` themselves run in ``.ci/run`` before the tests.
"""
import pathlib
import subprocess
import sys
import tomllib
import zipfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "planarm"

#: excluded for good: numba kernels (untyped decorators) and the SymPy-generated closed
#: forms with their generators, all in one private package
KERNELS = {"planarm._kernels", "planarm._kernels.*"}

#: not yet checked: modules edited on other branches when the typed API was started.
#: A module left this list (here and in pyproject.toml) once it was annotated; the
#: last ones (planarm.report and three of its modules) have.
NOT_YET_CHECKED: set[str] = set()


def _mypy_config():
    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["tool"]["mypy"]


def _module_exists(name):
    """Whether a module pattern (``a.b`` or ``a.b.*``) names a file or package under src."""
    parts = name.removesuffix(".*").split(".")
    path = ROOT / "src" / pathlib.Path(*parts)
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def test_py_typed_marker_is_in_the_source_tree():
    marker = SRC / "py.typed"
    assert marker.is_file(), f"expected the PEP 561 marker at {marker}"


def test_py_typed_ships_in_the_wheel(tmp_path):
    """A wheel built from the repository holds planarm/py.typed next to the package."""
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                           "-w", str(tmp_path), str(ROOT)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    wheels = list(tmp_path.glob("planarm-*.whl"))
    assert len(wheels) == 1, f"expected one planarm wheel, got {wheels}"
    names = set(zipfile.ZipFile(wheels[0]).namelist())
    assert "planarm/__init__.py" in names
    assert "planarm/py.typed" in names, sorted(n for n in names if "/" not in n[8:])


def test_mypy_is_strict_on_the_whole_package():
    cfg = _mypy_config()
    assert cfg["strict"] is True
    assert cfg["files"] == ["src/planarm"]
    assert "exclude" not in cfg, "exclude files by module overrides, which are checked here"


def test_only_kernels_and_the_documented_list_have_errors_ignored():
    overrides = _mypy_config().get("overrides", [])
    ignored = set()
    for o in overrides:
        mods = o["module"] if isinstance(o["module"], list) else [o["module"]]
        if o.get("ignore_errors"):
            ignored |= set(mods)
        else:
            # the other overrides are for third-party packages without stubs only
            assert not any(m.startswith("planarm") for m in mods), o
            assert set(o) == {"module", "ignore_missing_imports"}, o
    assert ignored - KERNELS - NOT_YET_CHECKED == set(), \
        "modules whose mypy errors are ignored without being on the documented list"
    assert (KERNELS | NOT_YET_CHECKED) - ignored == set(), \
        "documented as not yet checked but checked: take them off NOT_YET_CHECKED"


def test_untyped_calls_are_allowed_only_into_unchecked_modules():
    """mypy's untyped_calls_exclude names packages by prefix: each entry must be a module
    (or package) whose own errors are ignored, never a checked one."""
    allowed = {m for m in _mypy_config().get("untyped_calls_exclude", [])
               if m.split(".")[0] == "planarm"}
    unchecked = {m.removesuffix(".*") for m in KERNELS | NOT_YET_CHECKED}
    assert allowed - unchecked == set()
    assert "planarm.cli" not in allowed, "a prefix that would cover the checked CLI modules"


@pytest.mark.parametrize("name", sorted(KERNELS | NOT_YET_CHECKED))
def test_every_excluded_module_exists(name):
    """A stale entry would hide nothing but mislead."""
    assert _module_exists(name), f"{name}: listed in the mypy config, but no such module"


def test_ci_runs_ruff_and_mypy_before_the_tests():
    lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]

    def first(prefix):
        hits = [i for i, ln in enumerate(lines) if ln.startswith(prefix)]
        assert hits, f".ci/run: no line starting {prefix!r}"
        return hits[0]

    install = first(".venv/bin/pip install --quiet -e '.[test]'")
    ruff = first(".venv/bin/ruff check src tests benchmarks scripts")
    mypy = first(".venv/bin/mypy")
    tests = first(".venv/bin/python -m pytest")
    assert install < ruff < tests and install < mypy < tests


def test_the_checkers_are_in_the_test_extra():
    with open(ROOT / "pyproject.toml", "rb") as f:
        extra = tomllib.load(f)["project"]["optional-dependencies"]["test"]
    names = {req.split(">")[0].split("=")[0].split("[")[0].strip() for req in extra}
    assert {"mypy", "ruff"} <= names


def test_the_typing_page_lists_the_modules_not_yet_checked():
    """docs/typing.md names each module of NOT_YET_CHECKED (without the planarm. prefix)."""
    text = (ROOT / "docs" / "typing.md").read_text(encoding="utf-8")
    for mod in sorted(NOT_YET_CHECKED):
        name = mod.removeprefix("planarm.").removesuffix(".*")
        assert f"`{name}`" in text, f"docs/typing.md does not list {name}"
