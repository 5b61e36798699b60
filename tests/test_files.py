"""planarm._files: the atomic write and the file reading shared by every reader and writer."""

import pytest

from planarm._files import atomic_write, atomic_write_text, replacing


def test_atomic_write_text_replaces_the_file(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old", encoding="utf-8")
    atomic_write_text(p, "new é")
    assert p.read_text(encoding="utf-8") == "new é"
    assert [f.name for f in tmp_path.iterdir()] == ["a.txt"]


def test_a_failed_write_keeps_the_old_file_and_leaves_nothing_behind(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old", encoding="utf-8")

    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(p, write)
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
