"""Tests of planarm.kinematics against independent references written here.

References: the report's DH matrix (section 2.1.1) multiplied out in numpy, the
closed-form sum formula for the pose, central finite differences for every
Jacobian, numpy's SVD for the singularity measures.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planarm
from planarm import ConfigError, ConvergenceError, PlanarArm, UnreachableError

PI = np.pi
SEED = PlanarArm.seed()


# -- strategies and independent references -------------------------------------------


@st.composite
def arm_and_q(draw, n=None, min_n=1, max_n=7):
    """A random valid arm (general com and inertia) and a joint configuration."""
    n = draw(st.integers(min_n, max_n)) if n is None else n
    fl = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=n, max_size=n)  # noqa: E731
    lengths = np.array(draw(fl(0.2, 2.0)))
    masses = draw(fl(0.1, 5.0))
    frac = np.array(draw(fl(0.0, 1.0)))
    inertia = draw(fl(0.0, 1.0))
    arm = PlanarArm(lengths, masses, com=frac * lengths, inertia=inertia)
    # no subnormal angles: numpy 1.24's det(J J^T), the independent reference of the
    # singularity measures, returns nan for them (planarm's own answer is 0.0)
    q = np.array(draw(st.lists(st.floats(-PI, PI, allow_subnormal=False), min_size=n,
                               max_size=n)))
    return arm, q


def dh(theta, a):
    """The report's T_i^{i-1} (section 2.1.1) with d = alpha = 0."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0, a * c],
                     [s, c, 0.0, a * s],
                     [0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])


def fk_ref(lengths, q):
    """x = sum a_k cos(theta_k), y = sum a_k sin(theta_k), phi = theta_n."""
    th = np.cumsum(q)
    return np.array([np.sum(lengths * np.cos(th)), np.sum(lengths * np.sin(th)), th[-1]])


def joints_ref(lengths, q):
    th = np.cumsum(q)
    pts = np.zeros((len(q) + 1, 2))
    pts[1:, 0] = np.cumsum(lengths * np.cos(th))
    pts[1:, 1] = np.cumsum(lengths * np.sin(th))
    return pts


def com_ref(arm, q):
    """Centre of mass of each link: start of link k plus com_k along the link, (n, 2)."""
    th = np.cumsum(q)
    start = joints_ref(arm.lengths, q)[:-1]
    return start + arm.com[:, None] * np.column_stack([np.cos(th), np.sin(th)])


def jacobian_ref(lengths, q):
    """Closed-form end-effector Jacobian: column j = (-(y_e - y_j), x_e - x_j, 1)."""
    pts = joints_ref(lengths, q)
    e = pts[-1]
    J = np.ones((3, len(q)))
    J[0] = -(e[1] - pts[:-1, 1])
    J[1] = e[0] - pts[:-1, 0]
    return J


def central_diff(f, x, h=1e-6):
    """d f / d x column by column, shape f(x).shape + (len(x),)."""
    cols = []
    for j in range(len(x)):
        dx = np.zeros_like(x)
        dx[j] = h
        cols.append((np.asarray(f(x + dx)) - np.asarray(f(x - dx))) / (2 * h))
    return np.stack(cols, axis=-1)


def wrapped_close(a, b, atol):
    """a == b modulo 2 pi, elementwise."""
    d = np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))
    return np.all(np.abs(d) <= atol)


def in_half_open(a):
    a = np.asarray(a)
    return np.all((a > -PI) & (a <= PI))


# -- frames ---------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(arm_and_q())
def test_frames_are_rigid_and_equal_the_product_of_dh_matrices(aq):
    arm, q = aq
    T = planarm.frames(arm, q)
    assert T.shape == (arm.n + 1, 4, 4)
    np.testing.assert_array_equal(T[0], np.eye(4))
    product = np.eye(4)
    for k in range(arm.n + 1):
        if k > 0:
            product = product @ dh(q[k - 1], arm.lengths[k - 1])
        np.testing.assert_allclose(T[k], product, atol=1e-12)
        R = T[k, :3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_array_equal(T[k, 3], [0.0, 0.0, 0.0, 1.0])
        np.testing.assert_array_equal(T[k, 2], [0.0, 0.0, 1.0, 0.0])
        np.testing.assert_array_equal(T[k, :2, 2], [0.0, 0.0])
    # the last frame is the end-effector pose
    x, y, phi = planarm.fk(arm, q)
    np.testing.assert_allclose(T[-1, :2, 3], [x, y], atol=1e-12)
    assert wrapped_close(np.arctan2(T[-1, 1, 0], T[-1, 0, 0]), phi, 1e-12)


# -- forward kinematics ---------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(arm_and_q())
def test_fk_equals_closed_form_sum(aq):
    arm, q = aq
    np.testing.assert_allclose(planarm.fk(arm, q), fk_ref(arm.lengths, q), atol=1e-12)


def test_fk_phi_is_not_wrapped():
    q = np.array([3.0, 3.0, 3.0])
    assert planarm.fk(SEED, q)[2] == pytest.approx(9.0, abs=1e-15)


def test_fk_straight_arm_and_report_configuration():
    np.testing.assert_allclose(planarm.fk(SEED, np.zeros(3)), [2.8, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(planarm.fk(SEED, [PI / 2, 0, 0]), [0.0, 2.8, PI / 2], atol=1e-15)
    q = np.deg2rad([30.0, 45.0, -15.0])
    expected = [np.cos(PI / 6) + np.cos(5 * PI / 12) + 0.8 * np.cos(PI / 3),
                np.sin(PI / 6) + np.sin(5 * PI / 12) + 0.8 * np.sin(PI / 3), PI / 3]
    np.testing.assert_allclose(planarm.fk(SEED, q), expected, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(arm_and_q())
def test_joint_positions(aq):
    arm, q = aq
    pts = planarm.joint_positions(arm, q)
    assert pts.shape == (arm.n + 1, 2)
    np.testing.assert_array_equal(pts[0], [0.0, 0.0])
    np.testing.assert_allclose(pts, joints_ref(arm.lengths, q), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), arm.lengths,
                               rtol=1e-12)
    np.testing.assert_allclose(pts[-1], planarm.fk(arm, q)[:2], atol=1e-15)
    np.testing.assert_allclose(pts, planarm.frames(arm, q)[:, :2, 3], atol=1e-15)


# -- Jacobians ------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(arm_and_q())
def test_jacobian_matches_finite_differences_of_fk(aq):
    arm, q = aq
    J = planarm.jacobian(arm, q)
    assert J.shape == (3, arm.n)
    np.testing.assert_allclose(J, central_diff(lambda x: planarm.fk(arm, x), q), atol=1e-7)
    np.testing.assert_allclose(J, jacobian_ref(arm.lengths, q), atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(arm_and_q(), st.lists(st.floats(-3.0, 3.0), min_size=7, max_size=7))
def test_jacobian_dot_matches_finite_differences_along_qd(aq, qd_all):
    arm, q = aq
    qd = np.array(qd_all[:arm.n])
    Jd = planarm.jacobian_dot(arm, q, qd)
    assert Jd.shape == (3, arm.n)
    h = 1e-6
    fd = (planarm.jacobian(arm, q + h * qd) - planarm.jacobian(arm, q - h * qd)) / (2 * h)
    np.testing.assert_allclose(Jd, fd, atol=1e-6)
    np.testing.assert_array_equal(Jd[2], np.zeros(arm.n))


@settings(max_examples=40, deadline=None)
@given(arm_and_q())
def test_com_jacobians_match_finite_differences_of_com_positions(aq):
    arm, q = aq
    Jc = planarm.com_jacobians(arm, q)
    assert Jc.shape == (arm.n, 3, arm.n)
    fd = central_diff(lambda x: com_ref(arm, x), q)  # (n, 2, n)
    np.testing.assert_allclose(Jc[:, :2, :], fd, atol=1e-7)
    # the angle of link k is q_1 + ... + q_k: J_omega row is 1 up to k, then 0
    np.testing.assert_array_equal(Jc[:, 2, :], np.tril(np.ones((arm.n, arm.n))))


def test_com_jacobians_are_the_reports_for_the_seed_arm():
    # section 2.1.3, J_v1 / J_v2 / J_v3 written out for homogeneous links
    q = np.array([0.3, -0.7, 1.1])
    a1, a2, a3 = SEED.lengths
    t1, t12, t123 = np.cumsum(q)
    s, c = np.sin, np.cos
    Jv1 = [[-a1 / 2 * s(t1), 0, 0], [a1 / 2 * c(t1), 0, 0]]
    Jv2 = [[-a1 * s(t1) - a2 / 2 * s(t12), -a2 / 2 * s(t12), 0],
           [a1 * c(t1) + a2 / 2 * c(t12), a2 / 2 * c(t12), 0]]
    Jv3 = [[-a1 * s(t1) - a2 * s(t12) - a3 / 2 * s(t123), -a2 * s(t12) - a3 / 2 * s(t123),
            -a3 / 2 * s(t123)],
           [a1 * c(t1) + a2 * c(t12) + a3 / 2 * c(t123), a2 * c(t12) + a3 / 2 * c(t123),
            a3 / 2 * c(t123)]]
    Jc = planarm.com_jacobians(SEED, q)
    for k, Jv in enumerate((Jv1, Jv2, Jv3)):
        np.testing.assert_allclose(Jc[k, :2], Jv, atol=1e-15)


# -- analytic inverse kinematics ------------------------------------------------------


@st.composite
def arm3(draw):
    lengths = draw(st.lists(st.floats(0.2, 2.0), min_size=3, max_size=3))
    return PlanarArm(lengths, [1.0, 1.0, 1.0])


@settings(max_examples=80, deadline=None)
@given(arm3(), st.floats(-PI, PI), st.floats(0.05, PI - 0.05), st.floats(-PI, PI),
       st.sampled_from(["down", "up"]))
def test_ik_inverts_fk_on_the_chosen_branch(arm, q1, q2abs, q3, elbow):
    q2 = q2abs if elbow == "down" else -q2abs
    q = np.array([q1, q2, q3])
    x, y, phi = planarm.fk(arm, q)
    q_back = planarm.ik(arm, x, y, phi, elbow=elbow)
    assert q_back.shape == (3,)
    assert in_half_open(q_back)
    assert wrapped_close(q_back, q, 1e-9)
    # the other branch reaches the same pose with the opposite sign of q2
    other = planarm.ik(arm, x, y, phi, elbow="up" if elbow == "down" else "down")
    assert np.sign(other[1]) == -np.sign(q2)
    p = planarm.fk(arm, other)
    np.testing.assert_allclose(p[:2], [x, y], atol=1e-9)
    assert wrapped_close(p[2], phi, 1e-9)


@settings(max_examples=80, deadline=None)
@given(arm3(), st.floats(0.0, 1.0), st.floats(-PI, PI), st.floats(-20.0, 20.0))
def test_ik_branch_signs_and_wrapping_for_any_reachable_target(arm, frac, beta, phi):
    a1, a2, a3 = arm.lengths
    r = abs(a1 - a2) + frac * (a1 + a2 - abs(a1 - a2))
    x = r * np.cos(beta) + a3 * np.cos(phi)
    y = r * np.sin(beta) + a3 * np.sin(phi)
    down = planarm.ik(arm, x, y, phi, elbow="down")
    up = planarm.ik(arm, x, y, phi, elbow="up")
    for q in (down, up):
        assert np.all(np.isfinite(q))
        assert in_half_open(q)
        p = planarm.fk(arm, q)
        np.testing.assert_allclose(p[:2], [x, y], atol=1e-7)
        assert wrapped_close(p[2], phi, 1e-9)
    assert down[1] >= 0.0
    # the folded arm q2 = -pi wraps to +pi, the only value the (-pi, pi] convention allows
    assert up[1] <= 0.0 or up[1] == PI


def test_ik_default_is_elbow_down():
    q = np.array([0.2, 0.9, -0.4])
    np.testing.assert_allclose(planarm.ik(SEED, *planarm.fk(SEED, q)), q, atol=1e-12)


@pytest.mark.parametrize("elbow", ["down", "up"])
@pytest.mark.parametrize("q1, q3", [(0.3, 0.2), (-2.0, 3.0), (PI, -PI / 2)])
def test_ik_at_fully_stretched_boundary(elbow, q1, q3):
    q = np.array([q1, 0.0, q3])
    x, y, phi = planarm.fk(SEED, q)
    sol = planarm.ik(SEED, x, y, phi, elbow=elbow)
    assert np.all(np.isfinite(sol))
    assert abs(sol[1]) < 1e-7
    assert wrapped_close(sol, q, 1e-7)
    np.testing.assert_allclose(planarm.fk(SEED, sol)[:2], [x, y], atol=1e-12)


@pytest.mark.parametrize("elbow", ["down", "up"])
def test_ik_at_folded_boundary(elbow):
    arm = PlanarArm([1.0, 0.6, 0.5], [1.0, 1.0, 1.0])  # inner radius |a1 - a2| = 0.4
    q = np.array([0.7, PI, -0.3])
    x, y, phi = planarm.fk(arm, q)
    sol = planarm.ik(arm, x, y, phi, elbow=elbow)
    assert np.all(np.isfinite(sol))
    assert abs(abs(sol[1]) - PI) < 1e-7
    assert wrapped_close(sol, q, 1e-7)
    np.testing.assert_allclose(planarm.fk(arm, sol)[:2], [x, y], atol=1e-12)


@pytest.mark.parametrize("elbow", ["down", "up"])
def test_ik_wrist_at_the_base_of_an_equal_link_arm(elbow):
    # a1 == a2: the folded arm puts the wrist on the base, where q1 is arbitrary
    q = np.array([0.3, PI, 0.2])
    x, y, phi = planarm.fk(SEED, q)
    sol = planarm.ik(SEED, x, y, phi, elbow=elbow)
    assert np.all(np.isfinite(sol))
    np.testing.assert_allclose(planarm.fk(SEED, sol)[:2], [x, y], atol=1e-12)
    assert wrapped_close(planarm.fk(SEED, sol)[2], phi, 1e-12)


@pytest.mark.parametrize("rel", [1e-12, 2e-10])
def test_ik_accepts_targets_just_outside_the_boundary(rel):
    # within the documented relative tolerance 1e-9 on the law-of-cosines argument
    # c2 = (r^2 - a1^2 - a2^2) / (2 a1 a2) = 1 + 4 rel + ... for a1 = a2 = 1, r = 2 (1 + rel)
    r = 2.0 * (1 + rel)
    sol = planarm.ik(SEED, r + 0.8, 0.0, 0.0)
    assert np.all(np.isfinite(sol))
    np.testing.assert_allclose(sol, [0.0, 0.0, 0.0], atol=1e-12)
    with pytest.raises(UnreachableError):
        planarm.ik(SEED, 2.0 * (1 + 1e-9) + 0.8, 0.0, 0.0)


def test_ik_unreachable_outside_message():
    with pytest.raises(UnreachableError) as info:
        planarm.ik(SEED, 5.0, 0.0, 0.0)
    assert isinstance(info.value, ValueError)
    assert str(info.value) == (
        "target unreachable: the wrist centre (4.2, 0) is 4.2 m from the base, outside the "
        "reachable annulus [0, 2] m of links 1-2")
    with pytest.raises(UnreachableError, match=r"is 2\.00001 m from the base"):
        planarm.ik(SEED, 2.00001 + 0.8, 0.0, 0.0)


def test_ik_unreachable_inside_message():
    arm = PlanarArm([1.0, 0.6, 0.5], [1.0, 1.0, 1.0])
    with pytest.raises(UnreachableError) as info:
        planarm.ik(arm, 0.6, 0.0, 0.0, elbow="up")  # wrist at (0.1, 0)
    assert str(info.value) == (
        "target unreachable: the wrist centre (0.1, 0) is 0.1 m from the base, outside the "
        "reachable annulus [0.4, 1.6] m of links 1-2")


@pytest.mark.parametrize("n", [1, 2, 4, 7])
def test_ik_requires_three_links(n):
    arm = PlanarArm(np.ones(n), np.ones(n))
    with pytest.raises(ConfigError) as info:
        planarm.ik(arm, 0.5, 0.5, 0.0)
    assert str(info.value) == (f"ik: the analytic solution is for 3 links, this arm has {n}; "
                               "use ik_numeric")


def test_ik_argument_errors():
    with pytest.raises(ConfigError,
                       match=r"^elbow: expected one of 'down', 'up', 'auto', got 'left'$"):
        planarm.ik(SEED, 1.0, 1.0, 0.0, elbow="left")
    with pytest.raises(ConfigError, match=r"^x: expected a finite number, got nan$"):
        planarm.ik(SEED, np.nan, 1.0, 0.0)
    with pytest.raises(ConfigError, match=r"^phi: expected a number, got 'up'$"):
        planarm.ik(SEED, 1.0, 1.0, "up")
    with pytest.raises(ConfigError, match=r"^arm: expected a planarm.PlanarArm, got dict$"):
        planarm.ik({}, 1.0, 1.0, 0.0)


@settings(max_examples=60, deadline=None)
@given(st.floats(-1e3, 1e3))
def test_wrap_angle(a):
    w = float(planarm.wrap_angle(a))
    assert -PI < w <= PI
    k = (a - w) / (2 * PI)
    assert abs(k - round(k)) < 1e-9


def test_wrap_angle_edges():
    np.testing.assert_array_equal(planarm.wrap_angle([PI, -PI, 0.0]), [PI, PI, 0.0])
    assert planarm.wrap_angle(2 * PI) == pytest.approx(0.0, abs=1e-15)
    assert planarm.wrap_angle(-PI / 2) == -PI / 2


# -- numerical inverse kinematics -----------------------------------------------------


def _random_reachable_cases(n, count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        arm = PlanarArm(rng.uniform(0.3, 1.5, n), rng.uniform(0.5, 2.0, n))
        q = rng.uniform(-PI, PI, n)
        yield arm, q, planarm.fk(arm, q)


@pytest.mark.parametrize("with_phi", [True, False], ids=["pose", "position"])
@pytest.mark.parametrize("n", [2, 4, 5, 7])
def test_ik_numeric_reaches_targets_from_fk_of_random_q(n, with_phi):
    # every target here is reachable by construction: it is FK of a random q
    failures = []
    for arm, q, (x, y, phi) in _random_reachable_cases(n, 100, seed=1000 + n):
        try:
            sol = planarm.ik_numeric(arm, x, y, phi if with_phi else None)
        except ConvergenceError as exc:
            failures.append(f"lengths={arm.lengths.tolist()} q={q.tolist()}: {exc}")
            continue
        assert sol.shape == (n,) and in_half_open(sol)
        p = planarm.fk(arm, sol)
        np.testing.assert_allclose(p[:2], [x, y], atol=1e-10)
        if with_phi:
            assert wrapped_close(p[2], phi, 1e-10)
    assert not failures, (f"{len(failures)} of 100 reachable targets did not converge, "
                          f"first: {failures[0]}")


@pytest.mark.parametrize("n", [2, 4, 5, 7])
def test_ik_numeric_from_a_nearby_guess_returns_the_nearby_solution(n):
    for arm, q, (x, y, phi) in _random_reachable_cases(n, 20, seed=2000 + n):
        sol = planarm.ik_numeric(arm, x, y, phi, q0=q + 0.01)
        p = planarm.fk(arm, sol)
        np.testing.assert_allclose(p[:2], [x, y], atol=1e-10)
        assert wrapped_close(p[2], phi, 1e-10)
        if n == 2:  # two joints, three equations: the solution is unique
            assert wrapped_close(sol, q, 1e-8)


def test_ik_numeric_matches_analytic_ik_for_three_links():
    q = np.array([0.4, 1.0, -0.6])
    x, y, phi = planarm.fk(SEED, q)
    sol = planarm.ik_numeric(SEED, x, y, phi, q0=q + 0.05)
    assert wrapped_close(sol, planarm.ik(SEED, x, y, phi, elbow="down"), 1e-9)


@pytest.mark.parametrize("phi, target_text", [(0.0, "(10, 0, 0)"), (None, "(10, 0)")])
def test_ik_numeric_unreachable_raises_convergence_error(phi, target_text):
    arm = PlanarArm([1.0, 0.8, 0.6, 0.4], [1.0, 1.0, 1.0, 1.0])
    with pytest.raises(ConvergenceError) as info:
        planarm.ik_numeric(arm, 10.0, 0.0, phi, max_iter=50)
    msg = str(info.value)
    assert isinstance(info.value, RuntimeError)
    assert msg.startswith("ik_numeric: did not converge in 50 iterations; residual ")
    assert f"(target {target_text}, reach 2.8 m): the target may be unreachable" in msg
    residual = float(msg.split("residual ")[1].split(" ")[0])
    assert residual >= 10.0 - 2.8 - 1e-3


def test_ik_numeric_argument_errors():
    arm = PlanarArm([1.0, 1.0, 1.0, 1.0], [1.0] * 4)
    with pytest.raises(ConfigError, match=r"^q0: expected shape \(4,\) or \(B, 4\) for this "
                                          r"4-link arm, got \(3,\)$"):
        planarm.ik_numeric(arm, 1.0, 1.0, q0=[0.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match=r"^damping: expected a value >= 0.0, got -1.0$"):
        planarm.ik_numeric(arm, 1.0, 1.0, damping=-1.0)
    with pytest.raises(ConfigError, match=r"^y: expected a finite number, got inf$"):
        planarm.ik_numeric(arm, 1.0, np.inf)


# -- inverse kinematics along a path --------------------------------------------------


def _max_step(path):
    return float(np.max(np.abs(np.diff(path, axis=0))))


@pytest.mark.parametrize("elbow", ["down", "up"])
def test_ik_path_report_circle_is_continuous_on_one_branch(elbow):
    # report Table 4: centre (1.5, 0), radius 0.5, omega 0.5 rad/s, phi = 0, 20 s, dt 0.01
    t = np.linspace(0.0, 20.0, 2001)
    x = 1.5 + 0.5 * np.cos(0.5 * t)
    y = 0.5 * np.sin(0.5 * t)
    path = planarm.ik_path(SEED, x, y, 0.0, elbow=elbow)
    assert path.shape == (2001, 3)
    pose = planarm.fk(SEED, path)
    np.testing.assert_allclose(pose[:, 0], x, atol=1e-12)
    np.testing.assert_allclose(pose[:, 1], y, atol=1e-12)
    assert wrapped_close(pose[:, 2], 0.0, 1e-12)
    assert _max_step(path) < 0.02
    if elbow == "down":
        assert np.all(path[:, 1] > 0)
    else:
        assert np.all(path[:, 1] < 0)
    # each sample is the analytic solution of that branch, modulo 2 pi
    for i in range(0, 2001, 100):
        assert wrapped_close(path[i], planarm.ik(SEED, x[i], y[i], 0.0, elbow=elbow), 1e-12)


def test_ik_path_crossing_phi_pi_has_no_jumps():
    s = np.linspace(0.0, 1.0, 401)
    x = 0.2 + 0.3 * np.cos(2 * PI * s)
    y = 0.8 + 0.3 * np.sin(2 * PI * s)
    phi = PI - 0.6 + 1.2 * s  # crosses phi = pi
    wrapped_phi = planarm.wrap_angle(phi)  # the same path with a 2 pi jump in phi
    assert np.max(np.abs(np.diff(wrapped_phi))) > 6.0
    for phis in (phi, wrapped_phi):
        path = planarm.ik_path(SEED, x, y, phis, elbow="down")
        assert _max_step(path) < 0.05
        assert np.all(path[:, 1] > 0)
        pose = planarm.fk(SEED, path)
        np.testing.assert_allclose(pose[:, :2], np.column_stack([x, y]), atol=1e-12)
        np.testing.assert_allclose(pose[:, 2], phi, atol=1e-9)  # unwrapped, continuous
    np.testing.assert_allclose(planarm.ik_path(SEED, x, y, phi),
                               planarm.ik_path(SEED, x, y, wrapped_phi), atol=1e-9)


def test_ik_path_around_the_base_unwraps_q1():
    s = np.linspace(0.0, 4 * PI, 801)
    x, y = 1.6 * np.cos(s) + 0.8 * np.cos(s), 1.6 * np.sin(s) + 0.8 * np.sin(s)
    path = planarm.ik_path(SEED, x, y, s, elbow="up")
    assert _max_step(path) < 0.05
    assert path[-1, 0] - path[0, 0] == pytest.approx(4 * PI, abs=1e-9)
    assert np.all(path[:, 1] < 0)


def test_ik_path_numeric_for_four_links_is_continuous():
    arm = PlanarArm([1.0, 0.8, 0.6, 0.4], [1.0, 1.0, 1.0, 1.0])
    s = np.linspace(0.0, 2 * PI, 201)
    x, y = 1.4 + 0.3 * np.cos(s), 0.5 + 0.3 * np.sin(s)
    q0 = planarm.ik_numeric(arm, x[0], y[0], 0.3)
    path = planarm.ik_path(arm, x, y, 0.3, q0=q0)
    assert path.shape == (201, 4)
    assert _max_step(path) < 0.1
    pose = planarm.fk(arm, path)
    np.testing.assert_allclose(pose[:, :2], np.column_stack([x, y]), atol=1e-10)
    assert wrapped_close(pose[:, 2], 0.3, 1e-10)


def test_ik_path_q0_selects_the_branch_and_the_turn():
    x, y = np.array([1.5, 1.6, 1.7]), np.array([0.2, 0.25, 0.3])
    up = planarm.ik(SEED, x[0], y[0], 0.0, elbow="up")
    q0 = up + np.array([2 * PI, 0.0, 0.0])
    path = planarm.ik_path(SEED, x, y, 0.0, elbow="down", q0=q0)
    np.testing.assert_allclose(path[0], q0, atol=1e-12)
    assert np.all(path[:, 1] < 0)


def test_ik_path_errors():
    x = np.array([1.5, 1.6, 9.0, 1.7])
    y = np.zeros(4)
    with pytest.raises(UnreachableError, match=r"^ik_path: sample 2: target unreachable: "):
        planarm.ik_path(SEED, x, y, 0.0)
    with pytest.raises(ConfigError, match=r"^ik_path: expected x and y of the same shape "
                                          r"\(N,\), got \(4,\) and \(3,\)$"):
        planarm.ik_path(SEED, x, np.zeros(3), 0.0)
    arm4 = PlanarArm([1.0] * 4, [1.0] * 4)
    with pytest.raises(ConvergenceError, match=r"^ik_path: sample 1: ik_numeric: did not "):
        planarm.ik_path(arm4, [2.0, 9.0], [0.0, 0.0], 0.0)


def test_ik_path_phi_shape_error():
    # phi is neither a scalar nor of shape (N,): a ConfigError naming phi, like x and y
    with pytest.raises(ConfigError, match=r"phi"):
        planarm.ik_path(SEED, [1.5, 1.6, 1.7], [0.0, 0.0, 0.0], [0.0, 0.0])


# -- singularity measures ---------------------------------------------------------------


@pytest.mark.parametrize("q", [[0.3, 0.0, 0.5], [0.3, PI, -1.0], [-2.0, 0.0, 0.0]])
def test_three_link_pose_singularities(q):
    # det J = a1 a2 sin q2 for the pose Jacobian of a 3-link arm
    assert planarm.sigma_min(SEED, q) < 1e-12
    assert planarm.manipulability(SEED, q) < 1e-12
    assert planarm.is_singular(SEED, q) is True


def test_straight_arm_is_singular_in_position_and_bent_arm_is_not():
    assert planarm.is_singular(SEED, [0.3, 0.0, 0.0], task="position") is True
    assert planarm.manipulability(SEED, [0.3, 0.0, 0.0], task="position") < 1e-12
    assert planarm.is_singular(SEED, [0.3, 0.0, 0.5], task="position") is False
    assert planarm.sigma_min(SEED, [0.3, 0.0, 0.5], task="position") > 0.1


@settings(max_examples=40, deadline=None)
@given(st.floats(-PI, PI), st.floats(-PI, PI), st.floats(-PI, PI))
def test_three_link_manipulability_is_a1_a2_sin_q2(q1, q2, q3):
    m = planarm.manipulability(SEED, [q1, q2, q3])
    assert m == pytest.approx(abs(1.0 * 1.0 * np.sin(q2)), abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(arm_and_q(), st.sampled_from(["pose", "position"]))
def test_singularity_measures_equal_numpy_svd(aq, task):
    arm, q = aq
    J = jacobian_ref(arm.lengths, q)
    if task == "position":
        J = J[:2]
    s = np.linalg.svd(J, compute_uv=False)
    full_rank_possible = arm.n >= J.shape[0]
    m_ref = float(np.prod(s)) if full_rank_possible else 0.0
    smin_ref = float(s[-1]) if full_rank_possible else 0.0
    m = planarm.manipulability(arm, q, task=task)
    smin = planarm.sigma_min(arm, q, task=task)
    assert isinstance(m, float) and isinstance(smin, float)
    assert m == pytest.approx(m_ref, abs=1e-10)
    assert m == pytest.approx(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)), abs=1e-6)
    assert smin == pytest.approx(smin_ref, abs=1e-10)
    for tol in (1e-6, 0.05, 0.5):
        assert planarm.is_singular(arm, q, tol=tol, task=task) == (smin_ref < tol)


def test_two_link_arm_has_no_full_rank_pose_jacobian():
    arm = PlanarArm([1.0, 0.5], [1.0, 1.0])
    q = [0.2, 1.0]
    assert planarm.manipulability(arm, q) == 0.0
    assert planarm.sigma_min(arm, q) == 0.0
    assert planarm.is_singular(arm, q) is True
    assert planarm.manipulability(arm, q, task="position") == pytest.approx(0.5 * np.sin(1.0))


def test_singularity_measure_task_errors():
    with pytest.raises(ConfigError, match=r"^task: expected one of 'pose', 'position', got "
                                          r"'orientation'$"):
        planarm.manipulability(SEED, [0, 1, 0], task="orientation")
    with pytest.raises(ConfigError, match=r"^task: expected one of"):
        planarm.sigma_min(SEED, [0, 1, 0], task="xyz")


# -- argument shapes and batches ------------------------------------------------------

_SINGLE_Q = [planarm.frames, planarm.fk, planarm.joint_positions, planarm.jacobian,
             planarm.com_jacobians, planarm.manipulability, planarm.sigma_min,
             planarm.is_singular]


@pytest.mark.parametrize("func", _SINGLE_Q, ids=lambda f: f.__name__)
@pytest.mark.parametrize("bad, shape", [
    ([0.1, 0.2, 0.3, 0.4], "(4,)"),
    (np.zeros((2, 4)), "(2, 4)"),
    (0.5, "()"),
    (np.zeros((2, 2, 3)), "(2, 2, 3)"),
])
def test_shape_errors(func, bad, shape):
    with pytest.raises(ConfigError) as info:
        func(SEED, bad)
    assert str(info.value) == (f"q: expected shape (3,) or (B, 3) for this 3-link arm, "
                               f"got {shape}")


def test_shape_error_message_quoted_in_the_brief():
    with pytest.raises(ConfigError, match=r"expected shape \(3,\) or \(B, 3\) .* got \(4,\)"):
        planarm.fk(SEED, np.zeros(4))


@pytest.mark.parametrize("func", _SINGLE_Q, ids=lambda f: f.__name__)
def test_non_finite_and_non_numeric_errors(func):
    with pytest.raises(ConfigError, match=r"^q: expected finite values, got nan at joint 2$"):
        func(SEED, [0.0, np.nan, 0.0])
    with pytest.raises(ConfigError,
                       match=r"^q: expected finite values, got -inf at row 1, joint 3$"):
        func(SEED, [[0.0, 0.0, 0.0], [0.0, 0.0, -np.inf]])
    with pytest.raises(ConfigError, match=r"^q: expected numbers of shape \(3,\) or \(B, 3\), "
                                          r"got 'abc'$"):
        func(SEED, "abc")
    with pytest.raises(ConfigError, match=r"^arm: expected a planarm.PlanarArm, got list$"):
        func([1.0, 1.0, 1.0], [0.0, 0.0, 0.0])


def test_jacobian_dot_argument_errors():
    with pytest.raises(ConfigError, match=r"^qd: expected shape \(3,\) to match the other "
                                          r"arguments, got \(2, 3\)$"):
        planarm.jacobian_dot(SEED, np.zeros(3), np.zeros((2, 3)))
    with pytest.raises(ConfigError, match=r"^qd: expected shape \(2, 3\) to match the other "
                                          r"arguments, got \(4, 3\)$"):
        planarm.jacobian_dot(SEED, np.zeros((2, 3)), np.zeros((4, 3)))
    with pytest.raises(ConfigError, match=r"^qd: expected shape \(3,\) or \(B, 3\) for this "
                                          r"3-link arm, got \(2,\)$"):
        planarm.jacobian_dot(SEED, np.zeros(3), np.zeros(2))


@pytest.mark.parametrize("n", [1, 3, 6])
def test_batch_rows_equal_single_calls(n):
    rng = np.random.default_rng(n)
    arm = PlanarArm(rng.uniform(0.3, 1.5, n), rng.uniform(0.5, 2.0, n),
                    com=rng.uniform(0, 0.3, n), inertia=rng.uniform(0, 0.2, n))
    Q = rng.uniform(-PI, PI, (5, n))
    QD = rng.uniform(-2, 2, (5, n))
    Q[2, 1 % n] = 0.0  # include a straight-ish row
    for func in _SINGLE_Q:
        batch = func(arm, Q)
        assert np.shape(batch)[0] == 5, func.__name__
        for b in range(5):
            np.testing.assert_array_equal(batch[b], func(arm, Q[b]), err_msg=func.__name__)
    Jd = planarm.jacobian_dot(arm, Q, QD)
    assert Jd.shape == (5, 3, n)
    for b in range(5):
        np.testing.assert_array_equal(Jd[b], planarm.jacobian_dot(arm, Q[b], QD[b]))
    # a (1, n) batch stays a batch
    assert planarm.fk(arm, Q[:1]).shape == (1, 3)
    assert planarm.jacobian(arm, Q[:1]).shape == (1, 3, n)


def test_batch_shapes_and_empty_batch():
    Q = np.zeros((0, 3))
    assert planarm.frames(SEED, Q).shape == (0, 4, 4, 4)
    assert planarm.fk(SEED, Q).shape == (0, 3)
    assert planarm.joint_positions(SEED, Q).shape == (0, 4, 2)
    assert planarm.jacobian(SEED, Q).shape == (0, 3, 3)
    assert planarm.com_jacobians(SEED, Q).shape == (0, 3, 3, 3)
    assert planarm.jacobian_dot(SEED, Q, Q).shape == (0, 3, 3)
    assert planarm.manipulability(SEED, Q).shape == (0,)


def test_inputs_are_not_modified_and_lists_are_accepted():
    q = np.array([0.1, 0.2, 0.3])
    q_copy = q.copy()
    planarm.fk(SEED, q)
    planarm.jacobian_dot(SEED, q, q)
    np.testing.assert_array_equal(q, q_copy)
    np.testing.assert_array_equal(planarm.fk(SEED, [0.1, 0.2, 0.3]), planarm.fk(SEED, q))
    # non-contiguous input
    Q = np.zeros((4, 6))[:, ::2]
    assert planarm.fk(SEED, Q).shape == (4, 3)


@pytest.mark.parametrize("phi", [1e16, 1e20, -3e10, 7.0])
def test_ik_of_a_large_orientation_reaches_the_target(phi):
    # phi - q1 - q2 at phi = 1e16 lost q1 and q2 to phi's rounding: 0.14 m off the target
    arm = PlanarArm.seed()
    q = planarm.ik(arm, 1.0, 1.0, phi)
    x, y, phi_q = planarm.fk(arm, q)
    assert np.hypot(x - 1.0, y - 1.0) < 1e-12
    assert np.cos(phi_q) == pytest.approx(np.cos(phi), abs=1e-12)
    assert np.sin(phi_q) == pytest.approx(np.sin(phi), abs=1e-12)


def test_an_unreachable_target_just_beyond_reach_shows_enough_digits():
    # said "(2, 0) is 2 m from the base, outside the reachable annulus [0, 2] m"
    with pytest.raises(planarm.UnreachableError, match=re.escape(
            "the wrist centre (2.0000001, 0) is 2.0000001 m from the base, outside the "
            "reachable annulus [0, 2] m")):
        planarm.ik(planarm.PlanarArm.seed(), 2.8000001, 0.0, 0.0)
