"""File helpers shared by planarm's readers and writers (one copy of each).

* :func:`replacing` and :func:`atomic_write`: write through a temporary file beside
  the target (``path.tmp-PID``, or a shorter hidden name where that one would be longer
  than the file system allows, see :func:`temporary_name`), renamed into place with
  :func:`os.replace`, so that the target is never a half-written file and a failed
  write leaves nothing behind;
* :func:`read_text` and :func:`read_toml`: read a UTF-8 (TOML) file with every failure
  mapped to a :class:`~planarm.errors.ConfigError` that names the file (and, for bad
  TOML, the line and column the parser reports);
* :func:`check_output_dir` and :func:`check_output_file`: before any work is done,
  that an output directory or file can be written, with every failure a
  :class:`~planarm.errors.ConfigError` naming the path and the operating system's
  reason; :func:`make_output_dir` creates the directory with the same errors.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from typing import Any

from .errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: a file or directory name, as the functions here take it
StrPath = str | os.PathLike[str]


def path_arg(name: str, value: object) -> str:
    """``value`` as a file name, for the argument ``name`` (``"read_meta: path"``): a
    non-empty ``str`` or an :class:`os.PathLike` of one; anything else (None, a number,
    a list, bytes) is a ConfigError showing it. Every reader and writer here starts
    with it."""
    p: object = value
    if isinstance(value, os.PathLike):
        try:
            p = os.fspath(value)
        except TypeError:
            p = value
    from ._validate import shown

    if isinstance(p, str) and p and "\0" not in p:   # NUL: the OS's "embedded null byte"
        try:
            os.fsencode(p)
        except UnicodeEncodeError as exc:   # a lone surrogate: no file can have the name
            raise ConfigError(f"{name}: expected a file name the file system can encode, "
                              f"got {shown(value)} ({exc.reason} at character "
                              f"{exc.start + 1})") from None
        return p

    raise ConfigError(f"{name}: expected a file name (a non-empty str or os.PathLike), "
                      f"got {shown(value)}")


#: NAME_MAX where the file system does not say (``os.pathconf`` missing or failing)
_NAME_MAX = 255


def name_max(directory: StrPath) -> int:
    """The longest file name, in bytes, that the file system of ``directory`` takes
    (``os.pathconf(directory, "PC_NAME_MAX")``; 255, Linux's and most systems', where
    that is unavailable, fails (a missing directory) or gives no limit)."""
    try:
        limit = os.pathconf(directory, "PC_NAME_MAX")
    except (AttributeError, ValueError, OSError):   # Windows; an unknown name; no directory
        return _NAME_MAX
    return limit if limit > 0 else _NAME_MAX


def _name_bytes(name: str) -> int:
    """The length of ``name`` as the file system measures it: bytes in its encoding."""
    return len(os.fsencode(name))


def temporary_name(path: StrPath, *, limit: int | None = None, tag: str = "tmp") -> str:
    """The temporary file :func:`replacing` writes for ``path``: beside it (same
    directory, so that the rename is atomic), with this process's id in it (two
    processes writing the same target never share one).

    ``path.tmp-PID`` where that name fits in ``limit`` bytes (default: the directory's
    :func:`name_max`); otherwise, for a target name within a few bytes of the limit,
    the hidden ``.planarm-HASH.tmp-PID`` (HASH: 16 hex digits of the SHA-256 of the
    target's name), short whatever the target's length. ``tag`` replaces ``tmp``
    (``partial`` and ``old`` for the report's directories).

    >>> import os
    >>> temporary_name("out/fig.png") == f"out/fig.png.tmp-{os.getpid()}"
    True
    >>> tmp = temporary_name("out/" + "x" * 250, limit=255)
    >>> os.path.dirname(tmp), os.path.basename(tmp).startswith(".planarm-")
    ('out', True)
    >>> tmp.endswith(f".tmp-{os.getpid()}")
    True
    """
    path = path_arg("path", path)
    directory, name = os.path.split(path)
    suffix = f".{tag}-{os.getpid()}"
    if limit is None:
        limit = name_max(directory or ".")
    if _name_bytes(name + suffix) <= limit:
        return path + suffix
    digest = hashlib.sha256(os.fsencode(name)).hexdigest()[:16]
    return os.path.join(directory, f".planarm-{digest}{suffix}")


def check_name_length(path: str, where: str) -> int:
    """The directory's :func:`name_max` of ``path``, after checking that the name of
    ``path`` fits in it: a ConfigError (``the file name is longer than the system
    allows (N bytes, at most M)``) if not. Was the raw ENAMETOOLONG OSError."""
    directory, name = os.path.split(path)
    limit = name_max(directory or ".")
    length = _name_bytes(name)
    if length > limit:
        raise ConfigError(f"{where}: the file name is longer than the system allows "
                          f"({length} bytes, at most {limit})")
    return limit


def _check_path_length(path: str, where: str) -> None:
    """A ConfigError where ``path`` as given is longer than the system takes
    (``PC_PATH_MAX`` of the root, 4096 bytes on Linux), which the OS reports as a
    missing directory or file. The string is measured, not its absolute form: the OS
    resolves a relative path from the working directory whatever that one's length
    (and ``abspath`` fails when the working directory was removed)."""
    try:
        limit = os.pathconf("/", "PC_PATH_MAX")
    except (AttributeError, ValueError, OSError):
        return
    length = _name_bytes(path)   # the string the OS is given (a relative one from the cwd)
    if limit > 0 and length >= limit:
        raise ConfigError(f"{where}: the path is longer than the system allows ({length} "
                          f"bytes, at most {limit - 1})")


@contextlib.contextmanager
def replacing(path: StrPath) -> Iterator[str]:
    """A temporary name beside ``path`` (:func:`temporary_name`: ``path.tmp-PID``, or
    a shorter hidden one for a name near the file system's limit), renamed to ``path``
    when the block succeeds and removed when it fails.

    Raises
    ------
    ConfigError
        Before the block runs: ``path`` is a FIFO or a device, or its name is longer
        than the file system allows (``the file name is longer than the system allows
        (N bytes, at most M)``, in bytes of the file system's encoding). An OSError of
        the block where ``path`` cannot be written (no such directory, a directory, no
        permission) is a ConfigError saying why (:func:`check_output_file`); other
        OSErrors (a full disk) stay what they are.
    """
    path = path_arg("path", path)
    special = _special(path)
    if special:   # renamed over, a FIFO or a device would be replaced by a file
        raise ConfigError(f"{path}: expected a regular file to write, got {special}")
    limit = check_name_length(path, path)
    tmp = temporary_name(path, limit=limit)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError:
        # a path that cannot be written (no such directory, a directory, no permission):
        # a ConfigError naming it; other failures (a full disk) stay what they are
        check_output_file(path)
        raise
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def atomic_write(path: StrPath, write: Callable[[str], object]) -> None:
    """Call ``write(tmp)`` on a temporary name beside ``path``, then rename it into place
    (see :func:`replacing`)."""
    with replacing(path) as tmp:
        write(tmp)


def atomic_write_text(path: StrPath, text: str) -> None:
    """Write ``text`` to ``path`` as UTF-8, atomically (see :func:`replacing`)."""
    with replacing(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)


def read_text(path: StrPath, *, kind: str = "TOML",
              what: str | None = None) -> tuple[str, bytes]:
    """The UTF-8 text of a file and its bytes.

    Raises
    ------
    ConfigError
        Naming the file: ``no such {what}``, ``expected a {kind} file, got a
        directory``, ``cannot read [the {what}]: {reason}`` (any other OS error, such as
        a permission), ``invalid {kind}: not UTF-8 text``. ``what`` names the file in
        the messages (e.g. ``"arm file"``; default ``"file"``), ``expected a regular file,
        got a FIFO`` (or a device, a socket: reading one would block or never end).
    """
    path = path_arg("path", path)
    special = _special(path)
    if special:   # a named pipe blocks until something writes to it: the command hung
        raise ConfigError(f"{path}: expected a regular {kind} file, got {special}")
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
    try:   # a byte-order mark (Excel's and Notepad's UTF-8) is not part of the text
        return raw.decode("utf-8-sig"), raw
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: invalid {kind}: not UTF-8 text") from None


def read_toml(path: StrPath, *, what: str | None = None) -> tuple[dict[str, Any], bytes]:
    """The parsed TOML file and its bytes; errors as :func:`read_text`, and
    ``invalid TOML: {the parser's message, with line and column}``."""
    path = path_arg("path", path)
    text, raw = read_text(path, kind="TOML", what=what)
    try:
        return tomllib.loads(text), raw
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise ConfigError(f"{path}: invalid TOML: arrays or inline tables nested too deeply "
                          f"for the parser") from None


# -- output paths: checked before the work that fills them -----------------------------------
def _special(path: str) -> str | None:
    """What ``path`` is when it is neither a regular file, nor a directory, nor absent
    (a FIFO, a device, a socket: through symbolic links, as ``/dev/stdout``)."""
    import stat

    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    for test, what in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return None


def _where(path: str, name: str | None) -> str:
    return f"{name} {path}" if name else path


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _probe(directory: str, where: str) -> None:
    """Create and remove a file in ``directory``: the one sure test that a file can be
    written there (permissions, read-only file systems, pseudo file systems)."""
    try:
        fd, probe = tempfile.mkstemp(dir=directory, prefix=".planarm-probe-")
    except OSError as exc:
        raise ConfigError(f"{where}: cannot write in {directory}: {_reason(exc)}") from None
    os.close(fd)
    os.remove(probe)


def check_output_dir(path: StrPath, *, name: str | None = None) -> str:
    """Check that ``path`` is, or can be created as, a directory that files can be
    written in; create nothing (a failed run then leaves nothing behind).

    Parameters
    ----------
    path : str or os.PathLike
    name : str, optional
        What gives the path, put before it in the messages (e.g. an option name).

    Returns
    -------
    str
        ``path`` as a string.

    Raises
    ------
    ConfigError
        Naming the path: ``expected a directory, got a file`` (``path`` or one of its
        parents is a file), ``cannot write in {dir}: {reason}`` (the directory, or the
        nearest existing parent of a missing one, is read-only, on a pseudo file system,
        not accessible, ...).
    """
    path = path_arg(name or "path", path)
    where = _where(path, name)
    existing = os.path.abspath(path)
    while not os.path.lexists(existing):
        parent = os.path.dirname(existing)
        if parent == existing:  # pragma: no cover - the root always exists
            break
        existing = parent
    if not os.path.isdir(existing):
        got = "got a file" if existing == os.path.abspath(path) else f"{existing} is a file"
        raise ConfigError(f"{where}: expected a directory, {got}")
    _probe(existing, where)
    return path


def make_output_dir(path: StrPath, *, name: str | None = None) -> str:
    """Create the directory ``path`` (and its parents) if missing, after
    :func:`check_output_dir`; the same errors, and ``cannot create the directory:
    {reason}``."""
    path = check_output_dir(path, name=name)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{_where(path, name)}: cannot create the directory: "
                          f"{_reason(exc)}") from None
    return path


def check_output_file(path: StrPath, *, name: str | None = None) -> str:
    """Check that the file ``path`` can be written (it is replaced atomically, see
    :func:`replacing`): not a directory, in an existing directory that files can be
    written in, with a name the file system takes. Creates nothing.

    Raises
    ------
    ConfigError
        Naming the path: ``expected a file, got a directory``, ``no such directory
        {dir}``, ``{dir} is not a directory``, ``the file name is longer than the
        system allows (N bytes, at most M)`` (bytes of the file system's encoding,
        against its NAME_MAX), ``cannot write in {dir}: {reason}``.
    """
    path = path_arg(name or "path", path)
    where = _where(path, name)
    if os.path.isdir(path):
        raise ConfigError(f"{where}: expected a file, got a directory")
    special = _special(path)
    if special:
        raise ConfigError(f"{where}: expected a regular file to write, got {special}")
    directory = os.path.dirname(path) or "."
    if not os.path.lexists(directory):
        _check_path_length(path, where)   # (lexists is False for a path too long)
        raise ConfigError(f"{where}: no such directory {directory}")
    if not os.path.isdir(directory):
        raise ConfigError(f"{where}: {directory} is not a directory")
    check_name_length(path, where)
    _probe(directory, where)
    return path
