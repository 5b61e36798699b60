"""planarm's dynamics and kinematics against two independent engines.

planarm's own URDF export (:func:`planarm.io.to_urdf`) is loaded into Pinocchio and
its MJCF export (:func:`planarm.io.to_mjcf`) into MuJoCo; at 1,000 random states on
each of several random arms with 1 to 7 links, every quantity must agree with the
engine's to a norm-relative tolerance of 1e-10:
``norm(ours - theirs) <= 1e-10 * max(1, norm(theirs))``, state by state.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import planarm
from planarm.io import to_mjcf, to_urdf
from planarm.validation import Q_DYN_DEG, Q_FK_DEG, section3

RTOL = 1e-10
STATES = 1000
ARMS = [(n, seed) for n in range(1, 8) for seed in (0, 1)]


def random_arm(n: int, seed: int) -> planarm.PlanarArm:
    """Random lengths, masses, centres of mass in [0, length] and inertias.

    Seed 0 puts the first link's centre of mass on its joint and the last link's at
    its tip, the ends of the allowed range.
    """
    rng = np.random.default_rng([n, seed])
    lengths = rng.uniform(0.2, 1.5, n)
    masses = rng.uniform(0.2, 5.0, n)
    com = rng.uniform(0.0, 1.0, n) * lengths
    if seed == 0:
        com[0], com[-1] = 0.0, lengths[-1]
    inertia = rng.uniform(0.05, 1.0, n) * masses * lengths**2 / 12.0
    return planarm.PlanarArm(lengths, masses, com=com, inertia=inertia,
                             gravity=float(rng.uniform(1.0, 20.0)), name=f"random {n}/{seed}")


def random_states(arm: planarm.PlanarArm, seed: int):
    rng = np.random.default_rng([arm.n, seed, 99])
    shape = (STATES, arm.n)
    q = rng.uniform(-2 * np.pi, 2 * np.pi, shape)  # unwrapped angles too
    qd = rng.uniform(-3.0, 3.0, shape)
    qdd = rng.uniform(-5.0, 5.0, shape)
    tau = rng.uniform(-20.0, 20.0, shape)
    return q, qd, qdd, tau


def assert_close(ours, theirs, what: str, rtol: float = RTOL):
    """State by state: norm(ours - theirs) <= rtol * max(1, norm(theirs))."""
    ours = np.asarray(ours, dtype=float)
    theirs = np.asarray(theirs, dtype=float)
    assert ours.shape == theirs.shape, f"{what}: shape {ours.shape} vs {theirs.shape}"
    axes = tuple(range(1, ours.ndim))
    err = np.sqrt(np.sum((ours - theirs) ** 2, axis=axes))
    scale = np.maximum(1.0, np.sqrt(np.sum(theirs**2, axis=axes)))
    ratio = err / scale
    worst = int(np.argmax(ratio))
    assert ratio[worst] <= rtol, (f"{what}: relative error {ratio[worst]:.3e} > {rtol:g} at "
                                  f"state {worst}:\nplanarm {ours[worst]}\nengine  {theirs[worst]}")


# -- Pinocchio ---------------------------------------------------------------------
def pin_model(arm: planarm.PlanarArm, gravity: float | None = None):
    model = pin.buildModelFromXML(to_urdf(arm))
    model.gravity.linear = np.array([0.0, -(arm.gravity if gravity is None else gravity), 0.0])
    return model


def pin_q(q: np.ndarray) -> np.ndarray:
    """planarm angles -> Pinocchio's continuous-joint configuration (cos q_k, sin q_k)."""
    return np.stack([np.cos(q), np.sin(q)], axis=-1).reshape(*q.shape[:-1], 2 * q.shape[-1])


def pinocchio_reference(arm, q, qd, qdd, tau) -> dict:
    model = pin_model(arm)
    data = model.createData()
    model0 = pin_model(arm, gravity=0.0)  # for C qd alone, without subtracting G
    data0 = model0.createData()
    n, B = arm.n, q.shape[0]
    tip = model.getFrameId("tip")
    bodies = [model.getFrameId(f"link{k}") for k in range(1, n + 1)] + [tip]
    out = {key: np.empty((B, n)) for key in ("nle", "g", "cqd", "rnea", "aba")}
    out["M"] = np.empty((B, n, n))
    out["C"] = np.empty((B, n, n))
    out["pose"] = np.empty((B, 3, 3))  # tip position and the first column of its rotation
    out["points"] = np.empty((B, n + 1, 3))
    Q = pin_q(q)
    for b in range(B):
        x, v, a, t = Q[b], qd[b], qdd[b], tau[b]
        M = pin.crba(model, data, x)
        out["M"][b] = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        out["nle"][b] = pin.nonLinearEffects(model, data, x, v)
        out["g"][b] = pin.computeGeneralizedGravity(model, data, x)
        out["rnea"][b] = pin.rnea(model, data, x, v, a)
        out["aba"][b] = pin.aba(model, data, x, v, t)
        out["cqd"][b] = pin.nonLinearEffects(model0, data0, x, v)
        out["C"][b] = pin.computeCoriolisMatrix(model0, data0, x, v)
        pin.framesForwardKinematics(model, data, x)
        oMf = data.oMf[tip]
        out["pose"][b] = [oMf.translation, oMf.rotation[:, 0], oMf.rotation[:, 2]]
        out["points"][b] = [data.oMf[f].translation for f in bodies]
    return out


@pytest.fixture(scope="module", params=ARMS, ids=lambda p: f"n{p[0]}-arm{p[1]}")
def case(request):
    n, seed = request.param
    arm = random_arm(n, seed)
    states = random_states(arm, seed)
    return arm, states


def test_pinocchio_reads_the_export_as_the_same_chain(case):
    arm, _ = case
    model = pin_model(arm)
    assert (model.nq, model.nv) == (2 * arm.n, arm.n)
    assert [j.shortname() for j in model.joints[1:]] == ["JointModelRUBZ"] * arm.n
    masses = [model.inertias[k].mass for k in range(1, arm.n + 1)]
    np.testing.assert_array_equal(masses, arm.masses)


def test_dynamics_match_pinocchio(case):
    arm, (q, qd, qdd, tau) = case
    ref = pinocchio_reference(arm, q, qd, qdd, tau)
    assert_close(planarm.mass_matrix(arm, q), ref["M"], "M vs crba")
    assert_close(planarm.gravity_vector(arm, q), ref["g"], "G vs computeGeneralizedGravity")
    assert_close(planarm.coriolis_vector(arm, q, qd), ref["cqd"],
                 "C qd vs nonLinearEffects at zero gravity")
    assert_close(np.einsum("bij,bj->bi", planarm.coriolis_matrix(arm, q, qd), qd), ref["cqd"],
                 "coriolis_matrix @ qd vs nonLinearEffects at zero gravity")
    assert_close(planarm.bias(arm, q, qd), ref["nle"], "bias vs nonLinearEffects")
    assert_close(planarm.inverse_dynamics(arm, q, qd, qdd), ref["rnea"],
                 "inverse_dynamics vs rnea")
    assert_close(planarm.forward_dynamics(arm, q, qd, tau), ref["aba"],
                 "forward_dynamics vs aba")


def test_coriolis_matrix_matches_pinocchio(case):
    """Pinocchio's computeCoriolisMatrix is the Christoffel-symbol C as well."""
    arm, (q, qd, _, _) = case
    ref = pinocchio_reference(arm, q[:200], qd[:200], qd[:200], qd[:200])
    assert_close(planarm.coriolis_matrix(arm, q[:200], qd[:200]), ref["C"],
                 "coriolis_matrix vs computeCoriolisMatrix")


def test_kinematics_match_pinocchio(case):
    arm, (q, qd, qdd, tau) = case
    ref = pinocchio_reference(arm, q, qd, qdd, tau)
    pose = planarm.fk(arm, q)
    ours = np.zeros((q.shape[0], 3, 3))
    ours[:, 0, :2] = pose[:, :2]
    ours[:, 1, 0], ours[:, 1, 1] = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    ours[:, 2, 2] = 1.0  # the tip frame's z axis stays the base's
    assert_close(ours, ref["pose"], "fk vs framesForwardKinematics frame 'tip'")
    np.testing.assert_allclose(np.cos(pose[:, 2] - q.sum(axis=1)), 1.0, rtol=0, atol=1e-12)
    # base, joint and tip points: link k's frame is at joint k, 'tip' at the end
    points = np.zeros((q.shape[0], arm.n + 1, 3))
    points[:, :, :2] = planarm.joint_positions(arm, q)
    assert_close(points, ref["points"], "joint_positions vs the link frames")


def test_jacobians_frames_and_energies_match_pinocchio(case):
    arm, (q, qd, _, _) = case
    q, qd = q[:250], qd[:250]
    model = pin_model(arm)
    data = model.createData()
    tip = model.getFrameId("tip")
    links = [model.getFrameId(f"link{k}") for k in range(1, arm.n + 1)]
    B, n = q.shape
    J, Jd = np.empty((B, 3, n)), np.empty((B, 3, n))
    T = np.tile(np.eye(4), (B, n + 1, 1, 1))
    ke, pe = np.empty(B), np.empty(B)
    for b, x in enumerate(pin_q(q)):
        # planar rows x, y and the angle about z of Pinocchio's 6 x n frame Jacobians
        pin.computeJointJacobiansTimeVariation(model, data, x, qd[b])
        pin.updateFramePlacements(model, data)
        J[b] = pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED
                                    ).reshape(6, n)[[0, 1, 5]]
        Jd[b] = pin.getFrameJacobianTimeVariation(model, data, tip, pin.LOCAL_WORLD_ALIGNED
                                                  ).reshape(6, n)[[0, 1, 5]]
        # DH frame k: at the end of link k (link k+1's origin, or the tip), turned as link k
        for k in range(1, n + 1):
            T[b, k, :3, :3] = data.oMf[links[k - 1]].rotation
            T[b, k, :3, 3] = data.oMf[links[k] if k < n else tip].translation
        ke[b] = pin.computeKineticEnergy(model, data, x, qd[b])
        pe[b] = pin.computePotentialEnergy(model, data, x)
    assert_close(planarm.jacobian(arm, q), J, "jacobian vs getFrameJacobian")
    assert_close(planarm.jacobian_dot(arm, q, qd), Jd,
                 "jacobian_dot vs getFrameJacobianTimeVariation")
    assert_close(planarm.frames(arm, q), T, "frames vs the link frames")
    assert_close(planarm.kinetic_energy(arm, q, qd)[:, None], ke[:, None],
                 "kinetic_energy vs computeKineticEnergy")
    assert_close(planarm.potential_energy(arm, q)[:, None], pe[:, None],
                 "potential_energy vs computePotentialEnergy")


# -- MuJoCo ------------------------------------------------------------------------
def mujoco_reference(arm, q, qd, tau) -> dict:
    model = mujoco.MjModel.from_xml_string(to_mjcf(arm))
    data = mujoco.MjData(model)
    n, B = arm.n, q.shape[0]
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")
    out = {"M": np.empty((B, n, n)), "bias": np.empty((B, n)), "qacc": np.empty((B, n)),
           "pose": np.empty((B, 3, 3))}
    for b in range(B):
        data.qpos[:] = q[b]
        data.qvel[:] = qd[b]
        data.qfrc_applied[:] = tau[b]
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, out["M"][b])
        out["bias"][b] = data.qfrc_bias
        out["qacc"][b] = data.qacc
        R = data.site_xmat[site].reshape(3, 3)
        out["pose"][b] = [data.site_xpos[site], R[:, 0], R[:, 2]]
    return out


def test_mujoco_reads_the_export_as_the_same_chain(case):
    arm, _ = case
    model = mujoco.MjModel.from_xml_string(to_mjcf(arm))
    assert (model.nq, model.nv, model.njnt) == (arm.n, arm.n, arm.n)
    assert all(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    np.testing.assert_array_equal(model.body_mass[1:], arm.masses)
    np.testing.assert_array_equal(model.body_inertia[1:, 2], arm.inertia)
    np.testing.assert_array_equal(model.opt.gravity, [0.0, -arm.gravity, 0.0])
    assert not model.dof_damping.any() and not model.dof_armature.any()
    assert not model.dof_frictionloss.any() and not model.jnt_limited.any()


def test_dynamics_and_fk_match_mujoco(case):
    arm, (q, qd, _, tau) = case
    ref = mujoco_reference(arm, q, qd, tau)
    assert_close(planarm.mass_matrix(arm, q), ref["M"], "M vs mj_fullM")
    assert_close(planarm.bias(arm, q, qd), ref["bias"], "bias vs qfrc_bias")
    assert_close(planarm.forward_dynamics(arm, q, qd, tau), ref["qacc"],
                 "forward_dynamics vs qacc")
    pose = planarm.fk(arm, q)
    ours = np.zeros((q.shape[0], 3, 3))
    ours[:, 0, :2] = pose[:, :2]
    ours[:, 1, 0], ours[:, 1, 1] = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    ours[:, 2, 2] = 1.0
    assert_close(ours, ref["pose"], "fk vs site 'tip'")


# -- the report's section 3 checks ---------------------------------------------------
def test_section3_mass_and_gravity_match_pinocchio():
    """At the report's q = [14, 14, -9] deg on the seed arm, M and G are Pinocchio's."""
    arm = planarm.PlanarArm.seed()
    s = section3(arm)
    np.testing.assert_array_equal(s.q_dyn, np.deg2rad(Q_DYN_DEG))
    np.testing.assert_allclose(np.rad2deg(s.q_dyn), [14.0, 14.0, -9.0], rtol=1e-15)
    model = pin_model(arm)
    data = model.createData()
    x = pin_q(s.q_dyn)
    M = pin.crba(model, data, x)
    M = np.triu(M) + np.triu(M, 1).T
    assert_close(s.M[None], M[None], "section 3 M vs crba")
    assert_close(s.G[None], pin.computeGeneralizedGravity(model, data, x)[None],
                 "section 3 G vs computeGeneralizedGravity")
    assert_close(s.C_qd[None], pin.nonLinearEffects(model, data, x, np.zeros(3))[None]
                 - pin.computeGeneralizedGravity(model, data, x)[None], "section 3 C qd at qd=0")
    # and the same from MuJoCo
    ref = mujoco_reference(arm, s.q_dyn[None], np.zeros((1, 3)), np.zeros((1, 3)))
    assert_close(s.M[None], ref["M"], "section 3 M vs mj_fullM")
    assert_close(s.G[None], ref["bias"], "section 3 G vs qfrc_bias at qd=0")


def test_section3_forward_kinematics_matches_both_engines():
    arm = planarm.PlanarArm.seed()
    s = section3(arm)
    np.testing.assert_array_equal(s.q_fk, np.deg2rad(Q_FK_DEG))
    model = pin_model(arm)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin_q(s.q_fk))
    tip = data.oMf[model.getFrameId("tip")]
    ours = np.array([s.pose[0], s.pose[1], 0.0, np.cos(s.pose[2]), np.sin(s.pose[2]), 0.0])
    theirs = np.concatenate([tip.translation, tip.rotation[:, 0]])
    assert_close(ours[None], theirs[None], "section 3 fk vs Pinocchio")
    ref = mujoco_reference(arm, s.q_fk[None], np.zeros((1, 3)), np.zeros((1, 3)))
    assert_close(ours[None], ref["pose"][:, :2].reshape(1, 6), "section 3 fk vs MuJoCo")
