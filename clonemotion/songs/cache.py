"""Derived data kept next to a song (retargeting contacts, charts), keyed by content.

An entry lives in ``songs/<id>/.cache/<name>-<key>.npz``, where the key hashes the bytes of every
input file and the builder's version: when a song's motion or the method changes, the key
changes and the stale entry is never read (it is removed when the new one is written). A cache
that cannot be written (a song on read-only media) or read (a torn or foreign file) costs only
time: the data is built again.
"""

from __future__ import annotations

import hashlib
import io
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from clonemotion.atomicfile import write_atomic
from clonemotion.errors import FileWriteError

CACHE_FOLDER = ".cache"


def content_key(inputs: Sequence[Path], salt: str) -> str:
    """A short hash of ``salt`` and the names and bytes of the input files."""
    digest = hashlib.blake2b(salt.encode(), digest_size=12)
    for path in inputs:
        digest.update(Path(path).name.encode() + b"\0")
        digest.update(Path(path).read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def load_or_build(song_folder: Path, name: str, inputs: Sequence[Path],
                  build: Callable[[], Mapping[str, np.ndarray]], *, version: str
                  ) -> dict[str, np.ndarray]:
    """The arrays ``build()`` makes from ``inputs``, from the cache when it holds them."""
    if not name.isidentifier():
        raise ValueError(f"cache entry names are identifiers, not {name!r}")
    folder = Path(song_folder) / CACHE_FOLDER
    try:
        key = content_key(inputs, f"{name}:{version}")
    except OSError:  # an input missing or unreadable: the builder reading it says so in words
        return {key: np.asarray(value) for key, value in build().items()}
    path = folder / f"{name}-{key}.npz"
    if path.is_file():
        try:
            with np.load(path, allow_pickle=False) as stored:
                return {key: stored[key] for key in stored.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile):
            pass  # torn or foreign: build again and replace it
    data = {key: np.asarray(value) for key, value in build().items()}
    buffer = io.BytesIO()
    np.savez(buffer, **data)
    try:
        folder.mkdir(exist_ok=True)
        write_atomic(path, buffer.getvalue())
    except (OSError, FileWriteError):
        return data
    for stale in folder.glob(f"{name}-*.npz"):
        if stale != path:
            stale.unlink(missing_ok=True)
    return data
