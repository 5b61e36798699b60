"""Summaries of a results database: per-controller percentiles, box/violin plots, CSV.

A metric name is a column (``rms_task``, ``peak_torque_2``) or a joint metric
(``peak_torque``, ``rms_joint``...), which then means the largest over the
joints of each scenario. Percentiles use NumPy's default (linear
interpolation) over the scenarios that finished; diverged ones are counted in
``failed`` and left out.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from .._files import atomic_write, path_arg
from .._text import csv_cell
from .._validate import shown
from ..errors import ConfigError
from .db import meta_json, read_meta, read_results
from .spec import DEFAULT_METRICS, JOINT_METRICS, METRICS

if TYPE_CHECKING:
    import pandas

    from .._files import StrPath

__all__ = ["Summary", "summarize", "metric_values", "UNITS"]

UNITS = {"rms_task": "m", "max_task": "m", "final_task": "m", "effort": "N^2 m^2 s",
         "chattering": "N m/s", "rms_joint": "rad", "max_joint": "rad", "final_joint": "rad",
         "peak_torque": "N m"}
STATS = ("p50", "p95", "max")


def _unit(metric: str) -> str:
    base = metric if metric in UNITS else metric.rpartition("_")[0]
    return UNITS.get(base, "")


def _numeric(column: Any) -> bool:
    """Whether every value of a column converts to float64."""
    try:
        column.to_numpy(dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return True


def metric_values(df: pandas.DataFrame, metric: str) -> NDArray[np.float64]:
    """One value per row of ``df``: the column, or for a joint metric the max over joints."""
    out: NDArray[np.float64]
    cols = [metric] if metric in df.columns else []
    if not cols and metric in JOINT_METRICS:
        cols = sorted((c for c in df.columns if c.startswith(metric + "_")
                       and c[len(metric) + 1:].isdigit()), key=lambda c: int(c.rpartition("_")[2]))
    if cols:
        try:
            values = df[cols].to_numpy(dtype=np.float64)
        except (TypeError, ValueError):   # a column edited by hand, or written by another tool
            bad = next(c for c in cols if not _numeric(df[c]))
            raise ConfigError(f"metrics: the database's column {bad!r} holds values that are "
                              f"not numbers (a damaged or hand-edited database)") from None
        out = values[:, 0] if metric in df.columns else values.max(axis=1)
        return out
    have = [c for c in df.columns if c.partition("_")[0] in {m.partition("_")[0] for m in METRICS}]
    raise ConfigError(f"metrics: no metric {metric!r} in the database; it has "
                      f"{', '.join(have) or 'no metric columns yet'}")


@dataclass(frozen=True, eq=False)
class Summary:
    """Per-controller statistics of a sweep's metrics.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per (controller, metric): ``n``, ``failed``, ``p50``, ``p95``,
        ``max``, ``mean``.
    frame : pandas.DataFrame
        Every scenario row (what :func:`planarm.sweep.read_results` returns).
    metrics : tuple of str
    controllers : tuple of str
    meta : dict

    Examples
    --------
    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                               "metrics": ["rms_task"]},
    ...                     "experiment": {"t_final": 0.5},
    ...                     "controllers": {"pd": {}, "ctc": {}},
    ...                     "parameters": {"payload": {"values": [0.0, 1.0]}}})
    >>> db = os.path.join(tempfile.mkdtemp(), "demo.sqlite")
    >>> run = sw.run_sweep(s, db)
    >>> summ = sw.summarize(db)
    >>> summ.controllers, summ.metrics
    (('pd', 'ctc'), ('rms_task',))
    >>> summ.table.columns.tolist()[:3]
    ['controller', 'metric', 'n']
    """

    table: pandas.DataFrame
    frame: pandas.DataFrame
    metrics: tuple[str, ...]
    controllers: tuple[str, ...]
    meta: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"sweep": self.meta.get("name"),
                               "sweep_sha256": self.meta.get("sweep_sha256"),
                               "scenarios": int(len(self.frame)), "controllers": {}}
        for r in self.table.itertuples(index=False):
            c = out["controllers"].setdefault(r.controller, {})
            c[r.metric] = {"n": int(r.n), "failed": int(r.failed), "p50": _f(r.p50),
                           "p95": _f(r.p95), "max": _f(r.max), "mean": _f(r.mean)}
        return out

    def text(self) -> str:
        df = self.frame
        versions = sorted(set(df["planarm_version"])) if len(df) else []
        lines = [f"{self.meta.get('name', '?')}: {len(df)} scenarios, "
                 f"{len(self.controllers)} controllers, sweep sha256 "
                 f"{self.meta.get('sweep_sha256', '?')[:12]}, planarm "
                 f"{', '.join(versions) or '-'}"]
        width = max([10] + [len(c) for c in self.controllers])
        for m in self.metrics:
            unit = _unit(m)
            lines.append("")
            lines.append(f"{m}" + (f" [{unit}]" if unit else "")
                         + (" (max over joints)" if m in JOINT_METRICS else ""))
            lines.append(f"  {'controller':<{width}} {'n':>6} {'failed':>6} "
                         + " ".join(f"{s:>11}" for s in STATS))
            sub = self.table[self.table["metric"] == m]
            for r in sub.itertuples(index=False):
                lines.append(f"  {r.controller:<{width}} {r.n:>6d} {r.failed:>6d} "
                             + " ".join(f"{_g(getattr(r, s)):>11}" for s in STATS))
        return "\n".join(lines)

    def to_csv(self, path: StrPath) -> None:
        """The table as CSV; a label a spreadsheet would run as a formula (``=1+2``,
        ``@SUM(...)``, ``-x``) is written with a leading ``'`` (OWASP's advice), and
        cells are quoted as CSV quotes them."""
        table = self.table.copy()
        for col in ("controller", "metric"):
            table[col] = [csv_cell(str(v)) for v in table[col]]
        atomic_write(path, lambda p: table.to_csv(p, index=False, float_format="%.10g"))

    def plot(self, *, figsize: tuple[float, float] | None = None) -> Figure:
        """Violins (distribution) with boxes (quartiles, whiskers at 1.5 IQR) per
        controller, one panel per metric; log scale when a metric spans > 2 decades."""
        k = len(self.metrics)
        fig = Figure(figsize=figsize or (4.2 * k, 3.8), layout="constrained")
        axs = np.atleast_1d(fig.subplots(1, k))
        ok = self.frame[self.frame["status"] == 0]
        for ax, m in zip(axs, self.metrics):
            data = []
            for c in self.controllers:
                v = metric_values(ok[ok["controller"] == c], m)
                data.append(v[np.isfinite(v)])
            pos = [i + 1 for i, d in enumerate(data) if d.size]
            filled = [d for d in data if d.size]
            log = False
            if filled:
                allv = np.concatenate(filled)
                pos_v = allv[allv > 0]
                log = bool(allv.size and np.all(allv > 0) and pos_v.max() / pos_v.min() > 100)
                vals = [np.log10(d) for d in filled] if log else filled
                varying = [i for i, d in enumerate(vals) if np.ptp(d) > 0]
                if varying:
                    parts = ax.violinplot([vals[i] for i in varying],
                                          positions=[pos[i] for i in varying],
                                          showextrema=False, widths=0.8)
                    for body in parts["bodies"]:
                        body.set_alpha(0.35)
                ax.boxplot(vals, positions=pos, widths=0.25, showfliers=True,
                           flierprops={"markersize": 2, "alpha": 0.4})
            ax.set_xticks(range(1, len(self.controllers) + 1), self.controllers)
            unit = _unit(m)
            label = m + (f" [{unit}]" if unit else "")
            ax.set_ylabel(f"log10 {label}" if log else label)
            ax.set_title(m + (" (max over joints)" if m in JOINT_METRICS else ""),
                         fontsize="medium")
            ax.grid(True, axis="y", alpha=0.3)
        fig.suptitle(f"{self.meta.get('name', '')}: {len(self.frame)} scenarios")
        return fig


def _f(x: float) -> float | None:
    return None if x is None or x != x else float(x)


def _g(x: float) -> str:
    return "-" if x is None or x != x else f"{x:.4g}"


def summarize(path: StrPath, metrics: str | Sequence[str] | None = None) -> Summary:
    """Per-controller ``p50, p95, max`` (and ``n``, ``failed``, ``mean``) of ``metrics``
    (default the sweep file's ``sweep.metrics``) from a results database.

    Examples
    --------
    The percentiles are those of the rows :func:`planarm.sweep.read_results` reads:

    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                               "metrics": ["rms_task"]},
    ...                     "experiment": {"t_final": 0.5},
    ...                     "controllers": {"pd": {}, "ctc": {}},
    ...                     "parameters": {"payload": {"values": [0.0, 1.0]}}})
    >>> db = os.path.join(tempfile.mkdtemp(), "demo.sqlite")
    >>> run = sw.run_sweep(s, db)
    >>> summ = sw.summarize(db)
    >>> df = sw.read_results(db)
    >>> row = summ.table[(summ.table.controller == "ctc") & (summ.table.metric == "rms_task")]
    >>> bool(abs(row["max"].iloc[0] - df[df.controller == "ctc"].rms_task.max()) < 1e-15)
    True
    """
    import pandas as pd

    path = path_arg("summarize: path", path)
    if not (metrics is None or isinstance(metrics, str) or (
            isinstance(metrics, (list, tuple)) and all(isinstance(m, str) for m in metrics))):
        raise ConfigError(f"metrics: expected metric names (a list of str, or one str of "
                          f"comma-separated names), got {shown(metrics)}")
    meta = read_meta(path)
    df = read_results(path)
    if not len(df):
        raise ConfigError(f"{path}: no scenario rows in the results database: the sweep "
                          f"that made it stopped or failed before its first chunk was "
                          f"written; run the sweep (again) to compute them")
    if metrics is None:
        metrics = meta_json(meta, "metrics", list(DEFAULT_METRICS))
    elif isinstance(metrics, str):
        metrics = [m.strip() for m in metrics.split(",") if m.strip()]
    if not metrics:
        raise ConfigError("metrics: expected at least one metric name")
    order = [c[0] if isinstance(c, list) else c for c in meta_json(meta, "controllers", [])]
    controllers = [c for c in order if c in set(df["controller"])]
    controllers += sorted(set(df["controller"]) - set(controllers))
    rows: list[tuple[Any, ...]] = []
    ok_mask = (df["status"] == 0).to_numpy()
    for m in metrics:
        vals = metric_values(df, m)
        for c in controllers:
            sel = (df["controller"] == c).to_numpy()
            v = vals[sel & ok_mask]
            v = v[np.isfinite(v)]
            failed = int(np.sum(sel & ~ok_mask))
            if v.size:
                p50, p95 = np.percentile(v, [50, 95])
                rows.append((c, m, int(v.size), failed, float(p50), float(p95),
                             float(v.max()), float(v.mean())))
            else:
                rows.append((c, m, 0, failed, np.nan, np.nan, np.nan, np.nan))
    table = pd.DataFrame(rows, columns=["controller", "metric", "n", "failed", "p50", "p95",
                                        "max", "mean"])
    return Summary(table, df, tuple(metrics), tuple(controllers), meta)


def write(summary: Summary, out_dir: StrPath, *, plots: bool = True) -> list[str]:
    """``summary.csv`` and ``summary.png`` in ``out_dir``; returns the paths."""
    os.makedirs(out_dir, exist_ok=True)
    paths = [os.path.join(out_dir, "summary.csv")]
    summary.to_csv(paths[0])
    if plots:
        fig = summary.plot()
        png = os.path.join(out_dir, "summary.png")
        atomic_write(png, lambda p: fig.savefig(p, dpi=110, format="png"))
        paths.append(png)
    return paths
