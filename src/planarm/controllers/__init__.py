"""Controllers: the report's five laws, PD+gravity and PID, and the registry of short names.

==============  ============================  =====================================
short name      class                         law
==============  ============================  =====================================
``open``        :class:`OpenLoop`             tau = 0
``pd``          :class:`PD`                   Kp e + Kd e'
``pdg``         :class:`PDGravity`            Kp e + Kd e' + G(q)
``pid``         :class:`PID`                  Kp e + Ki int(e) + Kd e', anti-windup
``gravity``     :class:`GravityCompensation`  G(q)
``ctc``         :class:`ComputedTorque`       M (qdd_r + Kv e' + Kp e) + C qd + G
``impedance``   :class:`JointImpedance`       the report's 4.1.4 (= computed torque)
``smc``         :class:`SlidingMode`          M (qdd_r - lam e' - Ks sat(s/eps)) + C qd + G
``cartesian``   :class:`CartesianImpedance`   J^T (Kx e_x + Dx e_x') + G, Hogan
``osc``         :class:`OperationalSpace`     J^T Lambda (a* + J M^-1 h), Khatib
``adaptive``    :class:`AdaptiveComputedTorque` Y theta_hat - Kd s, Slotine-Li
==============  ============================  =====================================

:func:`make` builds one by short name with the report's default gains
(:func:`planarm.design.max_inertia_gains` with zeta = 1, wn = 5 rad/s; sliding
mode lam = 10, Ks = [50, 40, 30], eps = 0.01 from Table 8).
"""

from __future__ import annotations

import numpy as np

from ..design import max_inertia_gains
from ..errors import ConfigError
from ..model import PlanarArm
from .base import Controller
from .laws import (PD, PID, ComputedTorque, GravityCompensation, JointImpedance, OpenLoop,
                   PDGravity, SlidingMode)
from .adaptive import AdaptiveComputedTorque
from .task import CartesianImpedance, OperationalSpace

__all__ = ["Controller", "OpenLoop", "PD", "PDGravity", "PID", "GravityCompensation",
           "ComputedTorque", "JointImpedance", "SlidingMode", "CartesianImpedance",
           "OperationalSpace", "AdaptiveComputedTorque", "CONTROLLERS", "make", "parameters"]

#: short name -> class
CONTROLLERS: dict[str, type[Controller]] = {
    c.name: c for c in (OpenLoop, PD, ComputedTorque, GravityCompensation, JointImpedance,
                        SlidingMode, PDGravity, PID, CartesianImpedance, OperationalSpace,
                        AdaptiveComputedTorque)
}

#: the report's Table 8 switching gains (3 links)
REPORT_KS = (50.0, 40.0, 30.0)

_PARAMS = {
    "open": {},
    "gravity": {},
    "pd": {"kp": "design", "kd": "design", "zeta": 1.0, "wn": 5.0},
    "pdg": {"kp": "design", "kd": "design", "zeta": 1.0, "wn": 5.0},
    "ctc": {"kp": "design", "kv": "design", "zeta": 1.0, "wn": 5.0},
    "impedance": {"kp": "design", "kd": "design", "zeta": 1.0, "wn": 5.0},
    "pid": {"kp": "3 wn^2 M_max", "ki": "wn^3 M_max", "kd": "3 wn M_max", "wn": 5.0,
            "integral_limit": np.inf},
    "smc": {"lam": "2 zeta wn", "ks": list(REPORT_KS), "eps": 0.01, "switching": "sat",
            "zeta": 1.0, "wn": 5.0},
    "cartesian": {"kx": 2000.0, "dx": 150.0, "task": "position", "null_damping": 2.0},
    "osc": {"kp": "wn^2", "kd": "2 zeta wn", "task": "pose", "zeta": 1.0, "wn": 5.0,
            "null_damping": 0.0, "dls_lambda": 0.05, "dls_threshold": 0.02,
            "warn_sigma": 0.05},
    "adaptive": {"lam": "2 zeta wn", "kd": "2 zeta wn M_max", "gamma": 1.0, "zeta": 1.0,
                 "wn": 5.0},
}


def parameters(name: str) -> dict:
    """The parameters :func:`make` accepts for a controller, with their defaults."""
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller {name!r}; expected one of "
                          f"{', '.join(CONTROLLERS)}")
    return dict(_PARAMS[name])


def make(name: str, arm: PlanarArm, *, model: PlanarArm | None = None, **params) -> Controller:
    """Build a controller by short name with the report's default gains for ``arm``.

    Gains not given are designed by the maximum-inertia method on ``model``
    (default ``arm``) with ``zeta`` and ``wn``: ``kd`` (or ``kv``) =
    ``2 zeta wn M_ii,max``, ``kp = wn^2 M_ii,max``. PID places a triple pole at
    ``-wn`` on each joint's ``M_ii,max``: ``kp = 3 wn^2 M``, ``ki = wn^3 M``,
    ``kd = 3 wn M``. Sliding mode takes ``lam = 2 zeta wn``.

    Examples
    --------
    >>> import planarm
    >>> c = make("ctc", planarm.PlanarArm.seed())
    >>> type(c).__name__, round(float(c.kp[2]), 4)
    ('ComputedTorque', 5.3333)
    >>> make("smc", planarm.PlanarArm.seed(), ks=20).ks.tolist()
    20.0
    """
    spec = parameters(name)
    unknown = set(params) - set(spec)
    if unknown:
        allowed = ", ".join(spec) if spec else "none"
        raise ConfigError(f"controller {name!r}: unknown parameter {sorted(unknown)[0]!r}; "
                          f"accepted: {allowed}")
    cls = CONTROLLERS[name]
    design_arm = arm if model is None else model
    zeta = params.pop("zeta", 1.0)
    wn = params.pop("wn", 5.0)
    if name in ("open", "gravity"):
        return cls(model=model)
    if name == "cartesian":
        for key, default in (("kx", 2000.0), ("dx", 150.0), ("null_damping", 2.0)):
            params.setdefault(key, default)
        return cls(model=model, **params)
    if name == "adaptive":
        params.setdefault("lam", 2.0 * float(zeta) * float(wn))
        if "kd" not in params:
            params["kd"] = max_inertia_gains(design_arm, zeta=zeta, wn=wn).kd
        return cls(model=model, **params)
    if name == "osc":
        params.setdefault("kp", float(wn) ** 2)
        params.setdefault("kd", 2.0 * float(zeta) * float(wn))
        return cls(model=model, **params)
    if name == "smc":
        lam = params.pop("lam", 2.0 * float(zeta) * float(wn))
        if "ks" in params:
            ks_ = params.pop("ks")
        elif design_arm.n == 3:
            ks_ = list(REPORT_KS)
        else:
            raise ConfigError(f"controller 'smc': ks has no default for a {design_arm.n}-link "
                              f"arm (Table 8's values are for 3 links); give ks")
        return cls(lam=lam, ks=ks_, model=model, **params)
    d = max_inertia_gains(design_arm, zeta=zeta, wn=wn)
    if name == "pid":
        wn = d.wn
        M = d.m_max
        params.setdefault("kp", 3.0 * wn**2 * M)
        params.setdefault("ki", wn**3 * M)
        params.setdefault("kd", 3.0 * wn * M)
        return cls(model=model, **params)
    damping = "kv" if name == "ctc" else "kd"
    params.setdefault("kp", d.kp)
    params.setdefault(damping, d.kd)
    return cls(model=model, **params)
