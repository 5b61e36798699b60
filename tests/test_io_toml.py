"""Tests of planarm.io: the TOML arm schema, round trips and every error path."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planarm import ConfigError, PlanarArm
from planarm.io import arm_from_dict, arm_to_toml, load_arm, save_arm

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SEED = PlanarArm.seed()


def _write(tmp_path, text, name="arm.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _load_error(path):
    with pytest.raises(ConfigError) as info:
        load_arm(path)
    assert isinstance(info.value, ValueError)
    return str(info.value)


TWO_LINKS = """\
name = "two"
gravity = 9.81

[[links]]
length = 1.0
mass = 2.0

[[links]]
length = 0.5
mass = 1.0
"""


# -- round trips --------------------------------------------------------------------------


def test_seed_round_trip(tmp_path):
    p = tmp_path / "seed.toml"
    save_arm(SEED, p)
    back = load_arm(p)
    assert back == SEED
    assert back.name == SEED.name
    np.testing.assert_array_equal(back.params, SEED.params)
    assert os.listdir(tmp_path) == ["seed.toml"]  # the temporary file was renamed away


def test_arm_to_toml_parses_to_to_dict():
    arm = PlanarArm([1.0, 0.3], [2.0, 0.1], com=[0.1, 0.3], inertia=[0.0, 1e-5], gravity=1.62,
                    name="moon arm")
    data = tomllib.loads(arm_to_toml(arm))
    assert data == arm.to_dict()
    assert arm_from_dict(data) == arm


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.floats(1e-3, 1e3), st.floats(1e-3, 1e3), st.floats(0.0, 1.0),
                          st.floats(0.0, 1e3)), min_size=1, max_size=8),
       st.floats(0.0, 100.0),
       st.text(alphabet="abcdefghijklmnopqrstuvwxyz ABC0123456789-_.", max_size=20))
def test_round_trip_any_arm(tmp_path, links, gravity, name):
    lengths = [a for a, _, _, _ in links]
    arm = PlanarArm(lengths, [m for _, m, _, _ in links],
                    com=[f * a for (a, _, f, _) in links], inertia=[i for *_, i in links],
                    gravity=gravity, name=name)
    p = tmp_path / "arm.toml"
    save_arm(arm, str(p))
    back = load_arm(str(p))
    assert back == arm and back.name == arm.name
    np.testing.assert_array_equal(back.params, arm.params)  # floats round-trip exactly


@pytest.mark.parametrize("name", ["it's", 'say "hi"', "back\\slash", "tab\tand\nnewline"])
def test_round_trip_names_with_quotes_and_escapes(tmp_path, name):
    arm = SEED.replace(name=name)
    p = tmp_path / "arm.toml"
    save_arm(arm, p)
    assert load_arm(p).name == name


def test_save_overwrites(tmp_path):
    p = tmp_path / "arm.toml"
    save_arm(SEED, p)
    moon = SEED.replace(gravity=1.62)
    save_arm(moon, p)
    assert load_arm(p) == moon


def test_defaults_when_optional_keys_are_missing(tmp_path):
    arm = load_arm(_write(tmp_path, TWO_LINKS))
    assert arm == PlanarArm([1.0, 0.5], [2.0, 1.0])
    assert arm.name == "two"
    np.testing.assert_allclose(arm.com, [0.5, 0.25])
    np.testing.assert_allclose(arm.inertia, [2.0 / 12, 1.0 * 0.25 / 12])
    minimal = load_arm(_write(tmp_path, "[[links]]\nlength = 2\nmass = 3\n", "min.toml"))
    assert minimal.gravity == 9.81 and minimal.name == "planar arm"
    assert minimal.lengths.tolist() == [2.0] and minimal.masses.tolist() == [3.0]


def test_partial_com_and_inertia_fall_back_per_link(tmp_path):
    text = TWO_LINKS.replace("length = 0.5\n", "length = 0.5\ncom = 0.1\ninertia = 0.02\n")
    arm = load_arm(_write(tmp_path, text))
    np.testing.assert_allclose(arm.com, [0.5, 0.1])
    np.testing.assert_allclose(arm.inertia, [2.0 / 12, 0.02])


def test_integers_are_accepted(tmp_path):
    arm = load_arm(_write(tmp_path, "gravity = 10\n[[links]]\nlength = 1\nmass = 2\ncom = 0\n"))
    assert arm.gravity == 10.0 and arm.com.tolist() == [0.0]


# -- file errors -----------------------------------------------------------------------------


def test_missing_file(tmp_path):
    p = tmp_path / "nope.toml"
    assert _load_error(p) == f"{p}: no such arm file"


def test_directory(tmp_path):
    assert _load_error(tmp_path) == f"{tmp_path}: expected a TOML file, got a directory"


def test_path_through_a_regular_file(tmp_path):
    # open() raises NotADirectoryError (an OSError that is neither of the two above)
    f = tmp_path / "file.toml"
    f.write_text("", encoding="utf-8")
    p = f / "arm.toml"
    msg = _load_error(p)
    assert msg.startswith(f"{p}: ")


def test_bad_toml(tmp_path):
    p = _write(tmp_path, "[[links]\nlength = = 1\n")
    msg = _load_error(p)
    assert msg.startswith(f"{p}: invalid TOML: ")
    assert "\n" not in msg


def test_not_utf8(tmp_path):
    p = tmp_path / "arm.toml"
    p.write_bytes(b'name = "\xff\xfe"\n')
    assert _load_error(p) == f"{p}: invalid TOML: not UTF-8 text"


# -- schema errors: each names the file and the field --------------------------------------


SCHEMA_ERRORS = [
    ("gravty = 9.81\n" + TWO_LINKS.split("\n", 2)[2],
     "unknown key 'gravty'; expected gravity, links, name"),
    (TWO_LINKS.replace("length = 0.5", "lenght = 0.5"),
     "links[2]: unknown key 'lenght'; expected com, inertia, length, mass, q_max, q_min, "
     "qd_max, tau_max"),
    (TWO_LINKS.replace("length = 0.5\n", ""), "links[2].length: required, missing"),
    (TWO_LINKS.replace("mass = 2.0\n", ""), "links[1].mass: required, missing"),
    (TWO_LINKS.replace("mass = 1.0", 'mass = "1.0"'), "links[2].mass: expected a number, "
                                                      "got '1.0'"),
    (TWO_LINKS.replace("length = 1.0", "length = true"), "links[1].length: expected a number, "
                                                         "got True"),
    (TWO_LINKS.replace("mass = 1.0", "mass = [1.0]"), "links[2].mass: expected a number, "
                                                      "got [1.0]"),
    (TWO_LINKS.replace("mass = 1.0", "mass = -1.0"), "links[2].mass: mass must be > 0 kg, "
                                                     "got -1.0"),
    (TWO_LINKS.replace("mass = 2.0", "mass = 0"), "links[1].mass: mass must be > 0 kg, got 0.0"),
    (TWO_LINKS.replace("length = 1.0", "length = -1.0"), "links[1].length: length must be "
                                                         "> 0 m, got -1.0"),
    (TWO_LINKS.replace("length = 0.5\n", "length = 0.5\ncom = 0.6\n"),
     "links[2].com: com must lie in [0, 0.5] m (the link's length), got 0.6"),
    (TWO_LINKS.replace("length = 0.5\n", "length = 0.5\ninertia = -0.01\n"),
     "links[2].inertia: inertia must be >= 0 kg m^2, got -0.01"),
    (TWO_LINKS.replace("length = 1.0", "length = nan"), "links[1].length: length must be "
                                                        "finite, got nan"),
    (TWO_LINKS.replace("mass = 1.0", "mass = inf"), "links[2].mass: mass must be finite, "
                                                    "got inf"),
    (TWO_LINKS.replace("gravity = 9.81", 'gravity = "9.81"'), "gravity: expected a number, "
                                                              "got '9.81'"),
    (TWO_LINKS.replace("gravity = 9.81", "gravity = -9.81"), "gravity: expected a finite "
                                                             "value >= 0 m/s^2, got -9.81"),
    ('name = "x"\n', "links: expected a non-empty array of [[links]] tables, got None"),
    ("links = []\n", "links: expected a non-empty array of [[links]] tables, got []"),
    ("links = [1.0, 2.0]\n", "links[1]: expected a table, got 1.0"),
    # the field was named twice ("links[1].inertia:: inertia: the default ...")
    (TWO_LINKS.replace("length = 1.0", "length = 1e200"),
     "links[1].inertia: the default m L^2 / 12 of mass 2 kg and length 1e+200 m overflows "
     "float64 (got inf); expected a length and mass whose product fits, or give inertia"),
]


@pytest.mark.parametrize("text, field_msg", SCHEMA_ERRORS,
                         ids=[" ".join(m.split()[:4]) for _, m in SCHEMA_ERRORS])
def test_schema_errors_name_file_and_field(tmp_path, text, field_msg):
    p = _write(tmp_path, text)
    assert _load_error(p) == f"{p}: {field_msg}"


def test_arm_from_dict_errors_use_source():
    with pytest.raises(ConfigError, match=r"^arm: expected a table, got list$"):
        arm_from_dict([])
    with pytest.raises(ConfigError, match=r"^my.toml: links\[1\]\.mass: required, missing$"):
        arm_from_dict({"links": [{"length": 1.0}]}, source="my.toml")
    with pytest.raises(ConfigError, match=r"^cfg: links\[3\]\.mass: mass must be > 0 kg, "
                                          r"got -2\.0$"):
        arm_from_dict({"links": [{"length": 1, "mass": 1}] * 2 + [{"length": 1, "mass": -2}]},
                      source="cfg")


def test_arm_from_dict_takes_numpys_floats_and_refuses_a_name_that_is_not_a_string():
    import numpy as np

    from planarm.io import arm_from_dict

    arm = arm_from_dict({"links": [{"length": np.float32(1.0), "mass": np.float64(2.0)}]})
    assert arm.lengths.tolist() == [1.0] and arm.masses.tolist() == [2.0]
    for name in (None, 5, {"a": 1}):   # were turned into 'None', '5', "{'a': 1}"
        with pytest.raises(ConfigError, match=r"^arm: name: expected a string, got "):
            arm_from_dict({"name": name, "links": [{"length": 1.0, "mass": 1.0}]},
                          source="arm")
