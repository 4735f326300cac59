"""learner.files: reads bounded and of regular files only; outputs checked and atomic."""

from __future__ import annotations

import os
import stat
import threading
from pathlib import Path

import pytest

from learner.files import (FileError, check_out_dir, check_out_file, make_out_dir, read_bytes, read_json, read_toml,
                           write_atomic)


def test_reads_refuse_devices_fifos_and_directories_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    done: list[str] = []

    def read_fifo() -> None:  # a blocking open would hang here, with no writer
        with pytest.raises(FileError, match="a FIFO, not a regular file"):
            read_bytes(fifo, "task config")
        done.append("ok")

    t = threading.Thread(target=read_fifo, daemon=True)
    t.start()
    t.join(5)
    assert done == ["ok"]
    with pytest.raises(FileError, match="/dev/zero: a device, not a regular file"):
        read_bytes("/dev/zero", "config")
    with pytest.raises(FileError, match="a directory, not a regular file"):
        read_toml(tmp_path)
    with pytest.raises(FileError, match="no such file"):
        read_bytes(tmp_path / "missing")
    with pytest.raises(FileError, match="give a file"):
        read_bytes("")


def test_reads_are_bounded(tmp_path: Path) -> None:
    big = tmp_path / "big.toml"
    big.write_bytes(b"# " + b"x" * 2000 + b"\n")
    assert read_bytes(big, limit=4096).startswith(b"# x")
    with pytest.raises(FileError, match="2003 bytes, more than the 1000"):
        read_bytes(big, "task config", limit=1000)


def test_syntax_errors_name_file_and_line(tmp_path: Path) -> None:
    t = tmp_path / "a.toml"
    t.write_text('x = 1\n[base\n')
    with pytest.raises(FileError, match=r"a\.toml:2: not valid TOML"):
        read_toml(t)
    j = tmp_path / "a.json"
    j.write_text('{\n "a": 1,\n}\n')
    with pytest.raises(FileError, match=r"a\.json:3: not valid JSON"):
        read_json(j)
    (tmp_path / "u.toml").write_bytes(b"x = '\xff'\n")
    with pytest.raises(FileError, match="not UTF-8"):
        read_toml(tmp_path / "u.toml")


def test_an_output_file_is_never_a_device_a_fifo_or_a_directory(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for p, kind in (("/dev/full", "a device node"), ("/dev/null", "a device node"), (fifo, "a FIFO"),
                    (tmp_path, "a directory")):
        with pytest.raises(FileError, match=f"exists and is {kind}"):
            check_out_file(p)
        with pytest.raises(FileError, match="not a regular file"):
            write_atomic(p, "x")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode) and stat.S_ISFIFO(os.stat(fifo).st_mode)
    with pytest.raises(FileError, match="a folder; give a file name"):
        check_out_file("/")


def test_missing_parents_are_refused_not_created(tmp_path: Path) -> None:
    with pytest.raises(FileError, match="does not exist"):
        check_out_file(tmp_path / "no" / "x.json")
    with pytest.raises(FileError, match="does not exist"):
        make_out_dir(tmp_path / "no" / "run")
    assert not (tmp_path / "no").exists()
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(FileError, match="is not a folder"):
        check_out_file(f / "x.json")
    with pytest.raises(FileError, match="the root folder"):
        check_out_dir("/")
    with pytest.raises(FileError, match="exists and is a regular file, not a directory"):
        check_out_dir(f)
    assert make_out_dir(tmp_path / "run").is_dir()


def test_path_texts_empty_nul_and_too_long(tmp_path: Path) -> None:
    for bad, why in (("", "give a path"), ("a\0b", "NUL"), (str(tmp_path / ("a" * 300)), "component of 300 bytes")):
        with pytest.raises(FileError, match=why):
            check_out_dir(bad)
        with pytest.raises(FileError, match=why):
            check_out_file(bad)


def test_write_atomic_replaces_a_regular_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    p = tmp_path / "out.json"
    p.write_text("old")
    ino = p.stat().st_ino
    write_atomic(p, '{"new": 1}\n')
    assert p.read_text() == '{"new": 1}\n' and p.stat().st_ino != ino  # a new file moved over the old one
    assert sorted(x.name for x in tmp_path.iterdir()) == ["out.json"]
    link = tmp_path / "link.json"
    link.symlink_to(p)
    write_atomic(link, "through")  # a symlink to a regular file: its target is written
    assert link.is_symlink() and p.read_text() == "through"
    (tmp_path / "dev").symlink_to("/dev/full")
    with pytest.raises(FileError, match="not a regular file"):
        write_atomic(tmp_path / "dev", "x")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
