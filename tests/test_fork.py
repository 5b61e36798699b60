"""planarm._fork: helper processes forked from this one (Linux, one thread)."""

from __future__ import annotations

import os
import select
import signal
import sys
import threading

import pytest

from planarm import _fork

pytestmark = pytest.mark.usefixtures("forkable")


def test_a_child_answers_over_its_pipes_and_exits_0():
    def echo(jobs, answers):
        for line in jobs:
            answers.write(line.upper())
            answers.flush()

    child = _fork.Child(echo)
    child.stdin.write(b"q1\n")
    child.stdin.flush()
    assert child.stdout.readline() == b"Q1\n"
    child.stdin.close()
    assert child.wait() == 0 and child.poll() == 0
    child.stdout.close()


def test_an_error_in_the_child_is_exit_1_with_its_traceback_on_its_stderr(tmp_path):
    def fail(jobs, answers):
        print("printed, not answered")
        raise ValueError("no such link: 7")

    with open(tmp_path / "err", "w+b") as err:
        child = _fork.Child(fail, stderr_fd=err.fileno())
        assert child.wait() == 1
        assert child.stdout.read() == b""        # its prints went to stderr, not the pipe
        err.seek(0)
        text = err.read().decode()
    assert "printed, not answered" in text
    assert text.strip().splitlines()[-1] == "ValueError: no such link: 7"


def test_ctrl_c_in_the_child_is_exit_130():
    def interrupted(jobs, answers):
        raise KeyboardInterrupt

    assert _fork.Child(interrupted).wait() == 130


def test_a_killed_child_reports_the_signal():
    child = _fork.Child(lambda jobs, answers: jobs.read())   # waits for its stdin
    assert child.poll() is None
    child.kill()
    assert child.wait() == -signal.SIGKILL
    child.kill()    # already ended: nothing to do


def test_a_child_does_not_hold_another_pipe_open():
    """A pipe this process made before the fork: its reader sees the end as soon as
    this process closes the writing end, while the child still runs (the child's
    inherited copy points at /dev/null)."""
    r, w = os.pipe()
    child = _fork.Child(lambda jobs, answers: jobs.read())   # runs until its stdin closes
    try:
        os.close(w)
        ready, _, _ = select.select([r], [], [], 10.0)
        assert ready and os.read(r, 1) == b""     # end of file, not a hang
        assert child.poll() is None
    finally:
        os.close(r)
        child.stdin.close()
        assert child.wait() == 0


def test_no_fork_while_another_thread_runs():
    assert _fork.available()            # (the forkable fixture)
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not _fork.available()
    finally:
        stop.set()
        t.join()
    assert _fork.available()


def test_a_compiling_announcement_stops_while_the_process_forks_and_watches_on(monkeypatch):
    """The thread of kfn.compiling (the announcement of a long compile) is stopped while
    the process forks, not counted against it: planarm reproduce runs inside one
    compiling scope, and its first-use compiling children are forked from there (a new
    interpreter would spend most of a second importing). A new thread watches on
    afterwards and still says what compiles; a forked child starts with no scope."""
    from planarm._kernels import fn as kfn
    from planarm._kernels import warm

    monkeypatch.setattr(kfn, "ANNOUNCE_AFTER", 0.0)
    monkeypatch.setattr(kfn._CompileCounter, "count", 0)
    monkeypatch.setattr(warm, "_elsewhere", {})     # no other process's child: not busy()
    monkeypatch.setattr(warm, "_children", {})
    lines = []
    monkeypatch.setattr(sys, "stderr", type("E", (), {"write": lambda self, t: lines.append(t),
                                                      "flush": lambda self: None})())
    at_fork = []
    real_fork = os.fork

    def fork():
        at_fork.append((threading.active_count(), threading.get_ident()))
        return real_fork()

    monkeypatch.setattr(os, "fork", fork)

    def report(jobs, answers):
        answers.write(f"{kfn._announce['pending']} {len(_fork._pausable)}\n".encode())
        answers.flush()

    with kfn.compiling("the test's loop"):
        before = [t for t in threading.enumerate() if t is not threading.current_thread()]
        assert len(before) == 1 and _fork.available()
        child = _fork.Child(report)
        assert at_fork == [(1, threading.get_ident())]   # forked with no other thread
        assert child.stdout.readline() == b"[] 0\n"
        child.stdin.close()
        assert child.wait() == 0
        child.stdout.close()
        after = [t for t in threading.enumerate() if t is not threading.current_thread()]
        assert len(after) == 1 and after[0] is not before[0] and not before[0].is_alive()
        kfn._CompileCounter.count += 1          # something compiled: the line is due
        for _ in range(100):
            if lines:
                break
            threading.Event().wait(0.05)
    assert threading.active_count() == 1 and not _fork._pausable
    assert any("compiling the test's loop" in t for t in lines), lines


def test_a_watcher_that_does_not_stop_keeps_the_process_from_forking(monkeypatch):
    """A registered thread still running after its pause (stuck writing to a blocked
    stderr, say) is no reason to fork with it: OSError, which every caller takes for
    "start a new interpreter", and the paused threads started again."""
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)
    t.start()
    started = []
    _fork.pausable(t, lambda: (lambda: started.append(True)))    # does not stop it
    try:
        assert _fork.available()
        with pytest.raises(OSError, match="did not stop"):
            _fork.Child(lambda jobs, answers: None)
        assert started == [True]
    finally:
        _fork.pausable(t, None)
        stop.set()
        t.join()


def _script(code, *, shell_suffix=""):
    """Run ``code`` in a new interpreter (through the shell, for ``shell_suffix``
    redirections); its exit status and stderr."""
    import shlex
    import subprocess

    cmd = f"{shlex.quote(sys.executable)} -c {shlex.quote(code)} {shell_suffix}"
    p = subprocess.run(cmd, shell=True, stderr=subprocess.PIPE, timeout=120)
    return p.returncode, p.stderr.decode()


_ECHO = """
from planarm import _fork
def echo(jobs, answers):
    for line in jobs:
        answers.write(line.upper()); answers.flush()
c = _fork.Child(echo)
c.stdin.write(b"ab\\n"); c.stdin.flush()
got = c.stdout.readline()
c.stdin.close()
assert c.wait() == 0, c.returncode
assert got == b"AB\\n", got
"""


def test_a_child_of_a_process_whose_stdout_is_closed_keeps_its_pipes():
    """With fd 1 closed a new pipe is numbered 1; the child points 1 at its stderr,
    which must not be the pipe the jobs come in on."""
    code, err = _script(_ECHO, shell_suffix=">&-")
    assert code == 0, err


def test_a_child_whose_parent_ignores_sigchld_ends_with_status_0():
    code, err = _script("import signal; signal.signal(signal.SIGCHLD, signal.SIG_IGN)\n"
                        + _ECHO.replace("assert c.wait() == 0", "assert c.wait() in (0,)"))
    assert code == 0, err


@pytest.mark.parametrize("exit_code, status", [(None, 0), (0, 0), (3, 3), ("why", 1)])
def test_system_exit_in_the_child_is_its_status(exit_code, status):
    def leave(jobs, answers):
        raise SystemExit(exit_code)

    assert _fork.Child(leave).wait() == status


def test_a_failed_fork_leaves_no_descriptor_open(monkeypatch):
    def no_fork():
        raise OSError(11, "Resource temporarily unavailable")

    before = sorted(os.listdir("/proc/self/fd"))
    monkeypatch.setattr(os, "fork", no_fork)
    with pytest.raises(OSError, match="Resource temporarily unavailable"):
        _fork.Child(lambda jobs, answers: None)
    assert sorted(os.listdir("/proc/self/fd")) == before


def test_ctrl_c_at_the_fork_never_runs_the_callers_code_in_the_child():
    """A SIGINT that reaches the child as it starts is held until it is in its own
    code: the child ends with 130, and the caller's code after the fork runs once."""
    code, err = _script("""
import os, signal, sys
from planarm import _fork
os.register_at_fork(after_in_child=lambda: signal.raise_signal(signal.SIGINT))
try:
    c = _fork.Child(lambda jobs, answers: None)
    status = c.wait()
finally:
    print(f"after the fork in {os.getpid()}", file=sys.stderr)
assert status == 130, status
""")
    assert code == 0, err
    assert err.count("after the fork in") == 1, err


def test_a_poll_while_another_thread_waits_does_not_take_the_status(forkable):
    """One waitpid at a time: a poll from another thread while wait() blocks returns
    None, and the exit status is the child's own, not 0."""
    import threading
    import time

    from planarm import _fork

    def run(jobs, answers):
        time.sleep(0.3)
        raise SystemExit(3)

    child = _fork.Child(run)
    codes = []
    waiter = threading.Thread(target=lambda: codes.append(child.wait()))
    waiter.start()
    polls = []
    while waiter.is_alive():
        polls.append(child.poll())
        time.sleep(0.01)
    waiter.join()
    child.stdin.close()
    child.stdout.close()
    assert codes == [3] and child.returncode == 3 and child.poll() == 3
    assert polls and all(p in (None, 3) for p in polls)
