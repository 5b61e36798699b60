"""Tests of planarm.validation: the report's section 3 checks, recomputed.

Our numbers are compared with closed forms written out here; the report's printed
numbers kept in ``validation.REPORT_*`` are compared with the report's own text
(parsed from the seed file when it is present).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import planarm
from planarm import ConfigError, PlanarArm, validation
from planarm.validation import section3

REPORT = Path("/work/shared/seed/000_4f15128531e1f8c4.txt")
SEED = PlanarArm.seed()


# -- independent closed forms (homogeneous links unless com/inertia are given) ---------


def fk3(lengths, q):
    a1, a2, a3 = lengths
    t1, t12, t123 = np.cumsum(q)
    return np.array([a1 * np.cos(t1) + a2 * np.cos(t12) + a3 * np.cos(t123),
                     a1 * np.sin(t1) + a2 * np.sin(t12) + a3 * np.sin(t123), t123])


def mass3(arm, q):
    """The report's section 2.1.3 M(q), with l = lengths, r = com, I = inertia."""
    l1, l2, _ = arm.lengths
    m1, m2, m3 = arm.masses
    r1, r2, r3 = arm.com
    I1, I2, I3 = arm.inertia
    c2, c3, c23 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
    M11 = (I1 + I2 + I3 + m1 * r1**2 + m2 * (l1**2 + r2**2 + 2 * l1 * r2 * c2)
           + m3 * (l1**2 + l2**2 + r3**2 + 2 * l1 * l2 * c2 + 2 * l1 * r3 * c23
                   + 2 * l2 * r3 * c3))
    M12 = (I2 + I3 + m2 * (r2**2 + l1 * r2 * c2)
           + m3 * (l2**2 + r3**2 + l1 * l2 * c2 + l1 * r3 * c23 + 2 * l2 * r3 * c3))
    M13 = I3 + m3 * (r3**2 + l1 * r3 * c23 + l2 * r3 * c3)
    M22 = I2 + I3 + m2 * r2**2 + m3 * (l2**2 + r3**2 + 2 * l2 * r3 * c3)
    M23 = I3 + m3 * (r3**2 + l2 * r3 * c3)
    M33 = I3 + m3 * r3**2
    return np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])


def gravity3(arm, q):
    """G = dV/dq of the report's (correct) potential energy V, general com."""
    l1, l2, _ = arm.lengths
    m1, m2, m3 = arm.masses
    r1, r2, r3 = arm.com
    t1, t12, t123 = np.cumsum(q)
    k1, k2, k3 = m1 * r1 + (m2 + m3) * l1, m2 * r2 + m3 * l2, m3 * r3
    return arm.gravity * np.array([k1 * np.cos(t1) + k2 * np.cos(t12) + k3 * np.cos(t123),
                                   k2 * np.cos(t12) + k3 * np.cos(t123), k3 * np.cos(t123)])


# -- our numbers --------------------------------------------------------------------------


def test_section3_configurations():
    s = section3()
    np.testing.assert_allclose(s.q_fk, np.deg2rad([30.0, 45.0, -15.0]), rtol=1e-15)
    np.testing.assert_allclose(s.q_dyn, np.deg2rad([14.0, 14.0, -9.0]), rtol=1e-15)


@pytest.mark.parametrize("arm", [
    SEED,
    PlanarArm([0.9, 0.7, 0.4], [1.5, 1.0, 0.5], com=[0.3, 0.35, 0.1], inertia=[0.1, 0.05, 0.01],
              gravity=3.7),
], ids=["seed", "other"])
def test_section3_values_equal_closed_forms(arm):
    s = section3(arm)
    np.testing.assert_allclose(s.pose, fk3(arm.lengths, s.q_fk), atol=1e-15)
    np.testing.assert_allclose(s.q_ik, s.q_fk, atol=1e-12)
    assert s.ik_error == pytest.approx(float(np.max(np.abs(s.q_ik - s.q_fk))), abs=0)
    assert s.ik_error < 1e-12
    np.testing.assert_allclose(s.M, mass3(arm, s.q_dyn), atol=1e-14)
    np.testing.assert_allclose(s.G, gravity3(arm, s.q_dyn), atol=1e-13)
    np.testing.assert_array_equal(s.C_qd, np.zeros(3))


def test_section3_seed_numbers_by_hand():
    s = section3()
    c, sn = np.cos, np.sin
    r = np.pi / 180
    x = c(30 * r) + c(75 * r) + 0.8 * c(60 * r)
    y = sn(30 * r) + sn(75 * r) + 0.8 * sn(60 * r)
    np.testing.assert_allclose(s.pose, [x, y, np.pi / 3], atol=1e-15)
    assert s.M[2, 2] == pytest.approx(1.0 * 0.8**2 / 12 + 1.0 * 0.4**2, rel=1e-15)
    assert s.G[2] == pytest.approx(9.81 * 1.0 * 0.4 * c(19 * r), rel=1e-14)


def test_section3_rejects_other_link_counts():
    with pytest.raises(ConfigError, match=r"^validate: the report's checks are for 3 links, "
                                          r"this arm has 2$"):
        section3(PlanarArm([1.0, 1.0], [1.0, 1.0]))


def test_to_dict_and_text():
    s = section3()
    d = s.to_dict()
    assert set(d) == {"fk", "ik", "dynamics", "reasons"}
    assert d["fk"]["x"] == s.pose[0] and d["fk"]["y"] == s.pose[1]
    assert d["fk"]["phi_deg"] == pytest.approx(60.0, abs=1e-12)
    assert d["fk"]["report"] == {"x": 1.375, "y": 1.899, "phi_deg": 60.0}
    assert d["ik"]["report_q_deg"] == [30.01, 44.98, -14.99]
    assert d["dynamics"]["M"] == s.M.tolist() and d["dynamics"]["G"] == s.G.tolist()
    assert d["dynamics"]["report"]["M"] == [list(r) for r in validation.REPORT_M]
    assert d["reasons"] == validation.REASONS
    text = s.text()
    for reason in validation.REASONS.values():
        assert reason in text
    assert f"x = {s.pose[0]:.4f} m, y = {s.pose[1]:.4f} m" in text
    assert "report:  x = 1.375 m, y = 1.899 m, phi = 60.0 deg" in text
    assert "report:  q = [30.01, 44.98, -14.99] deg" in text
    assert "    1.5935    0.8729    0.2063" in text
    assert "report  G(q):       [10.6343, 3.4954, 0.4638]" in text
    assert set(validation.REASONS) == {"fk", "ik", "M", "G"}


# -- the reasons given for the differences hold -------------------------------------------


def test_report_fk_is_the_pose_of_a_half_metre_third_link():
    # NOTES.md item 1: (1.375, 1.899) corresponds to a3 = 0.5 m
    arm = SEED.replace(lengths=[1.0, 1.0, 0.5], com=None, inertia=None)
    x, y, phi = planarm.fk(arm, np.deg2rad(validation.Q_FK_DEG))
    assert abs(x - validation.REPORT_FK[0]) < 5e-4
    assert abs(y - validation.REPORT_FK[1]) < 5e-4
    assert np.rad2deg(phi) == pytest.approx(validation.REPORT_FK[2])
    # and with Table 2's a3 = 0.8 m it is not
    s = section3()
    assert abs(s.pose[0] - validation.REPORT_FK[0]) > 0.1
    assert abs(s.pose[1] - validation.REPORT_FK[1]) > 0.1


def test_report_ik_round_trip_is_rounding_of_the_printed_pose():
    # feeding the rounded pose back into the exact IK of that arm gives the report's numbers
    arm = SEED.replace(lengths=[1.0, 1.0, 0.5], com=None, inertia=None)
    x, y, phi_deg = validation.REPORT_FK
    q = np.rad2deg(planarm.ik(arm, x, y, np.deg2rad(phi_deg), elbow="down"))
    np.testing.assert_array_equal(np.round(q, 2), validation.REPORT_IK)


def test_report_M_and_G_are_not_those_of_table_2():
    s = section3()
    assert abs(s.M[2, 2] - validation.REPORT_M[2][2]) > 0.2
    assert np.max(np.abs(s.G - validation.REPORT_G)) > 1.0


# -- the report's numbers are quoted correctly -------------------------------------------


@pytest.fixture(scope="module")
def section_3_text():
    if not REPORT.exists():
        pytest.skip(f"{REPORT} is not present")
    text = REPORT.read_text(encoding="utf-8")
    start = text.index("### 3.1 Validation of Kinematic Models")
    end = text.index("### 3.3 Simulation Setup")
    return text[start:end]


def _num(pattern, text):
    m = re.search(pattern, text)
    assert m, f"pattern {pattern!r} not found in the report"
    return [float(g) for g in m.groups()]


NUM = r"(-?\d+(?:\.\d+)?)"


def test_report_fk_numbers_quoted(section_3_text):
    q = _num(rf"\\theta_1 = {NUM}\^\\circ, \\theta_2 = {NUM}\^\\circ, \\theta_3 = {NUM}\^\\circ\$"
             r"\n- The resulting", section_3_text)
    assert tuple(q) == validation.Q_FK_DEG
    pose = _num(rf"pose was:\s+\$x = {NUM}\$\s+m,\s+\$y = {NUM}\$\s+m,\s+\$\\phi = {NUM}\^\\circ",
                section_3_text)
    assert tuple(pose) == validation.REPORT_FK
    given = _num(rf"Given:\s+\$x_e = {NUM}\$\s+m,\s+\$y_e = {NUM}\$\s+m,\s+\$\\phi = {NUM}",
                 section_3_text)
    assert tuple(given) == validation.REPORT_FK


def test_report_ik_numbers_quoted(section_3_text):
    q = _num(rf"returned:\s+\$\\theta_1 = {NUM}\^\\circ, \\theta_2 = {NUM}\^\\circ, "
             rf"\\theta_3 = {NUM}\^\\circ", section_3_text)
    assert tuple(q) == validation.REPORT_IK


def test_report_dynamics_numbers_quoted(section_3_text):
    q = _num(rf"q = \[{NUM}\^\\circ, {NUM}\^\\circ, {NUM}\^\\circ\]", section_3_text)
    assert tuple(q) == validation.Q_DYN_DEG
    m = re.search(r"M\(q\) = \\begin\{bmatrix\}(.*?)\\end\{bmatrix\}", section_3_text)
    rows = [[float(v) for v in row.split("&")] for row in m.group(1).split(r"\\")]
    assert tuple(tuple(r) for r in rows) == validation.REPORT_M
    g = re.search(r"G\(q\) = \\begin\{bmatrix\}(.*?)\\end\{bmatrix\}", section_3_text)
    assert tuple(float(v) for v in g.group(1).split(r"\\")) == validation.REPORT_G
    c = re.search(r"C\(q, \\dot\{q\}\)\\ddot\{q\} = \\begin\{bmatrix\}(.*?)\\end\{bmatrix\}",
                  section_3_text)
    assert [float(v) for v in c.group(1).split(r"\\")] == [0.0, 0.0, 0.0]


def test_table_2_matches_the_seed_arm():
    if not REPORT.exists():
        pytest.skip(f"{REPORT} is not present")
    text = REPORT.read_text(encoding="utf-8")
    table = text[text.index("Table 2: Physical and Inertial"):
                 text.index("Additional specifications")]
    rows = re.findall(r"^([123])\t([0-9.]+)\t([0-9.]+)$", table, flags=re.M)
    assert [int(r[0]) for r in rows] == [1, 2, 3]
    assert [float(r[1]) for r in rows] == SEED.lengths.tolist()
    assert [float(r[2]) for r in rows] == SEED.masses.tolist()
    assert "g = 9.81" in text and SEED.gravity == 9.81
