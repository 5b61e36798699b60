"""The report's section 3 checks (kinematic and dynamic model validation), recomputed.

The report's printed values are kept beside ours (``REPORT_*``) for comparison
only; see ``NOTES.md``-style reasons in :data:`REASONS`. Nothing here is tuned
to them.
"""

from __future__ import annotations

from dataclasses import dataclass

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .dynamics import coriolis_vector, gravity_vector, mass_matrix
from .kinematics import fk, ik
from .model import PlanarArm

__all__ = ["Section3", "section3", "REPORT_FK", "REPORT_IK", "REPORT_M", "REPORT_G", "REASONS"]

#: report section 3.1: q = [30, 45, -15] deg gives (x, y, phi[deg])
Q_FK_DEG = (30.0, 45.0, -15.0)
REPORT_FK = (1.375, 1.899, 60.0)
#: report section 3.1: IK of the printed pose returned (deg)
REPORT_IK = (30.01, 44.98, -14.99)
#: report section 3.2: q = [14, 14, -9] deg, qd = 0
Q_DYN_DEG = (14.0, 14.0, -9.0)
REPORT_M = ((1.5935, 0.8729, 0.2063), (0.8729, 0.3878, 0.1118), (0.2063, 0.1118, 0.0130))
REPORT_G = (10.6343, 3.4954, 0.4638)

REASONS = {
    "fk": "The report's (1.375, 1.899) is the pose of an arm whose third link is 0.5 m; "
          "with Table 2's a3 = 0.8 m the pose is ours.",
    "ik": "The analytic IK is exact to machine precision; the report's 30.01, 44.98, -14.99 "
          "is a rounding artefact of feeding its rounded pose back in.",
    "M": "Not reproducible from Table 2 with homogeneous links (centre of mass at mid-link, "
         "I = m l^2/12): e.g. M33 = I3 + m3 r3^2 = 1.0*0.8^2/12 + 1.0*0.4^2 = 0.2133, "
         "a constant; the report prints 0.0130.",
    "G": "The report's G replaces cos(q1+q2) by cos(q2) cos(q1) (section 2.1.3) and is not "
         "the gradient of its own potential energy; ours is G = dV/dq.",
}


@dataclass(frozen=True)
class Section3:
    """Our section 3 numbers for one arm (angles in rad unless named _deg).

    Examples
    --------
    The inverse kinematics of the forward kinematics' pose gives back its angles:

    >>> import numpy as np, planarm
    >>> s = section3(planarm.PlanarArm.seed())
    >>> np.rad2deg(s.q_fk).round(6).tolist(), bool(s.ik_error < 1e-12)
    ([30.0, 45.0, -15.0], True)
    >>> bool(np.allclose(s.M, s.M.T)), s.to_dict()["fk"]["report"] is not None
    (True, True)
    """

    q_fk: NDArray[np.float64]
    pose: NDArray[np.float64]
    q_ik: NDArray[np.float64]
    ik_error: float
    q_dyn: NDArray[np.float64]
    M: NDArray[np.float64]
    G: NDArray[np.float64]
    C_qd: NDArray[np.float64]

    def to_dict(self) -> dict[str, Any]:
        return {
            "fk": {"q_deg": np.rad2deg(self.q_fk).tolist(),
                   "x": float(self.pose[0]), "y": float(self.pose[1]),
                   "phi_deg": float(np.rad2deg(self.pose[2])),
                   "report": {"x": REPORT_FK[0], "y": REPORT_FK[1], "phi_deg": REPORT_FK[2]}},
            "ik": {"q_deg": np.rad2deg(self.q_ik).tolist(), "max_error_rad": self.ik_error,
                   "report_q_deg": list(REPORT_IK)},
            "dynamics": {"q_deg": np.rad2deg(self.q_dyn).tolist(), "M": self.M.tolist(),
                         "G": self.G.tolist(), "C_qd": self.C_qd.tolist(),
                         "report": {"M": [list(r) for r in REPORT_M], "G": list(REPORT_G)}},
            "reasons": REASONS,
        }

    def text(self) -> str:
        x, y, phi = self.pose
        lines = [
            "Report section 3.1, forward kinematics at q = [30, 45, -15] deg",
            f"  planarm: x = {x:.4f} m, y = {y:.4f} m, phi = {np.rad2deg(phi):.4f} deg",
            f"  report:  x = {REPORT_FK[0]} m, y = {REPORT_FK[1]} m, phi = {REPORT_FK[2]} deg",
            f"  why: {REASONS['fk']}",
            "Inverse kinematics round trip (elbow down, the report's branch)",
            "  planarm: q = [" + ", ".join(f"{a:.10f}" for a in np.rad2deg(self.q_ik))
            + f"] deg, max error {self.ik_error:.1e} rad",
            f"  report:  q = [{', '.join(map(str, REPORT_IK))}] deg",
            f"  why: {REASONS['ik']}",
            "Report section 3.2, dynamics at q = [14, 14, -9] deg, qd = 0",
            "  planarm M(q) [kg m^2]:",
        ]
        lines += ["    " + "  ".join(f"{v:8.4f}" for v in row) for row in self.M]
        lines.append("  report M(q):")
        lines += ["    " + "  ".join(f"{v:8.4f}" for v in row) for row in REPORT_M]
        lines.append(f"  why: {REASONS['M']}")
        lines.append("  planarm G(q) [N m]: [" + ", ".join(f"{v:.4f}" for v in self.G) + "]")
        lines.append("  report  G(q):       [" + ", ".join(f"{v:.4f}" for v in REPORT_G) + "]")
        lines.append(f"  why: {REASONS['G']}")
        lines.append("  planarm C(q, qd) qd at qd = 0: ["
                     + ", ".join(f"{v:.1e}" for v in self.C_qd) + "] (report: zero)")
        return "\n".join(lines)


def section3(arm: PlanarArm | None = None) -> Section3:
    """Recompute the report's section 3 validation for ``arm`` (default the report's arm).

    Examples
    --------
    >>> s = section3()
    >>> round(float(s.M[2, 2]), 4), s.ik_error < 1e-12
    (0.2133, True)
    """
    arm = PlanarArm.seed() if arm is None else arm
    if arm.n != 3:
        from .errors import ConfigError
        raise ConfigError(f"validate: the report's checks are for 3 links, this arm has {arm.n}")
    from ._kernels.fn import compiling

    q_fk = np.deg2rad(Q_FK_DEG)
    q_dyn = np.deg2rad(Q_DYN_DEG)
    # one scope: its kernels' first compiles (each under a second, about two together)
    # are announced in one line, naming them
    with compiling(""):
        pose = fk(arm, q_fk)
        q_ik = ik(arm, pose[0], pose[1], pose[2], elbow="down")
        return Section3(q_fk=q_fk, pose=pose, q_ik=q_ik,
                        ik_error=float(np.max(np.abs(q_ik - q_fk))), q_dyn=q_dyn,
                        M=mass_matrix(arm, q_dyn), G=gravity_vector(arm, q_dyn),
                        C_qd=coriolis_vector(arm, q_dyn, np.zeros(3)))
