"""Shared test set-up: headless by default, and the real-data corpus when it is present."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from clonemotion.corpus import corpus_dir  # noqa: E402


@pytest.fixture(scope="session")
def corpus() -> Path:
    """The real-data corpus folder; tests that need it skip, saying why, when it is absent."""
    found = corpus_dir()
    if found is None:
        pytest.skip("the real-data corpus is absent: put it at ../shared/corpus or set "
                    "CLONEMOTION_CORPUS")
    return found
