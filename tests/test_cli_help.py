"""``planarm --help`` and the subcommands' help: the entry points work and the lists of
names in the help come from the library's registries."""

from __future__ import annotations

import contextlib
import io
import re
import subprocess
import sys

import pytest

import planarm
from planarm import cli

COMMANDS = ("info", "fk", "ik", "dynamics", "derive", "run", "reproduce", "validate",
            "sweep", "tune", "workspace", "identify", "excitation", "docs")


def _help(*argv) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as exc:
        cli.main([*argv, "--help"])
    assert exc.value.code == 0
    return out.getvalue()


def test_python_m_planarm_cli_help():
    p = subprocess.run([sys.executable, "-m", "planarm.cli", "--help"], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("usage: planarm ") and p.stderr == ""
    listed = re.findall(r"^    (\w+)\s", p.stdout, flags=re.M)
    assert tuple(listed) == COMMANDS


def test_every_command_has_help():
    for name in COMMANDS:
        text = _help(name)
        assert text.startswith(f"usage: planarm {name} ") and "--arm FILE" in text


def _flat(text: str) -> str:
    return " ".join(text.split())


def test_run_help_lists_every_controller_and_experiment():
    text = _flat(_help("run"))
    names = list(planarm.controllers.CONTROLLERS)
    assert ", ".join(names[:-1]) + " or " + names[-1] in text
    names = list(planarm.experiments.EXPERIMENTS)
    assert ", ".join(names[:-1]) + " or " + names[-1] in text


def test_sweep_help_lists_every_engine():
    from planarm.sweep.engines import ENGINES

    assert "--engine {" + ",".join(ENGINES) + "}" in _help("sweep")
