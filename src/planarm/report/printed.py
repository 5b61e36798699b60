"""The numbers the report printed, quoted for comparison only.

Source: "Modeling and Control of a 3-DOF RRR Serial Manipulator" (E. Gunay, Yildiz
Technical University, June 2025). Nothing in planarm is computed from or tuned to
these values; the report pages show them beside ours with the reason for each
difference (:data:`ERRATA`). Tests check that they are quoted correctly.
"""

from __future__ import annotations

#: Tables 5-7: the printed maxima of M_ii and the gains derived from them
M_MAX = (9.7058, 1.4669, 0.3800)
KD = (97.058, 14.669, 3.800)
KP = (242.645, 36.673, 9.500)
#: Table 8: sliding mode
SMC_LAMBDA = (10.0, 10.0, 10.0)
SMC_KS = (50.0, 40.0, 30.0)
SMC_EPS = 0.01

#: Table 9 (joint-space RMS, rad, set point) per controller
TABLE9 = {
    "pd": (0.0721, 0.0632, 0.0371),
    "ctc": (0.1659, 0.1079, 0.1229),
    "impedance": (0.1659, 0.1079, 0.1229),
    "smc": (0.0573, 0.0308, 0.0371),
}
#: section 4.1.4 prints impedance q1 as 0.1658 (Table 9 says 0.1659)
IMPEDANCE_SECTION_414 = (0.1658, 0.1079, 0.1229)
#: Table 10 (joint-space RMS, rad, static holding)
TABLE10 = {"open": (0.4476, 0.1625, 0.0870), "gravity": (0.0, 0.0, 0.0)}
#: Table 11 (task-space RMS, m, circle)
TABLE11 = {"pd": 0.0024, "ctc": 0.0002, "impedance": 0.0002, "smc": 0.0001}
#: Table 12 (task-space RMS, m, static holding)
TABLE12 = {"open": 3.3875, "gravity": 0.0}

#: the report's names of the controllers
NAMES = {"open": "Open Loop", "pd": "PD", "ctc": "CTC", "gravity": "Gravity Compensation",
         "impedance": "Impedance", "smc": "VSC", "pdg": "PD + gravity", "pid": "PID"}

#: why our numbers differ, per topic (see also planarm.validation.REASONS)
ERRATA = {
    "m_max": (
        "The report's maxima of M_ii (9.7058, 1.4669, 0.3800) are not those of its own arm. "
        "M33 = I3 + m3 r3^2 does not depend on q and equals 0.2133 for a 1 kg, 0.8 m "
        "homogeneous rod, so its maximum is 0.2133, not 0.38; M11 and M22 are largest "
        "with the arm stretched (q2 = q3 = 0). Our gains follow the report's method "
        "(Kd = 2 zeta wn M_ii,max, Kp = wn^2 M_ii,max) applied to the correct maxima."),
    "c_qd": (
        "The printed C(q, qd) qd keeps only m2 terms and drops every m3 and qd3 term; "
        "ours is the Christoffel-symbol C of the report's own formula, checked against "
        "Pinocchio and a SymPy derivation, with dM/dt - 2C skew-symmetric."),
    "g": (
        "The printed G1 and G2 replace cos(q1 + q2) by cos q2 cos q1 (and similarly for "
        "q3); ours is the gradient of the report's (correct) potential energy V."),
    "impedance": (
        "The report's impedance law (section 4.1.4) is the computed-torque law with Kd in "
        "place of Kv; with the same gains the two give identical results, as its own "
        "Tables 9 and 11 show. We implement it as written."),
    "pd_gravity": (
        "Under g = 9.81 a PD controller without gravity compensation cannot reach its set "
        "point: it settles where Kp (q_d - q) = G(q), an error of about Kp^-1 G(q). The "
        "report's PD numbers cannot be reproduced by a PD without gravity terms on its arm."),
    "circle_start": (
        "The circle starts from rest (qd0 = 0) while the reference already moves, so every "
        "controller has an initial transient that is part of the RMS. Our references are "
        "analytic (IK and the Jacobian); the report interpolated them linearly."),
    "hold_bound": (
        "The report's open-loop rows of Tables 10 and 12 cannot both be right: the "
        "end effector moves at most sum_i (a_i + ... + a_3) |dq_i| when the joints move "
        "by dq, so its joint RMS (0.4476, 0.1625, 0.0870 rad) bound the task-space RMS "
        "by sum_i (a_i + ... + a_3) RMS_i, less than half the 3.3875 m it prints; the "
        "reason of Table 12's open-loop row computes the bound from the arm's lengths."),
    "tables": (
        "The report's Tables 9-12 disagree with its own conclusion in places (PD beats CTC "
        "in Table 9). Our tables report what our simulations give; the verdicts are "
        "written from our numbers."),
    "gains_model_based": (
        "The report uses the same M_ii,max-scaled gains in computed torque, whose closed "
        "loop is e'' + Kv e' + Kp e = 0 without the inertia: each joint then has "
        "wn = sqrt(Kp_i) and zeta = Kv_i / (2 sqrt(Kp_i)), not the designed values. We keep "
        "the report's protocol; the gain table shows the effective wn and zeta."),
}
