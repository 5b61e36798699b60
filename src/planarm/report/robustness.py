"""The report page's robustness section: does sliding mode hold up under model error?

The report claims that sliding mode is "robust to model uncertainties" but simulates
only the nominal arm. This section reads a sweep's results database (one written by
``planarm sweep examples/robustness.toml``, or the reduced study :data:`STUDY` run by
``planarm reproduce --robustness N``) and shows, per controller, the distribution of
task-space RMS error, peak torque and chattering, with a verdict written from them.
"""

from __future__ import annotations

import html
import os
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validate import integer
from ..errors import ConfigError
from ..sweep.spec import MAX_SCENARIOS
from .figures import Draw, FigureSpec
from .printed import NAMES
from .tables import Table

if TYPE_CHECKING:
    import pandas
    from matplotlib.figure import Figure

    from ..model import PlanarArm

__all__ = ["STUDY", "REDUCED", "run_robustness", "start_robustness", "RobustnessJob",
           "robustness_section", "kernels_cached"]

#: scenarios per controller of the reduced study ``planarm reproduce`` runs by default
#: (4 controllers: 200 scenarios; the full study of examples/robustness.toml: 1,000 each)
REDUCED = 50
#: scenarios per controller of the full study (examples/robustness.toml)
STUDY_FULL = 1000

#: the robustness study of examples/robustness.toml (its first four controllers), as a
#: table for planarm.sweep.parse_sweep: the report's circle, an unknown payload of
#: 0..2 kg and +-20 % link-mass errors; ``samples`` per controller is set by the caller
STUDY: dict[str, Any] = {
    "sweep": {"name": "robustness (reproduce)", "experiment": "circle", "seed": 20240611,
              "metrics": ["rms_task", "peak_torque", "chattering"], "batch_size": 64},
    "simulation": {"control_dt": 0.001, "substeps": 1, "dt_out": 0.01},
    "controllers": {"ctc": {}, "smc": {}, "pdg": {}, "pid": {}},
    "parameters": {
        "payload": {"distribution": "uniform", "low": 0.0, "high": 2.0},
        "mass_scale": {"distribution": "uniform", "low": 0.8, "high": 1.2, "per_link": True},
    },
}


def run_robustness(db_path: str, samples: int, *, arm: PlanarArm | None = None,
                   progress: bool = False, workers: int | None = None) -> str:
    """Run :data:`STUDY` with ``samples`` scenarios per controller into ``db_path``
    (resuming it if present; ``workers`` threads, default all cores); returns
    ``db_path``."""
    from ..sweep.engines import run_sweep
    from ..sweep.spec import parse_sweep

    study, kw = _parse_args(samples, arm)
    run_sweep(parse_sweep(study, **kw), db_path, progress=progress, workers=workers)
    return db_path


def kernels_cached() -> bool:
    """Whether numba's cache holds the rk4 loop and the laws the study runs (so that a
    process started now loads them and compiles nothing)."""
    from .._kernels import warm
    from ..controllers import CONTROLLERS

    # cold("rk4_batch") counts the loop's run (by address) too
    return not warm.cold("rk4_batch") and not any(
        warm.cold(CONTROLLERS[c].kernel().dispatcher) for c in STUDY["controllers"])


def _background_workers() -> int:
    """Threads of the background study: the cores but one, which the caller uses."""
    from .._fork import cores

    return max(1, cores() - 1)


#: the most scenarios per controller the study takes: a sweep's limit over its controllers
MAX_SAMPLES = MAX_SCENARIOS // len(STUDY["controllers"])


def _parse_args(samples: int, arm: PlanarArm | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """:func:`planarm.sweep.parse_sweep`'s arguments for :data:`STUDY`: the table and
    the keywords; ``samples`` checked here, before a background process starts."""
    samples = integer("samples", samples, minimum=0)   # 0: the sweep itself refuses it
    if samples > MAX_SAMPLES:
        raise ConfigError(f"samples: expected at most {MAX_SAMPLES:,} scenarios per "
                          f"controller (the study's {len(STUDY['controllers'])} controllers "
                          f"x samples within a sweep's limit of {MAX_SCENARIOS:,}), got "
                          f"{samples:,}")
    return STUDY, {"source": "planarm.report.robustness.STUDY", "arm": arm,
                   "samples": samples}


#: what the background process runs: the caller's sys.path, then what
#: run_robustness runs, from planarm.sweep alone (not this module, whose package
#: imports matplotlib: half a second of CPU the sweep does not need)
_BOOT = ("import pickle, sys; sys.path[:], args, db, w = pickle.load(sys.stdin.buffer); "
         "from planarm.sweep import parse_sweep, run_sweep; "
         "run_sweep(parse_sweep(args[0], **args[1]), db, workers=w)")


class RobustnessJob:
    """:func:`run_robustness` running in a background process (see
    :func:`start_robustness`); :meth:`wait` returns the database path."""

    def __init__(self, db_path: str, samples: int, arm: PlanarArm | None = None) -> None:
        import pickle
        import subprocess
        import sys

        from .. import _fork

        args = _parse_args(samples, arm)   # before anything is written
        self.db_path = db_path
        self.samples = int(args[1]["samples"])
        self._err = open(f"{db_path}.log", "w+b")
        workers = _background_workers()
        self.proc: subprocess.Popen[bytes] | _fork.Child
        if _fork.available():   # forked: planarm imported and its kernels loaded already
            def run(jobs: object, answers: object) -> None:
                run_robustness(db_path, self.samples, arm=arm, workers=workers)

            try:
                with open(os.devnull, "wb") as null:
                    self.proc = _fork.Child(run, stdout_fd=null.fileno(),
                                            stderr_fd=self._err.fileno())
            except OSError:   # no fork (memory, process limit): a new interpreter may start
                pass
            else:
                self.proc.stdin.close()
                self.proc.stdout.close()
                return
        self.proc = subprocess.Popen([sys.executable, "-c", _BOOT], stdin=subprocess.PIPE,
                                     stdout=subprocess.DEVNULL, stderr=self._err)
        assert self.proc.stdin is not None      # stdin=PIPE
        try:
            pickle.dump((list(sys.path), args, db_path, workers), self.proc.stdin)
            self.proc.stdin.close()
        except BrokenPipeError:   # it died at once: wait() reports why
            pass

    def wait(self) -> str:
        rc = self.proc.wait()
        self._err.seek(0)
        err = self._err.read().decode("utf-8", "replace").strip()
        self._err.close()
        os.remove(self._err.name)
        if rc != 0:
            last = err.splitlines()[-1] if err else f"exit status {rc}"
            raise RuntimeError(f"robustness study ({self.samples} scenarios per controller, "
                               f"{self.db_path}) failed: {last}")
        return self.db_path

    def cancel(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        if not self._err.closed:
            self._err.close()
            os.remove(self._err.name)


def start_robustness(db_path: str | os.PathLike[str], samples: int, *,
                     arm: PlanarArm | None = None) -> RobustnessJob:
    """Start :func:`run_robustness` in a background process, so that it runs while the
    caller runs the study (on a machine with two cores or more, the study's single
    thread leaves one free); ``.wait()`` returns ``db_path`` or raises a
    ``RuntimeError`` with the process's last error line. The process is forked from
    this one where that is safe (:func:`planarm._fork.available`: it starts with
    planarm imported and the laws this process has loaded), else a new interpreter;
    it runs on all cores but one (the caller's)."""
    return RobustnessJob(os.fspath(db_path), samples, arm)


def _box(frame: pandas.DataFrame, metrics: list[str], controllers: list[str]) -> Draw:
    from ..sweep.summary import metric_values
    from .figures import _log_y, _new

    def draw() -> Figure:
        fig = _new((3.4 * len(metrics), 3.4))
        axs = np.atleast_1d(fig.subplots(1, len(metrics)))
        ok = (frame["status"] == 0).to_numpy()
        for ax, m in zip(axs, metrics):
            vals = metric_values(frame, m)
            data = [vals[ok & (frame["controller"] == c).to_numpy()] for c in controllers]
            ax.boxplot(data, showfliers=True)
            ax.set_xticks(range(1, len(controllers) + 1),
                          [NAMES.get(c, c) for c in controllers], rotation=20)
            if m in ("rms_task", "chattering"):
                _log_y(ax)
            ax.set_title(m)
        fig.suptitle("distribution over the scenarios")
        return fig
    return draw


def robustness_section(db_path: str) -> tuple[str, list[Table], list[FigureSpec]]:
    """(html, tables, figure specs) of the section, from a results database."""
    from ..sweep.summary import summarize

    summ = summarize(db_path)
    t = summ.table
    metrics = list(summ.metrics)
    controllers = list(summ.controllers)
    rows: list[list[str | float | None]] = []
    for c in controllers:
        for m in metrics:
            r = t[(t["controller"] == c) & (t["metric"] == m)].iloc[0]
            rows.append([NAMES.get(c, c), m, int(r["n"]), int(r["failed"]), float(r["p50"]),
                         float(r["p95"]), float(r["max"])])
    table = Table("robustness", "Robustness: task-space RMS [m], peak torque [N m] and "
                  "chattering [N m/s] over the scenarios",
                  ["controller", "metric", "scenarios", "diverged", "p50", "p95", "max"], rows,
                  digits=4, sig=True)

    def stat(c: str, m: str, s: str) -> float:
        r = t[(t["controller"] == c) & (t["metric"] == m)]
        return float(r[s].iloc[0]) if len(r) else np.nan

    verdict = ""
    if "smc" in controllers and "rms_task" in metrics:
        p95 = {c: stat(c, "rms_task", "p95") for c in controllers}
        best = min(p95, key=lambda c: p95[c] if np.isfinite(p95[c]) else np.inf)
        others = [c for c in controllers if c != "smc"]
        worse = [c for c in others if p95["smc"] > p95[c]]
        holds = not worse
        verdict = (
            f"At the 95th percentile of task-space RMS error, sliding mode reaches "
            f"{p95['smc']:.3g} m; " + ", ".join(f"{NAMES.get(c, c)} {p95[c]:.3g} m"
                                                 for c in others) + ". "
            + ("The report's claim holds in this study: sliding mode has the smallest "
               "error under these model errors" if holds else
               "The report's claim does not hold as stated: "
               f"{', '.join(NAMES.get(c, c) for c in worse)} "
               f"{'does' if len(worse) == 1 else 'do'} better than sliding mode")
            + (f" (best: {NAMES.get(best, best)})." if not holds else ".")
            + (f" Its price: median chattering {stat('smc', 'chattering', 'p50'):.3g} N m/s "
               f"against {min(stat(c, 'chattering', 'p50') for c in others):.3g} N m/s for "
               f"the smoothest other law." if "chattering" in metrics else ""))
    table.verdict = verdict
    n = int(np.nanmax([r[2] for r in rows])) if rows else 0
    fig = FigureSpec("robustness_box", "Distributions over the scenarios (box: quartiles; "
                     "whiskers: 1.5 IQR; points: outliers).",
                     _box(summ.frame, metrics, controllers), "robustness")
    intro = (f'<p class="note">{n} scenarios per controller on the report\'s circle: an '
             f"unknown payload and link-mass errors drawn from the study's distributions "
             f"(database <code>{html.escape(os.path.basename(db_path))}</code>; digital "
             f"control at 1 kHz). The controllers are designed on the nominal arm."
             + (f" A reduced study: the full one (examples/robustness.toml) has "
                f"{STUDY_FULL} per controller." if n < STUDY_FULL else "") + "</p>")
    return intro, [table], [fig]
