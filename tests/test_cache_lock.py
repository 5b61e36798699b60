"""numba's on-disk cache shared by several processes (pytest-xdist workers, commands
run side by side, a sweep's workers): every process that imports planarm saves under
the lock of planarm._kernels.warm.install_cache_lock, so that entries saved at once
are numbered apart and none is lost."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def test_importing_planarm_locks_the_cache_saves_once():
    code = textwrap.dedent("""
        from numba.core import caching
        import planarm
        from planarm._kernels import warm
        save = caching.IndexDataCacheFile.save
        import runpy   # the module again, as `python -m planarm._kernels.warm` runs it
        copy = runpy.run_module("planarm._kernels.warm", run_name="copy")
        print(save.__qualname__, copy["install_cache_lock"](),
              caching.IndexDataCacheFile.save is save)
    """)
    p = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["install_cache_lock.<locals>.save", "True", "True"]


def test_a_save_waits_for_the_save_in_progress(tmp_path):
    """Two saves of one function's entries at once (threads; ``flock`` locks of
    separate opens exclude each other within a process too): the second reads the
    index only after the first wrote it, so the entries are numbered apart."""
    import threading

    from numba.core import caching

    import planarm  # noqa: F401  (installs the lock)

    cls = caching.IndexDataCacheFile
    inside, release, b_read = threading.Event(), threading.Event(), threading.Event()
    save_index, load_index = cls._save_index, cls._load_index

    class File(cls):
        def _save_index(self, overloads):
            if self.who == "a":
                inside.set()
                release.wait(60)
            save_index(self, overloads)

        def _load_index(self):
            if self.who == "b":
                b_read.set()
            return load_index(self)

    def saver(who):
        f = File(str(tmp_path), "twice-1.py311", "stamp")
        f.who = who
        f.save(("sig", who), f"code of {who}")

    a = threading.Thread(target=saver, args=("a",))
    a.start()
    assert inside.wait(60)
    b = threading.Thread(target=saver, args=("b",))
    b.start()
    # b waits on the lock: it does not read the index while a holds it
    assert not b_read.wait(1.0)
    release.set()
    a.join(60)
    b.join(60)
    assert b_read.is_set()
    f = cls(str(tmp_path), "twice-1.py311", "stamp")
    index = f._load_index()
    assert index == {("sig", "a"): "twice-1.py311.1.nbc", ("sig", "b"): "twice-1.py311.2.nbc"}
    assert f.load(("sig", "a")) == "code of a" and f.load(("sig", "b")) == "code of b"
