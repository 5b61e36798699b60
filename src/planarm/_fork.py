"""Helper processes forked from this one, for the work ``planarm reproduce`` runs beside
its main process (the figure-writing workers, the robustness study).

A forked child starts with this process's modules already imported and its compiled
functions already loaded: a new interpreter (``python -c``) would spend about a second of
CPU importing numpy, numba and matplotlib and loading numba's cache again. Forking is
safe only where it is routine (Linux) and while this process runs no other thread (a
thread holding a lock at the fork would leave it held in the child); :func:`available`
says whether both hold, and callers start a new interpreter otherwise. The child never
returns into the caller's code: it runs one function and leaves with ``os._exit``,
without the caller's ``atexit`` handlers or ``finally`` blocks.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import warnings
from typing import IO, Callable

__all__ = ["available", "Child", "cores"]


def cores() -> int:
    """The CPU cores this process may run on (its affinity, where the system says)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


#: threads that :class:`Child` stops while it forks (:func:`pausable`): thread -> pause
_pausable: dict[threading.Thread, Callable[[], Callable[[], None]]] = {}
_pausable_lock = threading.Lock()


def pausable(thread: threading.Thread, pause: Callable[[], Callable[[], None]] | None) -> None:
    """Register ``thread`` as one that :class:`Child` stops while it forks (``pause``
    joins it and returns what starts its work again, in a new thread, afterwards), so
    that :func:`available` does not count it; ``pause=None`` removes it. For a helper
    thread of this package that only watches (:func:`planarm._kernels.fn.compiling`'s
    announcement): a thread stopped at a fork holds no lock the child could need."""
    with _pausable_lock:
        if pause is None:
            _pausable.pop(thread, None)
        else:
            _pausable[thread] = pause


def _pause_all() -> list[Callable[[], None]]:
    """Stop the pausable threads (:func:`pausable`); what starts them again. OSError
    (their work started again) if a thread other than this one is still running then
    (a watcher stuck writing to a blocked stderr, for one: it could hold the stream's
    lock in the child); on any error those paused are started again."""
    with _pausable_lock:
        pauses = [p for t, p in _pausable.items() if t.is_alive()]
    resume: list[Callable[[], None]] = []
    try:
        for pause in pauses:
            resume.append(pause())
        if threading.active_count() > 1:
            raise OSError("a helper thread did not stop for the fork")
    except BaseException:
        for start in resume:
            start()
        raise
    return resume


def available() -> bool:
    """Whether :class:`Child` can fork here: Linux (with ``/proc``, which
    :func:`_detach` reads), and no Python thread but this one and those that stop while
    it forks (:func:`pausable`). (Native threads, such as OpenBLAS's pool, are not
    counted: OpenBLAS is safe to fork.)"""
    with _pausable_lock:
        paused = sum(t.is_alive() for t in _pausable)
    return (sys.platform.startswith("linux") and hasattr(os, "fork")
            and os.path.isdir("/proc/self/fd") and threading.active_count() - paused == 1)


def _above_stdio(fd: int) -> int:
    """``fd``, or a copy of it numbered 3 or more (closing ``fd``): with this process's
    stdout closed, a new pipe may be numbered 1, which the child points at its stderr."""
    if fd > 2:
        return fd
    import fcntl

    try:
        return fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 3)
    finally:
        os.close(fd)


def _detach(keep: set[int | None]) -> None:
    """In a new child: point the descriptors it inherited that would tie it to other
    processes at ``/dev/null`` (by number, so that none is reused): pipes and sockets
    (a pipe's reader sees its end only when every copy of the writing end is
    closed: another helper's stdin must not stay open here) and the lock files of
    numba's cache (``*.lock``, ``*.compiling``: a ``flock`` lasts while any copy of
    its descriptor is open)."""
    import stat

    try:
        fds = [int(name) for name in os.listdir("/proc/self/fd")]
    except OSError:
        return
    null = os.open(os.devnull, os.O_RDWR)
    try:
        for fd in fds:
            if fd < 3 or fd in keep or fd == null:
                continue
            try:
                mode = os.fstat(fd).st_mode
                target = os.readlink(f"/proc/self/fd/{fd}")
            except OSError:
                continue
            if (stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)
                    or target.endswith((".lock", ".compiling"))):
                os.dup2(null, fd)
    finally:
        os.close(null)


class Child:
    """``run(stdin, stdout)`` in a process forked from this one (see :func:`available`).

    Like ``subprocess.Popen`` with ``stdin=PIPE, stdout=PIPE``, for what its callers
    use: ``stdin`` and ``stdout`` are this side's ends of the two pipes, ``run``
    gets the child's ends (binary file objects); the child's file descriptor 1 goes
    to ``stdout_fd`` (``None``: to its stderr, so that nothing it prints reaches the
    pipe) and 2 to ``stderr_fd`` (``None``: this process's). Its exit status is 0 when
    ``run`` returns, 1 when it raises (its traceback on its stderr), 130 on Ctrl-C,
    the code of a ``SystemExit``. A failed fork raises ``OSError`` here, with no
    descriptor left open.
    In the child, ``sys.stdout`` and ``sys.stderr`` write to its descriptors 1 and 2
    (whatever the caller had put in their place) and are flushed before it leaves.
    ``keep``: descriptors the child keeps as they are (a lock it holds for the caller),
    where it would point them at ``/dev/null`` (:func:`_detach`).
    """

    def __init__(self, run: Callable[[IO[bytes], IO[bytes]], object], *,
                 stdout_fd: int | None = None, stderr_fd: int | None = None,
                 keep: tuple[int, ...] = ()) -> None:
        fds: list[int] = []
        try:
            for _ in range(2):
                fds.extend(_above_stdio(fd) for fd in os.pipe())
            in_r, in_w, out_r, out_w = fds
            for stream in (sys.stdout, sys.stderr):   # nothing buffered is written twice
                if stream is not None:
                    stream.flush()
            # Ctrl-C is held back until each side is in its own code: a
            # KeyboardInterrupt in the child before its try would run the caller's
            # no watching thread at the fork; stopped before Ctrl-C is held back (one
            # while it waits is raised here, with the threads started again)
            resume = _pause_all()
            try:
                mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
                try:
                    with warnings.catch_warnings():   # Python >= 3.12, native threads
                        warnings.filterwarnings("ignore", ".*multi-threaded.*fork",
                                                DeprecationWarning)
                        pid = os.fork()
                except BaseException:
                    signal.pthread_sigmask(signal.SIG_SETMASK, mask)
                    raise
            except BaseException:
                for start in resume:
                    start()
                raise
            if pid:
                for start in resume:
                    start()
            else:
                _pausable.clear()     # the parent's threads, not running here
        except BaseException:
            for fd in fds:
                os.close(fd)
            raise
        if pid == 0:   # the child
            code = 1
            try:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
                os.close(in_w)
                os.close(out_r)
                _detach(keep={in_r, out_w, stdout_fd, stderr_fd, *keep})
                if stderr_fd is not None:
                    os.dup2(stderr_fd, 2)
                os.dup2(2 if stdout_fd is None else stdout_fd, 1)
                # Python's streams write to the descriptors (a caller may have replaced
                # them, as pytest's capture does)
                sys.stdout = open(1, "w", buffering=1, closefd=False)
                sys.stderr = open(2, "w", buffering=1, closefd=False)
                with os.fdopen(in_r, "rb") as jobs, os.fdopen(out_w, "wb") as answers:
                    run(jobs, answers)
                code = 0
            except KeyboardInterrupt:
                code = 130
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
            except BaseException:
                import traceback

                try:
                    traceback.print_exc()
                except BaseException:
                    pass
            finally:
                for stream in (sys.stdout, sys.stderr):
                    try:
                        stream.flush()
                    except BaseException:
                        pass
                os._exit(code)
        self.pid = pid
        self.returncode: int | None = None
        # one waitpid at a time (a poll from another thread while wait() blocks would
        # find the child reaped and take its status for 0), as Popen does
        self._waiting = threading.Lock()
        try:
            os.close(in_r)
            os.close(out_w)
            self.stdin: IO[bytes] = os.fdopen(in_w, "wb")
            self.stdout: IO[bytes] = os.fdopen(out_r, "rb")
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)   # a Ctrl-C held comes now
        except BaseException:
            self.kill()
            self.wait()
            raise

    def _status(self, flags: int) -> int | None:
        if self.returncode is not None:
            return self.returncode
        if not self._waiting.acquire(blocking=not flags & os.WNOHANG):
            return None          # another thread is waiting for it: still running
        try:
            if self.returncode is None:
                try:
                    pid, status = os.waitpid(self.pid, flags)
                except ChildProcessError:   # reaped elsewhere (SIGCHLD ignored): as Popen
                    self.returncode = 0
                    return self.returncode
                if pid:
                    self.returncode = os.waitstatus_to_exitcode(status)
            return self.returncode
        finally:
            self._waiting.release()

    def poll(self) -> int | None:
        """The exit status, or None while it runs."""
        return self._status(os.WNOHANG)

    def wait(self, timeout: float | None = None) -> int:
        """Wait for it to end; its exit status (negative: the signal that ended it).
        With ``timeout`` [s], ``subprocess.TimeoutExpired`` if it has not ended by
        then, as with ``Popen.wait``."""
        if timeout is not None:
            import subprocess
            import time

            end = time.monotonic() + timeout
            while self.poll() is None:
                if time.monotonic() > end:
                    raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout)
                time.sleep(0.005)
        code = self._status(0)
        assert code is not None
        return code

    def kill(self) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
