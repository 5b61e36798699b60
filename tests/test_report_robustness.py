"""The reduced robustness study that ``planarm reproduce`` runs by default, in a
background process (:func:`planarm.report.robustness.start_robustness`)."""

from __future__ import annotations

import pytest

from planarm.report.robustness import REDUCED, STUDY_FULL, start_robustness


@pytest.fixture(params=["forked", "new interpreter"])
def how(request, monkeypatch):
    """Each background study runs both ways: forked from this process where that is
    safe, else in a new interpreter (planarm._fork.available)."""
    from planarm import _fork

    if request.param == "forked":
        request.getfixturevalue("forkable")
    else:
        monkeypatch.setattr(_fork, "available", lambda: False)
    return request.param


def _is_forked(job):
    from planarm import _fork

    return isinstance(job.proc, _fork.Child)


def test_reduced_study_is_a_few_hundred_scenarios():
    assert 4 * REDUCED >= 200 and REDUCED < STUDY_FULL


def test_background_study_writes_its_database(tmp_path, how):
    from planarm.sweep import read_results

    db = tmp_path / "r.sqlite"
    job = start_robustness(db, 1)
    assert _is_forked(job) == (how == "forked")
    assert job.wait() == str(db)
    df = read_results(str(db))
    assert sorted(set(df["controller"])) == ["ctc", "pdg", "pid", "smc"] and len(df) == 4
    assert not (tmp_path / "r.sqlite.log").exists()


def test_a_failing_background_study_says_why(tmp_path, how):
    job = start_robustness(tmp_path / "r.sqlite", 0)
    assert _is_forked(job) == (how == "forked")
    with pytest.raises(RuntimeError, match=r"robustness study \(0 scenarios per controller.*"
                                           r"failed: .*samples"):
        job.wait()
    assert not (tmp_path / "r.sqlite.log").exists()


def test_a_cancelled_background_study_leaves_no_log(tmp_path, how):
    job = start_robustness(tmp_path / "r.sqlite", 50)
    assert _is_forked(job) == (how == "forked")
    job.cancel()
    assert job.proc.poll() is not None
    assert not (tmp_path / "r.sqlite.log").exists()


def test_kernels_cached_says_whether_the_loop_and_every_law_are_cached(monkeypatch):
    from planarm._kernels import warm
    from planarm.controllers import CONTROLLERS
    from planarm.report.robustness import STUDY, kernels_cached

    monkeypatch.setattr(warm, "cold", lambda name: False)
    assert kernels_cached()
    smc = CONTROLLERS["smc"].kernel().dispatcher
    assert "smc" in STUDY["controllers"]
    monkeypatch.setattr(warm, "cold", lambda name: name is smc)
    assert not kernels_cached()
    monkeypatch.setattr(warm, "cold", lambda name: name == "rk4_batch")
    assert not kernels_cached()


def test_a_failed_fork_starts_a_new_interpreter(tmp_path, monkeypatch):
    from planarm import _fork

    def no_fork():
        raise OSError(12, "Cannot allocate memory")

    monkeypatch.setattr(_fork, "available", lambda: True)
    monkeypatch.setattr(_fork.os, "fork", no_fork)
    job = start_robustness(tmp_path / "r.sqlite", 1)
    assert not _is_forked(job)
    assert job.wait() == str(tmp_path / "r.sqlite")


def test_a_study_beyond_a_sweeps_limit_is_refused_before_it_starts(tmp_path):
    from planarm import ConfigError
    from planarm.report.robustness import MAX_SAMPLES

    with pytest.raises(ConfigError, match=f"samples: expected at most {MAX_SAMPLES:,} "
                                          f"scenarios per controller"):
        start_robustness(tmp_path / "r.sqlite", MAX_SAMPLES + 1)
    assert list(tmp_path.iterdir()) == []
