"""Writing files so that a crash or power cut leaves the old version or the new one, never a
torn one: write a temporary file beside the target, flush it to disk, then rename it over the
target (an atomic step on POSIX and Windows) and flush the directory entry."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from clonemotion.errors import FileWriteError


def write_atomic(path: str | Path, data: bytes | str) -> None:
    """Replace ``path`` with ``data`` in one atomic step (text is written as UTF-8).

    Raises :class:`FileWriteError` naming the file when it cannot be written; the old file, if
    any, is then left as it was.
    """
    target = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    if target.is_dir():
        raise FileWriteError(f"cannot write {target}: it is a folder; name a file")
    if not target.parent.is_dir():
        raise FileWriteError(f"cannot write {target}: the folder {target.parent} does not "
                             "exist")
    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                             dir=target.parent)
    except OSError as error:
        raise FileWriteError(f"cannot write {target}: {error.strerror}") from None
    try:
        os.chmod(temporary, _mode_for(target))
        with os.fdopen(handle, "wb") as stream:
            stream.write(payload)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, target)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise FileWriteError(f"cannot write {target}: {error.strerror or error}; the old "
                             "file, if any, is unchanged") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    _sync_directory(target.parent)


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
