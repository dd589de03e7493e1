"""Atomic file writes: a reader (or an interrupted run) never sees a half-written file.

The data go to a temporary file in the target's folder, which then replaces the target in one
``os.replace`` (atomic on POSIX within a file system). An existing read-only target is replaced
without a chmod, since only the folder's permissions matter for a rename.
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def replacing(path, suffix: str = ""):
    """Yield a temporary path beside ``path``; on success it replaces ``path``, on error it is
    removed. For writers that take a file name (matplotlib, pyarrow, numpy). ``suffix`` keeps an
    extension a writer needs to choose its format."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_atomic(path, data: bytes | str, mode: int | None = None) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` atomically; ``mode`` (e.g. 0o444) if given."""
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    with replacing(path) as tmp:
        tmp.write_bytes(raw)
        if mode is not None:
            os.chmod(tmp, mode)
    return Path(path)


def read_json(path, what: str, error: type[Exception] = ValueError):
    """The decoded JSON of the file ``path``, a ``what`` (e.g. "controllers file"); a file that is
    missing, unreadable, not UTF-8 or not JSON raises ``error`` with one line that says which."""
    return read_json_bytes(path, what, error)[0]


def read_json_bytes(path, what: str, error: type[Exception] = ValueError):
    """``read_json``'s document and the bytes it was decoded from (e.g. to hash the file as read)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    try:
        return json.loads(data.decode("utf-8")), data
    except UnicodeDecodeError:
        raise error(f"{path}: not a UTF-8 text file (a {what} is JSON)") from None
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except RecursionError:
        raise error(f"{path}: not a {what} (JSON nested too deeply)") from None
