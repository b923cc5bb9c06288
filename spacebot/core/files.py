"""Atomic file output: write to a temporary file beside the target, then rename.

An interrupted run leaves either the old file or the new one, never half.
"""

from __future__ import annotations

import io
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from spacebot.core.errors import OutputError


def _Umask() -> int:
    """The process's file mode creation mask (read by setting it back)."""
    umask = os.umask(0)
    os.umask(umask)
    return umask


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
        os.chmod(tmp, 0o666 & ~_Umask())  # mkstemp makes it private; the usual mode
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


def stage_folder(out: "str | os.PathLike", ours: str, kind: str) -> Path:
    """A fresh temporary folder beside out, to write a whole folder into and
    then `publish_folder` it.  Refused (OutputError) when out is a file, a
    non-empty folder without the file named ours (an earlier output of the
    same kind, which publishing replaces; kind names it), or its parent
    cannot be written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"cannot write {out}: it is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / ours).is_file():
        raise OutputError(f"cannot write {out}: a folder that holds other files than "
                          f"{kind} (give an empty or new folder)")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.",
                                     suffix=".tmp"))
    except OSError as e:
        raise OutputError(f"cannot write {out}: {WhyUnwritable(out / 'x', e)}") from None


def publish_folder(stage: Path, out: "str | os.PathLike") -> None:
    """Moves a finished `stage_folder` to out: an earlier folder there is
    replaced only once the new one is whole, and comes back if the move
    fails."""
    out, old = Path(out), None
    try:
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.",
                                        suffix=".old"))
            os.rmdir(old)
            os.rename(out, old)
        os.rename(stage, out)
        os.chmod(out, 0o777 & ~_Umask())  # mkdtemp makes it private; the usual mode
    except OSError as e:
        if old is not None and old.exists() and not out.exists():
            os.rename(old, out)
        raise OutputError(f"cannot write {out}: {e.strerror or e}") from None
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
