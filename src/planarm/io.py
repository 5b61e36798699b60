"""Reading and writing arms: the TOML arm schema.

Arm file schema (TOML)::

    name = "my arm"          # optional
    gravity = 9.81           # optional, m/s^2 along -y

    [[links]]                # one table per link, base to tip
    length = 1.0             # m, > 0 (required)
    mass = 2.0               # kg, > 0 (required)
    com = 0.5                # m from the joint, in [0, length] (optional, default length/2)
    inertia = 0.1667         # kg m^2 about the COM (optional, default mass*length^2/12)

Unknown keys are rejected, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import os
import sys

from .errors import ConfigError
from .model import PlanarArm

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["load_arm", "arm_from_dict", "arm_to_toml", "save_arm"]

_TOP_KEYS = {"name", "gravity", "links"}
_LINK_KEYS = {"length", "mass", "com", "inertia"}


def arm_from_dict(data: dict, *, source: str = "arm") -> PlanarArm:
    """Build a :class:`PlanarArm` from the TOML schema's dictionary form.

    Errors name ``source`` and the offending field, e.g. ``arm.toml: links[2].mass``.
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
    fields = {key: [] for key in ("length", "mass", "com", "inertia")}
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
        for key, value in link.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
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
    if isinstance(gravity, bool) or not isinstance(gravity, (int, float)):
        raise ConfigError(f"{source}: gravity: expected a number, got {gravity!r}")
    try:
        return PlanarArm(fields["length"], fields["mass"], com=com, inertia=inertia,
                         gravity=gravity, name=str(data.get("name", "planar arm")))
    except ConfigError as exc:
        msg = str(exc)
        if msg.startswith("link "):  # "link 2: mass must be ..." -> "links[2].mass ..."
            head, _, rest = msg.partition(": ")
            field_name = rest.split(" ", 1)[0]
            msg = f"links[{head.split()[1]}].{field_name}: {rest}"
        raise ConfigError(f"{source}: {msg}") from None


def load_arm(path: str | os.PathLike) -> PlanarArm:
    """Read an arm from a TOML file (schema in this module's docstring).

    Raises
    ------
    ConfigError
        Naming the file and the field for a missing file, bad TOML or a bad value.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such arm file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: expected a TOML file, got a directory") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: invalid TOML: not UTF-8 text") from None
    return arm_from_dict(data, source=path)


def arm_to_toml(arm: PlanarArm) -> str:
    """The arm as TOML text in this module's schema (round-trips with :func:`load_arm`)."""
    d = arm.to_dict()
    lines = [f"name = {d['name']!r}".replace("'", '"'), f"gravity = {d['gravity']!r}", ""]
    for link in d["links"]:
        lines.append("[[links]]")
        for key in ("length", "mass", "com", "inertia"):
            lines.append(f"{key} = {link[key]!r}")
        lines.append("")
    return "\n".join(lines)


def save_arm(arm: PlanarArm, path: str | os.PathLike) -> None:
    """Write the arm as TOML, atomically (a temporary file renamed into place)."""
    path = os.fspath(path)
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(arm_to_toml(arm))
    os.replace(tmp, path)
