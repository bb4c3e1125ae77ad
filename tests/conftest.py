"""Shared test set-up: headless by default, and the real-data corpus when it is present."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from clonemotion.corpus import corpus_dir  # noqa: E402

# Property tests check behaviour, not speed: on a busy 2-core machine a slow example must not
# fail a run (timings belong in the benchmarks).
settings.register_profile("clonemotion", deadline=None)
settings.load_profile("clonemotion")


@pytest.fixture(scope="session")
def corpus() -> Path:
    """The real-data corpus folder; tests that need it skip, saying why, when it is absent."""
    found = corpus_dir()
    if found is None:
        pytest.skip("the real-data corpus is absent: put it at ../shared/corpus or set "
                    "CLONEMOTION_CORPUS")
    return found


@pytest.fixture(scope="module")
def ctx():
    """An offscreen OpenGL context (EGL; Mesa's llvmpipe in CI) for a module's drawing tests;
    they skip, saying why, on a machine without one."""
    from clonemotion.errors import DisplayError
    from clonemotion.render.gl import standalone_context

    try:
        context = standalone_context()
    except DisplayError as error:
        pytest.skip(f"no offscreen OpenGL: {error}")
    yield context
    context.release()
