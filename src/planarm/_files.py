"""File helpers shared by planarm's readers and writers (one copy of each).

* :func:`replacing` and :func:`atomic_write`: write through a temporary file beside
  the target, renamed into place with :func:`os.replace`, so that the target is never
  a half-written file and a failed write leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import os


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
