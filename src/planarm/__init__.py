"""planarm: model, simulate and control planar serial robot manipulators.

The default robot is the 3-DOF RRR arm of the report "Modeling and Control of a
3-DOF RRR Serial Manipulator" (:meth:`PlanarArm.seed`).
"""

from .errors import (ConfigError, ConvergenceError, PlanarmError, SimulationError,
                     SingularityWarning, UnreachableError)
from .model import PlanarArm
from .kinematics import (com_jacobians, fk, frames, ik, ik_numeric, ik_path, is_singular,
                         jacobian, jacobian_dot, joint_positions, manipulability, sigma_min,
                         wrap_angle)
from .dynamics import (bias, coriolis_matrix, coriolis_vector, forward_dynamics,
                       gravity_vector, inverse_dynamics, kinetic_energy, mass_matrix,
                       potential_energy, total_energy)

__version__ = "0.1.0"

__all__ = [
    "PlanarArm",
    "PlanarmError", "ConfigError", "UnreachableError", "ConvergenceError", "SimulationError",
    "SingularityWarning",
    "frames", "fk", "joint_positions", "jacobian", "jacobian_dot", "com_jacobians",
    "ik", "ik_numeric", "ik_path", "manipulability", "sigma_min", "is_singular", "wrap_angle",
    "mass_matrix", "coriolis_matrix", "coriolis_vector", "gravity_vector", "bias",
    "inverse_dynamics", "forward_dynamics", "kinetic_energy", "potential_energy",
    "total_energy",
]

from . import (controllers, design, environment, experiments, metrics, reference,  # noqa: E402
               trajectories, uncertainty)
from .result import Result  # noqa: E402
from .simulate import BatchResult, simulate, simulate_batch  # noqa: E402
from . import linear  # noqa: E402
from . import learning  # noqa: E402
from .linear import linearize, to_control  # noqa: E402
from . import identification  # noqa: E402
from .identification import Identification, identify  # noqa: E402
from .excitation import Excitation, excitation  # noqa: E402

__all__ += ["simulate", "simulate_batch", "BatchResult", "Result", "controllers", "design",
            "environment", "experiments", "metrics", "reference", "trajectories",
            "uncertainty", "linear", "linearize", "to_control", "learning",
            "identification", "identify", "Identification", "excitation", "Excitation"]


def __getattr__(name: str) -> object:  # lazy: the report pulls in matplotlib and Pillow
    if name == "report":
        import importlib

        return importlib.import_module(".report", __name__)
    raise AttributeError(f"module 'planarm' has no attribute {name!r}")


from ._display import register_ipython as _register_ipython  # noqa: E402

_register_ipython()   # in Jupyter, planarm's Figures show inline without %matplotlib
