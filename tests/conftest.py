"""Shared test set-up: numba's cache under parallel workers, xdist groups, helpers.

The suite runs on several cores with pytest-xdist: ``pytest -n auto --dist loadgroup``,
as .ci/run does (``--dist loadgroup`` is needed: the default ``load`` ignores the groups
below); everything here also holds for a plain serial ``pytest``.

numba's cache under several processes
    The workers share the package's ``__pycache__``. numba writes each file of its cache
    atomically (a unique temporary file, then ``os.replace``), but a save reads a
    function's index, numbers a new entry after the existing ones and writes the index
    back before the data: two processes saving entries of the same function at once can
    leave the index pointing at the other's code, and a load between a save's index and
    its data can read a stale data file of the same number. Each worker therefore saves
    under the exclusive ``flock`` of :func:`planarm._kernels.warm.install_cache_lock` (the
    lock the first-run warm-up child already takes) and loads under a shared one on the
    same file, so that no load sees half a save.

xdist groups (``--dist loadgroup``)
    A test whose module- or class-scoped fixture is expensive would, split over two
    workers, compute it twice; every test using such a fixture is put in its module's
    group (one worker runs them, in order). So are the modules of :data:`GROUPS`: tests
    that share files on a fixed path (the tutorials executed into
    ``test-artifacts/notebooks`` by tests/test_notebooks.py and reused by
    tests/test_docs_site.py) or a module-level cache (tests/test_cli_run.py).
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
from pathlib import Path

import pytest

#: modules kept on one worker that no fixture scope shows: module name -> xdist group
GROUPS = {
    # test-artifacts/notebooks: the tutorials executed by one, reused by the other
    "test_notebooks": "notebooks",
    "test_docs_site": "notebooks",
    # a module-level cache: the first test to need a command starts them all
    "test_cli_run": "test_cli_run",
}


def _install_cache_locks() -> None:
    """Saves under the exclusive lock of :func:`planarm._kernels.warm.install_cache_lock`,
    loads under a shared lock on the same ``<index>.lock`` file."""
    import fcntl

    from numba.core import caching

    from planarm._kernels import warm

    if not warm.install_cache_lock():
        return
    cls = caching.IndexDataCacheFile
    if getattr(cls.load, "_planarm_shared_lock", False):
        return
    original = cls.load

    def load(self, key):
        path = getattr(self, "_index_path", None)
        if path is None or not os.path.isdir(os.path.dirname(path)):
            return original(self, key)
        with open(path + ".lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_SH)
            try:
                return original(self, key)
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    load._planarm_shared_lock = True
    cls.load = load


def pytest_configure(config):
    _install_cache_locks()


def _module_name(item) -> str:
    return Path(str(item.fspath)).stem


def _shared(fixturedef) -> bool:
    """Whether a fixture's value is shared by several tests of one module: module or class
    scope, or session scope declared in a test module (a conftest's session fixture is
    computed once per worker however the tests are split)."""
    if fixturedef.scope in ("module", "class"):
        return True
    return fixturedef.scope in ("session", "package") and str(fixturedef.baseid).endswith(".py")


def pytest_collection_modifyitems(config, items):
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        module = _module_name(item)
        group = GROUPS.get(module)
        if group is None:
            info = getattr(item, "_fixtureinfo", None)
            defs = info.name2fixturedefs.values() if info is not None else ()
            if any(_shared(d[-1]) for d in defs if d):
                group = module
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))


# -- a directory that refuses new files -------------------------------------------------
def _refuses_files(d) -> bool:
    """Whether creating a file in directory ``d`` fails (the probe file is removed)."""
    try:
        fd, p = tempfile.mkstemp(dir=d)
    except OSError:
        return True
    os.close(fd)
    os.remove(p)
    return False


@pytest.fixture(scope="session")
def refuses_files():
    """The function ``refuses_files(d) -> bool``: creating a file in ``d`` fails."""
    return _refuses_files


@pytest.fixture
def readonly_dir(tmp_path):
    """A directory that refuses new files: chmod 555 (not enough for root), else sysfs;
    skipped where there is none."""
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
    try:
        if _refuses_files(d):
            yield str(d)
        elif sys.platform.startswith("linux") and _refuses_files("/sys"):
            yield "/sys"
        else:
            pytest.skip("no directory here refuses new files")
    finally:
        d.chmod(stat.S_IRWXU)


@pytest.fixture(autouse=True)
def _no_tqdm_monitor():
    """Stop tqdm's monitor thread after a test that made a plain ``tqdm`` bar: it would
    otherwise run for the rest of the worker, and a process with a second thread does
    not fork its helpers (planarm._fork.available), so later tests would run the other
    path than the one they mean to."""
    yield
    import sys

    std = sys.modules.get("tqdm.std")
    monitor = getattr(getattr(std, "tqdm", None), "monitor", None)
    if monitor is not None:
        monitor.exit()
        std.tqdm.monitor = None


@pytest.fixture
def forkable():
    """Skips a test of forked helpers where forking is not available (not Linux); on
    Linux under CI a failure, naming the threads that prevent it."""
    import sys
    import threading

    from planarm import _fork

    if _fork.available():
        return
    if os.environ.get("CI") and sys.platform.startswith("linux"):
        pytest.fail(f"forking is not available: threads {threading.enumerate()}")
    pytest.skip("forking is not available here (not Linux, or threads running)")
