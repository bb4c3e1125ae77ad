"""Where the real-data corpus (recordings made by others with real equipment) lives.

Tests and benchmarks use it; the game never does. ``$CLONEMOTION_CORPUS`` names the folder;
otherwise it is ``../shared/corpus`` beside the repository (or the current folder).
"""

from __future__ import annotations

import os
from pathlib import Path

_REPOSITORY = Path(__file__).resolve().parents[1]


def corpus_dir() -> Path | None:
    """The corpus folder, or None when it is not on this machine."""
    named = os.environ.get("CLONEMOTION_CORPUS")
    candidates = [Path(named)] if named else [
        _REPOSITORY.parent / "shared" / "corpus", Path.cwd().parent / "shared" / "corpus"]
    for candidate in candidates:
        if candidate.is_dir():
            return candidate
    return None
