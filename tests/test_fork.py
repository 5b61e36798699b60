"""planarm._fork: helper processes forked from this one (Linux, one thread)."""

from __future__ import annotations

import os
import select
import signal
import sys
import threading

import pytest

from planarm import _fork

pytestmark = pytest.mark.skipif(not _fork.available(),
                                reason="forking is not available here (not Linux, or threads)")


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
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not _fork.available()
    finally:
        stop.set()
        t.join()
    assert _fork.available() == sys.platform.startswith("linux")
