"""Process-wide tuning that the command-line entry points apply before heavy work."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_THRESHOLD = -3


def tune_allocator() -> bool:
    """Keep freed memory in the process instead of returning it to the system at once.

    numpy allocates a fresh buffer for every temporary; with glibc's defaults each buffer over
    128 KiB is mapped anew and every page faults on first touch. On virtual machines a fault
    costs about a microsecond, which made the vectorised BVH load and forward kinematics 2-3
    times slower than their arithmetic. Raising the mmap and trim thresholds lets buffers be
    reused. Returns whether the tuning was applied (glibc only; elsewhere nothing changes).
    """
    if not sys.platform.startswith("linux"):
        return False
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, 256 * 1024 * 1024)
    ok &= mallopt(_M_TRIM_THRESHOLD, 512 * 1024 * 1024)
    ok &= mallopt(_M_TOP_PAD, 64 * 1024 * 1024)
    return bool(ok)


@contextmanager
def c_stderr_silenced() -> Iterator[None]:
    """The C library's stderr (file descriptor 2) sent to /dev/null meanwhile: for libraries
    that print their probing there (ALSA looking for a sound device)."""
    try:
        saved = os.dup(2)
    except OSError:  # no stderr to silence
        yield
        return
    sys.stderr.flush()
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 2)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)
