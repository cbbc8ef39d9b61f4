"""Safe output files for the CLI: checked before the work, written atomically, never clobbered.

:func:`check_output_path` is called while parsing, *before* any planning or
benchmarking, so a typo in a folder name costs nothing: the target's folder
must exist and be writable, the target must not be a directory or a device,
and an existing file is replaced only with ``--force``. :func:`write_atomic`
writes a temporary file next to the target, flushes it to disk and renames
it into place, so a crash or a full disk never leaves a half-written file.

Only the standard library is imported here.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path


class OutputPathError(ValueError):
    """An output path cannot (or may not) be written; names the flag, the path and why."""

    def __init__(self, flag: str, path: str, why: str) -> None:
        self.flag = flag
        self.path = path
        self.why = why
        super().__init__(f"{flag} {path}: {why}")

    def as_problem(self) -> dict[str, str | None]:
        return {"field": self.flag, "message": self.why, "value": self.path, "limit": None}


def check_output_path(path: str, flag: str, force: bool) -> Path:
    """The target as a :class:`~pathlib.Path`, after checking it can be written.

    Raises
    ------
    OutputPathError
        The folder is missing or not writable, the target is a directory or not a
        regular file (e.g. ``/dev/full``), or it exists and ``force`` is false.
    """
    if not path:
        raise OutputPathError(flag, repr(path), "an empty path")
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.exists():
        raise OutputPathError(flag, path, f"the folder {folder} does not exist")
    if not folder.is_dir():
        raise OutputPathError(flag, path, f"{folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputPathError(flag, path, f"the folder {folder} is not writable")
    try:
        st = p.stat()
    except FileNotFoundError:
        return p
    except OSError as err:
        raise OutputPathError(flag, path, f"cannot inspect it: {err.strerror or err}") from None
    if stat.S_ISDIR(st.st_mode):
        raise OutputPathError(flag, path, "is a directory; give a file name")
    if not stat.S_ISREG(st.st_mode):
        raise OutputPathError(flag, path, "is not a regular file (a device, FIFO or socket)")
    if not force:
        raise OutputPathError(flag, path, "already exists; add --force to replace it")
    return p


def write_atomic(path: str | Path, text: str, force: bool = False) -> None:
    """Write ``text`` (UTF-8) to ``path`` all at once: temp file, fsync, rename.

    Without ``force`` an existing target is never replaced, not even one created
    meanwhile (the final step is a hard link, which fails if the name exists).

    Raises
    ------
    FileExistsError
        ``path`` exists and ``force`` is false.
    OSError
        The disk is full, the folder vanished, ... (the target is then untouched).
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{p.name}.", suffix=".tmp")
    try:
        umask = os.umask(0o022)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # as an ordinary new file, not mkstemp's 0600
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        if force:
            os.replace(tmp, p)
        else:
            try:
                os.link(tmp, p)
            except FileExistsError:
                raise
            except OSError:  # a file system without hard links: check, then rename
                if p.exists():
                    raise FileExistsError(f"{p} already exists") from None
                os.replace(tmp, p)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
