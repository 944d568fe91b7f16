"""Write files so that a reader never sees half of one: write a temporary sibling, then rename."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from pathlib import Path

from warpduel.errors import WarpduelError

# what a write fails with when the disk (or the user's quota, or the file size limit) is full
DISK_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


def disk_full_error(path: str | Path, err: OSError | None = None) -> WarpduelError:
    """The one line a full disk gets, naming what could not be written."""
    what = os.strerror(err.errno).lower() if err is not None and err.errno else "no space left on device"
    return WarpduelError(f"{path}: {what}; nothing was written there",
                         hint="free some space (or write elsewhere) and run it again")


@contextlib.contextmanager
def disk_full_as_error(path: str | Path):
    """Inside it, an OSError of a full disk becomes :func:`disk_full_error` for ``path``; others pass."""
    try:
        yield
    except OSError as e:
        if e.errno in DISK_FULL:
            raise disk_full_error(path, e) from None
        raise


def free_bytes(path: str | Path) -> int:
    """Free space on the disk that ``path`` is (or will be, once its folders are made) written to."""
    path = Path(path)
    while not path.exists() and path != path.parent:
        path = path.parent
    return shutil.disk_usage(path).free


def megabytes(n: float) -> str:
    return f"{n / 1e6:,.0f} MB" if n >= 1e7 else f"{n / 1e6:.1f} MB"


def check_free_space(path: str | Path, need: int, what: str) -> None:
    """Fail before any work if the disk ``path`` is written to cannot take ``need`` bytes of ``what``."""
    free = free_bytes(path)
    if free < need:
        raise WarpduelError(f"{path}: {megabytes(free)} free on its disk, and {what} needs about {megabytes(need)}; "
                            "nothing was run", hint="free some space (or write elsewhere) and run it again")


def check_output_path(path: str | Path, suffixes: tuple[str, ...] = ()) -> Path:
    """Fail before any work if its result could not be written to ``path`` (known extension, an
    existing writable folder, not a folder itself): never compute a result and then lose it."""
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise WarpduelError(f"{path}: unknown extension {path.suffix!r}", hint=f"use one of {', '.join(suffixes)}")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise WarpduelError(f"{path}: the output folder {folder} does not exist")
    if path.is_dir():
        raise WarpduelError(f"{path}: is a folder, not an output file")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise WarpduelError(f"{path}: the output folder {folder} is not writable")
    return path


@contextlib.contextmanager
def atomic_output(path: str | Path, suffix: str = ".tmp", sync: bool = False):
    """Yield a temporary path next to ``path``; on success it is renamed onto ``path`` (with the
    usual permissions), on failure removed: a reader never sees a half-written file. ``sync``
    flushes it to disk before the rename (checkpoints: a crash then keeps the previous one)."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise WarpduelError(f"{path}: the output folder {folder} does not exist")
    if path.is_dir():
        raise WarpduelError(f"{path}: is a folder, not an output file")
    with disk_full_as_error(path):
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=str(folder))
    os.close(fd)
    try:
        with disk_full_as_error(path):  # the writer's, or the sync's: the target keeps what it held
            yield tmp
            if sync:
                with open(tmp, "rb+") as f:
                    os.fsync(f.fileno())
            mask = os.umask(0)
            os.umask(mask)
            os.chmod(tmp, 0o666 & ~mask)
            os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
