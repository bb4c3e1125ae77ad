"""Writing files so that a crash or power cut leaves the old version or the new one, never a
torn one: write a temporary file beside the target, flush it to disk, then rename it over the
target (an atomic step on POSIX and Windows) and flush the directory entry."""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from clonemotion.errors import FileWriteError


def write_atomic(path: str | Path, data: bytes | str) -> None:
    """Replace ``path`` with ``data`` in one atomic step (text is written as UTF-8).

    Raises :class:`FileWriteError` naming the file when it cannot be written; the old file, if
    any, is then left as it was.
    """
    payload = data.encode("utf-8") if isinstance(data, str) else data
    replace_atomic(path, lambda temporary: temporary.write_bytes(payload))


def replace_atomic(path: str | Path, write: Callable[[Path], object],
                   suffix: str = ".tmp") -> None:
    """Replace ``path`` with what ``write`` puts in the temporary file it is given (for
    libraries that write a file by name themselves), in one atomic step; the temporary file
    ends in ``suffix``. Errors as :func:`write_atomic`'s (a library's RuntimeError too)."""
    with atomic_target(path, suffix) as temporary:
        try:
            write(temporary)
        except (OSError, RuntimeError) as error:
            raise FileWriteError(f"cannot write {path}: {_reason(error)}; the old file, if "
                                 "any, is unchanged") from None


@contextmanager
def atomic_target(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary file beside ``path`` to write (by name, over as long as it takes: a video
    frame by frame); when the block ends it replaces ``path`` in one atomic step, or, when the
    block raises, it is removed and ``path`` stays as it was. Errors as
    :func:`write_atomic`'s."""
    target = Path(path)
    if target.is_dir():
        raise FileWriteError(f"cannot write {target}: it is a folder; name a file")
    if not target.parent.is_dir():
        raise FileWriteError(f"cannot write {target}: the folder {target.parent} does not "
                             "exist")
    try:
        handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix,
                                        dir=target.parent)
        os.close(handle)
    except OSError as error:
        raise FileWriteError(f"cannot write {target}: {error.strerror}") from None
    temporary = Path(name)
    try:
        os.chmod(temporary, _mode_for(target))
        yield temporary  # what the block raises goes on as it is, the temporary file removed
        with open(temporary, "rb+") as stream:
            os.fsync(stream.fileno())
        os.replace(temporary, target)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        raise FileWriteError(f"cannot write {target}: {_reason(error)}; the old file, if any, "
                             "is unchanged") from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    _sync_directory(target.parent)


def _reason(error: BaseException) -> object:
    return error.strerror if isinstance(error, OSError) and error.strerror else error


def _mode_for(target: Path) -> int:
    """The replaced file's permissions, or those a new file gets (temporary files are 0600)."""
    try:
        return target.stat().st_mode & 0o7777
    except FileNotFoundError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def _sync_directory(directory: Path) -> None:
    try:
        descriptor = os.open(directory, os.O_RDONLY)
    except OSError:  # directories cannot be opened on some platforms (Windows)
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def remove_leftovers(path: str | Path, older_than_s: float = 60.0) -> list[Path]:
    """Remove the temporary files that writes of ``path`` cut off by a crash left beside it
    (``.NAME.*.tmp``); only those older than ``older_than_s``, so a write under way in
    another process keeps its own. Returns what was removed."""
    target = Path(path)
    removed = []
    try:
        candidates = list(target.parent.glob(f".{target.name}.*.tmp"))
    except OSError:
        return removed
    for candidate in candidates:
        try:
            if time.time() - candidate.stat().st_mtime > older_than_s:
                candidate.unlink()
                removed.append(candidate)
        except OSError:  # gone meanwhile, or not ours to remove
            continue
    return removed
