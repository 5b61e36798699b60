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
    experiment overrides, the gains files' names and SHA-256, the default
    metrics, the table layout (``format``).

A file is inspected before anything is written to it: an SQLite database of
something else is refused untouched, and SQLite's errors (a read-only, corrupted
or non-SQLite file) become one :class:`~planarm.errors.ConfigError` naming the
file and the reason.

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

import contextlib
import json
import os
import pathlib
import sqlite3
import time
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any

from .. import __version__
from .._files import path_arg
from ..errors import ConfigError

if TYPE_CHECKING:
    import pandas

    from .._files import StrPath
    from .spec import Scenario, Sweep

__all__ = ["ResultsDB", "read_results", "read_meta"]

#: the layout of the tables (``meta`` key ``format``)
FORMAT = "1"

_FIXED = [("scenario_id", "TEXT PRIMARY KEY NOT NULL"), ("controller", "TEXT NOT NULL"),
          ("law", "TEXT NOT NULL"), ("grid", "INTEGER NOT NULL"),
          ("sample", "INTEGER NOT NULL"), ("seed", "INTEGER NOT NULL"),
          ("status", "INTEGER NOT NULL"), ("fail_time", "REAL"),
          ("planarm_version", "TEXT NOT NULL"), ("sweep_sha256", "TEXT NOT NULL"),
          ("definition", "TEXT NOT NULL")]
FIXED_COLUMNS = tuple(c for c, _ in _FIXED)

#: meta keys that must match for a sweep to resume into a database, and the value a
#: database written before the key was recorded stands for
_IDENTITY = {"sweep_sha256": None, "arm": None, "overrides": None, "references": "{}"}

#: ids per ``SELECT ... WHERE scenario_id IN (...)`` (below SQLite's variable limit)
_ID_QUERY = 500


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _corrupt(exc: sqlite3.Error) -> bool:
    code = getattr(exc, "sqlite_errorname", "") or ""
    text = str(exc)
    return code in ("SQLITE_CORRUPT", "SQLITE_NOTADB") or "malformed" in text \
        or "not a database" in text


def _cause(exc: sqlite3.Error) -> str:
    """What an SQLite error means for the file, and SQLite's own words."""
    code = getattr(exc, "sqlite_errorname", "") or ""
    text = str(exc)
    if code.startswith("SQLITE_READONLY") or "readonly" in text:
        what = "the file (or its directory) is read-only"
    elif _corrupt(exc):
        what = "the file is corrupted or not an SQLite database"
    elif code == "SQLITE_FULL" or "disk is full" in text:
        what = "the disk is full"
    elif code.startswith("SQLITE_CANTOPEN") or "unable to open" in text:
        what = "cannot open the file"
    elif code.startswith(("SQLITE_BUSY", "SQLITE_LOCKED")) or "locked" in text:
        what = "another process held the database locked for more than 60 s"
    elif code.startswith("SQLITE_IOERR") or "disk I/O" in text:
        what = "an input/output error"
    else:
        what = "SQLite failed"
    return f"{what} ({text})"


@contextlib.contextmanager
def _errors(path: str, doing: str) -> Iterator[None]:
    """SQLite's errors as a ConfigError naming the file, what was being done and why."""
    try:
        yield
    except sqlite3.Error as exc:
        raise ConfigError(_message(path, doing, exc)) from None


def _message(path: str, doing: str, exc: sqlite3.Error) -> str:
    if _corrupt(exc):
        return f"{path}: not a results database, or a damaged one: {_cause(exc)}"
    return f"{path}: cannot {doing} the results database: {_cause(exc)}"


def _rollback(con: sqlite3.Connection) -> None:
    """End a failed transaction, if one is open (never hiding the first error)."""
    try:
        if con.in_transaction:
            con.execute("ROLLBACK")
    except sqlite3.Error:
        pass


def check_database(path: str, where: str | None = None, *, must_exist: bool = True) -> None:
    """Refuse a results database ``path`` that is not a regular file, saying what it is
    (a directory, a FIFO, a device, a socket) or, with ``must_exist``, that nothing is
    there; ``where`` starts the message (default the path). Only a ``stat``: nothing is
    opened, so a FIFO (whose reader waits for a writer) never blocks."""
    import stat

    from .._files import _special

    where = path if where is None else where
    try:
        mode = os.stat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):   # or a part of the path is a file
        if must_exist:
            raise ConfigError(f"{where}: no such results database") from None
        return
    except OSError as exc:       # no permission to look, a name too long, a loop
        raise ConfigError(f"{where}: cannot reach the results database's path: "
                          f"{exc.strerror or exc}") from None
    if stat.S_ISDIR(mode):
        raise ConfigError(f"{where}: expected a results database file, got a directory")
    if not stat.S_ISREG(mode):
        raise ConfigError(f"{where}: expected a results database (a regular file), got "
                          f"{_special(path) or 'another kind of file'}")


def _connect(path: str, *, readonly: bool = False) -> sqlite3.Connection:
    """A connection that has read the schema (so a file that is not SQLite fails
    here); nothing is written to the file."""
    check_database(path, must_exist=readonly)
    con = None
    with _errors(path, "read" if readonly else "open"):
        try:
            if readonly:
                uri = pathlib.Path(path).resolve().as_uri() + "?mode=ro"
                con = sqlite3.connect(uri, uri=True, timeout=60, isolation_level=None)
            else:
                con = sqlite3.connect(path, timeout=60, isolation_level=None)
            con.execute("PRAGMA busy_timeout=60000")
            con.execute("SELECT count(*) FROM sqlite_master").fetchone()
        except BaseException:
            if con is not None:
                con.close()
            raise
    return con


def _inspect(con: sqlite3.Connection, path: str) -> tuple[str, dict[str, Any]]:
    """``("empty", {})``, ``("planarm", meta)``; a database of something else is
    refused, whatever it holds."""
    tables = [r[0] for r in con.execute(
        "SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")]
    if not tables:
        return "empty", {}
    meta = {}
    if "meta" in tables:
        try:
            meta = dict(con.execute("SELECT key, value FROM meta").fetchall())
        except sqlite3.OperationalError:   # a table named meta, of other columns
            meta = {}
    if "format" not in meta or "scenarios" not in tables:
        shown = ", ".join(tables[:5]) + (", ..." if len(tables) > 5 else "")
        raise ConfigError(f"{path}: not a planarm results database: an SQLite database with "
                          f"the tables {shown} (a results database has meta and scenarios); "
                          f"it is left as it is: give the results another file")
    if meta["format"] != FORMAT:
        raise ConfigError(f"{path}: a results database of format {meta['format']!r}; this "
                          f"planarm ({__version__}) reads format {FORMAT!r}")
    return "planarm", meta


class ResultsDB:
    """A results database opened for writing one sweep's rows.

    Parameters
    ----------
    path : str
        The SQLite file (created when missing).
    sweep : planarm.sweep.Sweep
        Checked against what the file already holds: a database holds one
        sweep (same file contents, gains files, arm and experiment overrides;
        ``samples`` may grow).

    Raises
    ------
    ConfigError
        Naming the file: an SQLite file that is not a results database (refused,
        not converted), a database of another sweep, a file that cannot be read
        or written (read-only, corrupted, not SQLite, a full disk), with SQLite's
        reason.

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
    >>> with sw.ResultsDB(db, s) as rdb:
    ...     rdb.count()
    0
    >>> _ = sw.run_sweep(s, db)
    >>> first = s.scenarios[0].id
    >>> with sw.ResultsDB(db, s) as rdb:
    ...     rdb.count(), rdb.existing([first, "not-an-id"]) == {first}
    (8, True)
    """

    def __init__(self, path: StrPath, sweep: Sweep) -> None:
        from .spec import Sweep

        self.path = path_arg("ResultsDB: path", path)
        if not isinstance(sweep, Sweep):
            raise ConfigError(f"ResultsDB: sweep: expected a planarm.sweep.Sweep (from "
                              f"load_sweep or parse_sweep), got {type(sweep).__name__}")
        self.con = _connect(self.path)
        try:
            self._prepare(sweep)
            with _errors(self.path, "open"):
                self.con.execute("PRAGMA synchronous=NORMAL")
        except BaseException:
            self.con.close()
            raise

    # -- schema ------------------------------------------------------------------------
    def _prepare(self, sweep: Sweep) -> None:
        """Check the file holds this sweep (reading only), else create the tables
        under the write lock (looking again: another writer may have been first)."""
        meta = sweep.describe() | {"sweep_text": sweep.text, "format": FORMAT}
        con, path = self.con, self.path
        with _errors(path, "read"):
            kind, old = _inspect(con, path)
            if kind == "planarm":
                self._check(old, meta)
                if self._has_columns(sweep):
                    return
        with _errors(path, "write"):
            if kind == "empty" and self._journal() != "wal":
                con.execute("PRAGMA journal_mode=WAL")
            try:
                con.execute("BEGIN IMMEDIATE")
                kind, old = _inspect(con, path)
                if kind == "planarm":
                    self._check(old, meta)
                else:
                    con.execute("CREATE TABLE meta (key TEXT PRIMARY KEY NOT NULL, "
                                "value TEXT NOT NULL)")
                    meta["created"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
                    meta["planarm_version"] = __version__
                    con.executemany("INSERT INTO meta (key, value) VALUES (?, ?)",
                                    sorted(meta.items()))
                cols = [f"{_q(c)} {t}" for c, t in _FIXED]
                cols += [_q(c) for c in sweep.parameter_columns()]
                con.execute(f"CREATE TABLE IF NOT EXISTS scenarios ({', '.join(cols)})")
                if not self._has_columns(sweep):
                    have = set(self._table_columns())
                    missing = next(c for c in sweep.parameter_columns() if c not in have)
                    raise ConfigError(f"{path}: the scenarios table has no column "
                                      f"{missing!r} for this sweep's parameters; use another "
                                      f"results database")
                con.execute("COMMIT")
            except BaseException:
                _rollback(con)
                raise

    def _journal(self) -> str:
        return str(self.con.execute("PRAGMA journal_mode").fetchone()[0]).lower()

    def _has_columns(self, sweep: Sweep) -> bool:
        have = set(self._table_columns())
        return bool(have) and all(c in have for c in sweep.parameter_columns())

    def _check(self, old: dict[str, Any], new: dict[str, Any]) -> None:
        for key, default in _IDENTITY.items():
            if old.get(key, default) != new[key]:
                raise ConfigError(self._mismatch(key, old, new))

    def _mismatch(self, key: str, old: dict[str, Any], new: dict[str, Any]) -> str:
        what = {"sweep_sha256": "sweep file contents differ", "arm": "arm differs",
                "overrides": "experiment overrides differ",
                "references": "gains files differ"}[key]
        extra = ""
        if key == "sweep_sha256":
            extra = (f" (it holds {old.get('name', '?')!r} from {old.get('sweep_file', '?')}, "
                     f"sha256 {old[key][:12]}; this file's is {new[key][:12]})")
        elif key == "references":
            extra = _changed_references(old.get(key, "{}"), new[key])
        return (f"{self.path}: holds the results of a different sweep: the {what}"
                f"{extra}; resume with the same inputs, or use another results database")

    def _table_columns(self) -> list[str]:
        return [r[1] for r in self.con.execute("PRAGMA table_info(scenarios)").fetchall()]

    # -- rows --------------------------------------------------------------------------
    def ids(self) -> set[str]:
        """The scenario ids already stored (all of them: see :meth:`existing`)."""
        with _errors(self.path, "read"):
            return {r[0] for r in self.con.execute("SELECT scenario_id FROM scenarios")}

    def existing(self, ids: Iterable[str]) -> set[str]:
        """Those of ``ids`` already stored (a query per few hundred ids, by the
        primary key: memory follows ``ids``, not the database)."""
        ids = list(ids)
        out: set[str] = set()
        with _errors(self.path, "read"):
            for i in range(0, len(ids), _ID_QUERY):
                part = ids[i:i + _ID_QUERY]
                out.update(r[0] for r in self.con.execute(
                    f"SELECT scenario_id FROM scenarios WHERE scenario_id IN "
                    f"({', '.join('?' * len(part))})", part))
        return out

    def count(self) -> int:
        with _errors(self.path, "read"):
            return int(self.con.execute("SELECT count(*) FROM scenarios").fetchone()[0])

    def insert(self, rows: list[dict[str, Any]]) -> int:
        """Write ``rows`` in one transaction; returns how many were new."""
        if not rows:
            return 0
        con = self.con
        keys = list(dict.fromkeys(k for r in rows for k in r))
        with _errors(self.path, "write"):
            try:
                con.execute("BEGIN IMMEDIATE")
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
                # a Ctrl-C that lands just after COMMIT finds no transaction to undo
                _rollback(con)
                raise
        return added

    def close(self) -> None:
        self.con.close()

    def __enter__(self) -> ResultsDB:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def remove_new(path: str) -> None:
    """Remove the results database ``path``, which this process created, when it holds
    no scenario row (what a run that failed before its first chunk leaves): the file
    and SQLite's ``-wal``, ``-shm`` and ``-journal`` beside it. A file with rows (another
    process's, written meanwhile), or one that cannot be read, is left as it is."""
    if not os.path.isfile(path):
        return
    try:
        con = sqlite3.connect(path, timeout=5, isolation_level=None)
        try:
            kind, _ = _inspect(con, path)
            rows = 0 if kind == "empty" else con.execute(
                "SELECT count(*) FROM scenarios").fetchone()[0]
        finally:
            con.close()
    except (sqlite3.Error, ConfigError):
        return
    if rows:
        return
    for name in (path, path + "-wal", path + "-shm", path + "-journal"):
        with contextlib.suppress(FileNotFoundError):
            os.remove(name)


def _changed_references(old: str, new: str) -> str:
    try:
        a, b = json.loads(old), json.loads(new)
    except ValueError:
        return ""
    diff = []
    for label in sorted(set(a) | set(b)):
        x, y = a.get(label), b.get(label)
        if x == y:
            continue
        if x is None:
            diff.append(f"controllers.{label} now reads {y['file']}, which the database's "
                        f"sweep did not")
        elif y is None:
            diff.append(f"controllers.{label} no longer reads {x['file']}")
        else:
            diff.append(f"controllers.{label}.file {y['file']} has sha256 {y['sha256'][:12]}, "
                        f"the database's rows were computed from {x['file']} with sha256 "
                        f"{x['sha256'][:12]}")
    return f" ({'; '.join(diff)})" if diff else ""


def row(scenario: Scenario, record: dict[str, Any], sha256: str) -> dict[str, Any]:
    """A database row: the scenario's identity and parameters, then its metrics."""
    out: dict[str, Any] = {"scenario_id": scenario.id, "controller": scenario.controller,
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
    for key, v in record.items():
        if key not in ("status", "fail_time"):
            out[key] = None if v is None or v != v else float(v)  # NaN -> NULL
    return out


def read_meta(path: StrPath) -> dict[str, Any]:
    """The ``meta`` table of a results database.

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
    >>> meta = sw.read_meta(db)
    >>> meta["name"], meta["sweep_sha256"] == s.sha256
    ('demo', True)
    """
    return _read_meta(path_arg("read_meta: path", path))


def _read_meta(path: str) -> dict[str, Any]:
    con = _connect(path, readonly=True)
    try:
        with _errors(path, "read"):
            kind, meta = _inspect(con, path)
        if kind == "empty":
            what = "an empty file" if os.path.getsize(path) == 0 else "an empty SQLite file"
            raise ConfigError(f"{path}: not a planarm results database ({what})")
        return meta
    finally:
        con.close()


def read_results(path: StrPath) -> pandas.DataFrame:
    """Every scenario row as a :class:`pandas.DataFrame` (one row per scenario).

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
    >>> df = sw.read_results(db)
    >>> len(df), sorted(set(df.controller)), sorted(set(df.payload))
    (8, ['ctc', 'pd'], [0.0, 1.0])
    >>> bool((df.status == 0).all() and (df.rms_task > 0).all())     # 0: completed
    True
    """
    import pandas as pd

    path = path_arg("read_results: path", path)
    _read_meta(path)   # a results database, readable
    con = _connect(path, readonly=True)
    try:
        return pd.read_sql_query("SELECT * FROM scenarios ORDER BY controller, grid, sample",
                                 con)
    except Exception as exc:  # pandas wraps sqlite errors in its own
        cause = exc if isinstance(exc, sqlite3.Error) else exc.__cause__
        if isinstance(cause, sqlite3.Error):
            raise ConfigError(_message(path, "read", cause)) from None
        raise
    finally:
        con.close()


def meta_json(meta: dict[str, Any], key: str, default: Any = None) -> Any:
    try:
        return json.loads(meta[key])
    except (KeyError, ValueError):
        return default
