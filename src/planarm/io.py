"""Reading and writing arms: the TOML arm schema, URDF and MJCF.

Arm file schema (TOML)::

    name = "my arm"          # optional
    gravity = 9.81           # optional, m/s^2 along -y

    [[links]]                # one table per link, base to tip
    length = 1.0             # m, > 0 (required)
    mass = 2.0               # kg, > 0 (required)
    com = 0.5                # m from the joint, in [0, length] (optional, default length/2)
    inertia = 0.1667         # kg m^2 about the COM (optional, default mass*length^2/12)
q_min = -2.5             # rad, joint k's position limits (optional, default -inf / inf:
q_max = 2.5              #   none; TOML's -inf and inf are accepted), q_min < q_max
qd_max = 3.0             # rad/s, joint k's speed limit (optional, > 0, default none)
tau_max = 40.0           # N m, joint k's actuator torque limit (optional, > 0, default none)

Joint k is the joint at the base of link k, so its limits sit in that link's table.
Unknown keys are rejected, so a typo never silently falls back to a default.

For other tools the arm is also written as URDF (:func:`to_urdf`, for Pinocchio and
ROS; read back by :func:`from_urdf`) and as MJCF (:func:`to_mjcf`, for MuJoCo).
"""

from __future__ import annotations

import math
import json
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._files import atomic_write_text, path_arg, read_text, read_toml
from ._validate import check_arm, flag, is_number, shown
from ._validate import numbers as _numbers
from .errors import ConfigError
from .model import PlanarArm

__all__ = ["load_arm", "arm_from_dict", "arm_to_toml", "save_arm", "to_urdf", "to_mjcf",
           "from_urdf"]

_TOP_KEYS = {"name", "gravity", "links"}
_LIMIT_KEYS = ("q_min", "q_max", "qd_max", "tau_max")
_LINK_KEYS = {"length", "mass", "com", "inertia", *_LIMIT_KEYS}


def arm_from_dict(data: dict[str, Any], *, source: str = "arm") -> PlanarArm:
    """Build a :class:`PlanarArm` from the TOML schema's dictionary form.

    Errors name ``source`` and the offending field, e.g. ``arm.toml: links[2].mass``.

    Examples
    --------
    >>> arm = arm_from_dict({"name": "two", "links": [{"length": 1.0, "mass": 1.0},
    ...                                               {"length": 0.5, "mass": 2.0}]})
    >>> arm.n, arm.com.tolist()                      # homogeneous links by default
    (2, [0.5, 0.25])
    >>> arm_from_dict({"links": [{"length": 1.0, "mass": -1.0}]}, source="arm.toml")
    Traceback (most recent call last):
    ...
    planarm.errors.ConfigError: arm.toml: links[1].mass: ...
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a table, got {type(data).__name__}")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"{source}: unknown key {sorted(unknown)[0]!r}; expected "
                          f"{', '.join(sorted(_TOP_KEYS))}")
    links = data.get("links")
    if not isinstance(links, list) or not links:
        raise ConfigError(f"{source}: links: expected a non-empty array of [[links]] tables, "
                          f"got {links!r}")
    fields: dict[str, list[Any]] = {key: [] for key in ("length", "mass", "com", "inertia",
                                                         *_LIMIT_KEYS)}
    for i, link in enumerate(links, start=1):
        where = f"{source}: links[{i}]"
        if not isinstance(link, dict):
            raise ConfigError(f"{where}: expected a table, got {link!r}")
        unknown = set(link) - _LINK_KEYS
        if unknown:
            raise ConfigError(f"{where}: unknown key {sorted(unknown)[0]!r}; expected "
                              f"{', '.join(sorted(_LINK_KEYS))}")
        for key in ("length", "mass"):
            if key not in link:
                raise ConfigError(f"{where}.{key}: required, missing")
        # numpy's floats (np.float32, from a dict built in code) are numbers too
        link = {k: float(x) if isinstance(x, np.floating) else x for k, x in link.items()}
        for key, value in link.items():
            if not is_number(value):
                raise ConfigError(f"{where}.{key}: expected a number, got {value!r}")
        for key in fields:
            fields[key].append(link.get(key))
    com = None if all(c is None for c in fields["com"]) else fields["com"]
    inertia = None if all(c is None for c in fields["inertia"]) else fields["inertia"]
    if com is not None and any(c is None for c in com):
        com = [a / 2 if c is None else c for a, c in zip(fields["length"], com)]
    if inertia is not None and any(c is None for c in inertia):
        inertia = [m * a * a / 12 if c is None else c
                   for a, m, c in zip(fields["length"], fields["mass"], inertia)]
    gravity = data.get("gravity", 9.81)
    if not is_number(gravity):
        raise ConfigError(f"{source}: gravity: expected a number, got {gravity!r}")
    limits: dict[str, list[Any]] = {}
    for key, absent in zip(_LIMIT_KEYS, (-math.inf, math.inf, math.inf, math.inf)):
        values = fields[key]
        if any(x is not None for x in values):
            limits[key] = [absent if x is None else x for x in values]
    try:
        return PlanarArm(fields["length"], fields["mass"], com=com, inertia=inertia,
                         gravity=gravity, name=_name(data.get("name", "planar arm")),
                         **limits)
    except ConfigError as exc:
        msg = str(exc)
        if msg.startswith(("link ", "joint ")):  # "link 2: mass must..." -> "links[2].mass ..."
            head, _, rest = msg.partition(": ")
            field_name = rest.split(" ", 1)[0]
            if field_name.endswith(":"):   # "link 1: inertia: the default ..." said it once
                field_name = field_name[:-1]
                rest = rest.partition(": ")[2]
            msg = f"links[{head.split()[1]}].{field_name}: {rest}"
        raise ConfigError(f"{source}: {msg}") from None


def _name(name: object) -> str:
    """An arm's name: a str (None, 5 or a table were turned into 'None', '5', ...)."""
    if not isinstance(name, str):
        raise ConfigError(f"name: expected a string, got {name!r}")
    return name


def load_arm(path: str | os.PathLike[str]) -> PlanarArm:
    """Read an arm from a TOML file (schema in this module's docstring).

    Raises
    ------
    ConfigError
        Naming the file and the field for a missing file, bad TOML or a bad value.

    Examples
    --------
    >>> import os, tempfile, planarm
    >>> path = os.path.join(tempfile.mkdtemp(), "arm.toml")
    >>> save_arm(planarm.PlanarArm.seed(), path)
    >>> load_arm(path) == planarm.PlanarArm.seed()
    True
    >>> load_arm(os.path.join(os.path.dirname(path), "missing.toml"))
    Traceback (most recent call last):
    ...
    planarm.errors.ConfigError: ...missing.toml: no such arm file
    """
    path = path_arg("load_arm: path", path)
    data, _ = read_toml(path, what="arm file")
    return arm_from_dict(data, source=path)


def arm_to_toml(arm: PlanarArm) -> str:
    """The arm as TOML text in this module's schema (round-trips with :func:`load_arm`).

    Examples
    --------
    >>> import tomllib, planarm
    >>> arm = planarm.PlanarArm([1.0, 0.5], [1.0, 2.0], name="two")
    >>> print(arm_to_toml(arm).split("[[links]]")[0].strip())
    name = "two"
    gravity = 9.81
    >>> arm_from_dict(tomllib.loads(arm_to_toml(arm))) == arm
    True
    """
    d = arm.to_dict()
    # a JSON string is a valid TOML basic string (same escapes)
    lines = [f"name = {json.dumps(d['name'])}", f"gravity = {d['gravity']!r}", ""]
    for link in d["links"]:
        lines.append("[[links]]")
        for key in ("length", "mass", "com", "inertia", *_LIMIT_KEYS):
            if key in link:   # a limit only where finite
                lines.append(f"{key} = {link[key]!r}")
        lines.append("")
    return "\n".join(lines)


def save_arm(arm: PlanarArm, path: str | os.PathLike[str]) -> None:
    """Write the arm as TOML, atomically (a temporary file renamed into place).

    Examples
    --------
    >>> import os, tempfile, planarm
    >>> folder = tempfile.mkdtemp()
    >>> save_arm(planarm.PlanarArm.seed(), os.path.join(folder, "seed.toml"))
    >>> os.listdir(folder)                       # nothing half-written beside it
    ['seed.toml']
    """
    atomic_write_text(path, arm_to_toml(arm))


# -- URDF and MJCF ---------------------------------------------------------------------
#: Added to the transverse inertias ixx = iyy = izz / 2 (a thin lamina in the XY
#: plane) so that no exported link has a zero principal inertia. They never enter
#: the planar dynamics: every joint turns about z.
TRANSVERSE_EPS = 1e-9
#: The smallest izz written to MJCF [kg m^2]: MuJoCo refuses moving bodies with a
#: principal inertia below ``mjMINVAL = 1e-15``.
MJCF_MIN_INERTIA = 1e-14


def _f(x: float) -> str:
    """Exact, round-trippable text of a float."""
    return repr(float(x))


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


#: the characters XML 1.0 cannot carry at all, not even as a character reference
#: (``&#7;`` is not well-formed either): the C0 controls other than tab, newline and
#: carriage return, the surrogates, and U+FFFE and U+FFFF
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


#: what MuJoCo's XML reader cannot take in a name: NUL ends its string, and a lone
#: surrogate cannot be encoded to the UTF-8 it is given
_NOT_MJCF = re.compile("[\x00\ud800-\udfff]")


def _xml_name(where: str, name: str, bad_chars: re.Pattern[str] = _NOT_XML,
              reader: str = "XML 1.0") -> str:
    """The arm's ``name`` as a quoted XML attribute (tab, newline and carriage return
    escaped, so they read back), or a ConfigError when the ``reader`` cannot take it
    (``bad_chars``)."""
    bad = bad_chars.search(name)
    if bad is not None:
        ch = bad.group()
        kind = ("a control character" if ord(ch) < 0x20 else
                "a lone surrogate" if 0xD800 <= ord(ch) <= 0xDFFF else "a noncharacter")
        raise ConfigError(f"{where}: name: expected a name that {reader} can carry, got "
                          f"{shown(name)}, whose {ch!r} at index {bad.start()} is {kind} "
                          f"(U+{ord(ch):04X}) that {reader} does not allow, not even "
                          f"escaped; rename the arm (arm.replace(name=...))")
    return quoteattr(name)


def _names(n: int) -> tuple[list[str], list[str]]:
    return [f"link{k}" for k in range(1, n + 1)], [f"joint{k}" for k in range(1, n + 1)]


def to_urdf(arm: PlanarArm) -> str:
    """The arm as a URDF robot (for Pinocchio, ROS and other URDF readers).

    Structure: a massless root link ``base_link``; ``joint1 .. jointn`` of type
    ``continuous`` (no damping), axis ``(0, 0, 1)``, joint k+1 at
    ``xyz = (a_k, 0, 0)`` in link k's frame; ``link1 .. linkn`` with their mass,
    centre of mass at ``(com_k, 0, 0)`` and ``izz = inertia_k`` about it; and a
    fixed ``tip_joint`` at ``(a_n, 0, 0)`` to a massless link ``tip``, the end
    effector frame whose pose is :func:`planarm.fk`. The transverse inertias
    ``ixx = iyy = izz / 2 + TRANSVERSE_EPS`` are there only for readers that
    want a positive definite tensor; they do not enter the planar dynamics.
    Every number is written with ``repr(float)``, so :func:`from_urdf` reads the
    same arm back exactly.

    Joint limits: a joint with a position limit (finite ``q_min`` or ``q_max``) is
    of type ``revolute`` with ``<limit lower upper effort velocity>``; one without
    but with a speed or torque limit is ``continuous`` with ``<limit effort
    velocity>``; a joint with no limit has no ``<limit>``. URDF requires ``effort``
    and ``velocity`` in a ``<limit>``: where the arm has no such limit they are
    written ``0.0``, which :func:`from_urdf` reads as none (the usual URDF
    convention). A one-sided position limit writes its open side as ``-inf`` or
    ``inf``, which :func:`from_urdf` reads but other URDF readers may not.

    URDF has no gravity: set it in the reading tool (in Pinocchio,
    ``model.gravity.linear = (0, -arm.gravity, 0)``). Pinocchio reads a
    ``continuous`` joint about z as ``JointModelRUBZ``, whose configuration is
    ``(cos q_k, sin q_k)`` (``nq = 2 n``, ``nv = n``).

    The arm's name is the robot's ``name`` attribute, escaped (a tab, a newline and a
    carriage return included, so that :func:`from_urdf` reads the same name back).

    Parameters
    ----------
    arm : PlanarArm

    Returns
    -------
    str
        The URDF XML text.

    Raises
    ------
    ConfigError
        For an arm whose name XML 1.0 cannot carry, not even escaped: a control
        character other than tab, newline and carriage return (``"arm\\x07"``), a
        lone surrogate, U+FFFE or U+FFFF: ``to_urdf: name: expected a name that XML
        1.0 can carry, got ...``, naming the character (:func:`from_urdf` would refuse
        the file as not well-formed XML).

    See Also
    --------
    from_urdf, to_mjcf

    Examples
    --------
    >>> from planarm import PlanarArm
    >>> arm = PlanarArm([1.0, 0.5], [2.0, 1.0], com=[0.4, 0.25], inertia=[0.1, 0.02])
    >>> text = to_urdf(arm)
    >>> print(text.splitlines()[1])
    <robot name="planar arm">
    >>> from_urdf(text, gravity=arm.gravity) == arm
    True
    """
    check_arm(arm)
    robot = _xml_name("to_urdf", arm.name)
    links, joints = _names(arm.n)
    radius = 0.02 * float(arm.lengths.max())
    out = ['<?xml version="1.0"?>', f"<robot name={robot}>",
           '  <link name="base_link"/>']
    parent = "base_link"
    for k in range(arm.n):
        a, m, c, izz = (float(x) for x in arm.params[:, k])
        xyz = "0.0 0.0 0.0" if k == 0 else _vec(arm.lengths[k - 1], 0.0, 0.0)
        t = 0.5 * izz + TRANSVERSE_EPS
        kind, limit = _urdf_limit(arm, k)
        out += [
            f'  <joint name="{joints[k]}" type="{kind}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{links[k]}"/>',
            f'    <origin xyz="{xyz}" rpy="0.0 0.0 0.0"/>',
            '    <axis xyz="0.0 0.0 1.0"/>',
            *limit,
            "  </joint>",
            f'  <link name="{links[k]}">',
            "    <inertial>",
            f'      <origin xyz="{_vec(c, 0.0, 0.0)}" rpy="0.0 0.0 0.0"/>',
            f'      <mass value="{_f(m)}"/>',
            f'      <inertia ixx="{_f(t)}" ixy="0.0" ixz="0.0" iyy="{_f(t)}" iyz="0.0" '
            f'izz="{_f(izz)}"/>',
            "    </inertial>",
            "    <visual>",
            f'      <origin xyz="{_vec(a / 2, 0.0, 0.0)}" rpy="0.0 {_f(math.pi / 2)} 0.0"/>',
            f'      <geometry><cylinder radius="{_f(radius)}" length="{_f(a)}"/></geometry>',
            "    </visual>",
            "  </link>",
        ]
        parent = links[k]
    out += [
        '  <joint name="tip_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        '    <child link="tip"/>',
        f'    <origin xyz="{_vec(arm.lengths[-1], 0.0, 0.0)}" rpy="0.0 0.0 0.0"/>',
        "  </joint>",
        '  <link name="tip"/>',
        "</robot>",
        "",
    ]
    return "\n".join(out)


def _urdf_limit(arm: PlanarArm, k: int) -> tuple[str, list[str]]:
    """Joint k's URDF type and its ``<limit>`` line (none without limits)."""
    lo, hi = float(arm.q_min[k]), float(arm.q_max[k])
    effort, velocity = float(arm.tau_max[k]), float(arm.qd_max[k])
    rate = (f'effort="{_f(effort) if math.isfinite(effort) else "0.0"}" '
            f'velocity="{_f(velocity) if math.isfinite(velocity) else "0.0"}"')
    if math.isfinite(lo) or math.isfinite(hi):
        return "revolute", [f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" {rate}/>']
    if math.isfinite(effort) or math.isfinite(velocity):
        return "continuous", [f"    <limit {rate}/>"]
    return "continuous", []


#: MuJoCo's integrators, as ``<option integrator=...>`` names them
MJCF_INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")


def _per_joint(name: str, value: ArrayLike | None, n: int, unit: str
               ) -> NDArray[np.float64] | None:
    """``value`` (None, a number or one per joint, each finite and >= 0) as n floats, or
    None when not given."""
    if value is None:
        return None
    a = _numbers(f"to_mjcf: {name}", value, f"a number or {n} numbers (one per joint) "
                 f">= 0 [{unit}]")
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.ndim != 1 or a.shape[0] != n:
        raise ConfigError(f"to_mjcf: {name}: expected one value or {n} (one per joint) "
                          f"[{unit}], got shape {a.shape}")
    for k, x in enumerate(a):
        if not (np.isfinite(x) and x >= 0):
            raise ConfigError(f"to_mjcf: {name}: expected finite values >= 0 {unit}, got "
                              f"{x} at joint {k + 1}")
    return a


def _arm_limits(arm: PlanarArm, names: Sequence[str], n: int
                ) -> list[NDArray[np.float64]] | None:
    """The arm's per-joint limits ``names`` (attributes, e.g. ``q_min``) as float arrays,
    or None for an arm without them (an attribute missing or None)."""
    out = []
    for name in names:
        val = getattr(arm, name, None)
        if val is None:
            return None
        a = np.asarray(val, dtype=np.float64).reshape(-1)
        out.append(np.full(n, a[0]) if a.shape[0] == 1 else a)
    return out


def to_mjcf(arm: PlanarArm, *, armature: ArrayLike | None = None,
            damping: ArrayLike | None = None, frictionloss: ArrayLike | None = None,
            limits: bool = True, timestep: float = 0.001, integrator: str = "RK4") -> str:
    """The arm as a MuJoCo MJCF model.

    Nested bodies ``link1 .. linkn``, each with a hinge ``joint1 .. jointn``
    about z at its origin, body k+1 at ``pos = (a_k, 0, 0)``, an ``<inertial>``
    with the link's mass, centre of mass ``(com_k, 0, 0)`` and ``diaginertia =
    (izz/2 + eps, izz/2 + eps, izz)``, a visual capsule that never collides, and a
    site ``tip`` at ``(a_n, 0, 0)`` in the last body: the end effector of
    :func:`planarm.fk`. Gravity is ``<option gravity="0 -g 0"/>``, the same
    direction as planarm's (-y, in the arm's plane). One motor ``motor1 ..
    motorn`` per joint (``gear = 1``: ``data.ctrl`` is the joint torque [N m]).

    With no option given the joints have no damping, armature, friction or
    range: the rigid-body model of planarm's dynamics (``mj_forward`` on it gives
    :func:`planarm.forward_dynamics`). The options add what a real joint has:

    * ``armature`` [kg m^2] (rotor inertia reflected through the gear,
      ``gear^2 I_rotor``): added to the diagonal of ``M(q)``;
    * ``damping`` [N m s/rad]: viscous friction ``-b qd`` (planarm's
      :class:`~planarm.uncertainty.Variation` ``viscous``);
    * ``frictionloss`` [N m]: MuJoCo's dry friction, a constraint holding the
      joint up to that torque (not the smoothed ``tanh`` of ``Variation.coulomb``);
    * ``limits``: a joint range ``[q_min, q_max]`` from the arm's position limits
      and a motor ``ctrlrange`` of ``+-tau_max`` from its torque limits, for an arm
      that has them (attributes ``q_min``, ``q_max``, ``tau_max``; a joint whose
      limits are infinite gets none). MuJoCo's joint limit is its soft constraint,
      not a spring-damper.

    Parameters
    ----------
    arm : PlanarArm
    armature, damping, frictionloss : float or array_like (n,), optional
        Per joint (one value for all), finite and >= 0.
    limits : bool
        Write the arm's joint ranges and torque limits when it has them.
    timestep : float
        ``<option timestep>`` [s], > 0 (default 1 ms, planarm's control period).
    integrator : {"RK4", "Euler", "implicit", "implicitfast"}
        ``<option integrator>``; RK4 (the default) is the classical fourth-order
        method of planarm's ``method="rk4"``.

    Returns
    -------
    str
        The MJCF XML text, for ``mujoco.MjModel.from_xml_string``.

    Raises
    ------
    ConfigError
        For an option of the wrong count, sign or type.

    See Also
    --------
    to_urdf

    Notes
    -----
    MuJoCo refuses a moving body whose inertia is below ``mjMINVAL``, so a
    link's ``izz`` is written as at least ``MJCF_MIN_INERTIA`` (1e-14 kg m^2);
    only links with (almost) zero inertia are changed, by at most that much.

    Examples
    --------
    >>> from planarm import PlanarArm
    >>> text = to_mjcf(PlanarArm.seed())
    >>> 'gravity="0.0 -9.81 0.0"' in text, text.count('type="hinge"'), text.count("<motor")
    (True, 3, 3)
    >>> 'damping="0.5"' in to_mjcf(PlanarArm.seed(), damping=0.5)
    True
    """
    check_arm(arm)
    n = arm.n
    extra = {name: _per_joint(name, val, n, unit) for name, val, unit in (
        ("armature", armature, "kg m^2"), ("damping", damping, "N m s/rad"),
        ("frictionloss", frictionloss, "N m"))}
    flag("to_mjcf: limits", limits)
    if not is_number(timestep) or not (math.isfinite(timestep) and timestep > 0):
        raise ConfigError(f"to_mjcf: timestep: expected a finite number > 0 [s], got "
                          f"{timestep!r}")
    if integrator not in MJCF_INTEGRATORS:
        raise ConfigError(f"to_mjcf: integrator: expected one of "
                          f"{', '.join(map(repr, MJCF_INTEGRATORS))}, got {integrator!r}")
    q_range = _arm_limits(arm, ("q_min", "q_max"), n) if limits else None
    tau_max = _arm_limits(arm, ("tau_max",), n) if limits else None
    links, joints = _names(n)
    radius = 0.02 * float(arm.lengths.max())
    out = [f"<mujoco model={_xml_name('to_mjcf', arm.name, _NOT_MJCF, 'MuJoCo')}>",
           '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
           f'  <option gravity="{_vec(0.0, -arm.gravity, 0.0)}" timestep="{_f(timestep)}" '
           f'integrator="{integrator}"/>',
           "  <worldbody>"]
    for k in range(n):
        a, m, c, izz = (float(x) for x in arm.params[:, k])
        izz = max(izz, MJCF_MIN_INERTIA)
        t = 0.5 * izz + TRANSVERSE_EPS
        pad = "  " * (k + 2)
        pos = "0.0 0.0 0.0" if k == 0 else _vec(arm.lengths[k - 1], 0.0, 0.0)
        attrs = "".join(f' {name}="{_f(val[k])}"' for name, val in extra.items()
                        if val is not None and val[k] > 0)
        if q_range is not None and np.isfinite(q_range[0][k]) and np.isfinite(q_range[1][k]):
            attrs += f' range="{_vec(q_range[0][k], q_range[1][k])}"'
        out += [
            f'{pad}<body name="{links[k]}" pos="{pos}">',
            f'{pad}  <joint name="{joints[k]}" type="hinge" axis="0.0 0.0 1.0" '
            f'pos="0.0 0.0 0.0"{attrs}/>',
            f'{pad}  <inertial pos="{_vec(c, 0.0, 0.0)}" mass="{_f(m)}" '
            f'diaginertia="{_vec(t, t, izz)}"/>',
            f'{pad}  <geom type="capsule" fromto="{_vec(0.0, 0.0, 0.0, a, 0.0, 0.0)}" '
            f'size="{_f(radius)}" contype="0" conaffinity="0" group="1"/>',
        ]
    pad = "  " * (n + 2)
    out.append(f'{pad}<site name="tip" pos="{_vec(arm.lengths[-1], 0.0, 0.0)}"/>')
    for k in range(n - 1, -1, -1):
        out.append("  " * (k + 2) + "</body>")
    out += ["  </worldbody>", "  <actuator>"]
    for k in range(n):
        rng = ""
        if tau_max is not None and np.isfinite(tau_max[0][k]):
            rng = f' ctrlrange="{_vec(-tau_max[0][k], tau_max[0][k])}"'
        out.append(f'    <motor name="motor{k + 1}" joint="{joints[k]}" gear="1.0"{rng}/>')
    out += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(out)


def _fmt3(v: Iterable[float]) -> str:
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


def _triple(el: ET.Element | None, attr: str, default: tuple[float, ...], where: str
            ) -> tuple[float, ...]:
    """Attribute ``attr`` of ``el`` (or ``default`` if el/attr is missing) as 3 floats."""
    text = None if el is None else el.get(attr)
    if text is None:
        return default
    parts = text.split()
    try:
        if len(parts) != 3:
            raise ValueError
        values = tuple(float(x) for x in parts)
    except ValueError:
        raise ConfigError(f"{where} {attr}: expected 3 numbers, got {text!r}") from None
    if not all(math.isfinite(x) for x in values):   # an inf rpy was math's "domain error"
        raise ConfigError(f"{where} {attr}: expected 3 finite numbers, got {text!r}")
    return values


def _number(el: ET.Element, attr: str, where: str, default: float | None = None) -> float:
    text = el.get(attr)
    if text is None:
        if default is None:
            raise ConfigError(f"{where}: missing the {attr!r} attribute")
        return default
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{where} {attr}: expected a number, got {text!r}") from None


def _urdf_text(source: str | bytes | os.PathLike[str]) -> tuple[str, str]:
    """(XML text, error prefix) from URDF text or a path to a URDF file."""
    if isinstance(source, bytes):
        return source.decode("utf-8", errors="replace"), ""
    if isinstance(source, str) and source.lstrip().startswith("<"):
        return source, ""
    try:
        path = os.fspath(source)
    except TypeError:
        raise ConfigError(f"from_urdf: expected URDF text or a path to a URDF file, "
                          f"got {type(source).__name__}") from None
    return read_text(path, kind="URDF", what="URDF file")[0], f"{path}: "


def _inertial(link: ET.Element, name: str, where: str) -> tuple[float, float, float]:
    """(mass, com x, izz about the COM in the link frame) of a link's <inertial>."""
    inertial = link.find("inertial")
    if inertial is None:
        raise ConfigError(f"{where}link '{name}': missing <inertial> (planarm needs each "
                          "link's mass, centre of mass and inertia)")
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise ConfigError(f"{where}link '{name}': <inertial> has no <mass>")
    m = _number(mass_el, "value", f"{where}link '{name}': mass")
    origin = inertial.find("origin")
    xyz = _triple(origin, "xyz", (0.0, 0.0, 0.0), f"{where}link '{name}': inertial origin")
    rpy = _triple(origin, "rpy", (0.0, 0.0, 0.0), f"{where}link '{name}': inertial origin")
    if xyz[1] != 0.0 or xyz[2] != 0.0:
        raise ConfigError(f"{where}link '{name}': the centre of mass must lie on the link's "
                          f"x axis, inertial origin xyz (com, 0, 0), got {_fmt3(xyz)}")
    inertia = inertial.find("inertia")
    if inertia is None:
        raise ConfigError(f"{where}link '{name}': <inertial> has no <inertia>")
    iw = f"{where}link '{name}': inertia"
    izz = _number(inertia, "izz", iw)
    if rpy != (0.0, 0.0, 0.0):
        # izz in the link frame = r^T I r with r the link's z axis in the inertial frame
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        ixx, ixy, ixz, iyy, iyz, izz = (_number(inertia, k, iw, 0.0) for k in keys)
        r, p, _ = rpy
        rz = (-math.sin(p), math.sin(r) * math.cos(p), math.cos(r) * math.cos(p))
        tensor = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
        izz = sum(rz[i] * tensor[i][j] * rz[j] for i in range(3) for j in range(3))
    return m, xyz[0], izz


def from_urdf(text_or_path: str | bytes | os.PathLike[str], *, gravity: float = 9.81
              ) -> PlanarArm:
    """Read a planar revolute chain from URDF (text or a file path), such as :func:`to_urdf`'s.

    Accepted: one root link (the fixed base, its inertial ignored); an unbranched
    chain of ``revolute`` or ``continuous`` joints with axis ``(0, 0, 1)``, the
    first at the base origin and joint k+1 at ``xyz = (a_k, 0, 0)``, ``rpy = 0``
    in link k's frame; every moving link with an ``<inertial>`` whose centre of
    mass is at ``(com_k, 0, 0)``; and last a ``fixed`` joint at ``(a_n, 0, 0)``,
    ``rpy = 0``, to a massless end-effector link, which gives the last length.
    Only the link-frame ``izz`` of each inertia enters the planar dynamics;
    ``ixx``, ``iyy`` and the products of inertia are read and ignored. Visuals,
    collisions and other tool tags are ignored.

    Joint limits ``<limit lower upper effort velocity>`` are kept: ``lower`` and
    ``upper`` of a ``revolute`` joint as ``q_min`` and ``q_max`` (a missing one as
    no limit on that side), ``velocity`` as ``qd_max`` and ``effort`` as
    ``tau_max``, where an ``effort`` or ``velocity`` of 0 means none (URDF requires
    both attributes, and files without such a limit write 0). A ``continuous``
    joint has no position limits in URDF: its ``lower`` and ``upper``, if any, are
    dropped with one ``UserWarning``.

    Parameters
    ----------
    text_or_path : str, bytes or path-like
        URDF XML text (a string starting with ``<``) or the path of a URDF file.
    gravity : float, optional
        Gravitational acceleration [m/s^2] along -y; URDF carries none. Default 9.81.

    Returns
    -------
    PlanarArm
        Named after the robot.

    Raises
    ------
    ConfigError
        For a missing file, invalid XML, or anything a :class:`PlanarArm` cannot
        represent, naming the joint or link and what was wrong, e.g.
        ``joint 'j2': axis must be (0, 0, 1), got (1, 0, 0)``.

    Warns
    -----
    UserWarning
        Once per call, when ``continuous`` joints have ``lower`` or ``upper`` limits,
        which are dropped, e.g. ``from_urdf: position limits of continuous joints are
        not kept (URDF ignores them; make the joint revolute to keep them): joint 'j1'
        lower=-3.1 upper=3.1``.

    Examples
    --------
    >>> from planarm import PlanarArm
    >>> arm = PlanarArm.seed()
    >>> back = from_urdf(to_urdf(arm))
    >>> back == arm, back.name
    (True, 'report RRR arm')
    """
    text, where = _urdf_text(text_or_path)
    try:
        root = ET.fromstring(text.lstrip())
    except ET.ParseError as exc:
        raise ConfigError(f"{where}invalid URDF: not well-formed XML: {exc}") from None
    except UnicodeEncodeError as exc:   # a str with a lone surrogate: not text at all
        raise ConfigError(f"{where}invalid URDF: not well-formed XML: {exc.reason} "
                          f"({exc.object[exc.start]!r} at index {exc.start})") from None
    if root.tag != "robot":
        raise ConfigError(f"{where}invalid URDF: expected a <robot> root element, "
                          f"got <{root.tag}>")
    links: dict[str, ET.Element] = {}
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise ConfigError(f"{where}a <link> has no name")
        if name in links:
            raise ConfigError(f"{where}link '{name}': defined twice")
        links[name] = el
    parent_joint: dict[str, ET.Element] = {}  # link -> the joint it is the child of
    child_joints: dict[str, list[ET.Element]] = {}  # link -> joints it is the parent of
    for el in root.findall("joint"):
        name = el.get("name")
        if not name:
            raise ConfigError(f"{where}a <joint> has no name")
        for role in ("parent", "child"):
            ref = el.find(role)
            if ref is None or not ref.get("link"):
                raise ConfigError(f"{where}joint '{name}': missing <{role} link=...>")
            if ref.get("link") not in links:
                raise ConfigError(f"{where}joint '{name}': {role} link "
                                  f"'{ref.get('link')}' is not defined")
        parent, child = _end_link(el, "parent"), _end_link(el, "child")
        if child in parent_joint:
            raise ConfigError(f"{where}link '{child}': the child of two joints "
                              f"('{parent_joint[child].get('name')}', '{name}')")
        parent_joint[child] = el
        child_joints.setdefault(parent, []).append(el)
    robot = f"robot '{root.get('name')}'" if root.get("name") else "robot (unnamed)"
    if not links:   # and so no joints: a joint names its links, which were not defined
        raise ConfigError(f"{where}{robot}: no links and no joints; expected a serial chain "
                          f"of revolute joints ending in a fixed tip joint, got none")
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        got = ", ".join(f"'{r}'" for r in roots) or "none, the joints form a loop"
        raise ConfigError(f"{where}expected one root link (the base), got {got}")
    chain: list[ET.Element] = []
    link, seen = roots[0], {roots[0]}
    while child_joints.get(link):
        kids = child_joints[link]
        if len(kids) > 1:
            names = ", ".join(f"'{j.get('name')}'" for j in kids)
            raise ConfigError(f"{where}link '{link}': the parent of {len(kids)} joints "
                              f"({names}); planarm reads an unbranched chain")
        chain.append(kids[0])
        link = _end_link(kids[0], "child")
        if link in seen:  # pragma: no cover - excluded by the one-parent rule
            raise ConfigError(f"{where}link '{link}': the joints form a loop")
        seen.add(link)
    if len(seen) != len(links):
        stray = next(name for name in links if name not in seen)
        raise ConfigError(f"{where}link '{stray}': not connected to the root link "
                          f"'{roots[0]}' (the joints form a loop)")
    if not chain:
        raise ConfigError(f"{where}{robot}: no joints; expected a chain of revolute "
                          "joints ending in a fixed tip joint")

    tip = chain[-1] if len(chain) > 1 and chain[-1].get("type") == "fixed" else None
    revolute = chain[:-1] if tip is not None else chain
    lengths: list[float] = []
    masses: list[float] = []
    com: list[float] = []
    inertia: list[float] = []
    limits: dict[str, list[float]] = {key: [] for key in _LIMIT_KEYS}
    for k, joint in enumerate(revolute):
        jw = f"{where}joint '{joint.get('name')}'"
        kind = joint.get("type")
        if kind not in ("revolute", "continuous"):
            extra = (" (a fixed joint is allowed only last, to the massless end-effector "
                     "link)" if kind == "fixed" else "")
            raise ConfigError(f"{jw}: type must be 'revolute' or 'continuous', "
                              f"got {kind!r}{extra}")
        axis = _triple(joint.find("axis"), "xyz", (1.0, 0.0, 0.0), f"{jw}: axis")
        if not (axis[0] == 0.0 and axis[1] == 0.0 and axis[2] > 0.0):
            raise ConfigError(f"{jw}: axis must be (0, 0, 1), got {_fmt3(axis)}")
        origin = joint.find("origin")
        xyz = _triple(origin, "xyz", (0.0, 0.0, 0.0), f"{jw}: origin")
        rpy = _triple(origin, "rpy", (0.0, 0.0, 0.0), f"{jw}: origin")
        if rpy != (0.0, 0.0, 0.0):
            raise ConfigError(f"{jw}: origin rpy must be (0, 0, 0), got {_fmt3(rpy)}")
        parent = _end_link(joint, "parent")
        if k == 0:
            if xyz != (0.0, 0.0, 0.0):
                raise ConfigError(f"{jw}: origin xyz must be (0, 0, 0), the first joint at "
                                  f"the base, got {_fmt3(xyz)}")
        else:
            _check_offset(jw, xyz, parent)
            lengths.append(xyz[0])
        dyn = joint.find("dynamics")
        for attr in ("damping", "friction"):
            value = 0.0 if dyn is None else _number(dyn, attr, f"{jw}: dynamics", 0.0)
            if value != 0.0:
                raise ConfigError(f"{jw}: dynamics {attr} must be 0 (planarm models no "
                                  f"joint friction), got {value:g}")
        if joint.find("mimic") is not None:
            raise ConfigError(f"{jw}: mimic joints are not supported")
        name = _end_link(joint, "child")
        m, c, izz = _inertial(links[name], name, where)
        for key, value in _joint_limits(joint, jw).items():
            limits[key].append(value)
        masses.append(m)
        com.append(c)
        inertia.append(izz)
    last = _end_link(revolute[-1], "child")
    if tip is None:
        raise ConfigError(f"{where}link '{last}': the last link needs a fixed joint to a "
                          "massless end-effector link at xyz (length, 0, 0), which gives "
                          "its length; found none")
    jw = f"{where}joint '{tip.get('name')}'"
    origin = tip.find("origin")
    xyz = _triple(origin, "xyz", (0.0, 0.0, 0.0), f"{jw}: origin")
    rpy = _triple(origin, "rpy", (0.0, 0.0, 0.0), f"{jw}: origin")
    if rpy != (0.0, 0.0, 0.0):
        raise ConfigError(f"{jw}: origin rpy must be (0, 0, 0), got {_fmt3(rpy)}")
    _check_offset(jw, xyz, last)
    lengths.append(xyz[0])
    name = _end_link(tip, "child")
    tip_inertial = links[name].find("inertial")
    tip_mass = None if tip_inertial is None else tip_inertial.find("mass")
    if tip_mass is not None:
        m = _number(tip_mass, "value", f"{where}link '{name}': mass")
        if m != 0.0:
            raise ConfigError(f"{where}link '{name}': the end-effector link after the fixed "
                              f"joint '{tip.get('name')}' must be massless, got mass {m:g}")
    moving = [_end_link(j, "child") for j in revolute]
    for k in range(len(revolute)):
        lw = f"{where}link '{moving[k]}'"
        if not masses[k] > 0:
            raise ConfigError(f"{lw}: mass must be > 0 kg, got {masses[k]:g}")
        if not 0.0 <= com[k] <= lengths[k]:
            raise ConfigError(f"{lw}: the centre of mass must lie in [0, {lengths[k]:g}] m "
                              f"(the link's length) along x, got {com[k]:g}")
        if not inertia[k] >= 0:
            raise ConfigError(f"{lw}: izz must be >= 0 kg m^2, got {inertia[k]:g}")
    try:
        arm = PlanarArm(lengths, masses, com=com, inertia=inertia, gravity=gravity,
                        name=root.get("name", "planar arm"), **limits)
    except ConfigError as exc:
        msg = str(exc)
        if msg.startswith("joint ") and ": " in msg:   # "joint 2: q_min ..." -> its name
            head, _, rest = msg.partition(": ")
            msg = f"joint '{revolute[int(head.split()[1]) - 1].get('name')}': {rest}"
        raise ConfigError(f"{where}{msg}") from None
    _warn_limits_dropped(where, revolute)
    return arm


def _end_link(joint: ET.Element, role: str) -> str:
    """The link a joint's ``<parent>`` or ``<child>`` (``role``) names: from_urdf has
    checked, reading the joints, that both exist and name a defined link."""
    ref = joint.find(role)
    link = None if ref is None else ref.get("link")
    assert link is not None, f"<{role} link=...> of joint {joint.get('name')!r}"
    return link


def _joint_limits(joint: ET.Element, jw: str) -> dict[str, float]:
    """A joint's ``<limit>`` as the PlanarArm limits (+-inf where none): ``lower``,
    ``upper`` of a revolute joint, ``velocity`` and ``effort`` (0 means none)."""
    out = {"q_min": -math.inf, "q_max": math.inf, "qd_max": math.inf, "tau_max": math.inf}
    els = joint.findall("limit")
    if len(els) > 1:
        raise ConfigError(f"{jw}: expected at most one <limit>, got {len(els)}")
    if not els:
        return out
    el = els[0]
    if joint.get("type") == "revolute":
        out["q_min"] = _number(el, "lower", f"{jw}: limit", -math.inf)
        out["q_max"] = _number(el, "upper", f"{jw}: limit", math.inf)
    for attr, key in (("velocity", "qd_max"), ("effort", "tau_max")):
        value = _number(el, attr, f"{jw}: limit", 0.0)
        if math.isnan(value) or value < 0:
            raise ConfigError(f"{jw}: limit {attr} must be >= 0 (0 for none), got {value:g}")
        if value > 0:
            out[key] = value
    return out


def _warn_limits_dropped(where: str, joints: Iterable[ET.Element]) -> None:
    """One warning naming every continuous joint whose ``lower``/``upper`` are dropped
    (URDF gives a continuous joint no position limits)."""
    dropped = []
    for joint in joints:
        if joint.get("type") != "continuous":
            continue
        for el in joint.findall("limit"):
            values = [f"{a}={el.get(a)}" for a in ("lower", "upper") if el.get(a) is not None]
            if values:
                dropped.append(f"joint '{joint.get('name')}' {' '.join(values)}")
    if dropped:
        import warnings

        warnings.warn(f"from_urdf: {where}position limits of continuous joints are not kept "
                      f"(URDF ignores them; make the joint revolute to keep them): "
                      f"{'; '.join(dropped)}", UserWarning, stacklevel=3)


def _check_offset(jw: str, xyz: tuple[float, ...], parent: str) -> None:
    if xyz[1] != 0.0 or xyz[2] != 0.0:
        raise ConfigError(f"{jw}: origin xyz must be (length of link '{parent}', 0, 0), a "
                          f"translation along the link's x axis, got {_fmt3(xyz)}")
    if not xyz[0] > 0.0:
        raise ConfigError(f"{jw}: origin x is the length of link '{parent}' and must be "
                          f"> 0 m, got {xyz[0]:g}")
