"""The reduced robustness study that ``planarm reproduce`` runs by default, in a
background process (:func:`planarm.report.robustness.start_robustness`)."""

from __future__ import annotations

import pytest

from planarm.report.robustness import REDUCED, STUDY_FULL, start_robustness


def test_reduced_study_is_a_few_hundred_scenarios():
    assert 4 * REDUCED >= 200 and REDUCED < STUDY_FULL


def test_background_study_writes_its_database(tmp_path):
    from planarm.sweep import read_results

    db = tmp_path / "r.sqlite"
    job = start_robustness(db, 1)
    assert job.wait() == str(db)
    df = read_results(str(db))
    assert sorted(set(df["controller"])) == ["ctc", "pdg", "pid", "smc"] and len(df) == 4
    assert not (tmp_path / "r.sqlite.log").exists()


def test_a_failing_background_study_says_why(tmp_path):
    job = start_robustness(tmp_path / "r.sqlite", 0)
    with pytest.raises(RuntimeError, match=r"robustness study \(0 scenarios per controller.*"
                                           r"failed: .*samples"):
        job.wait()
    assert not (tmp_path / "r.sqlite.log").exists()


def test_a_cancelled_background_study_leaves_no_log(tmp_path):
    job = start_robustness(tmp_path / "r.sqlite", 50)
    job.cancel()
    assert job.proc.poll() is not None
    assert not (tmp_path / "r.sqlite.log").exists()
