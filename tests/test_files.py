"""planarm._files: the atomic write and the file reading shared by every reader and writer."""

import pytest

from planarm._files import (atomic_write, atomic_write_text, check_output_file, read_text,
                            read_toml, replacing)
from planarm.errors import ConfigError


def test_atomic_write_text_replaces_the_file(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old", encoding="utf-8")
    atomic_write_text(p, "new é")
    assert p.read_text(encoding="utf-8") == "new é"
    assert [f.name for f in tmp_path.iterdir()] == ["a.txt"]


def _half_then_fail(tmp):
    """A write that fails half-way, as a full disk would."""
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write("half")
    raise RuntimeError("disk full")


def test_a_failed_write_keeps_the_old_file_and_leaves_nothing_behind(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old", encoding="utf-8")
    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(p, _half_then_fail)
    assert p.read_text(encoding="utf-8") == "old"
    assert [f.name for f in tmp_path.iterdir()] == ["a.txt"]


def test_replacing_names_a_temporary_file_beside_the_target(tmp_path):
    p = tmp_path / "fig.png"
    with replacing(p) as tmp:
        assert tmp.startswith(str(p) + ".tmp-")
        with open(tmp, "wb") as fh:
            fh.write(b"png")
    assert p.read_bytes() == b"png"
    assert [f.name for f in tmp_path.iterdir()] == ["fig.png"]


def test_a_path_that_cannot_be_written_is_a_config_error_naming_it(tmp_path):
    # every writer goes through replacing (Result.to_csv, to_npz, to_json, io.save_arm,
    # sweep.write_gains...): was FileNotFoundError or IsADirectoryError
    (tmp_path / "a_dir").mkdir()
    (tmp_path / "a_file").write_text("x", encoding="utf-8")
    cases = {tmp_path / "missing" / "x.csv": f"no such directory {tmp_path / 'missing'}",
             tmp_path / "a_dir": "expected a file, got a directory",
             tmp_path / "a_file" / "x.csv": f"{tmp_path / 'a_file'} is not a directory"}
    for path, reason in cases.items():
        with pytest.raises(ConfigError) as e:
            atomic_write_text(path, "text")
        assert str(e.value) == f"{path}: {reason}"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["a_dir", "a_file"]


def test_a_fifo_or_a_device_is_not_replaced_by_a_file(tmp_path):
    # renamed over, /dev/null or a FIFO became a regular file (as root: the device gone)
    import os

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, what in ((fifo, "a FIFO"), ("/dev/null", "a character device")):
        for write in (lambda: atomic_write_text(path, "x"),
                      lambda: check_output_file(path, name="--out")):
            with pytest.raises(ConfigError, match=f"{path}: expected a regular file to write, "
                                                  f"got {what}$"):
                write()
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["fifo"]


def test_another_os_error_of_a_write_stays_an_os_error(tmp_path):
    def write(tmp):
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space left on device"):
        atomic_write(tmp_path / "x.csv", write)
    assert list(tmp_path.iterdir()) == []


# -- reading: every failure a ConfigError naming the file ------------------------------------


def _error(fn, *args, **kw):
    with pytest.raises(ConfigError) as e:
        fn(*args, **kw)
    return str(e.value)


def test_read_toml_returns_the_table_and_the_bytes(tmp_path):
    p = tmp_path / "a.toml"
    p.write_bytes(b'x = 1\n[t]\ny = "\xc3\xa9"\n')
    assert read_toml(p) == ({"x": 1, "t": {"y": "é"}}, p.read_bytes())


@pytest.mark.parametrize("what, missing, unreadable", [
    (None, "no such file", "cannot read: "),
    ("arm file", "no such arm file", "cannot read the arm file: "),
])
def test_read_toml_file_errors(tmp_path, what, missing, unreadable):
    p = tmp_path / "nope.toml"
    assert _error(read_toml, p, what=what) == f"{p}: {missing}"
    assert _error(read_toml, tmp_path, what=what) == (
        f"{tmp_path}: expected a TOML file, got a directory")
    f = tmp_path / "file.toml"
    f.write_text("", encoding="utf-8")
    through = f / "a.toml"  # open() raises NotADirectoryError: any other OS error
    assert _error(read_toml, through, what=what).startswith(f"{through}: {unreadable}")


def test_read_toml_decode_errors_name_the_file_line_and_column(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("a = 1\n[b\n", encoding="utf-8")
    msg = _error(read_toml, p)
    assert msg.startswith(f"{p}: invalid TOML: ") and "line 2, column 3" in msg
    p.write_bytes(b'name = "\xff"\n')
    assert _error(read_toml, p) == f"{p}: invalid TOML: not UTF-8 text"


def test_read_text_names_its_format(tmp_path):
    p = tmp_path / "arm.urdf"
    assert _error(read_text, p, kind="URDF", what="URDF file") == f"{p}: no such URDF file"
    assert _error(read_text, tmp_path, kind="URDF") == (
        f"{tmp_path}: expected a URDF file, got a directory")
    p.write_bytes(b"<robot name='\xff'/>")
    assert _error(read_text, p, kind="URDF") == f"{p}: invalid URDF: not UTF-8 text"
    p.write_text("<robot/>", encoding="utf-8")
    assert read_text(p, kind="URDF") == ("<robot/>", b"<robot/>")


def _readers_and_writers():
    import planarm
    import planarm.identification
    from planarm import io
    from planarm._files import check_output_dir, read_toml

    arm = planarm.PlanarArm([1.0], [1.0])
    res = planarm.simulate(arm, planarm.controllers.OpenLoop(),
                           planarm.reference.Setpoint([0.0]), 0.02)
    return {
        "read_text": read_text, "read_toml": read_toml,
        "atomic_write_text": lambda p: atomic_write_text(p, "x"),
        "check_output_file": check_output_file, "check_output_dir": check_output_dir,
        "load_arm": io.load_arm, "save_arm": lambda p: io.save_arm(arm, p),
        "read_log": lambda p: planarm.identification.read_log(p, arm),
        "Result.to_csv": res.to_csv, "Result.to_npz": res.to_npz,
    }


@pytest.mark.parametrize("value", [None, 3, b"arm.toml", "", ["a.toml"]])
def test_a_path_that_is_not_a_file_name_is_a_config_error(tmp_path, monkeypatch, value):
    # os.fspath's raw TypeError (None, 3) or a bytes path taken by some and not others
    monkeypatch.chdir(tmp_path)
    for name, f in _readers_and_writers().items():
        with pytest.raises(ConfigError) as exc:
            f(value)
        assert "expected a file name (a non-empty str or os.PathLike), got " in str(exc.value), \
            (name, str(exc.value))
    assert list(tmp_path.iterdir()) == []   # nothing written


def test_a_byte_order_mark_is_not_part_of_the_text(tmp_path):
    # a CSV saved by Excel as UTF-8 starts with one: its header read "\ufefft" for "t"
    p = tmp_path / "log.csv"
    p.write_bytes(b"\xef\xbb\xbft,q1\n0,1\n")
    text, raw = read_text(p, kind="CSV")
    assert text == "t,q1\n0,1\n" and raw.startswith(b"\xef\xbb\xbf")


def test_reading_a_fifo_is_refused_not_a_hang(tmp_path):
    # `planarm dynamics 0 0 0 --arm fifo` blocked until killed
    import os

    fifo = tmp_path / "arm.toml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="expected a regular TOML file, got a FIFO"):
        read_text(fifo)


def test_a_path_with_a_nul_byte_is_not_a_file_name(tmp_path):
    with pytest.raises(ConfigError, match="expected a file name"):
        atomic_write_text(str(tmp_path / "a\0b"), "x")


# -- names near the file system's NAME_MAX: path.tmp-PID was too long ------------------------


def _name_max(directory):
    from planarm._files import name_max

    return name_max(directory)


@pytest.mark.parametrize("short", [0, 3])
def test_a_name_at_the_limit_is_written_atomically(tmp_path, short):
    # a name of NAME_MAX bytes (or 3 fewer) was ENAMETOOLONG: path.tmp-PID is ~10 longer
    name = "a" * (_name_max(tmp_path) - short - 4) + ".csv"
    p = tmp_path / name
    p.write_text("old", encoding="utf-8")
    atomic_write_text(p, "new")
    assert p.read_text(encoding="utf-8") == "new"
    assert [f.name for f in tmp_path.iterdir()] == [name]   # the temporary is gone


def test_a_non_ascii_name_near_the_limit_is_written_atomically(tmp_path):
    # é is 2 bytes in UTF-8: fewer characters than NAME_MAX, but at most 2 bytes short
    import os

    name = "é" * ((_name_max(tmp_path) - 5) // 2) + ".txt"
    assert _name_max(tmp_path) - 2 <= len(os.fsencode(name)) <= _name_max(tmp_path)
    p = tmp_path / name
    atomic_write_text(p, "text")
    assert p.read_text(encoding="utf-8") == "text"
    assert [f.name for f in tmp_path.iterdir()] == [name]


def test_the_temporary_of_a_long_name_is_short_hidden_and_per_process(tmp_path):
    import os

    name = "b" * _name_max(tmp_path)
    p = tmp_path / name
    with replacing(p) as tmp:
        assert os.path.dirname(tmp) == str(tmp_path)   # beside it: the rename is atomic
        base = os.path.basename(tmp)
        assert base.startswith(".planarm-") and base.endswith(f".tmp-{os.getpid()}")
        assert len(base) < 64
        with open(tmp, "wb") as fh:
            fh.write(b"data")
        assert sorted(f.name for f in tmp_path.iterdir()) == [base]   # not yet renamed
    assert p.read_bytes() == b"data"
    assert [f.name for f in tmp_path.iterdir()] == [name]


def test_a_failed_write_of_a_long_name_leaves_nothing_behind(tmp_path):
    p = tmp_path / ("c" * _name_max(tmp_path))
    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(p, _half_then_fail)
    assert list(tmp_path.iterdir()) == []


def test_two_processes_writing_a_long_name_never_show_a_half_written_file(tmp_path):
    # each process has its own temporary (its pid in the name): no collision, no mix
    import os
    import subprocess
    import sys

    p = tmp_path / ("e" * _name_max(tmp_path))
    size = 200_000
    code = ("import sys; from planarm._files import atomic_write_text\n"
            "for _ in range(100): atomic_write_text(sys.argv[1], sys.argv[2] * %d)" % size)
    procs = [subprocess.Popen([sys.executable, "-c", code, str(p), c],
                              env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
             for c in "xy"]
    while any(proc.poll() is None for proc in procs):
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            continue
        assert len(text) == size and len(set(text)) == 1, "a half-written or mixed file"
    assert [proc.wait() for proc in procs] == [0, 0]
    assert p.read_text(encoding="utf-8") in ("x" * size, "y" * size)
    assert [f.name for f in tmp_path.iterdir()] == [p.name]


@pytest.mark.parametrize("char, size", [("d", 1), ("ü", 2)])
def test_a_name_longer_than_the_system_allows_is_a_config_error(tmp_path, char, size):
    # was the raw OSError [Errno 36] File name too long; measured in bytes, not characters
    limit = _name_max(tmp_path)
    count = limit // size + 1
    p = tmp_path / (char * count)
    message = (f"{p}: the file name is longer than the system allows "
               f"({count * size} bytes, at most {limit})")
    called = []
    with pytest.raises(ConfigError) as e:
        atomic_write(p, called.append)
    assert str(e.value) == message and called == []   # refused before any work
    with pytest.raises(ConfigError) as e:
        check_output_file(p, name="--out")
    assert str(e.value) == f"--out {message}"
    assert list(tmp_path.iterdir()) == []


def test_a_path_longer_than_the_system_allows_is_said_to_be(tmp_path):
    # was "no such directory" (the OS reports a path past PATH_MAX as missing)
    p = str(tmp_path) + "/" + "abc/" * 1100 + "x.csv"
    for call in (lambda: check_output_file(p, name="--out"), lambda: atomic_write_text(p, "x")):
        with pytest.raises(ConfigError, match=r": the path is longer than the system allows "
                                              r"\(\d+ bytes, at most 4095\)$"):
            call()
    assert list(tmp_path.iterdir()) == []


def test_a_name_the_file_system_cannot_encode_is_a_config_error(tmp_path):
    # a lone surrogate was a raw UnicodeEncodeError
    p = str(tmp_path / "\ud800.csv")
    for call in (lambda: atomic_write_text(p, "x"), lambda: read_text(p),
                 lambda: check_output_file(p, name="--out")):
        with pytest.raises(ConfigError, match=r"expected a file name the file system can "
                                              r"encode, got .*surrogates not allowed"):
            call()


def test_a_missing_directory_is_named_when_the_working_directory_was_removed(tmp_path,
                                                                               monkeypatch):
    # the path-length check's abspath() raised a raw FileNotFoundError from getcwd()
    import os

    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    os.rmdir(gone)
    with pytest.raises(ConfigError, match=r"^--out nodir/x\.txt: no such directory nodir$"):
        check_output_file("nodir/x.txt", name="--out")
