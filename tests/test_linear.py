"""planarm.linearize, to_control, lqr and tvlqr against independent references:
central finite differences of forward_dynamics, SymPy's Jacobians of the
symbolic model, python-control (linearize of a NonlinearIOSystem, lqr), SciPy's
Riccati solver and ODE integrator, and the closed-form finite-horizon solution."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.linalg import expm, solve_continuous_are

import planarm
from planarm import linear
from planarm.errors import ConfigError
from planarm.reference import Setpoint

SEED = planarm.PlanarArm.seed()
Q_SP = np.array([np.pi / 4, np.pi / 6, -np.pi / 6])   # the report's set point (Table 3)


def random_arm(rng, n):
    lengths = rng.uniform(0.3, 1.5, n)
    return planarm.PlanarArm(lengths, rng.uniform(0.5, 3.0, n),
                             com=lengths * rng.uniform(0.1, 0.9, n),
                             inertia=rng.uniform(0.01, 0.3, n), gravity=rng.uniform(0, 12))


def f(arm, x, tau):
    n = arm.n
    return np.concatenate([x[n:], planarm.forward_dynamics(arm, x[:n], x[n:], tau)])


def central(arm, q, qd, tau, eps=1e-6):
    n = arm.n
    x = np.concatenate([q, qd])
    A = np.column_stack([(f(arm, x + eps * e, tau) - f(arm, x - eps * e, tau)) / (2 * eps)
                         for e in np.eye(2 * n)])
    B = np.column_stack([(f(arm, x, tau + eps * e) - f(arm, x, tau - eps * e)) / (2 * eps)
                         for e in np.eye(n)])
    return A, B


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


# -- linearize ------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_linearize_equals_central_differences(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        arm = random_arm(rng, n)
        q, qd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n)
        tau = rng.uniform(-20, 20, n)
        A, B = planarm.linearize(arm, q, qd, tau)
        Af, Bf = central(arm, q, qd, tau)
        assert A.shape == (2 * n, 2 * n) and B.shape == (2 * n, n)
        assert rel(A, Af) < 1e-7 and rel(B, Bf) < 1e-7


def _sympy_jacobians(n):
    """Functions of (q, qd, qdd, params): SymPy's d ID / dq and d ID / dqd of the
    symbolic model's inverse dynamics ID = M qdd + C qd + G."""
    from planarm.symbolic import derive

    d = derive(n)
    qdd = sp.symbols(f"qdd1:{n + 1}", real=True)
    ID = d.M * sp.Matrix(qdd) + d.C_qd + d.G
    args = [*d.q, *d.qd, *qdd, *d.params]
    jq = sp.lambdify(args, ID.jacobian(sp.Matrix(d.q)), "numpy", cse=True)
    jqd = sp.lambdify(args, ID.jacobian(sp.Matrix(d.qd)), "numpy", cse=True)
    return d, jq, jqd


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_linearize_equals_the_sympy_jacobian(n):
    """A's lower blocks are -M^-1 dID/dq and -M^-1 dID/dqd at qdd = forward dynamics
    (d/dx of M^-1 (tau - h) = -M^-1 (dM/dx qdd + dh/dx)); SymPy differentiates the
    symbolic model, an independent derivation of M, C, G."""
    d, jq, jqd = _sympy_jacobians(n)
    rng = np.random.default_rng(10 + n)
    for _ in range(4):
        arm = random_arm(rng, n)
        p = [*arm.lengths, *arm.masses, *arm.com, *arm.inertia, arm.gravity]
        q, qd = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n)
        tau = rng.uniform(-20, 20, n)
        qdd = planarm.forward_dynamics(arm, q, qd, tau)
        Minv = np.linalg.inv(planarm.mass_matrix(arm, q))
        args = [*q, *qd, *qdd, *p]
        A, B = planarm.linearize(arm, q, qd, tau)
        np.testing.assert_allclose(A[n:, :n], -Minv @ np.asarray(jq(*args), float),
                                   rtol=1e-10, atol=1e-10 * np.max(np.abs(A)))
        np.testing.assert_allclose(A[n:, n:], -Minv @ np.asarray(jqd(*args), float),
                                   rtol=1e-10, atol=1e-10 * np.max(np.abs(A)))
        np.testing.assert_array_equal(A[:n], np.hstack([np.zeros((n, n)), np.eye(n)]))
        np.testing.assert_allclose(B[n:], Minv, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("n", [1, 2])
def test_linearize_equals_sympys_jacobian_of_the_forward_dynamics(n):
    """For n <= 2, SymPy differentiates qdd = M^-1 (tau - C qd - G) itself."""
    from planarm.symbolic import derive

    d = derive(n)
    tau_s = sp.symbols(f"tau1:{n + 1}", real=True)
    fd = d.M.LUsolve(sp.Matrix(tau_s) - d.C_qd - d.G)
    x = sp.Matrix([*d.q, *d.qd])
    args = [*d.q, *d.qd, *tau_s, *d.params]
    ja = sp.lambdify(args, fd.jacobian(x), "numpy")
    jb = sp.lambdify(args, fd.jacobian(sp.Matrix(tau_s)), "numpy")
    rng = np.random.default_rng(20 + n)
    for _ in range(4):
        arm = random_arm(rng, n)
        p = [*arm.lengths, *arm.masses, *arm.com, *arm.inertia, arm.gravity]
        q, qd, tau = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-9, 9, n)
        A, B = planarm.linearize(arm, q, qd, tau)
        a = [*q, *qd, *tau, *p]
        np.testing.assert_allclose(A[n:], np.asarray(ja(*a), float), rtol=1e-10,
                                   atol=1e-10 * np.max(np.abs(A)))
        np.testing.assert_allclose(B[n:], np.asarray(jb(*a), float), rtol=1e-10, atol=1e-12)


def test_linearize_of_a_batch_is_each_state_linearised():
    rng = np.random.default_rng(3)
    Q, QD, TAU = rng.uniform(-2, 2, (3, 7, 3))
    A, B = planarm.linearize(SEED, Q, QD, TAU)
    assert A.shape == (7, 6, 6) and B.shape == (7, 6, 3)
    for b in range(7):
        Ab, Bb = planarm.linearize(SEED, Q[b], QD[b], TAU[b])
        np.testing.assert_allclose(A[b], Ab, rtol=1e-14, atol=1e-13)
        np.testing.assert_allclose(B[b], Bb, rtol=1e-14, atol=1e-13)


def test_the_hanging_pendulum_closed_form():
    """A point-mass-and-rod pendulum hanging still: A = [[0, 1], [-g m r / J, 0]], B = [0, 1/J]."""
    arm = planarm.PlanarArm([0.8], [2.0], com=[0.3], inertia=[0.05], gravity=9.81)
    J = 0.05 + 2.0 * 0.3 ** 2
    A, B = planarm.linearize(arm, [-np.pi / 2], [0.0], [0.0])
    np.testing.assert_allclose(A, [[0.0, 1.0], [-9.81 * 2.0 * 0.3 / J, 0.0]], atol=1e-14)
    np.testing.assert_allclose(B, [[0.0], [1.0 / J]], rtol=1e-14)


@pytest.mark.parametrize("args,msg", [
    (([0.0, 0.0], [0.0] * 3, [0.0] * 3),
     r"q: expected shape (3,) or (B, 3) for this 3-link arm, got (2,)"),
    (([0.0] * 3, [0.0] * 2, [0.0] * 3),
     "qd: expected shape (3,) or (B, 3) for this 3-link arm, got (2,)"),
    (([0.0] * 3, [0.0] * 3, [[0.0] * 3] * 2),
     "tau: expected shape (3,) to match the other arguments, got (2, 3)"),
    (([0.0, np.nan, 0.0], [0.0] * 3, [0.0] * 3), "q: expected finite values, got nan at joint 2"),
])
def test_linearize_bad_input(args, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        planarm.linearize(SEED, *args)
    with pytest.raises(ConfigError, match="arm: expected a planarm.PlanarArm, got str"):
        planarm.linearize("arm", *args)


# -- to_control -----------------------------------------------------------------------------
control = pytest.importorskip("control")


def test_to_control_equals_control_linearize_of_the_nonlinear_system():
    n = SEED.n

    def updfcn(t, x, u, params):
        return f(SEED, x, u)

    nl = control.nlsys(updfcn, None, states=2 * n, inputs=n, outputs=2 * n)
    g = planarm.gravity_vector(SEED, Q_SP)
    x0 = np.concatenate([Q_SP, np.zeros(n)])
    ref = control.linearize(nl, x0, g)
    sys_ = planarm.to_control(SEED, Q_SP)
    assert isinstance(sys_, control.StateSpace)
    assert sys_.state_labels == ["q1", "q2", "q3", "qd1", "qd2", "qd3"]
    assert sys_.input_labels == ["tau1", "tau2", "tau3"]
    for a, b in ((sys_.A, ref.A), (sys_.B, ref.B), (sys_.C, ref.C), (sys_.D, ref.D)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6 * np.max(np.abs(sys_.A)))


def test_control_lqr_step_and_bode_work_on_it():
    sys_ = planarm.to_control(SEED, Q_SP)
    Q, R = np.diag([100.0, 100, 100, 1, 1, 1]), np.eye(3)
    K, P, E = control.lqr(sys_, Q, R)
    ours = linear.lqr(sys_.A, sys_.B, Q, R)
    np.testing.assert_allclose(ours.K, K, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(ours.P, P, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(np.sort_complex(ours.poles), np.sort_complex(E), rtol=1e-8)
    closed = control.ss(sys_.A - sys_.B @ K, sys_.B @ K[:, :3], np.eye(6)[:3], 0)
    resp = control.step_response(closed, T=np.linspace(0, 10, 501))
    # steps of the set points (without the gravity feedforward of the law): every
    # response settles at the DC gain -C (A - B K)^-1 B K_q of the linear loop
    assert resp.outputs.shape == (3, 3, 501)
    dc = -np.eye(6)[:3] @ np.linalg.solve(sys_.A - sys_.B @ K, sys_.B @ K[:, :3])
    np.testing.assert_allclose(resp.outputs[:, :, -1], dc, atol=1e-4)
    assert np.all(np.real(control.poles(closed)) < 0)
    # pole placement, a Bode plot (Agg) and margins of one loop
    want = np.array([-2.0, -3.0, -4.0, -5.0, -6.0, -7.0])
    Kp = control.place(sys_.A, sys_.B, want)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(sys_.A - sys_.B @ Kp).real), want[::-1],
                               rtol=1e-8)
    import matplotlib

    matplotlib.use("Agg")
    plot = control.bode_plot(sys_[0, 0], omega=np.logspace(-1, 2, 50))
    assert plot.figure is not None
    L = control.ss(sys_.A - sys_.B[:, 1:] @ K[1:], sys_.B[:, [0]], K[[0]], 0)
    gm, pm, _, _ = control.margin(L)
    assert pm >= 60.0 and gm <= 0.5          # LQR's guaranteed margins


def test_to_control_at_a_moving_state_when_asked():
    qd = np.array([0.5, -0.2, 0.1])
    tau = np.array([30.0, 10.0, 2.0])
    sys_ = planarm.to_control(SEED, Q_SP, qd, tau, require_equilibrium=False)
    A, B = planarm.linearize(SEED, Q_SP, qd, tau)
    np.testing.assert_array_equal(sys_.A, A)
    np.testing.assert_array_equal(sys_.B, B)


def test_to_control_refuses_a_non_equilibrium():
    with pytest.raises(ConfigError, match=re.escape(
            "to_control: expected an equilibrium, qd = 0, got qd = [0.0, 1.0, 0.0]")):
        planarm.to_control(SEED, Q_SP, [0.0, 1.0, 0.0])
    g = planarm.gravity_vector(SEED, Q_SP)
    with pytest.raises(ConfigError, match=r"to_control: expected an equilibrium, tau = G\(q\) "
                                          r"= \[.*\] N m, got tau = \[0.0, 0.0, 0.0\] N m "
                                          r"\(qdd = \[.*\] rad/s\^2\)"):
        planarm.to_control(SEED, Q_SP, tau=[0.0, 0.0, 0.0])
    assert planarm.to_control(SEED, Q_SP, 0.0, g).nstates == 6     # G(q) itself is fine
    with pytest.raises(ConfigError, match=re.escape("q: expected shape (3,), got (2, 3)")):
        planarm.to_control(SEED, np.zeros((2, 3)))


def test_to_control_without_python_control(monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)     # import control -> ImportError
    with pytest.raises(ConfigError, match=re.escape("install it with `pip install "
                                                    "planarm[control]`")):
        planarm.to_control(SEED, Q_SP)


# -- lqr ------------------------------------------------------------------------------------
def test_lqr_equals_scipy_on_random_systems():
    rng = np.random.default_rng(5)
    for nx, m in ((2, 1), (4, 2), (6, 3)):
        A = rng.normal(size=(nx, nx))
        B = rng.normal(size=(nx, m))
        L = rng.normal(size=(nx, nx))
        Q = L @ L.T
        R = np.diag(rng.uniform(0.5, 2.0, m))
        res = linear.lqr(A, B, Q, R)
        P = solve_continuous_are(A, B, Q, R)
        np.testing.assert_allclose(res.P, P, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(res.K, np.linalg.solve(R, B.T @ P), rtol=1e-9, atol=1e-10)
        K, _, _ = control.lqr(A, B, Q, R)
        np.testing.assert_allclose(res.K, K, rtol=1e-8, atol=1e-10)


def test_lqr_of_a_double_integrator_is_the_closed_form():
    # x'' = u / J, Q = diag(a, b), R = r: K = [sqrt(a/r), sqrt(b/r + 2 J sqrt(a/r))]
    J, a, b, r = 2.0, 9.0, 3.0, 0.5
    res = linear.lqr([[0, 1], [0, 0]], [[0], [1 / J]], [a, b], r)
    kp = np.sqrt(a / r)
    np.testing.assert_allclose(res.K, [[kp, np.sqrt(b / r + 2 * J * kp)]], rtol=1e-12)


@pytest.mark.parametrize("args,msg", [
    (([[1.0, 0.0], [0.0, -1.0]], [[0.0], [1.0]], np.eye(2), 1.0),
     "lqr: (A, B) is not stabilisable: the mode at 1 1/s (Re >= 0) cannot be moved by B"),
    (([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [0.0, 1.0], 1.0),
     "lqr: (A, Q) is not detectable: the mode at 0 1/s (Re >= 0) has no weight in Q"),
    ((np.zeros((2, 2)), [[0.0], [1.0]], [[1.0, 2.0], [2.0, 1.0]], 1.0),
     "lqr: Q: expected a symmetric positive semi-definite matrix, got the eigenvalue -1"),
    ((np.zeros((2, 2)), [[0.0], [1.0]], [[1.0, 0.5], [0.0, 1.0]], 1.0),
     "lqr: Q: expected a symmetric matrix, got [[1.0, 0.5], [0.0, 1.0]]"),
    ((np.zeros((2, 2)), [[0.0], [1.0]], np.eye(2), 0.0),
     "lqr: R: expected a symmetric positive definite matrix, got the eigenvalue 0"),
    ((np.zeros((2, 2)), [[0.0], [1.0]], np.eye(2), -2.0),
     "lqr: R: expected a symmetric positive definite matrix, got the eigenvalue -2"),
    ((np.zeros((2, 3)), [[0.0], [1.0]], np.eye(2), 1.0),
     "lqr: A: expected a square matrix (nx, nx), got shape (2, 3)"),
    ((np.zeros((2, 2)), [0.0, 1.0], np.eye(2), 1.0),
     "lqr: B: expected shape (2, m) for A of shape (2, 2), got shape (2,)"),
    ((np.zeros((2, 2)), [[0.0], [1.0]], np.eye(3), 1.0),
     "lqr: Q: expected shape (2, 2), got (3, 3)"),
    ((np.zeros((2, 2)), [[0.0], [1.0]], np.eye(2), "big"),
     "lqr: R: expected a number, 1 numbers or a (1, 1) matrix, got 'big'"),
    (([[0.0, np.inf], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), 1.0),
     "lqr: A: expected finite values"),
])
def test_lqr_bad_input(args, msg):
    with pytest.raises(ConfigError, match=re.escape(msg)):
        linear.lqr(*args)


# -- tvlqr ----------------------------------------------------------------------------------
def _finite_horizon(A, B, Q, R, Qf, t, T):
    """The closed-form solution of the LTI Riccati equation: with the Hamiltonian H,
    [X; Y](t) = expm(H (t - T)) [I; Qf] and P = Y X^-1, propagated between samples
    from [I; P] (Davison-Maki with re-initialisation, exact at every step)."""
    nx = A.shape[0]
    H = np.block([[A, -B @ np.linalg.solve(R, B.T)], [-Q, -A.T]])
    out = np.empty((t.shape[0], nx, nx))
    P = Qf.copy()
    out[-1] = P
    for k in range(t.shape[0] - 2, -1, -1):
        XY = expm(H * (t[k] - t[k + 1])) @ np.vstack([np.eye(nx), P])
        P = XY[nx:] @ np.linalg.inv(XY[:nx])
        P = 0.5 * (P + P.T)
        out[k] = P
    return out


@pytest.mark.parametrize("Qf", ["zero", "heavy"])
def test_tvlqr_on_a_time_invariant_plant_is_the_closed_form(Qf):
    """Along a set point the linearisation is constant: the RK4-integrated Riccati
    solution equals the closed form at every sample."""
    Q, R = np.diag([400.0, 100, 25, 4, 2, 1]), np.diag([1.0, 2.0, 4.0])
    Qf = np.zeros((6, 6)) if Qf == "zero" else 50.0 * np.eye(6)
    res = linear.tvlqr(SEED, Setpoint(Q_SP), 2.0, Q, R, dt=0.01, Qf=Qf)
    assert res.t.shape == (201,) and res.K.shape == (201, 3, 6) and res.P.shape == (201, 6, 6)
    A, B = planarm.linearize(SEED, Q_SP, np.zeros(3), planarm.gravity_vector(SEED, Q_SP))
    P = _finite_horizon(A, B, Q, R, Qf, res.t, 2.0)
    scale = np.max(np.abs(P))
    np.testing.assert_allclose(res.P, P, rtol=1e-7, atol=1e-8 * scale)
    np.testing.assert_allclose(res.K, np.linalg.solve(R, B.T) @ P, rtol=1e-7,
                               atol=1e-8 * np.max(np.abs(res.K)))


def test_tvlqr_default_terminal_weight_gives_the_lqr_everywhere():
    Q, R = np.diag([100.0, 100, 100, 1, 1, 1]), 1.0
    res = linear.tvlqr(SEED, Setpoint(Q_SP), 1.0, Q, R)
    A, B = planarm.linearize(SEED, Q_SP, np.zeros(3), planarm.gravity_vector(SEED, Q_SP))
    K = linear.lqr(A, B, Q, R).K
    np.testing.assert_allclose(res.K, np.broadcast_to(K, res.K.shape), rtol=1e-9, atol=1e-9)


def test_tvlqr_along_the_circle_equals_scipys_integration():
    """A truly time-varying case: SciPy's adaptive DOP853 integrates the same Riccati
    equation, with A(t), B(t) from linearize at the reference evaluated at each t."""
    circle = planarm.experiments.get("circle").reference
    Q, R, Qf = np.diag([400.0, 100, 25, 4, 2, 1]), np.eye(3), np.eye(6)
    T = 1.0
    res = linear.tvlqr(SEED, circle, T, Q, R, dt=0.005, Qf=Qf)

    def rhs(t, p):
        q, qd, qdd = circle.evaluate(SEED, [t])
        tau = planarm.inverse_dynamics(SEED, q[0], qd[0], qdd[0])
        A, B = planarm.linearize(SEED, q[0], qd[0], tau)
        P = p.reshape(6, 6)
        return -(A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T) @ P + Q).ravel()

    sol = solve_ivp(rhs, (T, 0.0), Qf.ravel(), method="DOP853", rtol=1e-11, atol=1e-11,
                    t_eval=res.t[::-1])
    P = sol.y.T[::-1].reshape(-1, 6, 6)
    np.testing.assert_allclose(res.P, P, rtol=1e-7, atol=1e-8 * np.max(np.abs(P)))
    # and it is time-varying: the gains move along the circle
    assert np.max(np.abs(res.K[0] - res.K[-1])) > 1e-2 * np.max(np.abs(res.K))


def test_tvlqr_bad_input():
    sp_ = Setpoint(Q_SP)
    with pytest.raises(ConfigError, match=re.escape(
            "tvlqr: R: expected a symmetric positive definite matrix, got the eigenvalue 0")):
        linear.tvlqr(SEED, sp_, 1.0, np.eye(6), [1.0, 0.0, 1.0])
    with pytest.raises(ConfigError, match=re.escape("tvlqr: Q: expected shape (6, 6), got (3, 3)")):
        linear.tvlqr(SEED, sp_, 1.0, np.eye(3), 1.0)
    with pytest.raises(ConfigError,
                       match=re.escape("tvlqr: t_final: expected a value > 0, got -1.0")):
        linear.tvlqr(SEED, sp_, -1.0, np.eye(6), 1.0)
    with pytest.raises(ConfigError, match=re.escape(
            "tvlqr: reference: expected a planarm.reference.Reference, got list")):
        linear.tvlqr(SEED, [0.0, 0.0, 0.0], 1.0, np.eye(6), 1.0)
    with pytest.raises(ConfigError, match=re.escape("tvlqr: Qf: expected a symmetric positive "
                                                    "semi-definite matrix, got the eigenvalue -1")):
        linear.tvlqr(SEED, sp_, 1.0, np.eye(6), 1.0, Qf=-np.eye(6))


def test_tvlqr_in_blocks_is_the_same(monkeypatch):
    """Long horizons are integrated block by block (bounded memory): the blocks hand
    P on exactly, whatever their size."""
    circle = planarm.experiments.get("circle").reference
    Q, R = np.diag([400.0, 100, 25, 4, 2, 1]), np.eye(3)
    whole = linear.tvlqr(SEED, circle, 1.0, Q, R)
    monkeypatch.setattr(linear, "_CHUNK", 97)
    blocks = linear.tvlqr(SEED, circle, 1.0, Q, R)
    np.testing.assert_array_equal(blocks.P, whole.P)
    np.testing.assert_array_equal(blocks.K, whole.K)
