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
        if not _fork.available():
            pytest.skip("forking is not available here (not Linux, or threads running)")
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
