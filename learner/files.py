"""Files in and out of every `learner` command: bounded reads, checked and atomic writes.

Reads: `read_bytes` / `read_text` / `read_toml` / `read_json` open regular files only (a
FIFO, a device such as /dev/zero, a directory is refused without blocking on it) and
read at most a size limit, so no input makes the learner block or run out of memory.

Writes: an output is a regular file, written to a temporary file beside its target and
moved over it with `os.replace`, so a reader never sees half a file and a crash leaves the
old one. `check_out_file` and `check_out_dir` are the checks of an output path, made before
any work starts: not empty, no component longer than the file system allows, never `/`,
an existing target of the right kind (a regular file, never a device node, a FIFO or a
directory; a directory for a folder), and a parent folder that exists (it is not created:
a typo in a path is reported, not turned into a tree of folders).

Every failure is a `FileError` (a ValueError) whose message is one line naming the flag
or file and what is wrong.
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
import tempfile
import tomllib
from pathlib import Path
from typing import Any

__all__ = ["FileError", "CONFIG_LIMIT", "JSON_LIMIT", "read_bytes", "read_text", "read_toml", "read_json",
           "check_path_text", "check_out_file", "check_out_dir", "make_out_dir", "write_atomic", "write_json"]

CONFIG_LIMIT = 1 << 20  # a TOML config or spec: 1 MiB (the project's are a few kB)
JSON_LIMIT = 64 << 20   # a JSON document the learner wrote (summary.json, trial.json): 64 MiB


class FileError(ValueError):
    """A file that cannot be read or written as asked: one line, exit 2 for the CLIs."""


def _name(what: str, path: str | Path) -> str:
    return f"{what} {path}" if what else str(path)


def read_bytes(path: str | Path, what: str = "", limit: int = CONFIG_LIMIT) -> bytes:
    """The bytes of a regular file of at most `limit` bytes; FileError otherwise."""
    who = _name(what, path)
    if not str(path):
        raise FileError(f"{what or 'file'} '': give a file")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        why = "no such file" if exc.errno == errno.ENOENT else (exc.strerror or str(exc))
        raise FileError(f"{who}: cannot read: {why}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = "a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode) else \
                "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "a special file"
            raise FileError(f"{who}: {kind}, not a regular file")
        if st.st_size > limit:
            raise FileError(f"{who}: {st.st_size} bytes, more than the {limit} a file of this kind may have")
        chunks, n = [], 0
        while True:
            b = os.read(fd, min(1 << 20, limit + 1 - n))
            if not b:
                break
            chunks.append(b)
            n += len(b)
            if n > limit:  # grew while being read
                raise FileError(f"{who}: more than the {limit} bytes a file of this kind may have")
        return b"".join(chunks)
    except OSError as exc:
        raise FileError(f"{who}: cannot read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def read_text(path: str | Path, what: str = "", limit: int = CONFIG_LIMIT) -> str:
    """A regular file's text (UTF-8), at most `limit` bytes."""
    try:
        return read_bytes(path, what, limit).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileError(f"{_name(what, path)}: not UTF-8 text (byte {exc.start})") from None


def read_toml(path: str | Path, what: str = "", limit: int = CONFIG_LIMIT) -> tuple[dict, str]:
    """(parsed, text) of a TOML file; FileError naming the file (and the line of a syntax error)."""
    text = read_text(path, what, limit)
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        line = toml_error_line(exc)
        loc = f"{path}:{line}" if line else str(path)
        raise FileError(f"{(what + ' ') if what else ''}{loc}: not valid TOML: {exc}") from None


def toml_error_line(exc: Exception) -> int | None:
    """The line of a tomllib error (its attribute from Python 3.14, else its message)."""
    line = getattr(exc, "lineno", None)
    if line is None:
        m = re.search(r"at line (\d+)", str(exc))
        line = int(m.group(1)) if m else None
    return line


def read_json(path: str | Path, what: str = "", limit: int = JSON_LIMIT) -> Any:
    """A JSON file's value; FileError naming the file and line of a syntax error."""
    text = read_text(path, what, limit)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileError(f"{(what + ' ') if what else ''}{path}:{exc.lineno}: not valid JSON: {exc.msg}") from None
    except RecursionError:
        raise FileError(f"{_name(what, path)}: JSON nested too deeply") from None


def check_path_text(path: str | Path, flag: str) -> Path:
    """A path as given on the command line: not empty, no NUL, components within NAME_MAX."""
    text = str(path)
    if not text.strip():
        raise FileError(f"{flag} '': give a path")
    if "\0" in text:
        raise FileError(f"{flag} {text!r}: a path cannot hold a NUL byte")
    p = Path(text)
    try:
        name_max = os.pathconf(_existing_ancestor(p), "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    long = next((c for c in p.parts if len(os.fsencode(c)) > name_max), None)
    if long is not None:
        raise FileError(f"{flag} {text[:60]}…: a path component of {len(os.fsencode(long))} bytes; "
                        f"at most {name_max}")
    if len(os.fsencode(text)) >= 4096:
        raise FileError(f"{flag} {text[:60]}…: {len(os.fsencode(text))} bytes, more than a path may have (4095)")
    return p


def _existing_ancestor(p: Path) -> Path:
    q = p.absolute()
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def _unwritable(p: Path) -> str:
    """Why a folder cannot be written into ("" if it can)."""
    if os.access(p, os.W_OK | os.X_OK):
        try:
            if not os.statvfs(p).f_flag & os.ST_RDONLY:
                return ""
        except OSError:
            return ""
    try:
        if os.statvfs(p).f_flag & os.ST_RDONLY:
            return "Read-only file system"
    except OSError:
        pass
    return "Permission denied"


def _parent_ok(p: Path, flag: str) -> None:
    parent = p.absolute().parent
    if not parent.exists():
        raise FileError(f"{flag} {p}: folder {parent} does not exist (create it first)")
    if not parent.is_dir():
        raise FileError(f"{flag} {p}: {parent} is not a folder")
    why = _unwritable(parent)
    if why:
        raise FileError(f"{flag} {p}: folder {parent} is not writable ({why})")


def _kind(mode: int) -> str:
    if stat.S_ISREG(mode):
        return "a regular file"
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device node"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    return "a special file"


def _stat_or_none(p: Path, flag: str) -> os.stat_result | None:
    """os.stat of an output path, None where nothing is there yet (a missing parent is
    named by the caller); FileError for any other failure."""
    try:
        return os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise FileError(f"{flag} {p}: {exc.strerror or exc}") from None


def check_out_file(path: str | Path, flag: str = "--out") -> Path:
    """An output file's path, checked before any work: a regular file or nothing yet, in
    an existing writable folder. Returns it as a Path."""
    p = check_path_text(path, flag)
    if p.absolute() == Path("/") or str(path).endswith("/"):
        raise FileError(f"{flag} {p}: a folder; give a file name")
    st = _stat_or_none(p, flag)
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise FileError(f"{flag} {p}: exists and is {_kind(st.st_mode)}, not a regular file (it is never replaced)")
    if st is not None and not os.access(p, os.W_OK):
        raise FileError(f"{flag} {p}: exists and is not writable")
    _parent_ok(p, flag)
    return p


def check_out_dir(path: str | Path, flag: str = "--out") -> Path:
    """An output folder's path, checked before any work: not `/`, a directory or nothing
    yet (then its parent folder must exist); writable. Returns it as a Path."""
    p = check_path_text(path, flag)
    if p.absolute() == Path("/") or p.resolve() == Path("/"):
        raise FileError(f"{flag} {p}: the root folder; give a folder of its own for the output")
    st = _stat_or_none(p, flag)
    if st is not None:
        if not stat.S_ISDIR(st.st_mode):
            raise FileError(f"{flag} {p}: exists and is {_kind(st.st_mode)}, not a directory")
        why = _unwritable(p)
        if why:
            raise FileError(f"{flag} {p}: directory is not writable ({why})")
        return p
    _parent_ok(p, flag)
    return p


def make_out_dir(path: str | Path, flag: str = "--out") -> Path:
    """check_out_dir, then create the folder (one level) if it is not there."""
    p = check_out_dir(path, flag)
    try:
        p.mkdir(exist_ok=True)
    except OSError as exc:
        raise FileError(f"{flag} {p}: cannot create it: {exc.strerror or exc}") from None
    return p


def write_atomic(path: str | Path, data: bytes | str, mode: int = 0o644) -> Path:
    """Write `data` to the regular file `path`: a temporary file in the same folder, then
    os.replace. Never over anything that is not a regular file; OSError / FileError."""
    p = Path(path)
    if not str(path) or p.absolute() == Path("/"):
        raise FileError(f"{path!r}: not a file name")
    try:
        st = os.lstat(p)
    except (FileNotFoundError, NotADirectoryError):
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode):
        # A symlink to a regular file is written through (its target replaced), anything else refused.
        target = p.resolve() if stat.S_ISLNK(st.st_mode) else None
        if target is None or not target.is_file():
            raise FileError(f"{p}: exists and is {_kind(st.st_mode)}, not a regular file (it is never replaced)")
        p = target
    raw = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name[:200]}.", suffix=".tmp", dir=p.absolute().parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode & ~_umask())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def write_json(path: str | Path, value: Any, indent: int | None = 1, **kw: Any) -> Path:
    """write_atomic of a JSON document (json.dumps keywords pass through)."""
    return write_atomic(path, json.dumps(value, indent=indent, **kw) + "\n")
