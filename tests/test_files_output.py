"""planarm._files: output paths checked before the work that fills them, and the TOML
reader's error for nesting too deep for the parser."""

from __future__ import annotations

import os

import pytest

from planarm._files import check_output_dir, check_output_file, make_output_dir, read_toml
from planarm.errors import ConfigError


def _error(fn, *args, **kw):
    with pytest.raises(ConfigError) as e:
        fn(*args, **kw)
    return str(e.value)


def test_an_existing_or_creatable_directory_passes_and_nothing_is_created(tmp_path):
    assert check_output_dir(tmp_path) == str(tmp_path)
    deep = tmp_path / "a" / "b" / "c"
    assert check_output_dir(deep, name="--out") == str(deep)
    assert list(tmp_path.iterdir()) == []   # no directory, no probe file left


def test_make_output_dir_creates_the_directory_and_its_parents(tmp_path):
    deep = tmp_path / "a" / "b"
    assert make_output_dir(deep) == str(deep)
    assert deep.is_dir() and list(deep.iterdir()) == []


def test_a_file_where_a_directory_is_expected(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    assert _error(check_output_dir, f, name="--out") == (
        f"--out {f}: expected a directory, got a file")
    assert _error(make_output_dir, f / "sub") == (
        f"{f / 'sub'}: expected a directory, {f} is a file")


def test_a_read_only_directory_names_the_path_and_the_reason(readonly_dir):
    target = os.path.join(readonly_dir, "out")
    msg = _error(check_output_dir, target, name="--out")
    assert msg.startswith(f"--out {target}: cannot write in {readonly_dir}: ")
    assert msg.split(": ")[-1] in (os.strerror(1), os.strerror(13), os.strerror(30))
    msg = _error(check_output_file, os.path.join(readonly_dir, "g.toml"))
    assert msg.startswith(f"{readonly_dir}/g.toml: cannot write in {readonly_dir}: ")


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="no /proc")
def test_a_pseudo_file_system_is_refused():
    assert _error(check_output_dir, "/proc/x").startswith("/proc/x: cannot write in /proc: ")
    assert not os.path.exists("/proc/x")


def test_check_output_file(tmp_path):
    assert check_output_file(tmp_path / "g.toml") == str(tmp_path / "g.toml")
    (tmp_path / "g.toml").write_text("old")
    assert check_output_file(tmp_path / "g.toml", name="--out")   # replaced atomically later
    assert (tmp_path / "g.toml").read_text() == "old"
    assert _error(check_output_file, tmp_path, name="--out") == (
        f"--out {tmp_path}: expected a file, got a directory")
    assert _error(check_output_file, tmp_path / "no" / "g.toml") == (
        f"{tmp_path / 'no' / 'g.toml'}: no such directory {tmp_path / 'no'}")
    f = tmp_path / "f"
    f.write_text("x")
    assert _error(check_output_file, f / "g.toml") == f"{f / 'g.toml'}: {f} is not a directory"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f", "g.toml"]


def test_a_relative_file_name_is_checked_in_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert check_output_file("g.toml") == "g.toml"
    assert check_output_dir("out") == "out"
    assert list(tmp_path.iterdir()) == []


def test_toml_nested_too_deeply_is_a_config_error_naming_the_file(tmp_path):
    p = tmp_path / "deep.toml"
    p.write_text("a = " + "[" * 100_000 + "\n")
    assert _error(read_toml, p) == (
        f"{p}: invalid TOML: arrays or inline tables nested too deeply for the parser")
    p.write_text("a = " + "{b = " * 20_000 + "1" + "}" * 20_000 + "\n")
    assert _error(read_toml, p).startswith(f"{p}: invalid TOML: arrays or inline tables")


def test_toml_nested_moderately_still_reads(tmp_path):
    p = tmp_path / "ok.toml"
    p.write_text("a = " + "[" * 50 + "1" + "]" * 50 + "\n")
    data, _ = read_toml(p)
    x = data["a"]
    for _ in range(50):
        (x,) = x
    assert x == 1
