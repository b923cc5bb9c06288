"""Atomic file output: write to a temporary file beside the target, then rename.

An interrupted run leaves either the old file or the new one, never half.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

import numpy as np

from spacebot.core.errors import OutputError


def WhyUnwritable(path: Path, error: OSError) -> str:
    """Why path cannot be written, in words (a file where a folder must be...)."""
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                return f"{parent} is a file, not a folder"
            break
    return str(error.strerror or error)


def atomic_write_bytes(filename: "str | os.PathLike", data: bytes) -> Path:
    """Writes data to filename atomically; returns the path.

    Raises OutputError (naming the file) when it cannot be written: a folder of
    that name, a folder that cannot be made, no permission, a full disk.
    """
    path = Path(filename)
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"
        )
    except OSError as e:
        raise OutputError(f"cannot write {path}: {WhyUnwritable(path, e)}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; use the usual mode
        os.replace(tmp, path)
    except BaseException as e:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise OutputError(f"cannot write {path}: {WhyUnwritable(path, e)}") from None
        raise
    return path


def make_output_folder(folder: "str | os.PathLike") -> Path:
    """Creates folder (and its parents) for output; OutputError if it cannot."""
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        reason = WhyUnwritable(path / "x", e)
        raise OutputError(f"cannot create output folder {path}: {reason}") from None
    return path


def atomic_write_text(filename: "str | os.PathLike", text: str) -> Path:
    """Writes text (UTF-8) to filename atomically; returns the path."""
    return atomic_write_bytes(filename, text.encode("utf-8"))


def atomic_write_csv(filename: "str | os.PathLike", columns, table,
                     fmt: str = "%.12g") -> Path:
    """Writes a header of column names and the rows of table (M, len(columns))
    as CSV, atomically; returns the path."""
    out = io.StringIO()
    out.write(",".join(columns) + "\n")
    np.savetxt(out, np.asarray(table), delimiter=",", fmt=fmt)
    return atomic_write_text(filename, out.getvalue())
