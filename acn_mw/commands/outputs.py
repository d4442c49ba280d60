"""Output files of the commands: checked before a run, written atomically after it.

A run that takes minutes must not find out at its end that ``--report`` points into a
directory that does not exist or cannot be written, and a report must never be seen half
written: :func:`check_writable` is called before the run (it creates and removes a probe file
beside the target), :func:`write_atomic` writes a temporary file in the same directory, makes
it durable (``fsync``) and renames it over the target (POSIX ``rename`` is atomic).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def check_writable(path: str | Path, flag: str) -> str | None:
    """Why ``path`` cannot be written (one line naming ``flag``), or None when it can."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        return f"{flag} {str(path)!r} is a directory"
    if not folder.is_dir():
        return f"{flag} {str(path)!r}: directory {str(folder)!r} does not exist"
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.")
    except OSError as exc:
        return f"{flag} {str(path)!r}: cannot write in {str(folder)!r} ({exc.strerror or exc})"
    os.close(fd)
    os.unlink(probe)
    return None


def check_directory(path: str | Path, flag: str) -> str | None:
    """Why ``path`` cannot be used as a work directory (created if missing), or None."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        return f"{flag} {str(path)!r} exists and is not a directory"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"{flag} {str(path)!r}: cannot create it ({exc.strerror or exc})"
    return check_writable(path / "probe", flag)


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one; OSError
    (a full disk, a vanished directory) leaves the old file as it was."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
