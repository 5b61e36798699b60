"""Tests of planarm.dynamics (and planarm.design's inertia maxima).

Two kinds of check:

* identities that any correct rigid-body model satisfies (M symmetric positive
  definite, dM/dt - 2C skew, G = dV/dq, inverse and forward dynamics inverse to
  each other, energy conserved without torque), on random arms n = 1..7;
* independent references written out here: the report's
  ``M = sum m Jv^T Jv + Jw^T D Jw`` with the Jacobians built in this file, the
  Christoffel symbols of that M by finite differences, and the textbook closed-form
  M, C qd, G of 2-link and 3-link arms derived by hand from the Lagrangian.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import planarm
from planarm import ConfigError, PlanarArm, design

PI = np.pi
SEED = PlanarArm.seed()


# -- strategies ---------------------------------------------------------------------


@st.composite
def arm_state(draw, n=None, min_n=1, max_n=7, gravity=None):
    """A random arm with general com/inertia and a state (q, qd, qdd)."""
    n = draw(st.integers(min_n, max_n)) if n is None else n
    fl = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=n, max_size=n)  # noqa: E731
    lengths = np.array(draw(fl(0.2, 2.0)))
    masses = draw(fl(0.1, 5.0))
    frac = np.array(draw(fl(0.0, 1.0)))
    inertia = draw(fl(1e-3, 1.0))  # > 0 so that M is positive definite for every link
    g = draw(st.floats(0.0, 20.0)) if gravity is None else gravity
    arm = PlanarArm(lengths, masses, com=frac * lengths, inertia=inertia, gravity=g)
    q = np.array(draw(fl(-PI, PI)))
    qd = np.array(draw(fl(-3.0, 3.0)))
    qdd = np.array(draw(fl(-5.0, 5.0)))
    return arm, q, qd, qdd


# -- independent references ---------------------------------------------------------


def com_jacobians_ref(arm, q):
    """Jv_k (2, n) of each link's centre of mass, built from the geometry (section 2.1.3)."""
    n = arm.n
    th = np.cumsum(q)
    u = np.column_stack([np.cos(th), np.sin(th)])
    joints = np.vstack([np.zeros(2), np.cumsum(arm.lengths[:, None] * u, axis=0)])
    out = np.zeros((n, 2, n))
    for k in range(n):
        c = joints[k] + arm.com[k] * u[k]
        for j in range(k + 1):
            d = c - joints[j]
            out[k, :, j] = [-d[1], d[0]]
    return out


def mass_matrix_ref(arm, q):
    """M = sum_k m_k Jv_k^T Jv_k + I_k Jw_k^T Jw_k (the report's formula, any n)."""
    n = arm.n
    Jv = com_jacobians_ref(arm, q)
    M = np.zeros((n, n))
    for k in range(n):
        jw = np.zeros(n)
        jw[:k + 1] = 1.0
        M += arm.masses[k] * Jv[k].T @ Jv[k] + arm.inertia[k] * np.outer(jw, jw)
    return M


def potential_energy_ref(arm, q):
    th = np.cumsum(q)
    u = np.column_stack([np.cos(th), np.sin(th)])
    joints = np.vstack([np.zeros(2), np.cumsum(arm.lengths[:, None] * u, axis=0)])
    y = joints[:-1, 1] + arm.com * u[:, 1]
    return arm.gravity * float(np.sum(arm.masses * y))


def dM_dq_ref(arm, q, h=1e-6):
    """dM/dq_k by central differences of mass_matrix_ref, shape (n, n, n) [k, i, j]."""
    out = []
    for k in range(arm.n):
        e = np.zeros(arm.n)
        e[k] = h
        out.append((mass_matrix_ref(arm, q + e) - mass_matrix_ref(arm, q - e)) / (2 * h))
    return np.array(out)


def christoffel_C_ref(arm, q, qd):
    """C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k (section 2.1.3)."""
    D = dM_dq_ref(arm, q)  # D[k, i, j] = dM_ij / dq_k
    dMij_dk = np.transpose(D, (1, 2, 0))  # [i, j, k]
    dMik_dj = np.transpose(D, (1, 0, 2))  # [i, j, k] = dM_ik / dq_j
    dMjk_di = D  # [i, j, k] = dM_jk / dq_i
    gamma = 0.5 * (dMij_dk + dMik_dj - dMjk_di)
    return gamma @ qd


def two_link_ref(arm, q, qd):
    """Textbook 2-link arm from the Lagrangian (written out by hand)."""
    (l1, _), (m1, m2), (r1, r2), (I1, I2), g = (arm.lengths, arm.masses, arm.com,
                                                arm.inertia, arm.gravity)
    c1, c2, c12, s2 = np.cos(q[0]), np.cos(q[1]), np.cos(q[0] + q[1]), np.sin(q[1])
    M11 = I1 + I2 + m1 * r1**2 + m2 * (l1**2 + r2**2 + 2 * l1 * r2 * c2)
    M12 = I2 + m2 * (r2**2 + l1 * r2 * c2)
    M22 = I2 + m2 * r2**2
    M = np.array([[M11, M12], [M12, M22]])
    h = m2 * l1 * r2 * s2
    Cqd = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    G = g * np.array([(m1 * r1 + m2 * l1) * c1 + m2 * r2 * c12, m2 * r2 * c12])
    return M, Cqd, G


def three_link_ref(arm, q, qd):
    """Textbook 3-link arm from the Lagrangian (written out by hand).

    M is the report's section 2.1.3 matrix with l_k the lengths and r_k the COM
    distances. The velocity terms are the Euler-Lagrange ones,
    ``C qd = Mdot qd - 1/2 [qd^T (dM/dq_i) qd]_i``, with the partial derivatives
    of M differentiated by hand.
    """
    l1, l2, _ = arm.lengths
    m1, m2, m3 = arm.masses
    r1, r2, r3 = arm.com
    I1, I2, I3 = arm.inertia
    g = arm.gravity
    c2, c3, c23 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
    s2, s3, s23 = np.sin(q[1]), np.sin(q[2]), np.sin(q[1] + q[2])
    c1, c12, c123 = np.cos(q[0]), np.cos(q[0] + q[1]), np.cos(q[0] + q[1] + q[2])

    M11 = (I1 + I2 + I3 + m1 * r1**2 + m2 * (l1**2 + r2**2 + 2 * l1 * r2 * c2)
           + m3 * (l1**2 + l2**2 + r3**2 + 2 * l1 * l2 * c2 + 2 * l1 * r3 * c23
                   + 2 * l2 * r3 * c3))
    M12 = (I2 + I3 + m2 * (r2**2 + l1 * r2 * c2)
           + m3 * (l2**2 + r3**2 + l1 * l2 * c2 + l1 * r3 * c23 + 2 * l2 * r3 * c3))
    M13 = I3 + m3 * (r3**2 + l1 * r3 * c23 + l2 * r3 * c3)
    M22 = I2 + I3 + m2 * r2**2 + m3 * (l2**2 + r3**2 + 2 * l2 * r3 * c3)
    M23 = I3 + m3 * (r3**2 + l2 * r3 * c3)
    M33 = I3 + m3 * r3**2
    M = np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])

    # with b = (m2 r2 + m3 l2) l1, d = m3 l1 r3, e = m3 l2 r3:
    b, d, e = (m2 * r2 + m3 * l2) * l1, m3 * l1 * r3, m3 * l2 * r3
    dM2 = np.array([[-2 * b * s2 - 2 * d * s23, -b * s2 - d * s23, -d * s23],
                    [-b * s2 - d * s23, 0.0, 0.0],
                    [-d * s23, 0.0, 0.0]])
    dM3 = np.array([[-2 * d * s23 - 2 * e * s3, -d * s23 - 2 * e * s3, -d * s23 - e * s3],
                    [-d * s23 - 2 * e * s3, -2 * e * s3, -e * s3],
                    [-d * s23 - e * s3, -e * s3, 0.0]])
    Mdot = dM2 * qd[1] + dM3 * qd[2]
    Cqd = Mdot @ qd - 0.5 * np.array([0.0, qd @ dM2 @ qd, qd @ dM3 @ qd])

    k1 = m1 * r1 + (m2 + m3) * l1
    k2 = m2 * r2 + m3 * l2
    k3 = m3 * r3
    G = g * np.array([k1 * c1 + k2 * c12 + k3 * c123, k2 * c12 + k3 * c123, k3 * c123])
    return M, Cqd, G


# -- identities on random arms --------------------------------------------------------

IDENT = settings(max_examples=40, deadline=None)


@IDENT
@given(arm_state())
def test_mass_matrix_symmetric_positive_definite_and_equals_reference(s):
    arm, q, _, _ = s
    M = planarm.mass_matrix(arm, q)
    assert M.shape == (arm.n, arm.n)
    np.testing.assert_array_equal(M, M.T)
    assert np.min(np.linalg.eigvalsh(M)) > 0
    np.linalg.cholesky(M)
    np.testing.assert_allclose(M, mass_matrix_ref(arm, q), atol=1e-11, rtol=1e-12)


@IDENT
@given(arm_state())
def test_mass_matrix_does_not_depend_on_q1(s):
    arm, q, _, _ = s
    q2 = q.copy()
    q2[0] += 1.234
    np.testing.assert_allclose(planarm.mass_matrix(arm, q), planarm.mass_matrix(arm, q2),
                               atol=1e-11)


@IDENT
@given(arm_state())
def test_dM_dt_minus_2C_is_skew_symmetric(s):
    arm, q, qd, _ = s
    h = 1e-6
    Mdot = (planarm.mass_matrix(arm, q + h * qd) - planarm.mass_matrix(arm, q - h * qd)) / (2 * h)
    C = planarm.coriolis_matrix(arm, q, qd)
    N = Mdot - 2 * C
    # finite-difference round-off is ~ eps |M| / h per entry
    scale = (1.0 + np.max(np.abs(planarm.mass_matrix(arm, q)))) * (1.0 + np.max(np.abs(qd)))
    np.testing.assert_allclose(N + N.T, 0.0, atol=1e-8 * scale)
    # and Mdot = C + C^T (the same property, stated without the skew part)
    np.testing.assert_allclose(C + C.T, Mdot, atol=1e-8 * scale)


@IDENT
@given(arm_state())
def test_coriolis_matrix_equals_christoffel_symbols_of_reference_M(s):
    arm, q, qd, _ = s
    C = planarm.coriolis_matrix(arm, q, qd)
    assert C.shape == (arm.n, arm.n)
    scale = (1.0 + np.max(np.abs(planarm.mass_matrix(arm, q)))) * (1.0 + np.max(np.abs(qd)))
    np.testing.assert_allclose(C, christoffel_C_ref(arm, q, qd), atol=1e-8 * scale)


@IDENT
@given(arm_state())
def test_coriolis_vector_equals_matrix_times_qd(s):
    arm, q, qd, _ = s
    Cqd = planarm.coriolis_vector(arm, q, qd)
    np.testing.assert_allclose(Cqd, planarm.coriolis_matrix(arm, q, qd) @ qd, atol=1e-10)
    np.testing.assert_array_equal(planarm.coriolis_vector(arm, q, np.zeros(arm.n)),
                                  np.zeros(arm.n))


@IDENT
@given(arm_state())
def test_gravity_is_gradient_of_potential_energy(s):
    arm, q, _, _ = s
    h = 1e-6
    grad = np.array([(planarm.potential_energy(arm, q + h * e) -
                      planarm.potential_energy(arm, q - h * e)) / (2 * h) for e in np.eye(arm.n)])
    G = planarm.gravity_vector(arm, q)
    np.testing.assert_allclose(G, grad, atol=1e-6 * (1 + arm.gravity))
    assert planarm.potential_energy(arm, q) == pytest.approx(potential_energy_ref(arm, q),
                                                             abs=1e-10)
    # G is linear in g, zero without gravity, and the static part of inverse dynamics
    zero = np.zeros(arm.n)
    np.testing.assert_allclose(G, planarm.inverse_dynamics(arm, q, zero, zero), atol=1e-10)
    np.testing.assert_array_equal(planarm.gravity_vector(arm.replace(gravity=0.0), q), zero)


@IDENT
@given(arm_state())
def test_bias_and_inverse_dynamics_equal_their_definitions(s):
    arm, q, qd, qdd = s
    M = planarm.mass_matrix(arm, q)
    Cqd = planarm.coriolis_vector(arm, q, qd)
    G = planarm.gravity_vector(arm, q)
    np.testing.assert_allclose(planarm.bias(arm, q, qd), Cqd + G, atol=1e-10)
    tau = planarm.inverse_dynamics(arm, q, qd, qdd)
    np.testing.assert_allclose(tau, M @ qdd + Cqd + G, atol=1e-9)
    np.testing.assert_allclose(planarm.bias(arm, q, qd),
                               planarm.inverse_dynamics(arm, q, qd, np.zeros(arm.n)), atol=1e-12)


@IDENT
@given(arm_state())
def test_forward_dynamics_inverts_inverse_dynamics(s):
    arm, q, qd, qdd = s
    tau = planarm.inverse_dynamics(arm, q, qd, qdd)
    back = planarm.forward_dynamics(arm, q, qd, tau)
    cond = np.linalg.cond(planarm.mass_matrix(arm, q))
    np.testing.assert_allclose(back, qdd, atol=1e-12 * cond * (1 + np.max(np.abs(tau))))
    tau2 = planarm.inverse_dynamics(arm, q, qd, planarm.forward_dynamics(arm, q, qd, tau))
    np.testing.assert_allclose(tau2, tau, atol=1e-9 * (1 + np.max(np.abs(tau))))


@IDENT
@given(arm_state())
def test_kinetic_energy_is_quadratic_form(s):
    arm, q, qd, _ = s
    M = planarm.mass_matrix(arm, q)
    ke = planarm.kinetic_energy(arm, q, qd)
    assert isinstance(ke, float)
    assert ke == pytest.approx(0.5 * qd @ M @ qd, rel=1e-12, abs=1e-12)
    assert planarm.total_energy(arm, q, qd) == pytest.approx(
        ke + planarm.potential_energy(arm, q), rel=1e-12, abs=1e-12)


# -- independent closed-form references for n = 2 and n = 3 ---------------------------


@settings(max_examples=60, deadline=None)
@given(arm_state(n=2))
def test_two_link_against_hand_derived_lagrangian(s):
    arm, q, qd, qdd = s
    M, Cqd, G = two_link_ref(arm, q, qd)
    np.testing.assert_allclose(planarm.mass_matrix(arm, q), M, atol=1e-12)
    np.testing.assert_allclose(planarm.coriolis_vector(arm, q, qd), Cqd, atol=1e-11)
    np.testing.assert_allclose(planarm.gravity_vector(arm, q), G, atol=1e-11)
    np.testing.assert_allclose(planarm.inverse_dynamics(arm, q, qd, qdd), M @ qdd + Cqd + G,
                               atol=1e-10)


@settings(max_examples=60, deadline=None)
@given(arm_state(n=3))
def test_three_link_against_hand_derived_lagrangian(s):
    arm, q, qd, qdd = s
    M, Cqd, G = three_link_ref(arm, q, qd)
    np.testing.assert_allclose(planarm.mass_matrix(arm, q), M, atol=1e-11)
    np.testing.assert_allclose(planarm.coriolis_vector(arm, q, qd), Cqd, atol=1e-10)
    np.testing.assert_allclose(planarm.gravity_vector(arm, q), G, atol=1e-10)
    np.testing.assert_allclose(planarm.inverse_dynamics(arm, q, qd, qdd), M @ qdd + Cqd + G,
                               atol=1e-9)


def test_three_link_reference_matches_its_own_christoffel_symbols():
    # guards the hand-written reference itself
    arm = PlanarArm([1.0, 0.7, 0.5], [2.0, 1.0, 0.5], com=[0.3, 0.4, 0.1],
                    inertia=[0.2, 0.1, 0.05])
    q, qd = np.array([0.3, -1.1, 0.8]), np.array([0.7, -1.3, 2.1])
    _, Cqd, _ = three_link_ref(arm, q, qd)
    np.testing.assert_allclose(Cqd, christoffel_C_ref(arm, q, qd) @ qd, atol=1e-7)


def test_seed_arm_constant_entries():
    # M33 = I3 + m3 r3^2 = 1.0 * 0.8^2 / 12 + 1.0 * 0.4^2 (NOTES.md item 2)
    for q in ([0.0, 0.0, 0.0], np.deg2rad([14.0, 14.0, -9.0]), [1.0, -2.0, 3.0]):
        M = planarm.mass_matrix(SEED, q)
        assert M[2, 2] == pytest.approx(0.64 / 12 + 0.16, rel=1e-14)


# -- energy conservation ---------------------------------------------------------------


def _energy_drift(arm, q0):
    n = arm.n
    tau = np.zeros(n)

    def rhs(_t, s):
        return np.concatenate([s[n:], planarm.forward_dynamics(arm, s[:n], s[n:], tau)])

    sol = solve_ivp(rhs, (0.0, 10.0), np.concatenate([q0, np.zeros(n)]), method="DOP853",
                    rtol=1e-12, atol=1e-12)
    assert sol.success, sol.message
    Q, QD = sol.y[:n].T.copy(), sol.y[n:].T.copy()
    E = planarm.total_energy(arm, Q, QD)
    ke_max = float(np.max(planarm.kinetic_energy(arm, Q, QD)))
    # relative to the energy that sloshes between kinetic and potential (and |E0|)
    scale = max(abs(E[0]), ke_max)
    assert ke_max > 1.0  # the arm did swing
    return float(np.max(np.abs(E - E[0]))) / scale


def test_energy_conserved_seed_arm():
    assert _energy_drift(SEED, np.array([0.5, 0.2, -0.3])) < 1e-8


def test_energy_conserved_five_link_arm():
    arm = PlanarArm([0.6, 0.5, 0.4, 0.3, 0.2], [1.0, 0.8, 0.6, 0.4, 0.2],
                    com=[0.2, 0.3, 0.1, 0.15, 0.2], inertia=[0.05, 0.02, 0.01, 0.01, 0.001])
    assert _energy_drift(arm, np.linspace(0.5, -0.3, 5)) < 1e-8


# -- batches and errors --------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 3, 7])
def test_batch_rows_equal_single_calls(n):
    rng = np.random.default_rng(10 + n)
    arm = PlanarArm(rng.uniform(0.3, 1.5, n), rng.uniform(0.5, 2.0, n),
                    com=rng.uniform(0, 0.3, n), inertia=rng.uniform(0.01, 0.2, n))
    B = 6
    Q, QD, QDD = (rng.uniform(-3, 3, (B, n)) for _ in range(3))
    calls = {
        "mass_matrix": (planarm.mass_matrix, (Q,), (B, n, n)),
        "coriolis_matrix": (planarm.coriolis_matrix, (Q, QD), (B, n, n)),
        "coriolis_vector": (planarm.coriolis_vector, (Q, QD), (B, n)),
        "gravity_vector": (planarm.gravity_vector, (Q,), (B, n)),
        "bias": (planarm.bias, (Q, QD), (B, n)),
        "inverse_dynamics": (planarm.inverse_dynamics, (Q, QD, QDD), (B, n)),
        "forward_dynamics": (planarm.forward_dynamics, (Q, QD, QDD), (B, n)),
        "kinetic_energy": (planarm.kinetic_energy, (Q, QD), (B,)),
        "potential_energy": (planarm.potential_energy, (Q,), (B,)),
        "total_energy": (planarm.total_energy, (Q, QD), (B,)),
    }
    for name, (func, args, shape) in calls.items():
        batch = func(arm, *args)
        assert batch.shape == shape, name
        for b in range(B):
            single = func(arm, *(a[b] for a in args))
            assert np.shape(single) == shape[1:], name
            np.testing.assert_array_equal(batch[b], single, err_msg=name)


def test_empty_batch():
    Z = np.zeros((0, 3))
    assert planarm.mass_matrix(SEED, Z).shape == (0, 3, 3)
    assert planarm.forward_dynamics(SEED, Z, Z, Z).shape == (0, 3)
    assert planarm.kinetic_energy(SEED, Z, Z).shape == (0,)


_Q_ONLY = [planarm.mass_matrix, planarm.gravity_vector, planarm.potential_energy]
_Q_QD = [planarm.coriolis_matrix, planarm.coriolis_vector, planarm.bias,
         planarm.kinetic_energy, planarm.total_energy]
_Q_QD_X = [planarm.inverse_dynamics, planarm.forward_dynamics]


def _call(func, *args):
    nargs = 1 if func in _Q_ONLY else 2 if func in _Q_QD else 3
    return func(SEED, *args[:nargs])


@pytest.mark.parametrize("func", _Q_ONLY + _Q_QD + _Q_QD_X, ids=lambda f: f.__name__)
def test_q_shape_and_finite_errors(func):
    z = np.zeros(3)
    with pytest.raises(ConfigError, match=r"^q: expected shape \(3,\) or \(B, 3\) for this "
                                          r"3-link arm, got \(4,\)$"):
        _call(func, np.zeros(4), z, z)
    with pytest.raises(ConfigError, match=r"^q: expected shape \(3,\) or \(B, 3\) for this "
                                          r"3-link arm, got \(\)$"):
        _call(func, 0.0, z, z)
    with pytest.raises(ConfigError, match=r"^q: expected finite values, got inf at joint 1$"):
        _call(func, [np.inf, 0.0, 0.0], z, z)
    with pytest.raises(ConfigError, match=r"^arm: expected a planarm.PlanarArm, got str$"):
        func("arm", *([z] * (1 if func in _Q_ONLY else 2 if func in _Q_QD else 3)))


@pytest.mark.parametrize("func", _Q_QD + _Q_QD_X, ids=lambda f: f.__name__)
def test_velocity_argument_errors(func):
    z = np.zeros(3)
    with pytest.raises(ConfigError, match=r"^qd: expected shape \(3,\) to match the other "
                                          r"arguments, got \(1, 3\)$"):
        _call(func, z, np.zeros((1, 3)), z)
    with pytest.raises(ConfigError, match=r"^qd: expected shape \(2, 3\) to match the other "
                                          r"arguments, got \(3, 3\)$"):
        _call(func, np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((2, 3)))
    with pytest.raises(ConfigError, match=r"^qd: expected finite values, got nan at row 1, "
                                          r"joint 2$"):
        _call(func, np.zeros((2, 3)), [[0, 0, 0], [0, np.nan, 0]], np.zeros((2, 3)))


def test_third_argument_errors():
    z = np.zeros(3)
    with pytest.raises(ConfigError, match=r"^qdd: expected shape \(3,\) or \(B, 3\) for this "
                                          r"3-link arm, got \(2,\)$"):
        planarm.inverse_dynamics(SEED, z, z, np.zeros(2))
    with pytest.raises(ConfigError, match=r"^tau: expected shape \(3,\) or \(B, 3\) for this "
                                          r"3-link arm, got \(2,\)$"):
        planarm.forward_dynamics(SEED, z, z, np.zeros(2))
    with pytest.raises(ConfigError, match=r"^tau: expected finite values, got nan at joint 3$"):
        planarm.forward_dynamics(SEED, z, z, [0.0, 0.0, np.nan])


# -- gain design: the maximum-inertia method -------------------------------------------


def _seed_straight_arm_diagonal():
    """M_ii at q = 0 for the seed arm, from the report's M with r = l/2, I = m l^2/12."""
    M, _, _ = three_link_ref(SEED, np.zeros(3), np.zeros(3))
    return np.diag(M)


def test_max_inertia_seed_arm_against_dense_random_search():
    mx = design.max_inertia(SEED)
    assert mx.m_max.shape == (3,) and mx.q_at_max.shape == (3, 3)
    rng = np.random.default_rng(12345)
    Q = rng.uniform(-PI, PI, (200_000, 3))
    diag = np.diagonal(planarm.mass_matrix(SEED, Q), axis1=1, axis2=2)
    brute = diag.max(axis=0)
    # a random search never beats planarm's maximum ...
    assert np.all(brute <= mx.m_max + 1e-12)
    # ... and gets close to it (the maximum is the straight arm, a smooth maximum)
    np.testing.assert_allclose(brute, mx.m_max, rtol=1e-3)
    # planarm's maximum is attained where it says
    for i in range(3):
        assert planarm.mass_matrix(SEED, mx.q_at_max[i])[i, i] == pytest.approx(mx.m_max[i],
                                                                                rel=1e-14)
    # and equals the straight-arm value of the closed form: 9.98, 2.5133, 0.2133
    np.testing.assert_allclose(mx.m_max, _seed_straight_arm_diagonal(), rtol=1e-14)
    np.testing.assert_allclose(mx.m_max, [9.98, 2.51333333333, 0.21333333333], rtol=1e-10)


@pytest.mark.parametrize("n", [1, 2, 5])
def test_max_inertia_other_link_counts(n):
    rng = np.random.default_rng(n)
    arm = PlanarArm(rng.uniform(0.3, 1.5, n), rng.uniform(0.5, 2.0, n))
    mx = design.max_inertia(arm)
    straight = np.diag(planarm.mass_matrix(arm, np.zeros(n)))
    np.testing.assert_allclose(mx.m_max, straight, rtol=1e-14)
    diag = np.diagonal(planarm.mass_matrix(arm, rng.uniform(-PI, PI, (20_000, n))), axis1=1,
                       axis2=2)
    assert np.all(diag.max(axis=0) <= mx.m_max + 1e-12)
    for i in range(n):
        assert planarm.mass_matrix(arm, mx.q_at_max[i])[i, i] == pytest.approx(mx.m_max[i])


@pytest.mark.parametrize("zeta, wn", [(1.0, 5.0), (0.7, 3.0), (2.0, 12.5)])
def test_max_inertia_gains(zeta, wn):
    d = design.max_inertia_gains(SEED, zeta=zeta, wn=wn)
    m = design.max_inertia(SEED).m_max
    np.testing.assert_allclose(d.m_max, m, rtol=0)
    np.testing.assert_allclose(d.kp, wn**2 * m, rtol=1e-15)
    np.testing.assert_allclose(d.kd, 2 * zeta * wn * m, rtol=1e-15)
    assert d.zeta == zeta and d.wn == wn
    assert d.q_at_max.shape == (3, 3)


def test_max_inertia_gains_report_design_values():
    # zeta = 1, wn = 5 (section 4.1.1): kp = 25 M_ii,max, kd = 10 M_ii,max
    d = design.max_inertia_gains(SEED)
    np.testing.assert_allclose(d.kp, [249.5, 62.8333333333, 5.3333333333], rtol=1e-10)
    np.testing.assert_allclose(d.kd, [99.8, 25.1333333333, 2.1333333333], rtol=1e-10)


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(zeta=0.0), r"^zeta: expected a value > 0, got 0.0$"),
    (dict(zeta=-1.0), r"^zeta: expected a value > 0, got -1.0$"),
    (dict(zeta=np.nan), r"^zeta: expected a finite number, got nan$"),
    (dict(zeta="one"), r"^zeta: expected a number, got 'one'$"),
    (dict(wn=0.0), r"^wn: expected a value > 0, got 0.0$"),
    (dict(wn=-5.0), r"^wn: expected a value > 0, got -5.0$"),
    (dict(wn=np.inf), r"^wn: expected a finite number, got inf$"),
])
def test_max_inertia_gains_bad_arguments(kwargs, pattern):
    with pytest.raises(ConfigError, match=pattern):
        design.max_inertia_gains(SEED, **kwargs)


def test_max_inertia_rejects_non_arm():
    with pytest.raises(ConfigError, match=r"^arm: expected a planarm.PlanarArm, got NoneType$"):
        design.max_inertia(None)
