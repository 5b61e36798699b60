"""File helpers shared by planarm's readers and writers (one copy of each).

* :func:`replacing` and :func:`atomic_write`: write through a temporary file beside
  the target, renamed into place with :func:`os.replace`, so that the target is never
  a half-written file and a failed write leaves nothing behind;
* :func:`read_text` and :func:`read_toml`: read a UTF-8 (TOML) file with every failure
  mapped to a :class:`~planarm.errors.ConfigError` that names the file (and, for bad
  TOML, the line and column the parser reports).
"""

from __future__ import annotations

import contextlib
import os
import sys

from .errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@contextlib.contextmanager
def replacing(path):
    """A temporary name beside ``path`` (``path.tmp-PID``), renamed to ``path`` when the
    block succeeds and removed when it fails."""
    path = os.fspath(path)
    tmp = f"{path}.tmp-{os.getpid()}"
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def atomic_write(path, write) -> None:
    """Call ``write(tmp)`` on a temporary name beside ``path``, then rename it into place
    (see :func:`replacing`)."""
    with replacing(path) as tmp:
        write(tmp)


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` as UTF-8, atomically (see :func:`replacing`)."""
    with replacing(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)


def read_text(path, *, kind: str = "TOML", what: str | None = None) -> tuple[str, bytes]:
    """The UTF-8 text of a file and its bytes.

    Raises
    ------
    ConfigError
        Naming the file: ``no such {what}``, ``expected a {kind} file, got a
        directory``, ``cannot read [the {what}]: {reason}`` (any other OS error, such as
        a permission), ``invalid {kind}: not UTF-8 text``. ``what`` names the file in
        the messages (e.g. ``"arm file"``; default ``"file"``).
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what or 'file'}") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: expected a {kind} file, got a directory") from None
    except OSError as exc:
        the = f" the {what}" if what else ""
        raise ConfigError(f"{path}: cannot read{the}: {exc.strerror or exc}") from None
    try:
        return raw.decode("utf-8"), raw
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: invalid {kind}: not UTF-8 text") from None


def read_toml(path, *, what: str | None = None) -> tuple[dict, bytes]:
    """The parsed TOML file and its bytes; errors as :func:`read_text`, and
    ``invalid TOML: {the parser's message, with line and column}``."""
    path = os.fspath(path)
    text, raw = read_text(path, kind="TOML", what=what)
    try:
        return tomllib.loads(text), raw
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
