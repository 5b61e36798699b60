"""Robustness studies at scale: batched Monte Carlo and parameter sweeps.

=====================  ==================================================================
:mod:`.spec`           sweep files (TOML): grids, distributions, seeds, scenario ids
:mod:`.db`             the SQLite results database (one row per scenario, resumable)
:mod:`.engines`        running chunks on this machine or on a Dask cluster
:mod:`.summary`        per-controller percentiles, box/violin plots, CSV
:mod:`.tune`           gain tuning on the batched kernel; the gains file
=====================  ==================================================================

Command line::

    planarm sweep FILE.toml --db results.sqlite [--engine local|dask]
                  [--scheduler tcp://HOST:8786] [--workers N] [--batch-size N]
                  [--samples N] [--set KEY=VALUE]
    planarm sweep summary results.sqlite [--metrics rms_task,peak_torque] [--out DIR]
    planarm tune FILE.toml --out gains.toml [--method es|de]

From Python::

    import planarm.sweep as sw
    s = sw.load_sweep("examples/robustness.toml", samples=10)
    sw.run_sweep(s, "results.sqlite")
    print(sw.summarize("results.sqlite").text())
    df = sw.read_results("results.sqlite")          # a pandas DataFrame, one row per scenario
"""

from __future__ import annotations

__all__ = ["load_sweep", "parse_sweep", "Sweep", "Scenario", "Parameter", "run_sweep",
           "SweepRun", "run_chunk", "Job", "ResultsDB", "read_results", "read_meta",
           "summarize", "Summary", "load_tune", "tune_gains", "TuneResult", "read_gains",
           "write_gains", "METRICS", "VARIATION_FIELDS", "ENGINES"]

#: public name -> submodule; imported on first use, so `planarm --help` stays fast
_LAZY = {"load_sweep": "spec", "parse_sweep": "spec", "Sweep": "spec", "Scenario": "spec",
         "Parameter": "spec", "METRICS": "spec", "VARIATION_FIELDS": "spec",
         "run_sweep": "engines", "SweepRun": "engines", "run_chunk": "engines",
         "Job": "engines", "ENGINES": "engines", "ResultsDB": "db", "read_results": "db",
         "read_meta": "db", "summarize": "summary", "Summary": "summary",
         "load_tune": "tune", "tune_gains": "tune", "TuneResult": "tune", "read_gains": "tune",
         "write_gains": "tune"}


def __getattr__(name: str) -> object:
    import importlib

    if name in _LAZY:
        mod = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(mod, name)
    if name in ("spec", "db", "engines", "summary", "tune"):
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
