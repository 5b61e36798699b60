"""Helpers shared by the benchmarks (not a benchmark itself).

* :func:`planarm_command`: the ``planarm`` executable of the running interpreter's
  environment (next to ``sys.executable``), so a benchmark run with a venv's Python
  times that venv's planarm;
* :func:`run_timed`: one command in a fresh subprocess with ``NUMBA_CACHE_DIR`` set,
  the whole process timed (wall clock, ``time.perf_counter`` around ``subprocess.run``);
* :func:`verdict` and :func:`load_line`: how goals and the machine's load are printed;
* :func:`circle_sweep` and :func:`toml_text`: a circle sweep's definition (the dict
  ``planarm.sweep.parse_sweep`` takes, or the TOML file ``planarm sweep`` reads).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path


def planarm_command() -> list[str]:
    """``[path]`` of the ``planarm`` script beside ``sys.executable`` (not resolved:
    a venv's ``bin/python`` is a symlink to the base interpreter); ``python -m
    planarm.cli`` when there is none (an interpreter without the script installed)."""
    exe = Path(sys.executable).parent / ("planarm.exe" if os.name == "nt" else "planarm")
    return [str(exe)] if exe.is_file() else [sys.executable, "-m", "planarm.cli"]


@dataclass(frozen=True)
class Timed:
    """A finished subprocess: wall time [s], exit status and its output."""

    wall: float
    returncode: int
    stdout: str
    stderr: str

    @property
    def ok(self) -> bool:
        return self.returncode == 0

    def last_error_line(self) -> str:
        """The last non-empty line of stderr (or of stdout), for a failure message."""
        for text in (self.stderr, self.stdout):
            lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
            if lines:
                return lines[-1]
        return f"exit status {self.returncode}, no output"


def run_timed(args, cache_dir: str, *, cwd=None, env=None, timeout: float = 1800.0) -> Timed:
    """Run ``args`` in a new process with ``NUMBA_CACHE_DIR=cache_dir`` (an empty
    directory: a cold JIT cache, as on a fresh install; one used before: warm) and time
    the whole process. A timeout or a missing executable is returned as a failure
    (status -1), not raised."""
    env = dict(os.environ if env is None else env, NUMBA_CACHE_DIR=str(cache_dir))
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        err = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else (
            exc.stderr or "")
        return Timed(time.perf_counter() - t0, -1, "",
                     err + f"\ntimed out after {timeout:g} s")
    except OSError as exc:
        return Timed(time.perf_counter() - t0, -1, "", f"cannot start {args[0]}: {exc}")
    return Timed(time.perf_counter() - t0, proc.returncode, proc.stdout, proc.stderr)


def verdict(value: float, goal: float, *, at_least: bool = False) -> str:
    """``met`` or ``NOT met`` for ``value <= goal`` (or ``>= goal`` with ``at_least``)."""
    return "met" if (value >= goal if at_least else value <= goal) else "NOT met"


def load_line() -> str:
    return f"load average {os.getloadavg()[0]:.2f} (on {os.cpu_count()} cores)"


def circle_sweep(samples: int, *, t_final: float = 20.0, controllers=("ctc",),
                 parameters=None, batch_size: int = 64, seed: int = 1,
                 name: str = "bench") -> dict:
    """A sweep of the report's circle: digital control at 1 kHz with an RK4 plant
    (``t_final * 1000`` steps per scenario), ``samples`` draws of ``parameters`` for
    each controller (``len(controllers) * samples`` scenarios)."""
    return {
        "sweep": {"name": name, "experiment": "circle", "seed": seed, "samples": samples,
                  "batch_size": batch_size},
        "experiment": {"t_final": t_final},
        "simulation": {"control_dt": 1e-3, "substeps": 1, "dt_out": 0.01},
        "controllers": list(controllers),
        "parameters": dict(parameters or {}),
    }


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"toml_text: expected a number, string, bool or list, got {v!r}")


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_value(k)


def toml_text(data: dict) -> str:
    """TOML for nested dicts of numbers, strings, bools and lists (what a sweep file
    holds): keys before sub-tables at each level, as TOML requires."""
    lines: list[str] = []

    def table(d: dict, path: list[str]) -> None:
        plain = {k: v for k, v in d.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in d.items() if isinstance(v, dict)}
        if path and (plain or not subs):
            lines.append(f"[{'.'.join(map(_toml_key, path))}]")
        lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in plain.items())
        if plain:
            lines.append("")
        for k, v in subs.items():
            table(v, path + [k])

    table(data, [])
    return "\n".join(lines).rstrip() + "\n"
