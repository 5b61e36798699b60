"""The results database: one SQLite file, one row per scenario.

Tables
------
``scenarios``
    ``scenario_id`` (primary key), ``controller`` (label), ``law``, ``grid``
    (grid point index), ``sample``, ``seed``, ``status`` (0 ok, else the
    simulation diverged and the metrics are NULL), ``fail_time`` [s],
    ``planarm_version``, ``sweep_sha256``, ``definition`` (the scenario's JSON,
    enough to rerun it), then one column per parameter (``payload``,
    ``mass_scale_1``...) and per metric (``rms_task``, ``peak_torque_1``...).
``meta``
    ``key, value``: the sweep's name, file, SHA-256 and text, the arm, the
    experiment overrides, the default metrics.

Rows are written a chunk at a time in one transaction (``BEGIN IMMEDIATE ...
COMMIT``), in WAL mode: a process killed at any moment leaves every chunk either
fully written or absent, and readers (pandas, ``summary``) never block the
writer. ``scenario_id`` is the primary key and rows are inserted with ``INSERT
OR IGNORE``, so a scenario is never stored twice.

Reading it with pandas::

    import sqlite3, pandas as pd
    df = pd.read_sql("SELECT * FROM scenarios", sqlite3.connect("results.sqlite"))

or :func:`read_results`.
"""

from __future__ import annotations

import json
import os
import pathlib
import sqlite3
import time

from .. import __version__
from ..errors import ConfigError

__all__ = ["ResultsDB", "read_results", "read_meta"]

_FIXED = [("scenario_id", "TEXT PRIMARY KEY NOT NULL"), ("controller", "TEXT NOT NULL"),
          ("law", "TEXT NOT NULL"), ("grid", "INTEGER NOT NULL"),
          ("sample", "INTEGER NOT NULL"), ("seed", "INTEGER NOT NULL"),
          ("status", "INTEGER NOT NULL"), ("fail_time", "REAL"),
          ("planarm_version", "TEXT NOT NULL"), ("sweep_sha256", "TEXT NOT NULL"),
          ("definition", "TEXT NOT NULL")]
FIXED_COLUMNS = tuple(c for c, _ in _FIXED)

#: meta keys that must match for a sweep to resume into a database
_IDENTITY = ("sweep_sha256", "arm", "overrides")


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _connect(path: str, *, readonly: bool = False) -> sqlite3.Connection:
    try:
        if readonly:
            if not os.path.isfile(path):
                raise ConfigError(f"{path}: no such results database")
            uri = pathlib.Path(path).resolve().as_uri() + "?mode=ro"
            con = sqlite3.connect(uri, uri=True, timeout=60, isolation_level=None)
        else:
            con = sqlite3.connect(path, timeout=60, isolation_level=None)
            con.execute("PRAGMA journal_mode=WAL")
            con.execute("PRAGMA synchronous=NORMAL")
        con.execute("PRAGMA busy_timeout=60000")
        con.execute("SELECT count(*) FROM sqlite_master").fetchone()
    except sqlite3.DatabaseError as exc:
        raise ConfigError(f"{path}: not a results database ({exc})") from None
    return con


class ResultsDB:
    """A results database opened for writing one sweep's rows.

    Parameters
    ----------
    path : str
        The SQLite file (created when missing).
    sweep : planarm.sweep.Sweep
        Checked against what the file already holds: a database holds one
        sweep (same file contents, arm and experiment overrides; ``samples``
        may grow).
    """

    def __init__(self, path: str, sweep):
        self.path = os.fspath(path)
        self.con = _connect(self.path)
        self._columns = None
        self._prepare(sweep)

    # -- schema ------------------------------------------------------------------------
    def _prepare(self, sweep):
        meta = sweep.describe() | {"sweep_text": sweep.text, "format": "1"}
        con = self.con
        con.execute("BEGIN IMMEDIATE")
        try:
            con.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY NOT NULL, "
                        "value TEXT NOT NULL)")
            old = dict(con.execute("SELECT key, value FROM meta").fetchall())
            if old:
                for key in _IDENTITY:
                    if old.get(key) != meta[key]:
                        raise ConfigError(self._mismatch(key, old, meta))
            else:
                meta["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
                meta["planarm_version"] = __version__
                con.executemany("INSERT INTO meta (key, value) VALUES (?, ?)",
                                sorted(meta.items()))
            cols = [f"{_q(c)} {t}" for c, t in _FIXED]
            cols += [_q(c) for c in sweep.parameter_columns()]
            con.execute(f"CREATE TABLE IF NOT EXISTS scenarios ({', '.join(cols)})")
            have = self._table_columns()
            for c in sweep.parameter_columns():
                if c not in have:
                    raise ConfigError(f"{self.path}: the scenarios table has no column {c!r} "
                                      f"for this sweep's parameters; use another results "
                                      f"database")
            con.execute("COMMIT")
        except BaseException:
            con.execute("ROLLBACK")
            raise

    def _mismatch(self, key, old, new) -> str:
        what = {"sweep_sha256": "sweep file contents differ", "arm": "arm differs",
                "overrides": "experiment overrides differ"}[key]
        extra = ""
        if key == "sweep_sha256":
            extra = (f" (it holds {old.get('name', '?')!r} from {old.get('sweep_file', '?')}, "
                     f"sha256 {old[key][:12]}; this file's is {new[key][:12]})")
        return (f"{self.path}: holds the results of a different sweep: the {what}"
                f"{extra}; resume with the same inputs, or use another results database")

    def _table_columns(self) -> list[str]:
        return [r[1] for r in self.con.execute("PRAGMA table_info(scenarios)").fetchall()]

    # -- rows --------------------------------------------------------------------------
    def ids(self) -> set[str]:
        """The scenario ids already stored."""
        return {r[0] for r in self.con.execute("SELECT scenario_id FROM scenarios")}

    def count(self) -> int:
        return int(self.con.execute("SELECT count(*) FROM scenarios").fetchone()[0])

    def insert(self, rows: list[dict]) -> int:
        """Write ``rows`` in one transaction; returns how many were new."""
        if not rows:
            return 0
        con = self.con
        keys = list(dict.fromkeys(k for r in rows for k in r))
        con.execute("BEGIN IMMEDIATE")
        try:
            have = set(self._table_columns())
            for k in keys:
                if k not in have:
                    con.execute(f"ALTER TABLE scenarios ADD COLUMN {_q(k)} REAL")
            before = con.total_changes
            con.executemany(
                f"INSERT OR IGNORE INTO scenarios ({', '.join(map(_q, keys))}) "
                f"VALUES ({', '.join('?' * len(keys))})",
                [tuple(r.get(k) for k in keys) for r in rows])
            added = con.total_changes - before
            con.execute("COMMIT")
        except BaseException:
            con.execute("ROLLBACK")
            raise
        return added

    def close(self):
        self.con.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def row(scenario, record: dict, sha256: str) -> dict:
    """A database row: the scenario's identity and parameters, then its metrics."""
    out = {"scenario_id": scenario.id, "controller": scenario.controller,
           "law": scenario.law, "grid": scenario.grid, "sample": scenario.sample,
           "seed": scenario.seed, "status": int(record.get("status", 0)),
           "fail_time": record.get("fail_time"), "planarm_version": __version__,
           "sweep_sha256": sha256, "definition": scenario.definition}
    for name, val in scenario.values.items():
        if isinstance(val, list):
            for k, x in enumerate(val):
                out[f"{name}_{k + 1}"] = x
        else:
            out[name] = val
    for k, v in record.items():
        if k not in ("status", "fail_time"):
            out[k] = None if v is None or v != v else float(v)  # NaN -> NULL
    return out


def read_meta(path: str) -> dict:
    """The ``meta`` table of a results database."""
    con = _connect(os.fspath(path), readonly=True)
    try:
        return dict(con.execute("SELECT key, value FROM meta").fetchall())
    except sqlite3.OperationalError:
        raise ConfigError(f"{path}: not a planarm results database (no meta table)") from None
    finally:
        con.close()


def read_results(path: str):
    """Every scenario row as a :class:`pandas.DataFrame` (one row per scenario)."""
    import pandas as pd

    con = _connect(os.fspath(path), readonly=True)
    try:
        return pd.read_sql_query("SELECT * FROM scenarios ORDER BY controller, grid, sample",
                                 con)
    except Exception as exc:  # pandas wraps sqlite errors in its own
        if "no such table" in str(exc):
            raise ConfigError(f"{path}: not a planarm results database (no scenarios "
                              f"table)") from None
        raise
    finally:
        con.close()


def meta_json(meta: dict, key: str, default=None):
    try:
        return json.loads(meta[key])
    except (KeyError, ValueError):
        return default
